"""QuaternionBatchQuadrotor: each vehicle equals QuaternionQuadrotor bit for bit."""

import numpy as np
import pytest

from quadsim import (
    QuadrotorParameters,
    QuaternionBatchQuadrotor,
    QuaternionQuadrotor,
    VehicleStatus,
    euler_state_to_quaternion_state,
)

RNG = np.random.default_rng(2026)


def _starts(n):
    euler = RNG.normal(size=(n, 12)) * [1, 1, 1, 0.5, 0.5, 0.5, 0.6, 0.5, 2, 2, 2, 2]
    return np.array([euler_state_to_quaternion_state(row) for row in euler])


@pytest.mark.parametrize("integrator", ["rk4", "euler"])
def test_each_vehicle_equals_the_single_model_through_flips(integrator):
    n = 70  # more than one thread's share
    x0 = _starts(n)
    params = [QuadrotorParameters(m=1.2 + 0.01 * i) for i in range(n)]
    us = RNG.normal(size=(120, n, 4)) * [3.0, 0.3, 0.3, 0.05] + [14.7, 0, 0, 0]
    us[:, 0, 2] = 1.0  # vehicle 0 pitches hard: through 90 degrees, no gimbal lock
    batch = QuaternionBatchQuadrotor(n, x0, 0.01, integrator, params=params)
    history = batch.rollout(us, 120)
    for i in (0, 1, 37, 69):
        single = QuaternionQuadrotor(x0[i], dt=0.01, integrator=integrator, params=params[i])
        for k in range(120):
            single.run_step(us[k, i])
        np.testing.assert_array_equal(history[:, i], single.state_history)
    assert np.all(batch.status == VehicleStatus.OK)
    pitch_axis = history[:, 0, 6:10]
    assert np.ptp(pitch_axis[:, 2]) > 0.7  # it really went round


def test_step_equals_rollout_and_reset_replays():
    x0 = _starts(5)
    a = QuaternionBatchQuadrotor(5, x0)
    b = QuaternionBatchQuadrotor(5, x0)
    u = np.tile([15.0, 0.01, -0.02, 0.003], (5, 1))
    for _ in range(30):
        a.step(u)
    np.testing.assert_array_equal(a.states, b.rollout(u, 30, return_history=False))
    a.reset()
    np.testing.assert_array_equal(a.rollout(u, 30)[-1], b.states)
    assert a.time == pytest.approx(0.3)


def test_a_diverging_vehicle_is_frozen_and_the_others_go_on():
    x0 = _starts(3)
    u = np.tile([14.7, 0.0, 0.0, 0.0], (3, 1))
    u[1] = [1e308, 1e308, 0.0, 0.0]
    batch = QuaternionBatchQuadrotor(3, x0)
    before = batch.states
    batch.step(u)
    assert batch.status.tolist() == [VehicleStatus.OK, VehicleStatus.NON_FINITE, VehicleStatus.OK]
    np.testing.assert_array_equal(batch.states[1], before[1])
    assert batch.steps_completed.tolist() == [1, 0, 1]


@pytest.mark.parametrize(
    ("kwargs", "exc", "name"),
    [
        ({"n_vehicles": 0}, ValueError, "n_vehicles"),
        ({"x0": np.zeros(13)}, ValueError, "unit norm"),
        ({"x0": np.zeros((2, 12))}, ValueError, "x0"),
        ({"dt": 0.0}, ValueError, "dt"),
        ({"integrator": "rk45"}, ValueError, "integrator"),
        ({"params": [QuadrotorParameters()]}, ValueError, "params"),
    ],
)
def test_bad_arguments_are_refused(kwargs, exc, name):
    x0 = np.zeros(13)
    x0[6] = 1.0  # q_w
    args = {"n_vehicles": 2, "x0": x0, **kwargs}
    with pytest.raises(exc, match=name):
        QuaternionBatchQuadrotor(**args)


def test_bad_controls_raise_and_move_nothing():
    batch = QuaternionBatchQuadrotor(2, _starts(2))
    before = batch.states
    with pytest.raises(ValueError, match="u must"):
        batch.step(np.full((2, 4), np.nan))
    with pytest.raises(ValueError, match="u must"):
        batch.step(np.zeros((3, 4)))
    np.testing.assert_array_equal(batch.states, before)
