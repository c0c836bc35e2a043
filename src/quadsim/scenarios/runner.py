r"""Closed-loop simulation of a batch of vehicles: controller, rotors, damage and the model.

One control step of length ``dt`` (zero-order hold of the command):

1. fire the damage events due (one :class:`~quadsim.RotorDamageManager` per vehicle) and read
   the effectiveness ``mu`` at the step's start (held over the step);
2. on fault detection (the first rotor-loss event plus the scenario's detection delay), tell a
   fault-tolerant controller which rotor is lost;
3. the controller gives a virtual command (mapped to rotor speeds squared by
   :func:`quadsim.control.virtual_to_rotor`) or rotor speeds squared directly, clipped to the
   rotor range;
4. the rotor speeds follow their commands with the first-order lag ``Omega(t) = Omega_c +
   (Omega_0 - Omega_c) exp(-t / tau)`` (the exact solution, evaluated at every RK4 stage time;
   :func:`quadsim.rotors.motor_speed_at` without a rate limit);
5. the state advances by one RK4 step (:func:`quadsim.rk4_step`) of
   :func:`quadsim.extended_ode_6dof` (the spec's model plus the vehicle's aerodynamic terms)
   with ``[T, tau] = M (mu Omega(t)^2)``.

A vehicle whose state turns non-finite or reaches ``|cos theta| < 1e-3`` (the Euler model's
singularity) is stopped and marked failed; its state is held from then on. A vehicle with
``ideal_wrench`` takes the virtual command as it is (steps 3-4 skipped; ``mu`` still applies
per rotor through the allocator's inverse).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from quadsim.aero import extended_ode_6dof
from quadsim.control.mixing import virtual_to_rotor
from quadsim.control.reference import Reference
from quadsim.damage import DamageProfile, RotorDamageManager, RotorLossEvent
from quadsim.integrators import rk4_step
from quadsim.scenarios.vehicles import Vehicle

__all__ = ["ControllerSpec", "SimulationResult", "motor_speeds", "simulate"]


@dataclass(frozen=True)
class ControllerSpec:
    """A controller as the runner flies it: the pure function, its gains and how to start it.

    Parameters
    ----------
    name : str
        Display name.
    control : callable
        ``control(state, reference, ctrl_state, gains, params) -> (command, ctrl_state)``.
    gains : object
        Passed through to ``control``.
    init : callable
        ``init(batch_shape) -> ctrl_state``.
    output : str
        ``"virtual"`` (``[T, tau_x, tau_y, tau_z]``) or ``"rotor"`` (speeds squared).
    on_rotor_loss : callable, optional
        ``on_rotor_loss(ctrl_state, detected, rotor_ids) -> ctrl_state`` for a fault-tolerant
        controller (``detected`` a bool mask of batch shape, ``rotor_ids`` ints); ``None`` for a
        controller that is not told.
    horizon : tuple of (int, float), optional
        ``(n, dt)``: the reference is sampled at ``t + k dt`` for ``k = 0..n`` (batch shape
        ``(n + 1,)``, one vehicle only), for a predictive controller.
    """

    name: str
    control: Callable[..., tuple[np.ndarray, Any]]
    gains: Any
    init: Callable[[tuple[int, ...]], Any]
    output: str = "virtual"
    on_rotor_loss: Callable[..., Any] | None = None
    horizon: tuple[int, float] | None = None


class SimulationResult(NamedTuple):
    """A closed-loop flight of ``N`` vehicles over ``K`` steps.

    Attributes
    ----------
    time : numpy.ndarray
        ``(K + 1,)``, s.
    states : numpy.ndarray
        ``(K + 1, N, 12)``, the Euler-model state.
    reference : Reference
        The reference at every time, batch shape ``(K + 1, N)``.
    omega_sq : numpy.ndarray
        Commanded rotor speeds squared, ``(K, N, 4)``, (rad/s)^2.
    mu : numpy.ndarray
        Rotor effectiveness over each step, ``(K, N, 4)``.
    failed : numpy.ndarray
        ``(N,)`` bool: the vehicle's state turned non-finite or reached the Euler singularity.
    detection_time : numpy.ndarray
        ``(N,)``, s: when the rotor loss was declared to the controller (NaN: never).
    """

    time: np.ndarray
    states: np.ndarray
    reference: Reference
    omega_sq: np.ndarray
    mu: np.ndarray
    failed: np.ndarray
    detection_time: np.ndarray


def motor_speeds(omega0: np.ndarray, omega_cmd: np.ndarray, elapsed: float, tau: float | None):
    """Rotor speeds ``elapsed`` s after ``omega0`` with ``omega_cmd`` held (rad/s, any shape).

    The exact first-order response without a rate limit; ``tau = None`` is an ideal rotor.
    """
    if tau is None:
        return omega_cmd
    return omega_cmd + (omega0 - omega_cmd) * np.exp(-elapsed / tau)


def _loss_of(profile: DamageProfile | None) -> tuple[float, int] | None:
    losses = [e for e in (profile or ()) if isinstance(e, RotorLossEvent)]
    if not losses:
        return None
    first = min(losses, key=lambda e: e.trigger_time)
    return first.trigger_time, first.rotor_id


def _stack_reference(refs: list[Reference]) -> Reference:
    return Reference(*(np.stack(parts) for parts in zip(*refs, strict=True)))


def simulate(
    vehicle: Vehicle,
    controller: ControllerSpec,
    trajectory: Callable[[np.ndarray], Reference],
    x0: np.ndarray,
    duration: float,
    dt: float,
    *,
    profiles: list[DamageProfile | None] | None = None,
    detection_delay: float | None = None,
) -> SimulationResult:
    """Fly ``N`` vehicles in closed loop (see the module docstring for one step).

    Parameters
    ----------
    vehicle : Vehicle
        What is flown (every vehicle of the batch is the same airframe).
    controller : ControllerSpec
        The controller.
    trajectory : callable
        ``trajectory(t) -> Reference`` for a time array ``t`` of shape ``(N,)`` (one time per
        vehicle; a vehicle's start offset can be folded in by the caller).
    x0 : numpy.ndarray
        Initial Euler-model states, ``(N, 12)``; rotors start at the hover speed.
    duration, dt : float
        Flight time and control period, s.
    profiles : list of DamageProfile or None, optional
        One damage profile per vehicle (``None``: no damage).
    detection_delay : float, optional
        Delay, s, after the first :class:`~quadsim.RotorLossEvent` at which a fault-tolerant
        controller is told which rotor is lost; ``None``: never told.

    Returns
    -------
    SimulationResult
        Time, states, reference, rotor commands, effectiveness and failure flags.

    Raises
    ------
    ValueError
        On ``x0`` not of shape ``(N, 12)``, non-positive ``duration`` or ``dt``, or a profile
        list of the wrong length.
    """
    x = np.array(x0, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 12:
        raise ValueError(f"x0 must have shape (N, 12), got shape {x.shape}")
    if not (duration > 0.0 and dt > 0.0):
        raise ValueError(f"duration and dt must be > 0, got duration={duration!r}, dt={dt!r}")
    n = x.shape[0]
    profiles = [None] * n if profiles is None else list(profiles)
    if len(profiles) != n:
        raise ValueError(f"profiles must have {n} entries (one per vehicle), got {len(profiles)}")
    steps = round(duration / dt)
    params = vehicle.params
    mix = vehicle.allocator.matrix
    aero = vehicle.aero.as_array()
    managers = [RotorDamageManager(p) for p in profiles]
    for manager in managers:
        manager.reset()
    losses = [_loss_of(p) for p in profiles]
    detect_at = np.array(
        [np.inf if (loss is None or detection_delay is None) else loss[0] + detection_delay
         for loss in losses]
    )  # fmt: skip
    lost_rotor = np.array([-1 if loss is None else loss[1] for loss in losses])
    detected = np.zeros(n, dtype=bool)
    detection_time = np.full(n, np.nan)
    hover = np.sqrt(params.hover_thrust / (4.0 * vehicle.allocator.k_T))
    omega = np.full((n, 4), hover)
    ctrl_state = controller.init((n,) if controller.horizon is None else ())
    failed = np.zeros(n, dtype=bool)
    time = np.arange(steps + 1) * dt
    states = np.empty((steps + 1, n, 12))
    states[0] = x
    omega_sq_log = np.empty((steps, n, 4))
    mu_log = np.empty((steps, n, 4))
    refs = []
    for k in range(steps):
        t = time[k]
        mu = np.empty((n, 4))
        for i, manager in enumerate(managers):
            manager.update(t, time[k - 1] if k else t, dt)
            mu[i] = manager.mu_at(float(t))
        mu_log[k] = mu
        ref = trajectory(np.full(n, t))
        refs.append(ref)
        newly = ~detected & (t >= detect_at - 1e-12)
        if newly.any() and controller.on_rotor_loss is not None:
            ctrl_state = controller.on_rotor_loss(ctrl_state, newly, lost_rotor)
            detection_time[newly] = t
            detected |= newly
        if controller.horizon is None:
            with np.errstate(over="ignore", invalid="ignore"):
                command, ctrl_state = controller.control(
                    x, ref, ctrl_state, controller.gains, params
                )
        else:
            count, step = controller.horizon
            horizon_ref = trajectory(t + step * np.arange(count + 1))
            command, ctrl_state = controller.control(
                x[0], horizon_ref, ctrl_state, controller.gains, params
            )
            command = command[None]
        if vehicle.ideal_wrench:
            omega_sq = command @ vehicle.allocator.matrix_inverse.T
        elif controller.output == "virtual":
            omega_sq = virtual_to_rotor(command, vehicle.allocator, vehicle.omega_max)
        else:
            omega_sq = np.clip(command, 0.0, vehicle.omega_max**2)
        omega_sq_log[k] = omega_sq
        omega_cmd = np.sqrt(np.maximum(omega_sq, 0.0))

        def rhs(xs, _u, ts, _p, t0=t, w0=omega, wc=omega_cmd, mu=mu, w2=omega_sq):
            if vehicle.ideal_wrench:
                return extended_ode_6dof(xs, (mu * w2) @ mix.T, ts, params, aero)
            w = motor_speeds(w0, wc, ts - t0, vehicle.motor_tau)
            return extended_ode_6dof(xs, (mu * w * w) @ mix.T, ts, params, aero)

        with np.errstate(over="ignore", invalid="ignore"):
            x_new = rk4_step(rhs, x, None, t, dt, params)
        omega = motor_speeds(omega, omega_cmd, dt, vehicle.motor_tau)
        bad = ~np.isfinite(x_new).all(axis=1) | (np.abs(np.cos(x_new[:, 7])) < 1e-3)
        failed |= bad
        x = np.where(failed[:, None], x, x_new)
        states[k + 1] = x
    refs.append(trajectory(np.full(n, time[-1])))
    return SimulationResult(
        time, states, _stack_reference(refs), omega_sq_log, mu_log, failed, detection_time
    )
