"""Agreement with an independent integrator (SciPy's DOP853) of an independent right-hand side.

The right-hand side below is written here from the equations of docs/theory.md and
docs/conventions.md (NED earth frame, FRD body frame, ZYX Euler angles, linear drag), in matrix
form, without calling anything of quadsim: a wrong term in quadsim's model changes the model's
trajectory but not this one.
"""

import numpy as np
from scipy.integrate import solve_ivp

from quadsim import NonlinearQuadrotor, QuadrotorParameters, set_initial_state

# A vehicle whose every inertia and drag coefficient differs, so a swapped axis shows.
PARAMS = QuadrotorParameters(
    m=1.3, g=9.79, Jx=0.019, Jy=0.023, Jz=0.041, kdx=0.25, kdy=0.4, kdz=0.6
)


def rhs(x, u, m, g, J, kd):
    """dx/dt of the 12 states from the spec's four blocks (matrix form)."""
    v, (phi, theta, psi), w = x[3:6], x[6:9], x[9:12]
    cf, sf, ct, st, cp, sp = (np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta),
                              np.cos(psi), np.sin(psi))  # fmt: skip
    rx = np.array([[1, 0, 0], [0, cf, -sf], [0, sf, cf]])
    ry = np.array([[ct, 0, st], [0, 1, 0], [-st, 0, ct]])
    rz = np.array([[cp, -sp, 0], [sp, cp, 0], [0, 0, 1]])
    r_eb = rz @ ry @ rx  # body -> earth, ZYX
    jm = np.diag(J)
    force_b = r_eb.T @ np.array([0.0, 0.0, m * g]) + np.array([0.0, 0.0, -u[0]]) - kd * v
    v_dot = force_b / m - np.cross(w, v)
    euler_rates = (
        np.array([[1, sf * st / ct, cf * st / ct], [0, cf, -sf], [0, sf / ct, cf / ct]]) @ w
    )
    w_dot = np.linalg.solve(jm, u[1:4] - np.cross(w, jm @ w))
    return np.concatenate([r_eb @ v, v_dot, euler_rates, w_dot])


def test_tumbling_drifting_manoeuvre_matches_dop853_of_an_independent_model():
    p = PARAMS
    inertia, drag = np.array([p.Jx, p.Jy, p.Jz]), np.array([p.kdx, p.kdy, p.kdz])
    x0 = set_initial_state(
        z_e=-20.0, u_b=3.0, v_b=-2.0, w_b=1.0, phi=0.4, theta=0.3, psi=-1.0, p=4.0, q=-3.0, r=6.0
    )
    dt, n = 0.001, 1500
    t_eval = np.arange(n + 1) * dt

    def u_of(k):  # piecewise-constant, so each step holds u exactly as the model does
        return np.array([12.0 + 4.0 * np.sin(0.01 * k), 0.05, -0.03, 0.02 * np.cos(0.02 * k)])

    model = NonlinearQuadrotor(x0, dt=dt, params=p)
    ref = [x0]
    x = x0
    for k in range(n):
        u = u_of(k)
        model.run_step(u)
        sol = solve_ivp(
            lambda t, y, u=u: rhs(y, u, p.m, p.g, inertia, drag),
            (t_eval[k], t_eval[k + 1]), x, method="DOP853", rtol=1e-12, atol=1e-12,
        )  # fmt: skip
        x = sol.y[:, -1]
        ref.append(x)
    ref = np.array(ref)
    err = np.abs(model.state_history - ref)
    scale = np.maximum(np.abs(ref), 1.0)
    # Rates of 4-6 rad/s at dt = 1e-3: RK4's local error ~(omega dt)^5 ~ 1e-11 per step, so at
    # most ~2e-8 after 1500 steps (measured 3.9e-9). A wrong term (a drag of 0.25 N*s/m on 3 m/s
    # is 0.6 m/s^2) would be off by 1e-3 or more within the 1.5 s.
    assert np.max(err / scale) < 1e-7
    assert np.ptp(ref[:, 8]) > 3.0  # the manoeuvre really tumbles
    assert np.ptp(ref[:, 3]) > 1.0 and np.ptp(ref[:, 4]) > 1.0  # and drifts


def test_independent_rhs_is_the_documented_hover_balance():
    # Sanity of the reference itself: level hover at T = m g with zero velocity is at rest, and
    # a body x velocity is slowed by exactly kdx / m.
    p = PARAMS
    inertia, drag = np.array([p.Jx, p.Jy, p.Jz]), np.array([p.kdx, p.kdy, p.kdz])
    x = np.zeros(12)
    np.testing.assert_allclose(rhs(x, [p.m * p.g, 0, 0, 0], p.m, p.g, inertia, drag), 0.0,
                               atol=1e-15)  # fmt: skip
    x[3] = 2.0
    d = rhs(x, [p.m * p.g, 0, 0, 0], p.m, p.g, inertia, drag)
    assert d[0] == 2.0 and d[3] == -p.kdx * 2.0 / p.m
