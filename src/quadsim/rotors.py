r"""Rotor dynamics: first-order motor lag with speed and rate limits, and rotor reaction torques.

Motor lag. Each rotor speed ``Omega`` (rad/s) follows its command ``Omega_c`` (held over a step,
clipped to ``[omega_min, omega_max]``) by

.. math::

    \dot\Omega = \mathrm{sat}_{\pm\dot\Omega_{max}}\bigl((\Omega_c - \Omega) / \tau\bigr),

whose exact solution is a ramp at ``rate_max`` while ``|Omega_c - Omega| > tau * rate_max``,
then the exponential ``Omega_c + (Omega - Omega_c) exp(-t / tau)``. :func:`motor_speed_at`
evaluates it in closed form at any elapsed time, so a step update is exact for any ``dt`` and an
integrator can read the rotor speeds at its stage times (as the damage effectiveness is read).
Without a rate limit (``rate_max = inf``) it is the pure exponential. The speed stays inside the
limits when it starts inside them.

Reaction torques of spinning rotors (rotor inertia ``J_r`` about the body z axis, spin
``s_i = +1`` for a rotor turning counter-clockwise seen from above, as
:attr:`quadsim.allocation.XConfigAllocator.rotor_spin`): each rotor's angular momentum is
``h_i = -s_i J_r Omega_i e_z`` (body FRD, z down), and the body feels
``-dh/dt - omega x h``, i.e. with ``Omega_net = sum_i s_i Omega_i``

.. math::

    \tau_{gyro} = J_r \Omega_{net} (q, -p, 0), \qquad \tau_{z,inertia} = J_r \dot\Omega_{net}.

:func:`rotor_reaction_torque` returns their sum (body frame, N*m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba.extending import register_jitable

from quadsim._validation import as_finite_vector, check_finite_real, check_positive

__all__ = ["MotorLag", "motor_rate_at", "motor_speed_at", "rotor_reaction_torque"]


@register_jitable
def motor_speed_at(omega0, omega_cmd, elapsed, tau, rate_max):
    """Rotor speed (rad/s) ``elapsed`` seconds after ``omega0`` with ``omega_cmd`` held.

    The exact solution of ``dOmega/dt = sat((omega_cmd - Omega) / tau, +-rate_max)``: a ramp
    at ``rate_max`` (rad/s^2) until the error is ``tau * rate_max``, then the exponential with
    time constant ``tau`` (s). ``rate_max = inf`` gives the pure exponential. Scalars.
    """
    error = omega_cmd - omega0
    knee = tau * rate_max
    if abs(error) <= knee:
        return omega_cmd - error * math.exp(-elapsed / tau)
    direction = 1.0 if error > 0.0 else -1.0
    ramp_time = (abs(error) - knee) / rate_max
    if elapsed <= ramp_time:
        return omega0 + direction * rate_max * elapsed
    return omega_cmd - direction * knee * math.exp(-(elapsed - ramp_time) / tau)


@register_jitable
def motor_rate_at(omega0, omega_cmd, elapsed, tau, rate_max):
    """``dOmega/dt`` (rad/s^2) of :func:`motor_speed_at` at the same arguments."""
    omega = motor_speed_at(omega0, omega_cmd, elapsed, tau, rate_max)
    rate = (omega_cmd - omega) / tau
    return min(max(rate, -rate_max), rate_max)


@register_jitable
def rotor_reaction_torque(p, q, omega_net, omega_net_rate, rotor_inertia):
    """Gyroscopic plus rotor-acceleration torque on the body, N*m (body FRD).

    Parameters are the body rates ``p, q`` (rad/s), ``Omega_net = sum s_i Omega_i`` (rad/s)
    and its rate (rad/s^2), and the rotor inertia ``J_r`` (kg*m^2).

    Returns
    -------
    tuple
        ``(tau_x, tau_y, tau_z) = J_r * (Omega_net * q, -Omega_net * p, dOmega_net/dt)``.
    """
    return (
        rotor_inertia * omega_net * q,
        -rotor_inertia * omega_net * p,
        rotor_inertia * omega_net_rate,
    )


@dataclass(frozen=True)
class MotorLag:
    """First-order motor lag with speed and rate limits (frozen, validated).

    Parameters
    ----------
    tau : float
        Motor time constant, s (> 0); 12.5-50 ms across platforms, 30 ms a fair default.
    omega_min, omega_max : float
        Speed limits, rad/s (``0 <= omega_min < omega_max``, finite); commands are clipped.
    rate_max : float
        Largest ``|dOmega/dt|``, rad/s^2 (> 0; ``inf`` for no rate limit).

    Raises
    ------
    TypeError, ValueError
        On a non-real value or one out of its range (the field is named).
    """

    tau: float = 0.03
    omega_min: float = 0.0
    omega_max: float = 1000.0
    rate_max: float = math.inf

    def __post_init__(self) -> None:
        object.__setattr__(self, "tau", check_positive(self.tau, "tau"))
        low = check_finite_real(self.omega_min, "omega_min")
        high = check_finite_real(self.omega_max, "omega_max")
        if not 0.0 <= low < high:
            raise ValueError(
                f"need 0 <= omega_min < omega_max, got omega_min={low!r}, omega_max={high!r}"
            )
        object.__setattr__(self, "omega_min", low)
        object.__setattr__(self, "omega_max", high)
        rate = self.rate_max
        if isinstance(rate, bool) or not isinstance(rate, int | float | np.floating | np.integer):
            raise TypeError(f"rate_max must be a real number, got {type(rate).__name__}")
        rate = float(rate)
        if not rate > 0.0 or math.isnan(rate):
            raise ValueError(f"rate_max must be > 0 (inf for no limit), got {rate!r}")
        object.__setattr__(self, "rate_max", rate)

    def advance(self, omega: Any, omega_cmd: Any, dt: float) -> np.ndarray:
        """Exact rotor speeds after ``dt`` with the clipped command held.

        Parameters
        ----------
        omega : array_like
            Current rotor speeds, rad/s, shape (n,) (inside the speed limits).
        omega_cmd : array_like
            Commanded speeds, rad/s, shape (n,) (clipped to the limits here).
        dt : float
            Step, s (> 0).

        Returns
        -------
        numpy.ndarray
            New speeds, rad/s, shape (n,).
        """
        omega = as_finite_vector(omega, "omega", np.size(omega))
        cmd = as_finite_vector(omega_cmd, "omega_cmd", omega.size)
        dt = check_positive(dt, "dt")
        cmd = np.clip(cmd, self.omega_min, self.omega_max)
        return np.array(
            [
                motor_speed_at(w, c, dt, self.tau, self.rate_max)
                for w, c in zip(omega, cmd, strict=True)
            ]
        )
