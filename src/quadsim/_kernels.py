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

from quadsim.dynamics.euler6dof import GIMBAL_LOCK_COS_THRESHOLD, euler6dof_rhs

__all__ = [
    "METHOD_EULER",
    "METHOD_RK4",
    "STATUS_BAD_INPUT",
    "STATUS_GIMBAL_LOCK",
    "STATUS_NON_FINITE",
    "STATUS_OK",
    "rhs_into",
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
