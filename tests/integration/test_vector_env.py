"""The native vector envs equal Gymnasium's SyncVectorEnv of single envs, sub-env by sub-env."""

import gymnasium as gym
import numpy as np
import pytest
from _vector_infos import assert_infos_equal

from quadsim import (
    LANZON_M1_LOSS,
    WEAR_DEGRADATION_M3,
    DamageProfile,
    MotorEfficiencyDecay,
    RotorDamageEvent,
)

N = 6


def _compare(env_id, actions_fn, steps, seed=0, **kwargs):
    native = gym.make_vec(env_id, num_envs=N, vectorization_mode="vector_entry_point", **kwargs)
    sync = gym.make_vec(env_id, num_envs=N, vectorization_mode="sync", **kwargs)
    o1, i1 = native.reset(seed=seed)
    o2, i2 = sync.reset(seed=seed)
    np.testing.assert_array_equal(o1, o2)
    assert_infos_equal(i1, i2, "reset")
    rng = np.random.default_rng(seed)
    ended = 0
    for t in range(steps):
        actions = actions_fn(rng)
        r1 = native.step(actions)
        r2 = sync.step(actions)
        for x, y in zip(r1[:4], r2[:4], strict=True):
            np.testing.assert_array_equal(x, y, err_msg=f"step {t}")
        assert_infos_equal(r1[4], r2[4], f"step {t}")
        ended += int(np.sum(r1[2] | r1[3]))
    native.close()
    sync.close()
    return ended


def _virtual(rng):
    return np.array([14.715, 0, 0, 0]) + rng.normal(0, [4.0, 0.08, 0.08, 0.02], (N, 4))


@pytest.mark.parametrize("integrator", ["rk4", "euler"])
def test_physics_env_no_damage_with_saturation_and_autoreset(integrator):
    ended = _compare(
        "NonlinearQuadrotor-v0", _virtual, 150, initial_state=np.zeros(12),
        number_time_steps=40, integrator=integrator,
    )  # fmt: skip
    assert ended >= N * 3  # truncations (and tumbling terminations) were exercised


def test_physics_env_with_damage_profiles_and_events_inside_steps():
    profile = DamageProfile(
        [RotorDamageEvent(0.123, 1, mu=0.6), MotorEfficiencyDecay(0.2, 2, tau=0.3, mu_floor=0.5)]
    )
    ended = _compare(
        "NonlinearQuadrotor-v0", _virtual, 120, initial_state=np.zeros(12),
        number_time_steps=50, dt=0.02, damage_profile=profile,
    )  # fmt: skip
    assert ended >= N


def test_physics_env_rotor_mode_with_preset():
    def rotor(rng):
        return np.full((N, 4), 14.715 / 4 / 7.5e-6) * rng.uniform(0.9, 1.1, (N, 4))

    _compare(
        "NonlinearQuadrotor-v0", rotor, 700, initial_state=np.zeros(12),
        number_time_steps=600, action_space="rotor", damage_profile=LANZON_M1_LOSS,
    )  # fmt: skip


@pytest.mark.parametrize("env_id", ["QuadrotorHover-v0", "QuadrotorFaultRecovery-v0"])
def test_task_envs(env_id):
    def act(rng):
        return rng.uniform(-0.6, 0.6, (N, 4)).astype(np.float32)

    kwargs = {"episode_steps": 120}
    if env_id == "QuadrotorFaultRecovery-v0":
        kwargs["include_complete_loss"] = True
    ended = _compare(env_id, act, 300, seed=5, **kwargs)
    assert ended >= N


def test_partial_reset_and_options():
    env = gym.make_vec(
        "NonlinearQuadrotor-v0", num_envs=3, vectorization_mode="vector_entry_point",
        initial_state=np.zeros(12), number_time_steps=300,
    )  # fmt: skip
    env.reset(options={"damage_profile": [None, WEAR_DEGRADATION_M3, None]})
    for _ in range(250):  # within the episode: an autoreset would re-arm the constructor's profile
        obs, *_, info = env.step(np.tile([14.715, 0, 0, 0.0], (3, 1)))
    assert info["_damage_state"].tolist() == [False, True, False]
    assert info["damage_state"]["mu"][1, 2] < 1.0
    x0 = np.zeros((3, 12))
    x0[:, 2] = [-1.0, -2.0, -3.0]
    obs, _ = env.reset(options={"initial_state": x0, "reset_mask": np.array([True, False, True])})
    assert obs[0, 2] == -1.0 and obs[2, 2] == -3.0 and obs[1, 2] != -2.0


@pytest.mark.parametrize(
    ("actions", "exc", "match"),
    [
        (np.zeros((N, 3)), ValueError, "shape"),
        (np.full((N, 4), np.nan), ValueError, "finite"),
        ("x", TypeError, "actions"),
    ],
)
def test_bad_actions_raise_and_change_nothing(actions, exc, match):
    env = gym.make_vec(
        "NonlinearQuadrotor-v0", num_envs=N, vectorization_mode="vector_entry_point",
        initial_state=np.zeros(12), number_time_steps=10,
    )  # fmt: skip
    env.reset()
    first, *_ = env.step(np.tile([15.0, 0, 0, 0.0], (N, 1)))
    with pytest.raises(exc, match=match):
        env.step(actions)
    again, *_ = env.step(np.tile([15.0, 0, 0, 0.0], (N, 1)))
    assert np.all(again[:, 5] < first[:, 5])  # it went on from where it was (climbing)


def test_constructor_arguments_are_validated():
    with pytest.raises(ValueError, match="num_envs"):
        gym.make_vec("NonlinearQuadrotor-v0", num_envs=0, vectorization_mode="vector_entry_point",
                     initial_state=np.zeros(12), number_time_steps=10)  # fmt: skip
    with pytest.raises(ValueError, match="dt"):
        gym.make_vec("NonlinearQuadrotor-v0", num_envs=2, vectorization_mode="vector_entry_point",
                     initial_state=np.zeros(12), number_time_steps=10, dt=-1.0)  # fmt: skip
