"""The one place where a vehicle's options choose its compiled step.

Every front-end (model, env, vector env, fleet, batch, scenarios) asks :func:`vehicle_kernels`
for the compiled pieces of its step and adds only its own bookkeeping. A row of
:data:`FAST_STEPS` is a whole-step kernel for the case where nothing needs the rotor path
(healthy rotors, a virtual command the rotors deliver, no damage event inside the step, instant
rotors); every other step runs :func:`quadsim._vehicle_kernels.vehicle_piece`, which composes
every option. Adding a physics term means a term in that kernel (and, if it deserves one, a
fast row here): every front-end then has it.

``tests/validation/test_vehicle_kernel.py`` pins each fast row to the general kernel.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from quadsim import _kernels, _vehicle_kernels
from quadsim.aero import AERO_SIZE
from quadsim.dynamics.quaternion import QUATERNION_STATE_SIZE
from quadsim.integrators import Integrator
from quadsim.state import STATE_SIZE

__all__ = [
    "FAST_STEPS",
    "METHOD_IDS",
    "VehicleKernels",
    "healthy_damage_rows",
    "vehicle_kernels",
]

METHOD_IDS: dict[Integrator, int] = {
    Integrator.EULER: _kernels.METHOD_EULER,
    Integrator.RK4: _kernels.METHOD_RK4,
}
"""Kernel id of each integrator."""

FAST_STEPS: dict[tuple[str, bool], Callable[..., int]] = {
    ("euler", False): _vehicle_kernels.spec_fast_step,
    ("euler", True): _vehicle_kernels.aero_fast_step,
    ("quaternion", False): _vehicle_kernels.quat_fast_step,
}
"""Whole-step kernels by ``(attitude, aero on)``, with instant rotors; the uniform signature
``(states, controls, k, u, t, dt, p, method, a, ext, work) -> status``. A pair not listed
(quaternion with aero) runs the general piece kernel on every step."""


@dataclass(frozen=True)
class VehicleKernels:
    """What a front-end needs to step one vehicle: the chosen kernels and their packed inputs.

    Attributes
    ----------
    attitude : str
        ``"euler"`` (12 states) or ``"quaternion"`` (13 states).
    state_size : int
        12 or 13.
    fast : callable or None
        The whole-step kernel (a :data:`FAST_STEPS` row), or ``None`` where every step takes
        the piece kernel (motor lag on, or a pair without a fast row).
    piece : callable
        :func:`quadsim._vehicle_kernels.vehicle_piece`.
    quaternion, aero_on : bool
        Flags the piece kernel reads.
    aero : numpy.ndarray
        Packed aerodynamic terms, (:data:`quadsim.aero.AERO_SIZE`,) (zeros where off).
    lag : numpy.ndarray
        Packed motor lag ``[tau (s), rate_max (rad/s^2), rotor inertia (kg m^2), unused]``;
        :data:`quadsim._vehicle_kernels.LAG_OFF` for instant rotors.
    method : int
        Kernel id of the integrator.
    """

    attitude: str
    state_size: int
    fast: Callable[..., int] | None
    piece: Callable[..., int]
    quaternion: bool
    aero_on: bool
    aero: np.ndarray
    lag: np.ndarray
    method: int

    def new_work(self) -> np.ndarray:
        """Return scratch rows for the piece kernel and the fast steps, (6, state size)."""
        return np.empty((_vehicle_kernels.VEHICLE_WORK_ROWS, self.state_size))


def vehicle_kernels(
    *,
    attitude: str,
    integrator: Integrator,
    aero: np.ndarray | None,
    lag: np.ndarray | None,
) -> VehicleKernels:
    """Choose the compiled step of a vehicle (arguments already validated by the caller).

    Parameters
    ----------
    attitude : {"euler", "quaternion"}
        The attitude state.
    integrator : Integrator
        RK4 or Euler.
    aero : numpy.ndarray or None
        Packed aerodynamic terms (:meth:`quadsim.aero.AeroOptions.as_array`), ``None`` for none.
    lag : numpy.ndarray or None
        Packed motor lag (4,), ``None`` for instant rotors.
    """
    aero_on = aero is not None
    lag_on = lag is not None
    fast = None if lag_on else FAST_STEPS.get((attitude, aero_on))
    quaternion = attitude == "quaternion"
    return VehicleKernels(
        attitude=attitude,
        state_size=QUATERNION_STATE_SIZE if quaternion else STATE_SIZE,
        fast=fast,
        piece=_vehicle_kernels.vehicle_piece,
        quaternion=quaternion,
        aero_on=aero_on,
        aero=np.zeros(AERO_SIZE) if aero is None else np.ascontiguousarray(aero, np.float64),
        lag=_vehicle_kernels.LAG_OFF if lag is None else np.ascontiguousarray(lag, np.float64),
        method=METHOD_IDS[integrator],
    )


def healthy_damage_rows(n_rotors: int) -> np.ndarray:
    """Damage rows (:data:`quadsim._kernels.DAMAGE_ROWS`, n) of rotors that are all healthy."""
    rows = np.zeros((_kernels.DAMAGE_ROWS, n_rotors))
    rows[0] = 1.0
    return rows
