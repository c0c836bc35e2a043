"""Global convergence order of the integrators on a manoeuvre that exercises every term."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from quadsim import NonlinearQuadrotor, QuadrotorParameters, quadrotor_ode_6dof, set_initial_state

PARAMS = QuadrotorParameters()
X0 = set_initial_state(
    x_e=1.0, y_e=-2.0, z_e=-5.0, u_b=2.0, v_b=-1.0, w_b=0.5,
    phi=0.3, theta=-0.2, psi=0.7, p=1.0, q=-0.8, r=1.5,
)  # fmt: skip
U = np.array([16.0, 0.02, -0.015, 0.01])
T_END = 1.0


def _reference() -> np.ndarray:
    sol = solve_ivp(
        lambda t, x: quadrotor_ode_6dof(x, U, t, PARAMS),
        (0.0, T_END), X0, method="DOP853", rtol=1e-13, atol=1e-13,
    )  # fmt: skip
    return sol.y[:, -1]


REFERENCE = _reference()


def _error(integrator: str, dt: float) -> float:
    model = NonlinearQuadrotor(X0, dt=dt, integrator=integrator)
    for _ in range(round(T_END / dt)):
        model.run_step(U)
    return float(np.max(np.abs(model.current_state - REFERENCE)))


@pytest.mark.parametrize(
    ("integrator", "dts", "order", "band"),
    [
        ("rk4", (0.04, 0.02, 0.01), 4, (13.0, 19.0)),
        ("euler", (0.004, 0.002, 0.001), 1, (1.8, 2.2)),
    ],
)
def test_halving_dt_divides_error_by_two_to_the_order(integrator, dts, order, band):
    errors = [_error(integrator, dt) for dt in dts]
    ratios = [errors[i] / errors[i + 1] for i in range(len(errors) - 1)]
    for ratio in ratios:
        assert band[0] < ratio < band[1], (errors, ratios, 2**order)
