"""Agreement with an independent integrator: scipy's DOP853 at tight tolerances."""

import numpy as np
from scipy.integrate import solve_ivp

from quadsim import NonlinearQuadrotor, QuadrotorParameters, quadrotor_ode_6dof, set_initial_state


def test_tumbling_drifting_manoeuvre_matches_dop853():
    params = QuadrotorParameters()
    x0 = set_initial_state(
        z_e=-20.0, u_b=3.0, v_b=-2.0, w_b=1.0, phi=0.4, theta=0.3, psi=-1.0, p=4.0, q=-3.0, r=6.0
    )
    dt, n = 0.001, 3000
    t_eval = np.arange(n + 1) * dt

    def u_of(k):  # piecewise-constant, so each step holds u exactly as the model does
        return np.array([12.0 + 4.0 * np.sin(0.01 * k), 0.05, -0.03, 0.02 * np.cos(0.02 * k)])

    model = NonlinearQuadrotor(x0, dt=dt)
    ref = [x0]
    x = x0
    for k in range(n):
        u = u_of(k)
        model.run_step(u)
        sol = solve_ivp(
            lambda t, y, u=u: quadrotor_ode_6dof(y, u, t, params),
            (t_eval[k], t_eval[k + 1]), x, method="DOP853", rtol=1e-12, atol=1e-12,
        )  # fmt: skip
        x = sol.y[:, -1]
        ref.append(x)
    ref = np.array(ref)
    err = np.abs(model.state_history - ref)
    scale = np.maximum(np.abs(ref), 1.0)
    # Rates of 4-6 rad/s at dt = 1e-3: RK4's local error ~(omega dt)^5 ~ 1e-11 per step, so
    # ~3e-8 after 3000 steps (measured 2.7e-8). A wrong term would be off by orders more.
    assert np.max(err / scale) < 1e-7
    assert np.ptp(ref[:, 8]) > 3.0  # the manoeuvre really tumbles
