"""NonlinearQuadrotor: the spec's sanity checks, history, selection, restart and bad input."""

import numpy as np
import pytest

from quadsim import (
    STATE_NAMES,
    GimbalLockError,
    NonFiniteStateError,
    NonlinearQuadrotor,
    QuadrotorParameters,
    set_initial_state,
)


def _snapshot(model):
    return (model.current_state, model.state_history, model.control_history, model.time,
            model.step_count)  # fmt: skip


def _assert_unchanged(model, before):
    after = _snapshot(model)
    for a, b in zip(before, after, strict=True):
        np.testing.assert_array_equal(a, b)


def test_history_accumulates_as_arrays():
    model = NonlinearQuadrotor(np.zeros(12), dt=0.01, t0=2.0)
    us = np.random.default_rng(1).normal(size=(1500, 4)) * 0.01 + [model.hover_thrust, 0, 0, 0]
    for u in us:
        model.run_step(u)
    assert model.state_history.shape == (1501, 12)
    assert model.control_history.shape == (1500, 4)
    np.testing.assert_array_equal(model.control_history, us)
    np.testing.assert_array_equal(model.time_history, 2.0 + np.arange(1501) * 0.01)
    assert model.time == 2.0 + 1500 * 0.01
    np.testing.assert_array_equal(model.state_history[-1], model.current_state)


def test_returned_arrays_do_not_alias_internal_state():
    model = NonlinearQuadrotor(np.zeros(12))
    out = model.run_step([model.hover_thrust, 0.1, 0, 0])
    cur = model.current_state
    hist = model.state_history
    out[:] = 99.0
    cur[:] = 99.0
    hist[:] = 99.0
    assert not np.any(model.current_state == 99.0)
    assert not np.any(model.state_history == 99.0)


def test_x0_is_copied():
    x0 = np.zeros(12)
    model = NonlinearQuadrotor(x0)
    x0[0] = 5.0
    assert model.current_state[0] == 0.0


def test_selected_state_output_by_name_and_index():
    model = NonlinearQuadrotor(set_initial_state(phi=0.1), selected_state_output=["phi", "z_e", 9])
    out = model.run_step([model.hover_thrust, 0.2, 0, 0])
    full = model.current_state
    np.testing.assert_array_equal(out, full[[6, 2, 9]])


def test_restart_reproduces_the_run():
    model = NonlinearQuadrotor(set_initial_state(theta=0.1, r=0.5), integrator="euler")
    us = np.random.default_rng(2).normal(size=(50, 4)) + [14.0, 0, 0, 0]
    for u in us:
        model.run_step(u)
    first = model.state_history
    model.restart()
    assert model.step_count == 0
    np.testing.assert_array_equal(model.current_state, first[0])
    for u in us:
        model.run_step(u)
    np.testing.assert_array_equal(model.state_history, first)


@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_both_integrators_run(integrator):
    model = NonlinearQuadrotor(np.zeros(12), integrator=integrator)
    assert model.integrator == integrator
    model.run_step(np.zeros(4))
    assert model.current_state[5] > 0.0  # falling (NED z down)


def test_invalid_integrator_name_lists_choices():
    with pytest.raises(ValueError, match=r"integrator must be one of 'euler', 'rk4'"):
        NonlinearQuadrotor(np.zeros(12), integrator="rk45")


def test_step_time_is_computed_not_accumulated():
    model = NonlinearQuadrotor(np.zeros(12), dt=0.1)
    for _ in range(1000):
        model.run_step([model.hover_thrust, 0, 0, 0])
    assert model.time == 1000 * 0.1  # a running sum of 0.1 would be off by ~1e-12


@pytest.mark.parametrize(
    ("kwargs", "exc", "name"),
    [
        ({"x0": np.zeros(11)}, ValueError, "x0"),
        ({"x0": np.full(12, np.nan)}, ValueError, "x0"),
        ({"x0": [0.0] * 11 + [np.inf]}, ValueError, "x0"),
        ({"x0": "abc"}, TypeError, "x0"),
        ({"x0": set_initial_state(theta=np.pi / 2)}, ValueError, "x0"),
        ({"dt": 0.0}, ValueError, "dt"),
        ({"dt": -0.01}, ValueError, "dt"),
        ({"dt": float("nan")}, ValueError, "dt"),
        ({"t0": float("inf")}, ValueError, "t0"),
        ({"integrator": "RK4"}, ValueError, "integrator"),
        ({"integrator": 4}, ValueError, "integrator"),
        ({"selected_state_output": ["phii"]}, ValueError, "selected_state_output"),
        ({"selected_state_output": [12]}, ValueError, "selected_state_output"),
        ({"selected_state_output": "phi"}, TypeError, "selected_state_output"),
        ({"selected_state_output": []}, ValueError, "selected_state_output"),
        ({"params": {"m": 1.0}}, TypeError, "params"),
    ],
)
def test_constructor_refuses_bad_arguments(kwargs, exc, name):
    args = {"x0": np.zeros(12), **kwargs}
    with pytest.raises(exc, match=name):
        NonlinearQuadrotor(**args)


@pytest.mark.parametrize(
    "u",
    [
        np.zeros(3),
        np.zeros(5),
        np.zeros((2, 4)),
        [np.nan, 0, 0, 0],
        [0, np.inf, 0, 0],
        [0, 0, 0, -np.inf],
    ],
)
def test_bad_control_raises_and_changes_nothing(u):
    model = NonlinearQuadrotor(set_initial_state(phi=0.1, p=0.3))
    for _ in range(3):
        model.run_step([14.0, 0.01, 0, 0])
    before = _snapshot(model)
    with pytest.raises(ValueError, match="u must"):
        model.run_step(u)
    _assert_unchanged(model, before)
    model.run_step([14.0, 0.01, 0, 0])  # and the model still works
    assert model.step_count == 4


def test_control_shapes_with_four_elements_are_accepted():
    a = NonlinearQuadrotor(np.zeros(12))
    b = NonlinearQuadrotor(np.zeros(12))
    a.run_step(np.array([[14.0], [0.1], [0.0], [0.0]]))
    b.run_step((14.0, 0.1, 0.0, 0.0))
    np.testing.assert_array_equal(a.current_state, b.current_state)


def test_gimbal_lock_raises_a_dedicated_error_and_keeps_state():
    model = NonlinearQuadrotor(set_initial_state(theta=np.pi / 2 - 2e-3, q=1.0), dt=0.002)
    before = _snapshot(model)
    with pytest.raises(GimbalLockError, match="quaternion"):
        for _ in range(10):
            before = _snapshot(model)
            model.run_step([0.0, 0.0, 0.0, 0.0])
    _assert_unchanged(model, before)


def test_non_finite_state_raises_and_keeps_state():
    model = NonlinearQuadrotor(np.zeros(12))
    before = _snapshot(model)
    with pytest.raises(NonFiniteStateError, match="non-finite"):
        model.run_step([1e308, 1e308, 0.0, 0.0])
    _assert_unchanged(model, before)


def test_state_names_are_the_spec_layout():
    assert STATE_NAMES == (
        "x_e", "y_e", "z_e", "u_b", "v_b", "w_b", "phi", "theta", "psi", "p", "q", "r"
    )  # fmt: skip


def test_other_platform_parameters():
    params = QuadrotorParameters(m=0.5, Jx=3.2e-3, Jy=3.2e-3, Jz=5.5e-3, arm_length=0.17)
    model = NonlinearQuadrotor(np.zeros(12), params=params)
    assert model.hover_thrust == 0.5 * 9.81
    for _ in range(100):
        model.run_step([model.hover_thrust, 0, 0, 0])
    assert np.max(np.abs(model.current_state)) < 1e-12


def test_set_initial_state_names_and_errors():
    x = set_initial_state(z_e=-5.0, theta=0.1)
    assert x.dtype == np.float64 and x.shape == (12,)
    assert x[2] == -5.0 and x[7] == 0.1 and np.count_nonzero(x) == 2
    with pytest.raises(TypeError):
        set_initial_state(zz=1.0)  # type: ignore[call-arg]
    with pytest.raises(ValueError, match="phi"):
        set_initial_state(phi=float("nan"))
