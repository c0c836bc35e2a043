r"""Fault-tolerant control for the complete loss of one rotor: reduced attitude, yaw given up.

After a rotor is lost, the vehicle cannot hold yaw; it spins about a body-fixed axis ``n``
(unit, body FRD, pointing up) that is held parallel to gravity: Mueller and D'Andrea's
*relaxed hover* (ICRA 2014; IJRR 35(8), 2016). Only the direction of ``n`` in the earth frame
(two degrees of freedom) and the collective thrust are controlled, as in the reduced-attitude
INDI controllers of Sun et al. (TU Delft, RA-L 2018, ICRA 2020). The spin rate settles where
the rotors' reaction torque meets the yaw drag ``gamma r``: without rotational damping there
is no steady state.

:func:`quadsim.relaxed_hover.solve_relaxed_hover` gives the equilibrium for a lost rotor
(with :func:`~quadsim.relaxed_hover.quad_relaxed_hover_ratios`: the opposite rotor at ``rho``
times the thrust of the two neighbours, which are equal), and body rates ``omega`` with

.. math::

    \tau(f) - C \omega - \omega \times J \omega = 0, \qquad T \frac{|r|}{\lVert\omega\rVert}
    = m g,

so that ``n = omega / |omega|`` (up) carries the weight. :func:`ftc_control` then flies

1. position PD: ``a_sp = k_p (p_ref - p) + k_d (v_ref - v) + a_ref``, the desired up direction
   ``n_d = (a_sp - g e3) / |.|`` (NED; tilt limited), ``d = R^T n_d`` in the body frame;
2. reduced attitude: ``omega_d = k_n (n x d) + lambda d`` (which gives ``dd/dt = k_n (n -
   (n.d) d)``), with ``lambda`` chosen so that ``omega_d,z`` is the measured ``r`` (yaw is not
   commanded);
3. rates p, q by dynamic inversion: ``tau_xy = J nu + (omega x J omega + C omega)_xy`` with
   ``nu = k_w (omega_d - omega)``;
4. thrust ``T = m |a_sp - g e3| / (-d_z)`` and the three healthy rotors from ``[T, tau_x,
   tau_y]`` (a 3 x 3 inverse), the thrust lowered where a rotor would pass its limit (attitude
   before altitude); the lost rotor is commanded 0.

Before a loss is declared (:func:`declare_rotor_loss`) it flies the PX4-style cascade.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from quadsim._validation import check_positive
from quadsim.aero import RotationalDamping
from quadsim.allocation import XConfigAllocator
from quadsim.control.cascade import CascadeGains, CascadeState, cascade_control, cascade_init
from quadsim.control.geometry import kinematic_state
from quadsim.control.mixing import virtual_to_rotor
from quadsim.control.reference import Reference
from quadsim.params import QuadrotorParameters
from quadsim.relaxed_hover import quad_relaxed_hover_ratios, solve_relaxed_hover

__all__ = [
    "FTCGains",
    "FTCState",
    "declare_rotor_loss",
    "ftc_control",
    "ftc_init",
]

_E3 = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class FTCGains:
    """Gains of the fault-tolerant controller (frozen).

    Parameters
    ----------
    nominal : CascadeGains
        The cascade flown before a loss is declared (its ``dt`` is the control period).
    allocator : XConfigAllocator
        Rotor geometry and coefficients.
    omega_max : float
        Rotor speed limit, rad/s.
    damping : tuple of float
        Rotational damping ``(c_p, c_q, c_r)`` of the vehicle, N*m*s (``c_r > 0``).
    vehicle : QuadrotorParameters
        Mass and inertia of the vehicle (for the relaxed hover and the inversion).
    pos_p, pos_d : float
        Position PD after the loss, 1/s^2 and 1/s.
    axis_gain : float
        ``k_n`` of the reduced attitude, 1/s.
    rate_gain : float
        ``k_w`` of the p, q loop, 1/s.
    tilt_max : float
        Largest tilt of the desired up direction, rad.
    rho : float
        Opposite-rotor thrust ratio of the relaxed hover.
    thrust_floor : float
        Fraction of the demanded thrust kept when a rotor saturates, in ``[0, 1]``.
    """

    nominal: CascadeGains
    allocator: XConfigAllocator
    omega_max: float
    damping: tuple[float, float, float]
    vehicle: QuadrotorParameters
    pos_p: float = 2.0
    pos_d: float = 2.5
    axis_gain: float = 8.0
    rate_gain: float = 40.0
    tilt_max: float = np.deg2rad(30.0)
    rho: float = 0.5
    thrust_floor: float = 0.6
    _axes: np.ndarray = field(init=False, repr=False, compare=False)
    _inverse: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("omega_max", "pos_p", "pos_d", "axis_gain", "rate_gain", "tilt_max"):
            object.__setattr__(self, name, check_positive(getattr(self, name), name))
        if not isinstance(self.vehicle, QuadrotorParameters):
            raise TypeError(
                f"vehicle must be a QuadrotorParameters, got {type(self.vehicle).__name__}"
            )
        object.__setattr__(self, "damping", tuple(float(v) for v in self.damping))
        n = self.allocator.n_rotors
        params = self.vehicle
        damping = RotationalDamping(*self.damping)
        axes = np.empty((n, 3))
        inverse = np.zeros((n, n, 3))
        for lost in range(n):
            ratios = quad_relaxed_hover_ratios(self.allocator, lost, self.rho)
            axes[lost] = solve_relaxed_hover(self.allocator, params, damping, ratios).axis_up
            healthy = [i for i in range(n) if i != lost]
            inverse[lost, healthy] = np.linalg.inv(self.allocator.matrix[0:3, healthy])
        object.__setattr__(self, "_axes", axes)
        object.__setattr__(self, "_inverse", inverse)

    @property
    def axes(self) -> np.ndarray:
        """Relaxed-hover axis ``n`` per lost rotor, body FRD, (4, 3) (a copy)."""
        return self._axes.copy()


class FTCState(NamedTuple):
    """State of the fault-tolerant controller (batch shape ``S``).

    Attributes
    ----------
    nominal : CascadeState
        The cascade's state.
    lost_rotor : numpy.ndarray
        Declared lost rotor (int, ``S``), -1 while none is.
    """

    nominal: CascadeState
    lost_rotor: np.ndarray


def ftc_init(batch_shape: tuple[int, ...] = ()) -> FTCState:
    """Return the initial :class:`FTCState`: nominal flight, no rotor declared lost."""
    return FTCState(cascade_init(batch_shape), np.full(batch_shape, -1, dtype=int))


def declare_rotor_loss(
    ctrl_state: FTCState, detected: np.ndarray, rotor_ids: np.ndarray
) -> FTCState:
    """Return ``ctrl_state`` with ``rotor_ids`` declared lost where ``detected`` (bool, ``S``)."""
    lost = np.where(detected, rotor_ids, ctrl_state.lost_rotor)
    return ctrl_state._replace(lost_rotor=np.asarray(lost, dtype=int))


def _reduced_attitude(
    state: np.ndarray, reference: Reference, lost: np.ndarray, gains: FTCGains, params
) -> np.ndarray:
    kin = kinematic_state(state)
    omega = kin.omega_b
    acc_sp = (
        gains.pos_p * (reference.pos - kin.pos_ned)
        + gains.pos_d * (reference.vel - kin.vel_ned)
        + reference.acc
    )
    up = acc_sp - params.g * _E3
    up_norm = np.linalg.norm(up, axis=-1, keepdims=True)
    n_des = up / np.maximum(up_norm, 1e-9)
    # Tilt limit about the vertical (-e3 is straight up in NED).
    tilt = np.arccos(np.clip(-n_des[..., 2], -1.0, 1.0))
    horizontal = n_des[..., 0:2]
    h_norm = np.linalg.norm(horizontal, axis=-1, keepdims=True)
    unit_h = np.divide(horizontal, h_norm, out=np.zeros_like(horizontal), where=h_norm > 0)
    limited = np.concatenate(
        [np.sin(gains.tilt_max) * unit_h, np.full_like(n_des[..., 2:3], -np.cos(gains.tilt_max))],
        axis=-1,
    )
    n_des = np.where((tilt > gains.tilt_max)[..., None], limited, n_des)
    d = np.einsum("...ji,...j->...i", kin.rot_eb, n_des)
    index = np.clip(lost, 0, gains.allocator.n_rotors - 1)
    axis = gains._axes[index]
    turn = gains.axis_gain * np.cross(axis, d)
    d_z = np.where(np.abs(d[..., 2]) < 0.2, -0.2, d[..., 2])
    lam = (omega[..., 2] - turn[..., 2]) / d_z
    omega_des = turn + lam[..., None] * d
    inertia = gains.vehicle.inertia
    c = np.array(gains.damping)
    nu = gains.rate_gain * (omega_des - omega)
    torque = inertia * nu + np.cross(omega, inertia * omega) + c * omega
    thrust = params.m * up_norm[..., 0] / np.maximum(-d_z, 0.2)
    inverse = gains._inverse[index]
    per_thrust = inverse[..., 0]
    torque_part = np.einsum("...ij,...j->...i", inverse[..., 1:3], torque[..., 0:2])
    # Attitude before altitude: lower the thrust until no healthy rotor passes its limit.
    with np.errstate(divide="ignore", invalid="ignore"):
        room = np.where(per_thrust > 0.0, (gains.omega_max**2 - torque_part) / per_thrust, np.inf)
    limited = np.minimum(thrust, np.min(room, axis=-1))
    thrust = np.clip(np.maximum(limited, gains.thrust_floor * thrust), 0.0, None)
    omega_sq = per_thrust * thrust[..., None] + torque_part
    return np.clip(omega_sq, 0.0, gains.omega_max**2)


def ftc_control(
    state: np.ndarray,
    reference: Reference,
    ctrl_state: FTCState,
    gains: FTCGains,
    params: QuadrotorParameters,
) -> tuple[np.ndarray, FTCState]:
    """Cascade until a loss is declared, then reduced-attitude control on three rotors.

    Parameters
    ----------
    state : numpy.ndarray
        Euler (``S + (12,)``) or quaternion (``S + (13,)``) model state.
    reference : Reference
        Batch shape ``S``; after a loss the heading is ignored.
    ctrl_state : FTCState
        From :func:`ftc_init`, :func:`declare_rotor_loss` or the previous call.
    gains : FTCGains
        Gains.
    params : QuadrotorParameters
        Mass and gravity.

    Returns
    -------
    command : numpy.ndarray
        Rotor speeds squared, (rad/s)^2, ``S + (4,)`` (the lost rotor's 0).
    ctrl_state : FTCState
    """
    virtual, nominal = cascade_control(state, reference, ctrl_state.nominal, gains.nominal, params)
    omega_sq = virtual_to_rotor(virtual, gains.allocator, gains.omega_max)
    lost = ctrl_state.lost_rotor
    if np.any(lost >= 0):
        recovery = _reduced_attitude(state, reference, lost, gains, params)
        omega_sq = np.where((lost >= 0)[..., None], recovery, omega_sq)
    return omega_sq, ctrl_state._replace(nominal=nominal)
