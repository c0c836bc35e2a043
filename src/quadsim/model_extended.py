"""``ExtendedQuadrotor``: the spec's Euler model with opt-in aerodynamics, wind and disturbances.

It is :class:`~quadsim.model.NonlinearQuadrotor` (same state, history, errors and API) plus an
:class:`~quadsim.aero.AeroOptions` and per-step external force and torque. A step with every term
off and no external wrench runs the spec's own kernel (:func:`quadsim._kernels.step_into`), so it
is the spec model bit for bit; otherwise it runs :func:`quadsim._ext_kernels.ext_step_into`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from quadsim import _ext_kernels, _kernels
from quadsim._validation import as_finite_vector
from quadsim.aero import EXTERNAL_SIZE, AeroOptions
from quadsim.airframes import resolve_params
from quadsim.model import NonlinearQuadrotor
from quadsim.params import QuadrotorParameters
from quadsim.state import CONTROL_SIZE

__all__ = ["ExtendedQuadrotor"]


class ExtendedQuadrotor(NonlinearQuadrotor):
    """Euler-attitude 6-DoF model with opt-in aerodynamic and disturbance terms.

    Parameters
    ----------
    x0, selected_state_output, t0, dt, integrator
        As for :class:`~quadsim.model.NonlinearQuadrotor`.
    params : QuadrotorParameters, optional
        Vehicle parameters (keyword-only); default the spec's.
    airframe : str, optional
        Name of an airframe preset, instead of ``params``.
    aero : AeroOptions, optional
        The terms to switch on; default none (the spec's model).

    Raises
    ------
    ValueError, TypeError
        As for :class:`~quadsim.model.NonlinearQuadrotor`; also for an unknown airframe, both
        ``params`` and ``airframe``, or ``aero`` not an :class:`~quadsim.aero.AeroOptions`.

    Notes
    -----
    Turbulence (if set) is sampled once per step from its seeded generator and held over the
    step; :meth:`restart` restarts the series, so a rerun is identical. Constant wind and the
    gust are evaluated at every integrator stage time.
    """

    def __init__(
        self,
        x0: Any,
        selected_state_output: Sequence[str | int] | None = None,
        t0: float = 0,
        dt: float = 0.01,
        integrator: str = "rk4",
        *,
        params: QuadrotorParameters | None = None,
        airframe: str | None = None,
        aero: AeroOptions | None = None,
    ) -> None:
        params = resolve_params(params, airframe)
        if aero is None:
            aero = AeroOptions()
        elif not isinstance(aero, AeroOptions):
            raise TypeError(f"aero must be an AeroOptions, got {type(aero).__name__}")
        super().__init__(x0, selected_state_output, t0, dt, integrator, params=params)
        self._aero = aero
        self._aero_array = aero.as_array()
        self._any_term = aero.any_on
        self._ext = np.zeros(EXTERNAL_SIZE)
        self._turbulence = None if aero.turbulence is None else aero.turbulence.generator(self.dt)

    @property
    def aero(self) -> AeroOptions:
        """The opt-in terms (frozen)."""
        return self._aero

    def run_step(
        self, u: Any, *, force_b: Any | None = None, torque_b: Any | None = None
    ) -> np.ndarray:
        """Advance one step of ``dt`` with ``u``, and optional external wrench, held constant.

        Parameters
        ----------
        u : array_like
            ``[T, tau_x, tau_y, tau_z]``: 4 finite entries, N and N*m (body frame).
        force_b : array_like, optional
            External force on the centre of gravity, body FRD, N (3 finite entries).
        torque_b : array_like, optional
            External torque, body FRD, N*m (3 finite entries).

        Returns
        -------
        numpy.ndarray
            A flat copy of the new state (or the selected entries), as for the spec's model.

        Raises
        ------
        ValueError
            On a bad ``u``, ``force_b`` or ``torque_b`` (nothing changes).
        GimbalLockError, NonFiniteStateError
            As for the spec's model (the step is not taken).
        """
        if not self._any_term and force_b is None and torque_b is None:
            return super().run_step(u)
        ext = self._ext
        ext[:] = 0.0
        if force_b is not None:
            ext[0:3] = as_finite_vector(force_b, "force_b", 3)
        if torque_b is not None:
            ext[3:6] = as_finite_vector(torque_b, "torque_b", 3)
        u_arr = as_finite_vector(u, "u", CONTROL_SIZE)
        k = self._k
        if k == self._controls.shape[0]:
            self._grow()
        if self._turbulence is not None:
            ext[6:9] = self._turbulence.next()
        status = _ext_kernels.ext_step_into(
            self._states, self._controls, k, u_arr, self.time, self.dt, self._param_array,
            self._method_id, self._aero_array, ext, self._work,
        )  # fmt: skip
        if status != _kernels.STATUS_OK:
            self._raise_for(status, u_arr)
        self._k = k + 1
        if self._selection is None:
            return self._states[k + 1].copy()
        return self._states[k + 1, self._selection]

    def restart(self) -> None:
        """Return to ``x0`` at ``t0``, clear the history and restart the turbulence series."""
        super().restart()
        if self._turbulence is not None:
            self._turbulence.reset()
