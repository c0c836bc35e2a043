"""Compiled (Numba) single-vehicle kernels of the Euler 6-DoF model.

The physics is :func:`quadsim.dynamics.euler6dof.euler6dof_rhs`, compiled here, not rewritten.
What is written out again is the integrators' arithmetic (the Butcher tableaux of
:mod:`quadsim.integrators`) as scalar loops into preallocated buffers, so that a step allocates
nothing. ``tests/validation/test_kernels.py`` pins every kernel to the NumPy reference.

Kernels return a status code instead of raising, so the caller can raise a precise exception and
keep its state untouched.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numba.extending import register_jitable

from quadsim.dynamics.euler6dof import GIMBAL_LOCK_COS_THRESHOLD, euler6dof_rhs

__all__ = [
    "DAMAGE_ROWS",
    "METHOD_EULER",
    "METHOD_RK4",
    "STATUS_BAD_INPUT",
    "STATUS_GIMBAL_LOCK",
    "STATUS_NON_FINITE",
    "STATUS_OK",
    "advance_rotor_piece",
    "decayed_effectiveness",
    "rhs_into",
    "saturate_into",
    "step_into",
]

METHOD_EULER = 0
METHOD_RK4 = 1

STATUS_OK = 0
STATUS_GIMBAL_LOCK = 1
STATUS_NON_FINITE = 2
STATUS_BAD_INPUT = 3

_N_STATE = 12
_N_CONTROL = 4

DAMAGE_ROWS = 5
"""Rows of the damage array ``d`` (shape (5, n_rotors)) that the rotor kernels read:
``d[0]`` mu at the anchor, ``d[1]`` anchor time (s), ``d[2]`` decay floor, ``d[3]`` decay time
constant tau (s), ``d[4]`` 1.0 where the rotor's effectiveness is decaying, else 0.0."""


@njit(cache=True, nogil=True)
def rhs_into(x, u, p, out):
    """Write dx/dt for state ``x`` (12,), control ``u`` (4,), params ``p`` (8,) to ``out``."""
    d = euler6dof_rhs(
        x[3], x[4], x[5], x[6], x[7], x[8], x[9], x[10], x[11],
        u[0], u[1], u[2], u[3],
        p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7],
    )  # fmt: skip
    for i in range(_N_STATE):
        out[i] = d[i]


@njit(cache=True, nogil=True)
def _advance(x, u, dt, p, method, out, work):
    """Advance ``x`` by one step into ``out`` (``work`` is a (5, 12) scratch buffer)."""
    k1 = work[0]
    if method == METHOD_EULER:
        rhs_into(x, u, p, k1)
        for i in range(_N_STATE):
            out[i] = x[i] + dt * k1[i]
        return
    k2 = work[1]
    k3 = work[2]
    k4 = work[3]
    xs = work[4]
    half = 0.5 * dt
    rhs_into(x, u, p, k1)
    for i in range(_N_STATE):
        xs[i] = x[i] + half * k1[i]
    rhs_into(xs, u, p, k2)
    for i in range(_N_STATE):
        xs[i] = x[i] + half * k2[i]
    rhs_into(xs, u, p, k3)
    for i in range(_N_STATE):
        xs[i] = x[i] + dt * k3[i]
    rhs_into(xs, u, p, k4)
    sixth = dt / 6.0
    for i in range(_N_STATE):
        out[i] = x[i] + sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(cache=True, nogil=True)
def check_state(x):
    """Status of a state: OK, GIMBAL_LOCK (``|cos(theta)|`` below threshold) or NON_FINITE."""
    for i in range(_N_STATE):
        if not np.isfinite(x[i]):
            return STATUS_NON_FINITE
    if abs(np.cos(x[7])) < GIMBAL_LOCK_COS_THRESHOLD:
        return STATUS_GIMBAL_LOCK
    return STATUS_OK


@njit(cache=True, nogil=True)
def step_into(states, controls, k, u, dt, p, method, work):
    """Advance ``states[k]`` one step into ``states[k + 1]``, storing ``u`` in ``controls[k]``.

    Returns a status code; on anything but ``STATUS_OK`` the caller must not count the step
    (``states[k + 1]`` and ``controls[k]`` are then scratch).
    """
    for i in range(_N_CONTROL):
        if not np.isfinite(u[i]):
            return STATUS_BAD_INPUT
        controls[k, i] = u[i]
    out = states[k + 1]
    _advance(states[k], controls[k], dt, p, method, out, work)
    return check_state(out)


@register_jitable
def decayed_effectiveness(mu_anchor, t_anchor, mu_floor, tau, t):
    """Effectiveness of a decaying rotor at time ``t`` (s): the exact exponential.

    ``mu(t) = mu_floor + (mu_anchor - mu_floor) * exp(-(t - t_anchor) / tau)``, the solution of
    ``mu' = -(mu - mu_floor) / tau`` through ``mu(t_anchor) = mu_anchor``. Floats or arrays.
    """
    return mu_floor + (mu_anchor - mu_floor) * np.exp(-(t - t_anchor) / tau)


@njit(cache=True, nogil=True)
def saturate_into(omega_sq, omega_sq_min, omega_sq_max, out):
    """Clip rotor speeds squared into ``[omega_sq_min, omega_sq_max]`` ((rad/s)^2) into ``out``."""
    for i in range(omega_sq.shape[0]):
        out[i] = min(max(omega_sq[i], omega_sq_min), omega_sq_max)


@njit(cache=True, nogil=True)
def _rotor_rhs_into(x, omega_sq, t, p, mix, d, out, u):
    """dx/dt with rotor commands ``omega_sq`` scaled by mu(t) and mixed by ``mix`` (4, n)."""
    n = omega_sq.shape[0]
    for j in range(4):
        u[j] = 0.0
    for i in range(n):
        mu = d[0, i]
        if d[4, i] != 0.0:
            mu = decayed_effectiveness(d[0, i], d[1, i], d[2, i], d[3, i], t)
        w = mu * omega_sq[i]
        for j in range(4):
            u[j] += mix[j, i] * w
    rhs_into(x, u, p, out)


@njit(cache=True, nogil=True)
def advance_rotor_piece(x, omega_sq, t_a, t_b, p, mix, d, method, out, work, u):
    """Advance ``x`` from ``t_a`` to ``t_b`` with saturated rotor commands ``omega_sq`` held.

    The rotor effectiveness follows ``d`` (see :data:`DAMAGE_ROWS`) at every integrator stage
    time, so a decaying rotor is exact inside the piece. No event may fall inside
    ``(t_a, t_b)``: the caller splits its step at event times. ``work`` is (5, 12) scratch,
    ``u`` (4,) scratch. Returns the state status code of the result.
    """
    h = t_b - t_a
    k1 = work[0]
    if method == METHOD_EULER:
        _rotor_rhs_into(x, omega_sq, t_a, p, mix, d, k1, u)
        for i in range(_N_STATE):
            out[i] = x[i] + h * k1[i]
        return check_state(out)
    k2 = work[1]
    k3 = work[2]
    k4 = work[3]
    xs = work[4]
    half = 0.5 * h
    _rotor_rhs_into(x, omega_sq, t_a, p, mix, d, k1, u)
    for i in range(_N_STATE):
        xs[i] = x[i] + half * k1[i]
    _rotor_rhs_into(xs, omega_sq, t_a + half, p, mix, d, k2, u)
    for i in range(_N_STATE):
        xs[i] = x[i] + half * k2[i]
    _rotor_rhs_into(xs, omega_sq, t_a + half, p, mix, d, k3, u)
    for i in range(_N_STATE):
        xs[i] = x[i] + h * k3[i]
    _rotor_rhs_into(xs, omega_sq, t_b, p, mix, d, k4, u)
    sixth = h / 6.0
    for i in range(_N_STATE):
        out[i] = x[i] + sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return check_state(out)
