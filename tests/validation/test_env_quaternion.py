"""NonlinearQuadrotorEnv(attitude="quaternion"): the 13-state model on every env path."""

import math

import numpy as np
import pytest

from quadsim import (
    DamageProfile,
    MotorEfficiencyDecay,
    NonlinearQuadrotorEnv,
    QuaternionQuadrotor,
    RotorDamageEvent,
)
from quadsim.dynamics.quaternion import euler_state_to_quaternion_state
from quadsim.params import QuadrotorParameters

HOVER = QuadrotorParameters().hover_thrust
X0_EULER = np.array([0.0, 0.0, -1.0, 0.2, 0.0, 0.0, 0.1, -0.05, 0.3, 0.1, 0.0, 0.05])
X0 = euler_state_to_quaternion_state(X0_EULER)


def _actions(n, seed=0, spread=0.3):
    rng = np.random.default_rng(seed)
    return np.column_stack(
        [HOVER + rng.normal(0, spread, n), rng.normal(0, 0.01, (n, 2)), rng.normal(0, 0.002, n)]
    )


@pytest.mark.parametrize("integrator", ["rk4", "euler"])
def test_bare_path_is_the_quaternion_model_bit_for_bit(integrator):
    env = NonlinearQuadrotorEnv(X0, 60, integrator=integrator, attitude="quaternion")
    obs, _ = env.reset(seed=0)
    assert env.observation_space.shape == (13,) and obs.shape == (13,)
    assert env.attitude == "quaternion"
    model = QuaternionQuadrotor(X0, integrator=integrator)
    for action in _actions(60):
        obs, _, terminated, _, info = env.step(action)
        model.run_step(action)
        assert not info["saturated"] and not terminated
    np.testing.assert_array_equal(env.state_history, model.state_history)
    np.testing.assert_array_equal(env.control_history, model.control_history)
    assert env.observation_space.contains(obs)


def test_flip_through_90_degrees_completes_where_the_euler_env_terminates():
    # Torque-free pitch at q = 2 pi rad/s (p = r = 0 keeps q constant): one full loop in 1 s,
    # attitude q(t) = [cos(q t / 2), 0, sin(q t / 2), 0] in closed form.
    rate = 2.0 * math.pi
    x0 = np.zeros(13)
    x0[6], x0[11] = 1.0, rate
    env = NonlinearQuadrotorEnv(x0, 100, attitude="quaternion")
    env.reset()
    for _ in range(100):
        _, _, terminated, truncated, _ = env.step(np.zeros(4))
        assert not terminated
    assert truncated
    history = env.state_history
    t = np.arange(101) * 0.01
    expected = np.column_stack([np.cos(rate * t / 2), 0 * t, np.sin(rate * t / 2), 0 * t])
    np.testing.assert_allclose(history[:, 6:10], expected, atol=1e-7)
    np.testing.assert_allclose(np.linalg.norm(history[:, 6:10], axis=1), 1.0, atol=1e-15)
    np.testing.assert_allclose(history[:, 11], rate, rtol=0, atol=1e-12)

    euler = np.zeros(12)
    euler[10] = rate
    euler_env = NonlinearQuadrotorEnv(euler, 100)
    euler_env.reset()
    for _ in range(100):
        _, _, terminated, _, info = euler_env.step(np.zeros(4))
        if terminated:
            break
    assert info["termination"] == "gimbal_lock"
    assert euler_env.step_count < 30


@pytest.mark.parametrize("action_space", ["virtual", "rotor"])
def test_damage_saturation_and_rotor_paths_agree_with_the_euler_env(action_space):
    # Away from the singularity the two models agree to integrator accuracy on every path:
    # a rotor decaying from inside a step, a step change, saturated actions.
    profile = DamageProfile(
        [
            MotorEfficiencyDecay(trigger_time=0.105, rotor_id=1, tau=0.3, mu_floor=0.4),
            RotorDamageEvent(trigger_time=0.5, rotor_id=2, mu=0.7),
        ]
    )
    kwargs = {"damage_profile": profile, "action_space": action_space, "omega_max": 480.0}
    quat_env = NonlinearQuadrotorEnv(X0, 80, attitude="quaternion", **kwargs)
    euler_env = NonlinearQuadrotorEnv(X0_EULER, 80, **kwargs)
    quat_env.reset(seed=1)
    euler_env.reset(seed=1)
    actions = _actions(80, seed=2, spread=3.0)
    if action_space == "rotor":
        actions = actions @ quat_env.allocator.matrix_inverse.T
    saturated = 0
    for action in actions:
        _, _, term_q, _, info_q = quat_env.step(action)
        _, _, term_e, _, info_e = euler_env.step(action)
        assert not term_q and not term_e
        np.testing.assert_array_equal(info_q["damage_state"]["mu"], info_e["damage_state"]["mu"])
        saturated += info_q["saturated"]
    assert saturated > 5
    assert quat_env.damage_log == euler_env.damage_log
    np.testing.assert_allclose(
        quat_env.state_history, euler_state_to_quaternion_state(euler_env.state_history),
        rtol=0, atol=1e-7,
    )  # fmt: skip


def test_quaternion_env_refuses_bad_states():
    with pytest.raises(ValueError, match="must have unit norm"):
        NonlinearQuadrotorEnv(np.r_[np.zeros(6), 1.1, 0, 0, 0, np.zeros(3)], 5,
                              attitude="quaternion")  # fmt: skip
    with pytest.raises(ValueError, match="initial_state"):
        NonlinearQuadrotorEnv(X0_EULER, 5, attitude="quaternion")
    with pytest.raises(ValueError, match="attitude"):
        NonlinearQuadrotorEnv(X0_EULER, 5, attitude="rodrigues")
    env = NonlinearQuadrotorEnv(X0, 5, attitude="quaternion")
    with pytest.raises(ValueError, match=r"options\['initial_state'\]"):
        env.reset(options={"initial_state": X0_EULER})
    scaled = X0.copy()
    scaled[6:10] *= 1.0 + 5e-7  # within the tolerance: normalised
    obs, _ = env.reset(options={"initial_state": scaled})
    np.testing.assert_allclose(obs, X0, rtol=0, atol=1e-15)
    assert NonlinearQuadrotorEnv(X0_EULER, 5).attitude == "euler"


def test_euler_attitude_given_explicitly_is_the_default_bit_for_bit():
    runs = []
    for extra in ({}, {"attitude": "euler"}):
        env = NonlinearQuadrotorEnv(X0_EULER, 40, **extra)
        env.reset(seed=0)
        for action in _actions(40, seed=4, spread=3.0):
            env.step(action)
        runs.append(env.state_history)
    np.testing.assert_array_equal(runs[0], runs[1])
    assert runs[0].shape == (41, 12)
