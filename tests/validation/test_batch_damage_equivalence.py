"""BatchQuadrotor's rotor/damage path: each vehicle equals a NonlinearQuadrotorEnv bit for bit."""

import numpy as np
import pytest

from quadsim import (
    LANZON_M1_LOSS,
    WEAR_DEGRADATION_M3,
    BatchQuadrotor,
    DamageProfile,
    MotorEfficiencyDecay,
    NonlinearQuadrotorEnv,
    QuadrotorParameters,
    RotorDamageEvent,
    RotorLossEvent,
    VehicleStatus,
)

N = 5


def _random_profile(rng):
    events = []
    for _ in range(int(rng.integers(0, 4))):
        t = float(rng.uniform(0.0, 0.6))
        rotor = int(rng.integers(4))
        kind = int(rng.integers(3))
        if kind == 0:
            events.append(RotorDamageEvent(t, rotor, mu=float(rng.uniform(0.3, 1.0))))
        elif kind == 1:
            events.append(MotorEfficiencyDecay(t, rotor, tau=float(rng.uniform(0.05, 1.0)),
                                               mu_floor=float(rng.uniform(0.2, 0.9))))  # fmt: skip
        else:
            events.append(RotorLossEvent(t, rotor))
    return DamageProfile(events) if events else None


@pytest.mark.parametrize("command", ["virtual", "rotor"])
@pytest.mark.parametrize("integrator", ["rk4", "euler"])
def test_random_profiles_random_manoeuvres(command, integrator):
    rng = np.random.default_rng(42)
    profiles = [_random_profile(rng) for _ in range(N)]
    x0 = rng.normal(size=(N, 12)) * [1, 1, 1, 0.5, 0.5, 0.5, 0.1, 0.1, 1, 0.3, 0.3, 0.3]
    dt = 0.03  # coarser than the spacing of some events: steps are split
    batch = BatchQuadrotor(N, x0, dt, integrator, command=command, damage_profile=profiles)
    envs = [
        NonlinearQuadrotorEnv(
            x0[i],
            40,
            dt=dt,
            integrator=integrator,
            action_space=command,
            damage_profile=profiles[i],
        )
        for i in range(N)
    ]
    for env in envs:
        env.reset()
    hover = 14.715
    for _ in range(40):
        if command == "virtual":
            u = np.array([hover, 0, 0, 0]) + rng.normal(0, [3.0, 0.05, 0.05, 0.01], (N, 4))
        else:
            u = np.full((N, 4), hover / 4 / 7.5e-6) * rng.uniform(0.8, 1.2, (N, 4))
        states = batch.step(u)
        for i, env in enumerate(envs):
            if batch.status[i] != VehicleStatus.OK:
                continue
            obs, *_ = env.step(u[i])
            np.testing.assert_array_equal(states[i], obs)
    assert sum(len(env.damage_log) for env in envs) >= 3


def test_presets_per_vehicle_and_per_vehicle_parameters():
    params = [QuadrotorParameters(m=1.5 + 0.1 * i) for i in range(3)]
    profiles = [LANZON_M1_LOSS, None, WEAR_DEGRADATION_M3]
    batch = BatchQuadrotor(3, np.zeros(12), params=params, damage_profile=profiles)
    envs = [NonlinearQuadrotorEnv(np.zeros(12), 700, params=params[i], damage_profile=profiles[i])
            for i in range(3)]  # fmt: skip
    for env in envs:
        env.reset()
    u = np.array([[p.hover_thrust, 0.0, 0.0, 0.0] for p in params])
    for _ in range(600):
        states = batch.step(u)
        for i, env in enumerate(envs):
            if batch.status[i] == VehicleStatus.OK:
                obs, _, term, _, info = env.step(u[i])
                np.testing.assert_array_equal(states[i], obs)
            else:
                assert term and info["termination"] == "gimbal_lock"
    # The healthy vehicle hovers exactly; the others were hit.
    assert np.max(np.abs(batch.states[1])) < 1e-12
    assert batch.status[0] in (VehicleStatus.OK, VehicleStatus.GIMBAL_LOCK)


def test_rollout_equals_steps_and_reset_rearms_damage():
    a = BatchQuadrotor(4, np.zeros(12), damage_profile=WEAR_DEGRADATION_M3)
    b = BatchQuadrotor(4, np.zeros(12), damage_profile=WEAR_DEGRADATION_M3)
    u = np.tile([14.715, 0.0, 0.0, 0.0], (4, 1))
    hist = a.rollout(u, 300)
    for _k in range(300):
        b.step(u)
    np.testing.assert_array_equal(hist[-1], b.states)
    a.reset()
    again = a.rollout(u, 300)
    np.testing.assert_array_equal(again, hist)


@pytest.mark.parametrize(
    ("kwargs", "exc", "name"),
    [
        ({"command": "rotors"}, ValueError, "command"),
        ({"damage_profile": "LANZON"}, TypeError, "damage_profile"),
        ({"damage_profile": [None]}, ValueError, "damage_profile"),
        ({"damage_profile": [None, 3]}, TypeError, "damage_profile"),
        ({"command": "rotor", "omega_min": 10.0, "omega_max": 5.0}, ValueError, "omega_min"),
        ({"command": "rotor", "allocator": "x"}, TypeError, "allocator"),
        ({"command": "rotor", "damage_event_callback": 1}, TypeError, "damage_event_callback"),
    ],
)
def test_rotor_path_arguments_are_validated(kwargs, exc, name):
    with pytest.raises(exc, match=name):
        BatchQuadrotor(2, np.zeros(12), **kwargs)
