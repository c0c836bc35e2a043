"""Compiled (Numba) single-vehicle kernels of the quaternion model.

The physics is :func:`quadsim.dynamics.quaternion.quaternion_rhs`, compiled, not rewritten.
The RK4 / Euler arithmetic is that of :mod:`quadsim.integrators` (the same tableaux as
:mod:`quadsim._kernels`, over 13 states); after each step the quaternion is renormalised, which
does not change the physical trajectory (the right-hand side is homogeneous of degree one in
the quaternion, see :mod:`quadsim.dynamics.quaternion`). ``tests/validation/test_quaternion.py``
pins the kernel to the NumPy reference.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from quadsim._kernels import (
    METHOD_EULER,
    STATUS_BAD_INPUT,
    STATUS_NON_FINITE,
    STATUS_OK,
    effective_mix_into,
)
from quadsim.dynamics.quaternion import QUATERNION_STATE_INDEX, quaternion_rhs

__all__ = [
    "QUAT_WORK_ROWS",
    "finish_quaternion_step",
    "normalize_quaternion_into",
    "quat_advance_rotor_piece",
    "quat_rhs_into",
    "quat_step_into",
]

_N_STATE = len(QUATERNION_STATE_INDEX)
_N_CONTROL = 4
_Q0 = QUATERNION_STATE_INDEX["q_w"]

QUAT_WORK_ROWS = 5
"""Rows of the scratch buffer ``work`` (shape (5, 13)) that :func:`quat_step_into` needs."""


@njit(cache=True, nogil=True)
def quat_rhs_into(x, u, p, out):
    """Write dx/dt for state ``x`` (13,), control ``u`` (4,), params ``p`` (8,) to ``out``."""
    d = quaternion_rhs(
        x[3], x[4], x[5], x[6], x[7], x[8], x[9], x[10], x[11], x[12], u[0], u[1], u[2], u[3],
        p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7],
    )  # fmt: skip
    for i in range(_N_STATE):
        out[i] = d[i]


@njit(cache=True, nogil=True)
def normalize_quaternion_into(x):
    """Scale the quaternion entries of ``x`` (13,) to unit norm; return the norm before.

    A zero quaternion is left as it is (the caller treats norm 0 as a failed step).
    """
    norm = math.sqrt(x[_Q0] ** 2 + x[_Q0 + 1] ** 2 + x[_Q0 + 2] ** 2 + x[_Q0 + 3] ** 2)
    if norm > 0.0:
        for i in range(4):
            x[_Q0 + i] = x[_Q0 + i] / norm
    return norm


@njit(cache=True, nogil=True)
def _advance(x, u, dt, p, method, out, work):
    k1 = work[0]
    if method == METHOD_EULER:
        quat_rhs_into(x, u, p, k1)
        for i in range(_N_STATE):
            out[i] = x[i] + dt * k1[i]
        return
    k2 = work[1]
    k3 = work[2]
    k4 = work[3]
    xs = work[4]
    half = 0.5 * dt
    quat_rhs_into(x, u, p, k1)
    for i in range(_N_STATE):
        xs[i] = x[i] + half * k1[i]
    quat_rhs_into(xs, u, p, k2)
    for i in range(_N_STATE):
        xs[i] = x[i] + half * k2[i]
    quat_rhs_into(xs, u, p, k3)
    for i in range(_N_STATE):
        xs[i] = x[i] + dt * k3[i]
    quat_rhs_into(xs, u, p, k4)
    sixth = dt / 6.0
    for i in range(_N_STATE):
        out[i] = x[i] + sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(cache=True, nogil=True)
def quat_step_into(states, controls, k, u, dt, p, method, work):
    """Advance ``states[k]`` one step into ``states[k + 1]`` and renormalise its quaternion.

    Stores ``u`` in ``controls[k]``. Returns ``STATUS_BAD_INPUT`` for a non-finite ``u``,
    ``STATUS_NON_FINITE`` for a non-finite result (or a zero quaternion), else ``STATUS_OK``;
    on anything but ``STATUS_OK`` the caller must not count the step.
    """
    for i in range(_N_CONTROL):
        if not np.isfinite(u[i]):
            return STATUS_BAD_INPUT
        controls[k, i] = u[i]
    out = states[k + 1]
    _advance(states[k], controls[k], dt, p, method, out, work)
    return finish_quaternion_step(out)


@njit(cache=True, nogil=True)
def finish_quaternion_step(out):
    """Status of a step's result ``out`` (13,), renormalising its quaternion when finite."""
    for i in range(_N_STATE):
        if not np.isfinite(out[i]):
            return STATUS_NON_FINITE
    norm = normalize_quaternion_into(out)
    if not norm > 0.0:
        return STATUS_NON_FINITE
    return STATUS_OK


@njit(cache=True, nogil=True)
def _rotor_rhs_into(x, omega_sq, t, p, mix, d, out, u, omega_sq_eff):
    """dx/dt with rotor commands scaled by mu(t) (:func:`quadsim._kernels.effective_mix_into`)."""
    effective_mix_into(omega_sq, t, mix, d, omega_sq_eff, u)
    quat_rhs_into(x, u, p, out)


@njit(cache=True, nogil=True)
def quat_advance_rotor_piece(x, omega_sq, t_a, t_b, p, mix, d, method, out, work, u,
                             omega_sq_eff):  # fmt: skip
    """:func:`quadsim._kernels.advance_rotor_piece` for the quaternion state (13,).

    Advance ``x`` from ``t_a`` to ``t_b`` (s) with saturated rotor commands ``omega_sq``
    ((rad/s)^2, (n,)) held and the rotor effectiveness of ``d`` (:data:`quadsim._kernels.
    DAMAGE_ROWS`) at every stage time; no event may fall inside the piece. The quaternion of
    ``out`` is renormalised. ``work`` is (5, 13) scratch, ``u`` (4,) and ``omega_sq_eff`` (n,).
    Returns ``STATUS_NON_FINITE`` for a non-finite result, else ``STATUS_OK``.
    """
    h = t_b - t_a
    k1 = work[0]
    if method == METHOD_EULER:
        _rotor_rhs_into(x, omega_sq, t_a, p, mix, d, k1, u, omega_sq_eff)
        for i in range(_N_STATE):
            out[i] = x[i] + h * k1[i]
        return finish_quaternion_step(out)
    k2 = work[1]
    k3 = work[2]
    k4 = work[3]
    xs = work[4]
    half = 0.5 * h
    _rotor_rhs_into(x, omega_sq, t_a, p, mix, d, k1, u, omega_sq_eff)
    for i in range(_N_STATE):
        xs[i] = x[i] + half * k1[i]
    _rotor_rhs_into(xs, omega_sq, t_a + half, p, mix, d, k2, u, omega_sq_eff)
    for i in range(_N_STATE):
        xs[i] = x[i] + half * k2[i]
    _rotor_rhs_into(xs, omega_sq, t_a + half, p, mix, d, k3, u, omega_sq_eff)
    for i in range(_N_STATE):
        xs[i] = x[i] + h * k3[i]
    _rotor_rhs_into(xs, omega_sq, t_b, p, mix, d, k4, u, omega_sq_eff)
    sixth = h / 6.0
    for i in range(_N_STATE):
        out[i] = x[i] + sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return finish_quaternion_step(out)
