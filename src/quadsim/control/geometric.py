r"""Geometric tracking control on SE(3) (Lee, Leok and McClamroch, CDC 2010), NED, batched.

With ``e3`` pointing down (NED, as in the paper), position and velocity errors ``e_x = x -
x_d``, ``e_v = v - v_d``:

.. math::

    f = -(-k_x e_x - k_v e_v - m g e_3 + m \ddot x_d) \cdot R e_3, \qquad
    b_{3c} = -\frac{-k_x e_x - k_v e_v - m g e_3 + m \ddot x_d}
                   {\lVert -k_x e_x - k_v e_v - m g e_3 + m \ddot x_d \rVert},

    b_{2c} = \frac{b_{3c} \times b_{1d}}{\lVert b_{3c} \times b_{1d} \rVert}, \quad
    b_{1c} = b_{2c} \times b_{3c}, \quad R_c = [b_{1c}, b_{2c}, b_{3c}],

    e_R = \tfrac12 (R_c^T R - R^T R_c)^\vee, \quad e_\Omega = \Omega - R^T R_c \Omega_c,

    M = -k_R e_R - k_\Omega e_\Omega + \Omega \times J \Omega
        - J (\hat\Omega R^T R_c \Omega_c - R^T R_c \dot\Omega_c).

``b1d = (cos yaw, sin yaw, 0)`` from the reference heading. ``Omega_c`` and its rate are the
backward differences of ``R_c`` over the control period (``Omega_c = (R_c,prev^T R_c -
I)^vee / dt``; zero on the first call), kept in the controller state, instead of the paper's
analytic derivatives of ``R_c``. The paper's gains (``k_x = 16 m``, ``k_v = 5.6 m``, ``k_R =
8.81``, ``k_Omega = 2.54``) are :meth:`GeometricGains.lee2010`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from quadsim._validation import check_positive
from quadsim.control.geometry import hat, kinematic_state, vee
from quadsim.control.reference import Reference
from quadsim.params import QuadrotorParameters

__all__ = ["GeometricGains", "GeometricState", "geometric_control", "geometric_init"]

_E3 = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class GeometricGains:
    """Gains of the SE(3) controller (frozen).

    Parameters
    ----------
    dt : float
        Control period, s (> 0): the step of the ``Omega_c`` differences.
    k_x : float
        Position gain, N/m.
    k_v : float
        Velocity gain, N/(m/s).
    k_R : float
        Attitude gain, N*m (per unit of ``e_R``).
    k_omega : float
        Rate gain, N*m/(rad/s).
    """

    dt: float
    k_x: float
    k_v: float
    k_R: float
    k_omega: float

    def __post_init__(self) -> None:
        for name in ("dt", "k_x", "k_v", "k_R", "k_omega"):
            object.__setattr__(self, name, check_positive(getattr(self, name), name))

    @classmethod
    def lee2010(cls, dt: float, mass: float = 4.34) -> GeometricGains:
        """Return the paper's gains: k_x = 16 m, k_v = 5.6 m, k_R = 8.81, k_Omega = 2.54.

        Parameters
        ----------
        dt : float
            Control period, s.
        mass : float
            Vehicle mass ``m``, kg (the paper's 4.34 kg by default).
        """
        return cls(dt=dt, k_x=16.0 * mass, k_v=5.6 * mass, k_R=8.81, k_omega=2.54)


class GeometricState(NamedTuple):
    """Last commanded attitude and its rate (for the ``Omega_c`` differences).

    Attributes
    ----------
    rot_c : numpy.ndarray
        Last ``R_c``, ``S + (3, 3)``.
    omega_c : numpy.ndarray
        Last ``Omega_c``, rad/s, ``S + (3,)``.
    started : numpy.ndarray
        Whether ``rot_c`` is set (bool, ``S``); ``omega_c`` is valid after two calls.
    steps : numpy.ndarray
        Calls so far (int, ``S``).
    """

    rot_c: np.ndarray
    omega_c: np.ndarray
    started: np.ndarray
    steps: np.ndarray


def geometric_init(batch_shape: tuple[int, ...] = ()) -> GeometricState:
    """Return the initial :class:`GeometricState` for ``batch_shape`` vehicles."""
    return GeometricState(
        np.broadcast_to(np.eye(3), (*batch_shape, 3, 3)).copy(),
        np.zeros((*batch_shape, 3)),
        np.zeros(batch_shape, dtype=bool),
        np.zeros(batch_shape, dtype=int),
    )


def geometric_control(
    state: np.ndarray,
    reference: Reference,
    ctrl_state: GeometricState,
    gains: GeometricGains,
    params: QuadrotorParameters,
) -> tuple[np.ndarray, GeometricState]:
    """One step of Lee, Leok and McClamroch's SE(3) tracking controller.

    Parameters
    ----------
    state : numpy.ndarray
        Euler (``S + (12,)``) or quaternion (``S + (13,)``) model state.
    reference : Reference
        Batch shape ``S``: position, velocity, acceleration (NED) and heading.
    ctrl_state : GeometricState
        From :func:`geometric_init` or the previous call.
    gains : GeometricGains
        Gains.
    params : QuadrotorParameters
        Mass, gravity and the inertia ``J = diag(Jx, Jy, Jz)`` are used.

    Returns
    -------
    command : numpy.ndarray
        ``[f, M_x, M_y, M_z]``, N and N*m, ``S + (4,)``.
    ctrl_state : GeometricState
    """
    kin = kinematic_state(state)
    rot, omega = kin.rot_eb, kin.omega_b
    e_x = kin.pos_ned - reference.pos
    e_v = kin.vel_ned - reference.vel
    a = -gains.k_x * e_x - gains.k_v * e_v - params.m * params.g * _E3 + params.m * reference.acc
    thrust = -np.sum(a * rot[..., :, 2], axis=-1)
    b3c = -a / np.linalg.norm(a, axis=-1, keepdims=True)
    yaw = np.asarray(reference.yaw, dtype=np.float64)
    b1d = np.stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)], axis=-1)
    b2c = np.cross(b3c, b1d)
    b2c = b2c / np.linalg.norm(b2c, axis=-1, keepdims=True)
    b1c = np.cross(b2c, b3c)
    rot_c = np.stack([b1c, b2c, b3c], axis=-1)
    started = ctrl_state.started
    relative = np.einsum("...ji,...jk->...ik", ctrl_state.rot_c, rot_c)
    omega_c = np.where(started[..., None], vee(relative - np.swapaxes(relative, -1, -2)) / (
        2.0 * gains.dt), 0.0)  # fmt: skip
    rate_valid = (ctrl_state.steps >= 2)[..., None]
    omega_c_dot = np.where(rate_valid, (omega_c - ctrl_state.omega_c) / gains.dt, 0.0)
    rct_r = np.einsum("...ji,...jk->...ik", rot_c, rot)
    e_r = 0.5 * vee(rct_r - np.swapaxes(rct_r, -1, -2))
    rt_rc = np.swapaxes(rct_r, -1, -2)
    desired_rate = np.einsum("...ij,...j->...i", rt_rc, omega_c)
    e_omega = omega - desired_rate
    inertia = np.array([params.Jx, params.Jy, params.Jz])
    moment = (
        -gains.k_R * e_r
        - gains.k_omega * e_omega
        + np.cross(omega, inertia * omega)
        - inertia
        * (
            np.einsum("...ij,...j->...i", hat(omega), desired_rate)
            - np.einsum("...ij,...j->...i", rt_rc, omega_c_dot)
        )
    )
    command = np.concatenate([thrust[..., None], moment], axis=-1)
    new_state = GeometricState(
        rot_c, omega_c, np.ones_like(started, dtype=bool), ctrl_state.steps + 1
    )
    return command, new_state
