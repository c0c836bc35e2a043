"""Inertial, geometric and actuator-limit parameters of a rigid-body quadrotor."""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from quadsim._validation import check_finite_real, check_nonnegative, check_positive

__all__ = ["KERNEL_PARAMETER_NAMES", "QuadrotorParameters", "default_parameters"]

KERNEL_PARAMETER_NAMES: tuple[str, ...] = ("m", "g", "Jx", "Jy", "Jz", "kdx", "kdy", "kdz")
"""Order of the entries of :meth:`QuadrotorParameters.as_array` (what the compiled kernels read)."""


@dataclass(frozen=True)
class QuadrotorParameters:
    """Inertial + geometric parameters of a single rigid-body quadrotor (frozen, validated).

    The defaults are the spec's 1.5 kg Hummingbird/Pelican-class research quadrotor.

    Parameters
    ----------
    m : float
        Mass, kg (> 0).
    g : float
        Gravitational acceleration, m/s^2, acting along earth +z (NED down). Must be >= 0.
    Jx, Jy, Jz : float
        Principal moments of inertia about body x, y, z, kg*m^2 (> 0). The inertia tensor is
        ``diag(Jx, Jy, Jz)``.
    arm_length : float
        Distance from the centre of gravity to each rotor hub, m (> 0).
    kdx, kdy, kdz : float
        Linear body-frame drag coefficients, N*s/m (>= 0): drag force ``-diag(kd) @ v_b``.
    thrust_max, thrust_min : float
        Bounds of the collective thrust, N (``thrust_min < thrust_max``). They bound the
        environment's virtual action space; rotor limits are the actuator physics.
    torque_max : float
        Bound on each body torque of the virtual action space, N*m (> 0).

    Raises
    ------
    TypeError
        If a field is not a real number.
    ValueError
        If a field is non-finite or out of its range.
    """

    m: float = 1.5
    g: float = 9.81
    Jx: float = 0.0211
    Jy: float = 0.0211
    Jz: float = 0.0366
    arm_length: float = 0.225
    kdx: float = 0.1
    kdy: float = 0.1
    kdz: float = 0.2
    thrust_max: float = 30.0
    thrust_min: float = 0.0
    torque_max: float = 1.5

    def __post_init__(self) -> None:
        checks = {
            "m": check_positive,
            "g": check_nonnegative,
            "Jx": check_positive,
            "Jy": check_positive,
            "Jz": check_positive,
            "arm_length": check_positive,
            "kdx": check_nonnegative,
            "kdy": check_nonnegative,
            "kdz": check_nonnegative,
            "thrust_max": check_finite_real,
            "thrust_min": check_finite_real,
            "torque_max": check_positive,
        }
        for field in fields(self):
            value = checks[field.name](getattr(self, field.name), field.name)
            object.__setattr__(self, field.name, value)
        if not self.thrust_min < self.thrust_max:
            raise ValueError(
                "thrust_min must be < thrust_max, got "
                f"thrust_min={self.thrust_min!r}, thrust_max={self.thrust_max!r}"
            )

    @classmethod
    def default_parameters(cls) -> QuadrotorParameters:
        """Return the spec's reference platform (1.5 kg, arm 0.225 m)."""
        return cls()

    @property
    def hover_thrust(self) -> float:
        """Collective thrust that holds the vehicle stationary at level attitude, N (``m*g``)."""
        return self.m * self.g

    @property
    def inertia(self) -> np.ndarray:
        """Principal inertias ``[Jx, Jy, Jz]``, kg*m^2, shape (3,) (a new array)."""
        return np.array([self.Jx, self.Jy, self.Jz])

    @property
    def drag(self) -> np.ndarray:
        """Linear drag coefficients ``[kdx, kdy, kdz]``, N*s/m, shape (3,) (a new array)."""
        return np.array([self.kdx, self.kdy, self.kdz])

    def as_array(self) -> np.ndarray:
        """Return the dynamics parameters, float64 (8,), in :data:`KERNEL_PARAMETER_NAMES` order."""
        return np.array([getattr(self, name) for name in KERNEL_PARAMETER_NAMES], dtype=np.float64)


def default_parameters() -> QuadrotorParameters:
    """Return the spec's reference platform (as :meth:`QuadrotorParameters.default_parameters`)."""
    return QuadrotorParameters()
