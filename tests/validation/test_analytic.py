"""The spec's five analytic checks (docs/validation.md), with the spec's tolerances."""

import math

import numpy as np
import pytest

from quadsim import NonlinearQuadrotor, QuadrotorParameters, quadrotor_ode_6dof, set_initial_state


@pytest.mark.parametrize("integrator", ["rk4", "euler"])
def test_hover_equilibrium_10s(integrator):
    model = NonlinearQuadrotor(x0=np.zeros(12), dt=0.01, integrator=integrator)
    u = np.array([model.hover_thrust, 0.0, 0.0, 0.0])
    for _ in range(1000):
        model.run_step(u)
    assert model.time == pytest.approx(10.0)
    assert np.max(np.abs(model.state_history)) < 1e-9


def test_free_fall_without_drag():
    params = QuadrotorParameters(kdx=0.0, kdy=0.0, kdz=0.0)
    model = NonlinearQuadrotor(x0=np.zeros(12), dt=0.01, params=params)
    for _ in range(300):
        model.run_step(np.zeros(4))
    t = model.time_history
    z_exact = 0.5 * params.g * t[1:] ** 2
    rel = np.abs(model.state_history[1:, 2] - z_exact) / z_exact
    assert np.max(rel) < 1e-3
    # RK4 is exact on this quadratic: far inside the spec's tolerance.
    assert np.max(rel) < 1e-12


def test_free_fall_with_drag():
    params = QuadrotorParameters()
    tau = params.m / params.kdz
    v_inf = params.g * tau
    model = NonlinearQuadrotor(x0=np.zeros(12), dt=0.01, params=params)
    for _ in range(500):
        model.run_step(np.zeros(4))
    t = model.time_history[1:]
    z_exact = v_inf * t + v_inf * tau * (np.exp(-t / tau) - 1.0)
    rel = np.abs(model.state_history[1:, 2] - z_exact) / z_exact
    assert np.max(rel) < 1e-3
    w_exact = v_inf * (1.0 - np.exp(-t / tau))
    assert np.max(np.abs(model.state_history[1:, 5] - w_exact) / w_exact) < 1e-9


def test_single_step_roll_torque():
    model = NonlinearQuadrotor(x0=np.zeros(12), dt=0.01)
    tau_x = 0.1
    state = model.run_step([model.hover_thrust, tau_x, 0.0, 0.0])
    expected = tau_x * 0.01 / model.params.Jx
    assert abs(state[9] - expected) / expected < 1e-9
    # And the roll angle follows the constant-acceleration closed form phi = 0.5 * pdot * dt^2.
    assert state[6] == pytest.approx(0.5 * tau_x / model.params.Jx * 0.01**2, rel=1e-9)


def test_gyroscopic_coupling():
    params = QuadrotorParameters()
    x = set_initial_state(q=1.0, r=1.0)
    dx = quadrotor_ode_6dof(x, np.zeros(4), 0.0, params)
    expected = (params.Jy - params.Jz) * 1.0 * 1.0 / params.Jx
    assert abs(dx[9] - expected) / abs(expected) < 1e-12
    assert dx[10] == 0.0 and dx[11] == 0.0


def test_tilted_hover_thrust_decomposes_gravity():
    """A level-thrust-free vehicle pitched by theta accelerates at g sin(theta) along body -x."""
    params = QuadrotorParameters()
    theta = math.radians(20.0)
    dx = quadrotor_ode_6dof(set_initial_state(theta=theta), np.zeros(4), 0.0, params)
    assert dx[3] == pytest.approx(-params.g * math.sin(theta), rel=1e-15)
    assert dx[5] == pytest.approx(params.g * math.cos(theta), rel=1e-15)
