"""Task reward terms against their closed forms (the env cards), term by term.

Each expected value below is computed by hand from the documented formula, not from the env's
own dictionary: ``alive`` +1, ``position`` -|e|, ``attitude`` -0.5 (phi^2 + theta^2),
``rates`` -0.05 |omega|^2, ``action`` -0.01 |a|^2 (a clipped to [-1, 1]), ``termination``
-100 on the terminating step.
"""

import numpy as np
import pytest

from quadsim.envs import QuadrotorHoverEnv, RewardWeights, SafeSet
from quadsim.envs.tasks import task_reward_terms

TARGET = np.array([1.0, -2.0, -5.0])
W = RewardWeights(alive=0.7, position=1.3, attitude=0.45, rates=0.06, action=0.02,
                  termination=50.0)  # fmt: skip


def _state(offset=(0, 0, 0), phi=0.0, theta=0.0, psi=0.0, rates=(0, 0, 0), vel=(0, 0, 0)):
    x = np.zeros(12)
    x[0:3] = TARGET + np.asarray(offset, dtype=float)
    x[3:6] = vel
    x[6:9] = phi, theta, psi
    x[9:12] = rates
    return x


def test_position_term_of_a_3_4_0_offset_is_minus_five_times_its_weight():
    terms = task_reward_terms(_state((3.0, 4.0, 0.0)), np.zeros(4), False, TARGET, W)
    assert terms["position"] == -1.3 * 5.0
    terms = task_reward_terms(_state((0.0, -3.0, 4.0)), np.zeros(4), False, TARGET, W)
    assert terms["position"] == -1.3 * 5.0  # every axis enters, signs do not matter
    for key in ("attitude", "rates", "action", "termination"):
        assert terms[key] == 0.0
    assert terms["alive"] == 0.7


def test_attitude_term_is_a_penalty_on_roll_and_pitch_only():
    terms = task_reward_terms(_state(phi=0.3, theta=-0.4, psi=2.0), np.zeros(4), False, TARGET, W)
    assert terms["attitude"] == pytest.approx(-0.45 * (0.09 + 0.16), rel=1e-15)
    assert terms["attitude"] < 0.0  # tilting is penalised, whatever the sign of the angles
    yaw_only = task_reward_terms(_state(psi=2.5), np.zeros(4), False, TARGET, W)
    assert yaw_only["attitude"] == 0.0  # yaw is free


def test_rates_and_action_terms():
    x = _state(rates=(1.0, -2.0, 2.0), vel=(3.0, 1.0, -1.0))
    a = np.array([0.5, -2.0, 0.1, 0.0])  # -2 is clipped to -1 before squaring
    terms = task_reward_terms(x, a, False, TARGET, W)
    assert terms["rates"] == pytest.approx(-0.06 * 9.0, rel=1e-15)
    assert terms["action"] == pytest.approx(-0.02 * (0.25 + 1.0 + 0.01), rel=1e-15)
    assert terms["position"] == 0.0  # velocity is not part of the reward


def test_termination_term_and_batch_shape():
    states = np.stack([_state((3.0, 4.0, 0.0)), _state(phi=0.2)])
    actions = np.array([[0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 1.0, 1.0]])
    terms = task_reward_terms(states, actions, np.array([True, False]), TARGET, W)
    np.testing.assert_array_equal(terms["termination"], [-50.0, 0.0])
    np.testing.assert_array_equal(terms["alive"], [0.7, 0.7])
    np.testing.assert_array_equal(terms["position"], [-6.5, 0.0])
    np.testing.assert_allclose(terms["action"], [0.0, -0.08], rtol=1e-15)
    np.testing.assert_allclose(terms["attitude"], [0.0, -0.45 * 0.04], rtol=1e-15)
    assert list(terms) == ["alive", "position", "attitude", "rates", "action", "termination"]


def _expected_reward(x, a, terminated, target, w):
    """The env card's reward, written out by hand from a state and an action."""
    a = np.clip(a, -1.0, 1.0)
    e = x[0:3] - target
    return (w.alive - w.position * np.sqrt(e @ e) - w.attitude * (x[6] ** 2 + x[7] ** 2)
            - w.rates * (x[9:12] @ x[9:12]) - w.action * (a @ a)
            - (w.termination if terminated else 0.0))  # fmt: skip


def test_env_step_reward_is_the_closed_form_of_its_state_and_action():
    env = QuadrotorHoverEnv(target=TARGET, weights=W)
    env.reset(seed=3)
    start = _state((3.0, 4.0, 0.0), phi=0.1, theta=-0.2, rates=(0.3, -0.2, 0.1))
    env.sim.reset(options={"initial_state": start})
    rng = np.random.default_rng(5)
    for _ in range(5):
        a = rng.uniform(-1.2, 1.2, 4)
        _, reward, term, _, info = env.step(a.astype(np.float32))
        x = env.sim.state
        expected = _expected_reward(x, a.astype(np.float32).astype(np.float64), term, TARGET, W)
        assert reward == pytest.approx(expected, rel=1e-12, abs=1e-12)
        assert info["position_error"] == pytest.approx(np.linalg.norm(x[0:3] - TARGET), 1e-14)


def test_env_terminating_step_pays_the_termination_weight():
    env = QuadrotorHoverEnv(target=TARGET, weights=W, safe_set=SafeSet(position=0.5))
    env.reset(seed=1)
    env.sim.reset(options={"initial_state": _state((0.49, 0.0, 0.0), vel=(2.0, 0, 0))})
    _, reward, term, _, info = env.step(np.zeros(4, dtype=np.float32))
    assert term and info["termination"] == "left_safe_box"
    x = env.sim.state
    assert x[0] - TARGET[0] > 0.5
    assert reward == pytest.approx(_expected_reward(x, np.zeros(4), True, TARGET, W), abs=1e-12)


def test_action_mapping_clips_both_ends():
    env = QuadrotorHoverEnv(torque_scale=(0.3, 0.2, 0.1))
    p = env.sim.params
    span = min(p.hover_thrust - p.thrust_min, p.thrust_max - p.hover_thrust)
    np.testing.assert_allclose(env.action_to_virtual([-5.0, -3.0, 2.0, -1.0]),
                               [p.hover_thrust - span, -0.3, 0.2, -0.1], rtol=1e-15)  # fmt: skip
    half = [p.hover_thrust - 0.5 * span, 0.15, -0.05, 0.1]
    np.testing.assert_allclose(env.action_to_virtual([-0.5, 0.5, -0.25, 1.0]), half, rtol=1e-15)


BOUNDS = [2.0] * 3 + [3.0] * 3 + [0.8] * 2 + [None] + [4.0] * 3  # position, speed, tilt, -, rate


@pytest.mark.parametrize("index", [i for i in range(12) if i != 8])  # every bounded component
def test_safe_set_bounds_are_inclusive(index):
    bound = BOUNDS[index]
    # On the bound is inside; a hair beyond, on either side, is outside.
    env = QuadrotorHoverEnv(target=TARGET, safe_set=SafeSet(position=2.0, speed=3.0, tilt=0.8,
                                                            rate=4.0))  # fmt: skip
    states = np.tile(_state(), (5, 1))
    offsets = [bound, -bound, bound * (1 + 1e-12), -bound * (1 + 1e-12), 0.0]
    for row, offset in enumerate(offsets):
        states[row, index] += offset
    np.testing.assert_array_equal(env.outside_safe_set(states), [False, False, True, True, False])


def test_yaw_is_not_bounded_by_the_safe_set():
    env = QuadrotorHoverEnv(target=TARGET)
    states = np.stack([_state(psi=3.1), _state(psi=-3.1), _state(psi=100.0)])
    np.testing.assert_array_equal(env.outside_safe_set(states), False)


def test_default_weights_and_safe_set_are_the_env_card():
    w = RewardWeights()
    assert (w.alive, w.position, w.attitude, w.rates, w.action, w.termination) == (
        1.0, 1.0, 0.5, 0.05, 0.01, 100.0,
    )  # fmt: skip
    s = SafeSet()
    assert (s.position, s.speed, s.tilt, s.rate) == (5.0, 15.0, 1.4, 30.0)


def test_start_state_is_the_target_plus_the_documented_draws_in_order():
    from quadsim.envs.tasks import HOVER_START_SPREAD, draw_start_state

    x0 = draw_start_state(np.random.default_rng(4), TARGET, HOVER_START_SPREAD)
    rng = np.random.default_rng(4)  # position (3), velocity (3), roll and pitch, yaw, rates (3)
    expected = np.concatenate([TARGET + rng.uniform(-1.0, 1.0, 3), rng.uniform(-0.5, 0.5, 3),
                               rng.uniform(-0.2, 0.2, 2), [rng.uniform(-np.pi, np.pi)],
                               rng.uniform(-0.5, 0.5, 3)])  # fmt: skip
    np.testing.assert_array_equal(x0, expected)
