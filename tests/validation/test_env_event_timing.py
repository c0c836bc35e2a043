"""Events take effect at exactly their trigger time, however coarse dt is (closed forms)."""

import numpy as np
import pytest

from quadsim import (
    LANZON_M1_LOSS,
    LU_M1_50PCT_LOSS,
    WEAR_DEGRADATION_M3,
    DamageProfile,
    NonlinearQuadrotorEnv,
    QuadrotorParameters,
    RotorDamageEvent,
    RotorLossEvent,
)

NO_DRAG = QuadrotorParameters(kdx=0.0, kdy=0.0, kdz=0.0)


def _hover_rotor_command(env):
    return np.full(4, env.params.hover_thrust / (4 * env.allocator.k_T))


def test_free_fall_after_losing_all_rotors_inside_a_coarse_step():
    """RK4 integrates each piece's quadratic exactly, so only a mistimed split would show."""
    integrator = "rk4"
    t_f = 0.537  # inside the step (0.5, 0.6]
    events = [RotorLossEvent(t_f, i) for i in range(4)]
    env = NonlinearQuadrotorEnv(
        np.zeros(12), 20, dt=0.1, integrator=integrator, action_space="rotor",
        damage_profile=DamageProfile(events), params=NO_DRAG,
    )  # fmt: skip
    env.reset()
    w2 = _hover_rotor_command(env)
    z = []
    for _ in range(20):
        obs, *_ = env.step(w2)
        z.append(obs[2])
    t = 0.1 * np.arange(1, 21)
    z_exact = np.where(t > t_f, 0.5 * NO_DRAG.g * (t - t_f) ** 2, 0.0)
    # Before t_f the hover is exact up to rounding of 4 k_T w2 vs m g; after it, a quadratic.
    assert np.max(np.abs(np.array(z) - z_exact)) < 1e-12 * max(1.0, z_exact.max())
    assert [entry.time for entry in env.damage_log] == [t_f] * 4


def test_two_events_inside_one_step_give_the_piecewise_closed_form():
    t1, t2 = 0.52, 0.57  # both inside (0.5, 0.6]
    events = [RotorDamageEvent(t1, i, mu=0.5) for i in range(4)]
    events += [RotorLossEvent(t2, i) for i in range(4)]
    env = NonlinearQuadrotorEnv(
        np.zeros(12), 10, dt=0.1, action_space="rotor",
        damage_profile=DamageProfile(events), params=NO_DRAG,
    )  # fmt: skip
    env.reset()
    w2 = _hover_rotor_command(env)
    g = NO_DRAG.g
    for _ in range(10):
        obs, *_ = env.step(w2)
    t = 1.0
    # accel 0 before t1, g/2 on [t1, t2], g after t2
    v2 = 0.5 * g * (t2 - t1)
    z2 = 0.25 * g * (t2 - t1) ** 2
    z_exact = z2 + v2 * (t - t2) + 0.5 * g * (t - t2) ** 2
    w_exact = v2 + g * (t - t2)
    assert obs[2] == pytest.approx(z_exact, rel=1e-12)
    assert obs[5] == pytest.approx(w_exact, rel=1e-12)


@pytest.mark.parametrize(
    ("preset", "rotor", "mu_after"),
    [(LANZON_M1_LOSS, 0, 0.0), (LU_M1_50PCT_LOSS, 0, 0.5)],
)
def test_step_presets_fire_at_five_seconds(preset, rotor, mu_after):
    env = NonlinearQuadrotorEnv(np.zeros(12), 600, damage_profile=preset)
    env.reset()
    fired_at = []
    for k in range(600):
        _, _, term, _, info = env.step([env.params.hover_thrust, 0, 0, 0])
        if "damage_events_triggered" in info:
            fired_at.append((k, info["damage_events_triggered"], info["time"]))
        if term:
            break
    label = preset.events[0].label
    assert fired_at == [(499, [label], pytest.approx(5.0, abs=1e-12))]
    assert env.damage_log[0].time == 5.0
    mu = env.mu_history
    assert np.all(mu[:500] == 1.0)
    assert mu[500, rotor] == mu_after
    assert np.all(np.delete(mu[500], rotor) == 1.0)


def test_wear_preset_follows_the_exact_exponential():
    env = NonlinearQuadrotorEnv(
        np.zeros(12), 1000, dt=0.01, action_space="rotor", damage_profile=WEAR_DEGRADATION_M3
    )
    env.reset()
    for _ in range(1000):  # rotors off: a free fall that never tumbles, so all 10 s are flown
        env.step(np.zeros(4))
    t = 0.01 * np.arange(1001)
    expected = np.where(t > 2.0, 0.3 + 0.7 * np.exp(-(t - 2.0) / 8.0), 1.0)
    np.testing.assert_allclose(env.mu_history[:, 2], expected, rtol=0, atol=1e-14)
    assert np.all(env.mu_history[:, [0, 1, 3]] == 1.0)


def test_decay_inside_a_step_is_evaluated_at_every_stage():
    """A rotor decaying within a step: the env equals RK4 of the time-varying ODE."""
    from scipy.integrate import solve_ivp

    from quadsim import MotorEfficiencyDecay, quadrotor_ode_6dof

    events = [MotorEfficiencyDecay(0.0, i, tau=0.5, mu_floor=0.2) for i in range(4)]
    env = NonlinearQuadrotorEnv(
        np.zeros(12), 100, dt=0.01, action_space="rotor",
        damage_profile=DamageProfile(events), params=NO_DRAG,
    )  # fmt: skip
    env.reset()
    w2 = _hover_rotor_command(env)
    for _ in range(100):
        obs, *_ = env.step(w2)
    T_cmd = env.allocator.mix(w2)[0]

    def rhs(t, x):
        mu = 0.2 + 0.8 * np.exp(-t / 0.5)
        return quadrotor_ode_6dof(x, [mu * T_cmd, 0, 0, 0], t, NO_DRAG)

    ref = solve_ivp(rhs, (0.0, 1.0), np.zeros(12), method="DOP853", rtol=1e-12, atol=1e-12)
    assert obs[2] == pytest.approx(ref.y[2, -1], rel=1e-9)
