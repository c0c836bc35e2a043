r"""Nonlinear MPC with CasADi (the ``mpc`` extra), on the spec's model written symbolically.

:func:`symbolic_dynamics` builds a CasADi function ``f(x, u)`` from the spec's own equations:
it calls :func:`quadsim.dynamics.euler6dof.euler6dof_rhs_trig` (plain arithmetic on the
sines and cosines of the Euler angles) with CasADi symbols, so there is no second copy of the
model to drift; a test pins it to :func:`quadsim.quadrotor_ode_6dof` at 1e-12.

:func:`build_mpc` sets up a multiple-shooting problem over ``N`` intervals of ``dt_mpc``
(RK4 per interval, the input held):

.. math::

    \min \sum_{k=0}^{N-1} \lVert x_k - x_{ref,k} \rVert_Q^2
        + \lVert u_k - u_{hover} \rVert_R^2 + \lVert x_N - x_{ref,N} \rVert_{Q}^2

subject to ``x_0 = x``, ``x_{k+1} = RK4(x_k, u_k)`` and ``0 <= T <= thrust_max``, ``|tau_i|
<= torque_max``, solved by IPOPT (bundled with CasADi), warm-started from the last solution.
:func:`mpc_control` applies the first input. It serves one vehicle (not batched).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from quadsim.control.reference import Reference
from quadsim.dynamics.euler6dof import euler6dof_rhs_trig
from quadsim.params import QuadrotorParameters

__all__ = ["MPCGains", "MPCState", "build_mpc", "mpc_control", "mpc_init", "symbolic_dynamics"]


def _casadi() -> Any:
    try:
        import casadi
    except ImportError as exc:
        raise ImportError(
            "quadsim.control.mpc needs CasADi: install the 'mpc' extra (pip install quadsim[mpc])"
        ) from exc
    return casadi


def symbolic_dynamics(params: QuadrotorParameters) -> Any:
    """CasADi function ``f(x[12], u[4]) -> dx/dt[12]`` of the spec's model.

    Parameters
    ----------
    params : QuadrotorParameters
        Vehicle parameters (numbers baked into the function).

    Returns
    -------
    casadi.Function
        ``f(x, u)`` with the state order of :data:`quadsim.state.STATE_NAMES`.
    """
    ca = _casadi()
    x = ca.SX.sym("x", 12)
    u = ca.SX.sym("u", 4)
    phi, theta, psi = x[6], x[7], x[8]
    derivs = euler6dof_rhs_trig(
        x[3], x[4], x[5], ca.sin(phi), ca.cos(phi), ca.sin(theta), ca.cos(theta),
        ca.sin(psi), ca.cos(psi), x[9], x[10], x[11], u[0], u[1], u[2], u[3],
        params.m, params.g, params.Jx, params.Jy, params.Jz, params.kdx, params.kdy, params.kdz,
    )  # fmt: skip
    return ca.Function("quadrotor_ode_6dof", [x, u], [ca.vertcat(*derivs)], ["x", "u"], ["dx"])


@dataclass(frozen=True)
class MPCGains:
    """A built NMPC problem (frozen). Make it with :func:`build_mpc`.

    Parameters
    ----------
    horizon : int
        Number of shooting intervals ``N``.
    dt_mpc : float
        Interval length, s.
    solver : object
        The CasADi ``nlpsol`` function.
    lower, upper : numpy.ndarray
        Bounds of the decision vector.
    u_hover : numpy.ndarray
        Hover input (4,).
    """

    horizon: int
    dt_mpc: float
    solver: Any
    lower: np.ndarray
    upper: np.ndarray
    u_hover: np.ndarray


class MPCState(NamedTuple):
    """Warm start of the NMPC: the last solution's decision vector (or ``None``)."""

    guess: np.ndarray | None


def mpc_init(batch_shape: tuple[int, ...] = ()) -> MPCState:
    """Return an empty :class:`MPCState` (one vehicle; ``batch_shape`` must be ``()``).

    Raises
    ------
    ValueError
        If ``batch_shape`` is not ``()``.
    """
    if tuple(batch_shape) != ():
        raise ValueError(f"the NMPC serves one vehicle: batch_shape must be (), got {batch_shape}")
    return MPCState(None)


def build_mpc(
    params: QuadrotorParameters,
    *,
    horizon: int = 10,
    dt_mpc: float = 0.1,
    state_weights: Any = None,
    input_weights: Any = None,
    max_iter: int = 50,
) -> MPCGains:
    """Build the multiple-shooting NMPC (see the module docstring).

    Parameters
    ----------
    params : QuadrotorParameters
        Vehicle; its ``thrust_min/max`` and ``torque_max`` bound the inputs.
    horizon : int
        Shooting intervals ``N`` (>= 1).
    dt_mpc : float
        Interval, s (> 0).
    state_weights, input_weights : array_like, optional
        Diagonals of ``Q`` (12) and ``R`` (4); defaults: 10 on position, 1 on velocity and
        attitude, 0.1 on rates; 0.01 on thrust, 1 on torques.
    max_iter : int
        IPOPT iteration limit per solve.

    Returns
    -------
    MPCGains
        The solver and its bounds.

    Raises
    ------
    ValueError
        On ``horizon < 1`` or ``dt_mpc <= 0``.
    ImportError
        Without CasADi (the ``mpc`` extra).
    """
    ca = _casadi()
    if int(horizon) != horizon or horizon < 1:
        raise ValueError(f"horizon must be an int >= 1, got {horizon!r}")
    if not dt_mpc > 0.0:
        raise ValueError(f"dt_mpc must be > 0, got {dt_mpc!r}")
    q = np.array([10.0] * 3 + [1.0] * 6 + [0.1] * 3) if state_weights is None else state_weights
    r = np.array([0.01, 1.0, 1.0, 1.0]) if input_weights is None else input_weights
    q = np.asarray(q, dtype=np.float64)
    r = np.asarray(r, dtype=np.float64)
    f = symbolic_dynamics(params)
    x_sym = ca.SX.sym("x", 12)
    u_sym = ca.SX.sym("u", 4)
    h = dt_mpc
    k1 = f(x_sym, u_sym)
    k2 = f(x_sym + 0.5 * h * k1, u_sym)
    k3 = f(x_sym + 0.5 * h * k2, u_sym)
    k4 = f(x_sym + h * k3, u_sym)
    step = ca.Function("rk4", [x_sym, u_sym], [x_sym + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    n = int(horizon)
    xs = ca.SX.sym("X", 12, n + 1)
    us = ca.SX.sym("U", 4, n)
    p = ca.SX.sym("P", 12 + 12 * (n + 1))
    u_hover = np.array([params.hover_thrust, 0.0, 0.0, 0.0])
    cost = 0
    constraints = [xs[:, 0] - p[0:12]]
    for k in range(n):
        ref_k = p[12 + 12 * k : 24 + 12 * k]
        err = xs[:, k] - ref_k
        du = us[:, k] - u_hover
        cost += ca.dot(q * err, err) + ca.dot(r * du, du)
        constraints.append(xs[:, k + 1] - step(xs[:, k], us[:, k]))
    err = xs[:, n] - p[12 + 12 * n :]
    cost += ca.dot(q * err, err)
    decision = ca.vertcat(ca.reshape(xs, -1, 1), ca.reshape(us, -1, 1))
    nlp = {"x": decision, "f": cost, "g": ca.vertcat(*constraints), "p": p}
    options = {"ipopt.print_level": 0, "print_time": False, "ipopt.max_iter": int(max_iter)}
    options["ipopt.sb"] = "yes"
    solver = ca.nlpsol("nmpc", "ipopt", nlp, options)
    lower = np.concatenate(
        [np.full(12 * (n + 1), -np.inf),
         np.tile([params.thrust_min, *([-params.torque_max] * 3)], n)]
    )  # fmt: skip
    upper = np.concatenate(
        [np.full(12 * (n + 1), np.inf), np.tile([params.thrust_max, *([params.torque_max] * 3)], n)]
    )
    return MPCGains(n, float(dt_mpc), solver, lower, upper, u_hover)


def mpc_control(
    state: np.ndarray,
    reference: Reference,
    ctrl_state: MPCState,
    gains: MPCGains,
    params: QuadrotorParameters,
) -> tuple[np.ndarray, MPCState]:
    """Solve the NMPC from ``state`` and return its first input.

    Parameters
    ----------
    state : numpy.ndarray
        Euler-model state (12,).
    reference : Reference
        Batch shape ``(N + 1,)``: the reference at ``t + k dt_mpc``, ``k = 0..N`` (position,
        velocity rotated into the body frame at the reference heading, heading; zero tilt
        and rates).
    ctrl_state : MPCState
        Warm start.
    gains : MPCGains
        From :func:`build_mpc`.
    params : QuadrotorParameters
        Unused (the problem holds the vehicle); kept for the common signature.

    Returns
    -------
    command : numpy.ndarray
        ``[T, tau_x, tau_y, tau_z]`` (4,), N and N*m.
    ctrl_state : MPCState
        The solution, for the next warm start.

    Raises
    ------
    ValueError
        If the reference does not have ``N + 1`` samples or ``state`` is not (12,).
    """
    x = np.asarray(state, dtype=np.float64)
    n = gains.horizon
    if x.shape != (12,):
        raise ValueError(f"state must have shape (12,), got shape {x.shape}")
    pos = np.asarray(reference.pos, dtype=np.float64)
    if pos.shape != (n + 1, 3):
        raise ValueError(
            f"reference must have {n + 1} samples (shape ({n + 1}, 3)), got {pos.shape}"
        )
    yaw = np.asarray(reference.yaw, dtype=np.float64)
    vel = np.asarray(reference.vel, dtype=np.float64)
    c, s = np.cos(yaw), np.sin(yaw)
    refs = np.zeros((n + 1, 12))
    refs[:, 0:3] = pos
    refs[:, 3] = c * vel[:, 0] + s * vel[:, 1]
    refs[:, 4] = -s * vel[:, 0] + c * vel[:, 1]
    refs[:, 5] = vel[:, 2]
    refs[:, 8] = x[8] + np.angle(np.exp(1j * (yaw - x[8])))
    if ctrl_state.guess is None:
        guess = np.concatenate([np.tile(x, n + 1), np.tile(gains.u_hover, n)])
    else:
        guess = ctrl_state.guess
    solution = gains.solver(
        x0=guess, p=np.concatenate([x, refs.reshape(-1)]), lbx=gains.lower, ubx=gains.upper,
        lbg=0.0, ubg=0.0,
    )  # fmt: skip
    decision = np.asarray(solution["x"]).reshape(-1)
    u0 = decision[12 * (n + 1) : 12 * (n + 1) + 4]
    # Warm start: shift the trajectory and the inputs by one interval.
    states = decision[: 12 * (n + 1)].reshape(n + 1, 12)
    inputs = decision[12 * (n + 1) :].reshape(n, 4)
    shifted = np.concatenate(
        [
            np.vstack([states[1:], states[-1:]]).reshape(-1),
            np.vstack([inputs[1:], inputs[-1:]]).reshape(-1),
        ]
    )
    return u0.copy(), MPCState(shifted)
