"""One vehicle's rotor-damage bookkeeping for a step, shared by the single and the vector env.

A step of a damaged vehicle: fire the events due at its start, split it at the event times
inside it, integrate each piece with ``mu(t)`` at every stage
(:func:`quadsim._kernels.advance_rotor_piece`), fire the events at each split point and at its
end. :class:`RotorPath` holds what that needs between steps: the
:class:`~quadsim.damage.RotorDamageManager` (which events fire when, and the log) and the
closed-form decay parameters in the layout the kernels read (:data:`quadsim._kernels.DAMAGE_ROWS`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from quadsim import _ext_kernels, _kernels, _quat_kernels
from quadsim.damage.events import DamageEvent
from quadsim.damage.manager import RotorDamageManager
from quadsim.damage.profile import DamageProfile

__all__ = ["NO_DAMAGE", "RotorPath"]

NO_DAMAGE = DamageProfile(())
"""The empty profile: no event."""


class RotorPath:
    """Damage state of one vehicle between steps, and the piecewise integration of a step.

    Parameters
    ----------
    n_rotors : int
        Rotor count of the vehicle.
    callback : callable, optional
        ``callback(event, snapshot)`` once per fired event, after it is applied.
    """

    def __init__(self, n_rotors: int, callback: Callable[[Any, Any], None] | None = None) -> None:
        self.manager = RotorDamageManager(None, n_rotors=n_rotors)
        self._callback = callback
        self._n_rotors = n_rotors
        self.rows = np.empty((_kernels.DAMAGE_ROWS, n_rotors))
        self.aero: tuple[np.ndarray, np.ndarray] | None = None
        """Opt-in terms for the pieces: ``(packed terms, per-step inputs)`` of
        :mod:`quadsim.aero`, read by reference at each step; ``None`` for the spec's model."""
        self.quaternion = False
        """Integrate the 13-state quaternion model (:func:`quadsim._quat_kernels.
        quat_advance_rotor_piece`) instead of the Euler one (no aero terms then)."""
        self._mix_scratch = np.empty(n_rotors)
        self.reset(None)

    def reset(self, profile: DamageProfile | None) -> None:
        """Re-arm ``profile`` (``None``: no damage) with every rotor healthy (validates first)."""
        self.manager.reset(profile=NO_DAMAGE if profile is None else profile)
        self.active = profile is not None
        self._refresh()

    def inject(self, event: DamageEvent) -> None:
        """Add a single-fire event to this episode."""
        self.manager.inject_event(event)
        self.active = True
        self._refresh_next()

    @property
    def next_event_time(self) -> float:
        """Trigger time of the next unfired event, s (``inf`` when none)."""
        return self._next

    def _refresh_next(self) -> None:
        pending = self.manager.pending_events
        self._next = pending[0].trigger_time if pending else math.inf

    def _refresh(self) -> None:
        mu_anchor, t_anchor, mu_floor, tau, decaying = self.manager.state.decay_arrays()
        self.rows[0], self.rows[1], self.rows[2] = mu_anchor, t_anchor, mu_floor
        self.rows[3], self.rows[4] = tau, decaying
        self.healthy = not decaying.any() and bool(np.all(mu_anchor == 1.0))
        self._refresh_next()

    def _fire(self, t_current: float, t_previous: float) -> list[DamageEvent]:
        fired = self.manager.update(t_current, t_previous, t_current - t_previous)
        if fired:
            self._refresh()
            if self._callback is not None:
                snapshot = self.manager.state
                for event in fired:
                    self._callback(event, snapshot)
        return fired

    def begin(self, t_prev: float, t_next: float) -> tuple[list[DamageEvent], list[float]]:
        """Fire the events due at the start of the step; return them and the split times."""
        if self._next > t_next:
            return [], []
        fired = self._fire(t_prev, t_prev)
        return fired, self.manager.next_event_times(t_prev, t_next)

    def integrate(
        self,
        x_prev: np.ndarray,
        out: np.ndarray,
        omega_sq_sat: np.ndarray,
        t_prev: float,
        t_next: float,
        cuts: list[float],
        params: np.ndarray,
        mix: np.ndarray,
        method: int,
        work: np.ndarray,
        u_work: np.ndarray,
    ) -> tuple[int, list[DamageEvent]]:
        """Integrate ``[t_prev, t_next]`` into ``out``, split at ``cuts``; fire events at cuts.

        Returns the kernel status and the events fired at the cuts.
        """
        fired: list[DamageEvent] = []
        x_a, t_a = x_prev, t_prev
        for t_b in cuts:
            piece = np.empty_like(x_prev)
            status = self._piece(x_a, omega_sq_sat, t_a, t_b, params, mix, method, piece, work,
                                 u_work)  # fmt: skip
            if status != _kernels.STATUS_OK:
                return status, fired
            fired += self._fire(t_b, t_a)
            x_a, t_a = piece, t_b
        status = self._piece(x_a, omega_sq_sat, t_a, t_next, params, mix, method, out, work,
                             u_work)  # fmt: skip
        return status, fired

    def _piece(self, x_a, omega_sq_sat, t_a, t_b, params, mix, method, out, work, u_work) -> int:
        """One piece: the spec's kernel, the extended one (:attr:`aero`) or the quaternion one."""
        if self.quaternion:
            return _quat_kernels.quat_advance_rotor_piece(
                x_a, omega_sq_sat, t_a, t_b, params, mix, self.rows, method, out, work, u_work,
                self._mix_scratch,
            )  # fmt: skip
        if self.aero is None:
            return _kernels.advance_rotor_piece(
                x_a, omega_sq_sat, t_a, t_b, params, mix, self.rows, method, out, work, u_work
            )
        terms, ext = self.aero
        return _ext_kernels.ext_advance_rotor_piece(
            x_a, omega_sq_sat, t_a, t_b, params, mix, self.rows, method, out, work, u_work,
            terms, ext, self._mix_scratch,
        )  # fmt: skip

    def end(self, t_next: float) -> list[DamageEvent]:
        """Fire the events at exactly the end of the step (they act from the next step on)."""
        if self._next > t_next:
            return []
        return self._fire(t_next, self.manager.time)

    def mu_at(self, t: float) -> np.ndarray:
        """Rotor effectiveness at ``t`` from the kernel rows, (n_rotors,)."""
        mu = np.empty(self._n_rotors)
        for i in range(self._n_rotors):
            mu[i] = _kernels.effectiveness(self.rows, i, t)
        return mu
