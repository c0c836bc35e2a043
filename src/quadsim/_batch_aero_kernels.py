"""Compiled SIMD batch kernel of the extended Euler model with deterministic aero terms on.

:func:`advance_batch_aero` is :func:`quadsim._batch_kernels.advance_batch` (chunks of
:data:`~quadsim._batch_kernels.CHUNK` lanes in a struct-of-arrays buffer, spread over threads)
with the right-hand side of :func:`quadsim._ext_kernels.ext_rhs_into`: the spec's equations
(:func:`~quadsim.dynamics.euler6dof.euler6dof_rhs_trig`) plus the wrench of
:func:`quadsim.aero.aero_wrench_gust` (quadratic drag, rotor drag, rotational damping, ground
effect, constant wind and the 1-cosine gust), both compiled, not rewritten.

Same arithmetic as the single-vehicle kernel
--------------------------------------------
Each lane does the operations of :func:`quadsim._ext_kernels.ext_step_into` in its order, with
the sines and cosines of :func:`quadsim._kernels.sincos_reduced` (or :func:`~quadsim._kernels.
sincos` lane by lane where a chunk holds an angle outside its range), and the checks of
``_kernels.check_step`` (:func:`quadsim._batch_kernels._commit`). Lane ``j`` is at time
``t0 + steps_done * dt``, the stage times are those of ``ext_step_into``, so each vehicle equals
:class:`quadsim.ExtendedQuadrotor` with the same terms bit for bit (no ``fastmath``).

The packed terms are read once per chunk into a tuple of scalars, so the enabled/disabled
branches of the wrench are loop-invariant and LLVM if-converts them: the lane loop stays
vectorised. The gust shape (a libm cosine) is evaluated lane by lane into a buffer row before
each stage, outside the vectorised loop, only where a gust is set.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from quadsim._batch_kernels import (
    _ACC,
    _K,
    _N_CONTROL,
    _N_PARAM,
    _N_STATE,
    _P,
    _U,
    _X,
    _XN,
    _XS,
    CHUNK,
    _axpy_rows,
    _commit,
    _in_range,
    _store_derivs,
)
from quadsim._kernels import METHOD_RK4, sincos, sincos_reduced
from quadsim.aero import aero_wrench_gust
from quadsim.dynamics.euler6dof import body_to_earth_entries, euler6dof_rhs_trig
from quadsim.wind import gust_1cosine

__all__ = ["advance_batch_aero", "advance_batch_aero_serial"]

# Rows after those of quadsim._batch_kernels (0 .. 73): time of each lane at the start of the
# step, s, and the gust shape at the current stage.
_TIME = 74
_GUST = 75
_ROWS = 76

_JIT = {"error_model": "numpy", "cache": True, "nogil": True}


@njit(inline="always")
def _aero_rhs_lane(buf, src, j, s_phi, c_phi, s_theta, c_theta, s_psi, c_psi, at, et):
    """dx/dt of lane ``j`` (state rows at ``src``): :func:`ext_rhs_into`'s operations."""
    c = CHUNK
    u_b = buf[(src + 3) * c + j]
    v_b = buf[(src + 4) * c + j]
    w_b = buf[(src + 5) * c + j]
    p = buf[(src + 9) * c + j]
    q = buf[(src + 10) * c + j]
    r = buf[(src + 11) * c + j]
    thrust = buf[_U * c + j]
    m = buf[_P * c + j]
    j_x = buf[(_P + 2) * c + j]
    j_y = buf[(_P + 3) * c + j]
    j_z = buf[(_P + 4) * c + j]
    kdx = buf[(_P + 5) * c + j]
    kdy = buf[(_P + 6) * c + j]
    kdz = buf[(_P + 7) * c + j]
    d = euler6dof_rhs_trig(
        u_b, v_b, w_b, s_phi, c_phi, s_theta, c_theta, s_psi, c_psi, p, q, r,
        thrust, buf[(_U + 1) * c + j], buf[(_U + 2) * c + j], buf[(_U + 3) * c + j],
        m, buf[(_P + 1) * c + j], j_x, j_y, j_z, kdx, kdy, kdz,
    )  # fmt: skip
    r11, r12, r13, r21, r22, r23, r31, r32, r33 = body_to_earth_entries(
        s_phi, c_phi, s_theta, c_theta, s_psi, c_psi
    )
    f_x, f_y, f_z, m_x, m_y, m_z = aero_wrench_gust(
        buf[(src + 2) * c + j], u_b, v_b, w_b, p, q, r, r11, r12, r13, r21, r22, r23, r31, r32,
        r33, thrust, buf[_GUST * c + j], m, kdx, kdy, kdz, at, et,
    )  # fmt: skip
    return (
        d[0], d[1], d[2], d[3] + f_x / m, d[4] + f_y / m, d[5] + f_z / m, d[6], d[7], d[8],
        d[9] + m_x / j_x, d[10] + m_y / j_y, d[11] + m_z / j_z,
    )  # fmt: skip


@njit(inline="always")
def _gust_row(buf, at, offset, shifted):
    """Write the gust shape at each lane's stage time (``t + offset`` if ``shifted``)."""
    c = CHUNK
    if at[25] != 0.0 and at[19] != 0.0:
        for j in range(c):
            t = buf[_TIME * c + j]
            if shifted:
                t = t + offset
            buf[_GUST * c + j] = gust_1cosine(t, at[20], at[21])
    else:
        for j in range(c):
            buf[_GUST * c + j] = 0.0


@njit(**_JIT)
def _derivs(buf, src, at, et):
    """Write the derivatives of every lane of the state rows at ``src`` to the ``_K`` rows."""
    c = CHUNK
    if _in_range(buf, src + 6, 3):
        for j in range(c):
            s_phi, c_phi = sincos_reduced(buf[(src + 6) * c + j])
            s_theta, c_theta = sincos_reduced(buf[(src + 7) * c + j])
            s_psi, c_psi = sincos_reduced(buf[(src + 8) * c + j])
            d = _aero_rhs_lane(buf, src, j, s_phi, c_phi, s_theta, c_theta, s_psi, c_psi, at, et)
            _store_derivs(buf, j, d)
    else:
        for j in range(c):
            s_phi, c_phi = sincos(buf[(src + 6) * c + j])
            s_theta, c_theta = sincos(buf[(src + 7) * c + j])
            s_psi, c_psi = sincos(buf[(src + 8) * c + j])
            d = _aero_rhs_lane(buf, src, j, s_phi, c_phi, s_theta, c_theta, s_psi, c_psi, at, et)
            _store_derivs(buf, j, d)


@njit(**_JIT)
def _step(buf, dt, method, at, et):
    """Take one step of the chunk into the ``_XN`` rows (RK4 or explicit Euler).

    The operations and stage times of ``ext_step_into``: ``x + sixth * (((k1 + 2 k2) + 2 k3)
    + k4)`` at ``t``, ``t + dt/2``, ``t + dt/2``, ``t + dt``; Euler ``x + dt * f(x, t)``.
    """
    c = CHUNK
    _gust_row(buf, at, 0.0, False)
    _derivs(buf, _X, at, et)
    if method != METHOD_RK4:
        _axpy_rows(buf, _XN, _X, dt)
        return
    half = 0.5 * dt
    for i in range(_N_STATE):
        for j in range(c):
            buf[(_ACC + i) * c + j] = buf[(_K + i) * c + j]
    _axpy_rows(buf, _XS, _X, half)
    _gust_row(buf, at, half, True)
    _derivs(buf, _XS, at, et)
    _axpy_rows(buf, _ACC, _ACC, 2.0)
    _axpy_rows(buf, _XS, _X, half)
    _derivs(buf, _XS, at, et)
    _axpy_rows(buf, _ACC, _ACC, 2.0)
    _axpy_rows(buf, _XS, _X, dt)
    _gust_row(buf, at, dt, True)
    _derivs(buf, _XS, at, et)
    sixth = dt / 6.0
    for i in range(_N_STATE):
        for j in range(c):
            acc = buf[(_ACC + i) * c + j] + buf[(_K + i) * c + j]
            buf[(_XN + i) * c + j] = buf[(_X + i) * c + j] + sixth * acc


@njit(**_JIT)
def _run_chunk(x, u, params, t0, dt, method, n_steps, status, steps_done, history, a, ext, base,
               buf, lane_status, lane_steps):  # fmt: skip
    """Load chunk ``base`` into ``buf``, advance it ``n_steps`` steps, write it back."""
    at = (
        a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8], a[9], a[10], a[11], a[12], a[13],
        a[14], a[15], a[16], a[17], a[18], a[19], a[20], a[21], a[22], a[23], a[24], a[25],
    )  # fmt: skip
    et = (ext[0], ext[1], ext[2], ext[3], ext[4], ext[5], ext[6], ext[7], ext[8])
    c = CHUNK
    n_vehicles = x.shape[0]
    n = min(c, n_vehicles - base)
    per_vehicle_params = params.shape[0] > 1
    per_step_u = u.shape[0] > 1
    for j in range(c):
        src = base + (j if j < n else 0)
        for i in range(_N_STATE):
            buf[(_X + i) * c + j] = x[src, i]
        prow = src if per_vehicle_params else 0
        for i in range(_N_PARAM):
            buf[(_P + i) * c + j] = params[prow, i]
        lane_status[j] = status[src]
        lane_steps[j] = steps_done[src]
    record = history.shape[0] > 0
    if record:
        for j in range(n):
            for i in range(_N_STATE):
                history[0, base + j, i] = buf[(_X + i) * c + j]
    for step in range(n_steps):
        if step == 0 or per_step_u:
            for j in range(c):
                src = base + (j if j < n else 0)
                for i in range(_N_CONTROL):
                    buf[(_U + i) * c + j] = u[step if per_step_u else 0, src, i]
        for j in range(c):
            buf[_TIME * c + j] = t0 + lane_steps[j] * dt
        _step(buf, dt, method, at, et)
        _commit(buf, lane_status, lane_steps)
        if record:
            for j in range(n):
                for i in range(_N_STATE):
                    history[step + 1, base + j, i] = buf[(_X + i) * c + j]
    for j in range(n):
        for i in range(_N_STATE):
            x[base + j, i] = buf[(_X + i) * c + j]
        status[base + j] = lane_status[j]
        steps_done[base + j] = lane_steps[j]


@njit(**_JIT, parallel=True)
def advance_batch_aero(x, u, params, t0, dt, method, n_steps, status, steps_done, history, a,
                       ext):  # fmt: skip
    """Advance every vehicle ``n_steps`` steps of the extended model, chunks over threads.

    Parameters
    ----------
    x, u, params, dt, method, n_steps, status, steps_done, history
        As for :func:`quadsim._batch_kernels.advance_batch`: ``x`` (N, 12) in place, ``u``
        (1 or n_steps, N, 4), ``params`` (1 or N, 8), ``status`` int8 (N,), ``steps_done``
        int64 (N,), ``history`` (n_steps + 1, N, 12) or (0, N, 12).
    t0 : float
        Time of the initial states, s; vehicle ``v`` is at ``t0 + steps_done[v] * dt``.
    a : numpy.ndarray
        Packed terms (:data:`quadsim.aero.AERO_SIZE`,), shared by every vehicle.
    ext : numpy.ndarray
        Per-step inputs (:data:`quadsim.aero.EXTERNAL_SIZE`,), shared and held for all steps.
    """
    n_chunks = (x.shape[0] + CHUNK - 1) // CHUNK
    for chunk in prange(n_chunks):
        buf = np.empty(_ROWS * CHUNK)
        lane_status = np.empty(CHUNK, dtype=np.int64)
        lane_steps = np.empty(CHUNK, dtype=np.int64)
        _run_chunk(x, u, params, t0, dt, method, n_steps, status, steps_done, history, a, ext,
                   chunk * CHUNK, buf, lane_status, lane_steps)  # fmt: skip


@njit(**_JIT)
def advance_batch_aero_serial(x, u, params, t0, dt, method, n_steps, status, steps_done,
                              history, a, ext):  # fmt: skip
    """:func:`advance_batch_aero` on the calling thread (small batches: no thread start-up)."""
    n_chunks = (x.shape[0] + CHUNK - 1) // CHUNK
    buf = np.empty(_ROWS * CHUNK)
    lane_status = np.empty(CHUNK, dtype=np.int64)
    lane_steps = np.empty(CHUNK, dtype=np.int64)
    for chunk in range(n_chunks):
        _run_chunk(x, u, params, t0, dt, method, n_steps, status, steps_done, history, a, ext,
                   chunk * CHUNK, buf, lane_status, lane_steps)  # fmt: skip
