r"""Linearisation of the spec's model and LQR about hover.

:func:`linearize` returns the Jacobians ``A = df/dx`` (12 x 12) and ``B = df/du`` (12 x 4) of
:func:`quadsim.quadrotor_ode_6dof` at any ``(x, u)``, by the complex step

.. math::

    \frac{\partial f}{\partial x_j} = \frac{\operatorname{Im} f(x + i h e_j)}{h},
    \qquad h = 10^{-30},

which has no subtractive cancellation, so the Jacobians are exact to rounding. It evaluates the
spec's own equations (:func:`quadsim.dynamics.euler6dof.euler6dof_rhs`, plain arithmetic with
``sin`` and ``cos``, which NumPy extends to complex numbers).

:func:`design_lqr` linearises about hover at heading ``yaw`` and solves the continuous
algebraic Riccati equation with :func:`scipy.linalg.solve_continuous_are` (SciPy: the
``control`` extra). :func:`lqr_control` applies ``u = u_hover - K (x - x_ref)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from quadsim._validation import as_finite_vector
from quadsim.control.reference import Reference
from quadsim.dynamics.euler6dof import euler6dof_rhs
from quadsim.params import QuadrotorParameters
from quadsim.state import CONTROL_SIZE, STATE_SIZE

__all__ = ["LQRGains", "design_lqr", "hover_point", "linearize", "lqr_control"]

_COMPLEX_STEP = 1e-30


def _rhs(x: np.ndarray, u: np.ndarray, params: QuadrotorParameters) -> np.ndarray:
    derivs = euler6dof_rhs(
        *(x[..., i] for i in range(3, 12)),
        *(u[..., i] for i in range(4)),
        params.m, params.g, params.Jx, params.Jy, params.Jz, params.kdx, params.kdy, params.kdz,
    )  # fmt: skip
    return np.stack(np.broadcast_arrays(*derivs), axis=-1)


def linearize(
    x: np.ndarray, u: np.ndarray, params: QuadrotorParameters
) -> tuple[np.ndarray, np.ndarray]:
    """Jacobians of the spec's 6-DoF model at ``(x, u)`` (complex step, exact to rounding).

    Parameters
    ----------
    x : array_like
        State, 12 entries (:data:`quadsim.state.STATE_NAMES`; NED m, body m/s, rad, rad/s).
    u : array_like
        ``[T, tau_x, tau_y, tau_z]``, N and N*m.
    params : QuadrotorParameters
        Vehicle parameters.

    Returns
    -------
    A : numpy.ndarray
        ``d(dx/dt)/dx``, shape (12, 12).
    B : numpy.ndarray
        ``d(dx/dt)/du``, shape (12, 4).

    Raises
    ------
    ValueError
        If ``x`` or ``u`` has the wrong length or a non-finite entry.
    """
    x = as_finite_vector(x, "x", STATE_SIZE)
    u = as_finite_vector(u, "u", CONTROL_SIZE)
    eye_x = np.eye(STATE_SIZE) * (1j * _COMPLEX_STEP)
    eye_u = np.eye(CONTROL_SIZE) * (1j * _COMPLEX_STEP)
    jac_x = _rhs(x + eye_x, np.broadcast_to(u, (STATE_SIZE, CONTROL_SIZE)), params)
    jac_u = _rhs(np.broadcast_to(x, (CONTROL_SIZE, STATE_SIZE)), u + eye_u, params)
    return jac_x.imag.T / _COMPLEX_STEP, jac_u.imag.T / _COMPLEX_STEP


def hover_point(
    params: QuadrotorParameters, position_ned: Any = (0.0, 0.0, 0.0), yaw: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Hover equilibrium ``(x, u)``: at rest at ``position_ned`` (m) and ``yaw`` (rad), ``T = m g``.

    Returns
    -------
    x : numpy.ndarray
        State (12,).
    u : numpy.ndarray
        ``[m g, 0, 0, 0]`` (4,). With the spec's linear drag the point is an exact equilibrium.
    """
    x = np.zeros(STATE_SIZE)
    x[0:3] = as_finite_vector(position_ned, "position_ned", 3)
    x[8] = as_finite_vector(yaw, "yaw", 1)[0]
    return x, np.array([params.hover_thrust, 0.0, 0.0, 0.0])


def _solve_care(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    try:
        from scipy.linalg import solve_continuous_are
    except ImportError as exc:
        raise ImportError(
            "design_lqr needs SciPy: install the 'control' extra (pip install quadsim[control])"
        ) from exc
    return solve_continuous_are(a, b, q, r)


@dataclass(frozen=True)
class LQRGains:
    """A state-feedback gain about an equilibrium (frozen; the arrays are read-only).

    Parameters
    ----------
    K : numpy.ndarray
        Gain, shape (4, 12): ``u = u_eq - K (x - x_ref)``; units N or N*m per state unit.
    x_eq : numpy.ndarray
        Equilibrium state, (12,).
    u_eq : numpy.ndarray
        Equilibrium input, (4,).
    A, B : numpy.ndarray
        The linearisation the gain was designed on, (12, 12) and (12, 4).
    """

    K: np.ndarray
    x_eq: np.ndarray
    u_eq: np.ndarray
    A: np.ndarray = field(repr=False)
    B: np.ndarray = field(repr=False)

    def __post_init__(self) -> None:
        shapes = {"K": (4, 12), "x_eq": (12,), "u_eq": (4,), "A": (12, 12), "B": (12, 4)}
        for name, shape in shapes.items():
            value = np.array(getattr(self, name), dtype=np.float64)
            if value.shape != shape or not np.isfinite(value).all():
                raise ValueError(
                    f"{name} must be a finite array of shape {shape}, got shape {value.shape}"
                )
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @property
    def closed_loop_poles(self) -> np.ndarray:
        """Eigenvalues of ``A - B K``, 1/s, sorted by real part (all < 0 for a stabilising K)."""
        poles = np.linalg.eigvals(self.A - self.B @ self.K)
        return poles[np.argsort(poles.real)]


def design_lqr(
    params: QuadrotorParameters,
    *,
    state_weights: Any = None,
    input_weights: Any = None,
) -> LQRGains:
    """LQR gain about hover (heading 0) from the model's linearisation.

    Minimises ``integral(dx^T Q dx + du^T R du) dt`` on ``(A, B) = linearize(x_hover,
    u_hover)``. The defaults follow Bryson's rule: ``Q = diag(1 / dx_max^2)`` with ``dx_max`` =
    0.1 m, 0.5 m/s, 0.1 rad and 0.5 rad/s, and ``R = diag(1 / du_max^2)`` with 0.5 m g and 0.1
    ``torque_max``.

    Parameters
    ----------
    params : QuadrotorParameters
        Vehicle.
    state_weights : array_like, optional
        Diagonal of ``Q``, 12 entries >= 0.
    input_weights : array_like, optional
        Diagonal of ``R``, 4 entries > 0.

    Returns
    -------
    LQRGains
        The gain and the linearisation.

    Raises
    ------
    ValueError
        On weights of the wrong length, negative ``Q`` or non-positive ``R`` entries.
    ImportError
        Without SciPy (the ``control`` extra).
    """
    x_eq, u_eq = hover_point(params)
    a, b = linearize(x_eq, u_eq, params)
    if state_weights is None:
        dx_max = np.repeat([0.1, 0.5, 0.1, 0.5], 3)
        state_weights = 1.0 / dx_max**2
    if input_weights is None:
        du_max = np.array([0.5 * params.hover_thrust, *([0.1 * params.torque_max] * 3)])
        input_weights = 1.0 / du_max**2
    q = as_finite_vector(state_weights, "state_weights", STATE_SIZE)
    r = as_finite_vector(input_weights, "input_weights", CONTROL_SIZE)
    if (q < 0.0).any():
        raise ValueError(f"state_weights must be >= 0, got {q.tolist()}")
    if (r <= 0.0).any():
        raise ValueError(f"input_weights must be > 0, got {r.tolist()}")
    r_mat = np.diag(r)
    p = _solve_care(a, b, np.diag(q), r_mat)
    k = np.linalg.solve(r_mat, b.T @ p)
    return LQRGains(k, x_eq, u_eq, a, b)


def lqr_control(
    state: np.ndarray,
    reference: Reference,
    ctrl_state: None,
    gains: LQRGains,
    params: QuadrotorParameters,
) -> tuple[np.ndarray, None]:
    """``u = u_eq - K e``: the hover gain applied in the reference's heading frame.

    The error ``e`` is the state minus the hover point with the position and velocity errors
    rotated about NED z into the reference heading (position by ``-yaw_ref``; the reference
    velocity into the heading frame, compared with the body velocity) and the yaw error
    wrapped to ``(-pi, pi]``. The model is invariant under a rotation about z, so the gain
    designed at heading 0 serves every heading.

    Parameters
    ----------
    state : numpy.ndarray
        Euler-model state, shape ``S + (12,)``.
    reference : Reference
        Batch shape ``S`` (or broadcastable): position, velocity and heading.
    ctrl_state : None
        The controller is static.
    gains : LQRGains
        From :func:`design_lqr`.
    params : QuadrotorParameters
        Unused (the gain holds the vehicle); kept for the common signature.

    Returns
    -------
    command : numpy.ndarray
        ``[T, tau_x, tau_y, tau_z]``, N and N*m, shape ``S + (4,)``.
    ctrl_state : None
    """
    x = np.asarray(state, dtype=np.float64)
    yaw_ref = np.asarray(reference.yaw, dtype=np.float64)
    c, s = np.cos(yaw_ref)[..., None], np.sin(yaw_ref)[..., None]

    def heading_frame(v: np.ndarray) -> np.ndarray:
        return np.concatenate(
            [c * v[..., 0:1] + s * v[..., 1:2], -s * v[..., 0:1] + c * v[..., 1:2], v[..., 2:3]],
            axis=-1,
        )

    error = x - gains.x_eq
    error[..., 0:3] = heading_frame(x[..., 0:3] - reference.pos)
    error[..., 3:6] = x[..., 3:6] - heading_frame(np.asarray(reference.vel, dtype=np.float64))
    error[..., 8] = np.angle(np.exp(1j * (x[..., 8] - yaw_ref)))
    return gains.u_eq - error @ gains.K.T, None
