"""Compiled (Numba) step of the extended Euler model with rotor speeds as state (motor lag on).

Over a step the rotor speeds follow their held commands exactly
(:func:`quadsim.rotors.motor_speed_at`); at every integrator stage time the kernel reads them in
closed form, mixes ``Omega_i**2`` to ``[T, tau]`` with the allocator's matrix, evaluates the
extended right-hand side (:func:`quadsim._ext_kernels.ext_rhs_into`, so the aerodynamic terms
compose) and adds the rotor reaction torques (:func:`quadsim.rotors.rotor_reaction_torque`).
Nothing here restates an equation; the loops are the integrator's arithmetic.
``tests/validation/test_rotor_model.py`` checks the result against an independent
``scipy.integrate.solve_ivp`` solution of the 16-state ODE.
"""

from __future__ import annotations

from numba import njit

from quadsim._ext_kernels import ext_rhs_into
from quadsim._kernels import METHOD_EULER, check_step
from quadsim.rotors import motor_rate_at, motor_speed_at, rotor_reaction_torque

__all__ = ["LAG_SIZE", "lag_rhs_into", "lag_step_into", "rotor_input_into"]

_N_STATE = 12

LAG_SIZE = 4
"""Length of the packed lag array ``[tau (s), rate_max (rad/s^2), rotor_inertia (kg*m^2),
airframe substeps per step]``."""


@njit(cache=True, nogil=True)
def rotor_input_into(omega0, omega_cmd, elapsed, lag, mix, spin, u):
    """Write ``u = mix @ Omega(elapsed)**2`` (4,); return ``(Omega_net, dOmega_net/dt)``.

    ``omega0`` (n,) speeds at the start of the step and ``omega_cmd`` (n,) the held commands
    (rad/s), ``elapsed`` (s) since the start, ``lag`` the packed :data:`LAG_SIZE` array,
    ``mix`` (4, n), ``spin`` (n,) +1 CCW / -1 CW seen from above.
    """
    n = omega0.shape[0]
    for j in range(4):
        u[j] = 0.0
    net = 0.0
    net_rate = 0.0
    for i in range(n):
        w = motor_speed_at(omega0[i], omega_cmd[i], elapsed, lag[0], lag[1])
        net += spin[i] * w
        net_rate += spin[i] * motor_rate_at(omega0[i], omega_cmd[i], elapsed, lag[0], lag[1])
        w2 = w * w
        for j in range(4):
            u[j] += mix[j, i] * w2
    return net, net_rate


@njit(cache=True, nogil=True)
def lag_rhs_into(x, omega0, omega_cmd, elapsed, t, p, a, ext, lag, mix, spin, out, u):
    """Write dx/dt (12,) at ``elapsed`` s into the step (time ``t``, s) to ``out``."""
    net, net_rate = rotor_input_into(omega0, omega_cmd, elapsed, lag, mix, spin, u)
    ext_rhs_into(x, u, t, p, a, ext, out)
    tau_x, tau_y, tau_z = rotor_reaction_torque(x[9], x[10], net, net_rate, lag[2])
    out[9] += tau_x / p[2]
    out[10] += tau_y / p[3]
    out[11] += tau_z / p[4]


@njit(cache=True, nogil=True)
def lag_step_into(states, rotors, controls, k, omega_cmd, t, dt, p, method, a, ext, lag, mix,
                  spin, work, u):  # fmt: skip
    """Advance ``states[k]``, ``rotors[k]`` at time ``t`` (s) one step into row ``k + 1``.

    ``omega_cmd`` (n,) clipped commands (rad/s) held over the step; ``controls[k]`` gets the
    ``[T, tau]`` delivered at the start of the step. The airframe is integrated in
    ``lag[3]`` equal substeps (each no longer than ``tau``, so the rotor transient is
    resolved); the rotor speeds at the end are the closed form at ``dt``. ``work`` is
    (6, 12) scratch, ``u`` (4,). Returns a status code of :mod:`quadsim._kernels` (the rows
    ``k + 1`` are scratch unless ``STATUS_OK``).
    """
    x = states[k]
    omega0 = rotors[k]
    out = states[k + 1]
    rotor_input_into(omega0, omega_cmd, 0.0, lag, mix, spin, u)
    for j in range(4):
        controls[k, j] = u[j]
    n_sub = int(lag[3])
    h = dt / n_sub
    half = 0.5 * h
    sixth = h / 6.0
    k1 = work[0]
    k2 = work[1]
    k3 = work[2]
    k4 = work[3]
    xs = work[4]
    xa = work[5]
    for i in range(_N_STATE):
        out[i] = x[i]
    for sub in range(n_sub):
        s0 = sub * h
        for i in range(_N_STATE):
            xa[i] = out[i]
        lag_rhs_into(xa, omega0, omega_cmd, s0, t + s0, p, a, ext, lag, mix, spin, k1, u)
        if method == METHOD_EULER:
            for i in range(_N_STATE):
                out[i] = xa[i] + h * k1[i]
            continue
        for i in range(_N_STATE):
            xs[i] = xa[i] + half * k1[i]
        lag_rhs_into(xs, omega0, omega_cmd, s0 + half, t + s0 + half, p, a, ext, lag, mix,
                     spin, k2, u)  # fmt: skip
        for i in range(_N_STATE):
            xs[i] = xa[i] + half * k2[i]
        lag_rhs_into(xs, omega0, omega_cmd, s0 + half, t + s0 + half, p, a, ext, lag, mix,
                     spin, k3, u)  # fmt: skip
        for i in range(_N_STATE):
            xs[i] = xa[i] + h * k3[i]
        lag_rhs_into(xs, omega0, omega_cmd, s0 + h, t + s0 + h, p, a, ext, lag, mix, spin, k4, u)
        for i in range(_N_STATE):
            out[i] = xa[i] + sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    for i in range(omega0.shape[0]):
        rotors[k + 1, i] = motor_speed_at(omega0[i], omega_cmd[i], dt, lag[0], lag[1])
    return check_step(x, out)
