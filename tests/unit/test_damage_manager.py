import math

import numpy as np
import pytest

from quadsim import (
    LANZON_M1_LOSS,
    LU_M1_50PCT_LOSS,
    WEAR_DEGRADATION_M3,
    DamageProfile,
    MotorEfficiencyDecay,
    RotorDamageEvent,
    RotorDamageManager,
    RotorLossEvent,
)

DT = 0.01


def run(manager, n_steps, dt=DT, t0=0.0):
    """Step the manager like the env does (times computed, not accumulated)."""
    fired = []
    for k in range(n_steps):
        a, b = t0 + k * dt, t0 + (k + 1) * dt
        fired.append((b, manager.update(b, a, dt)))
    return [(t, events) for t, events in fired if events]


def test_no_profile_is_healthy_forever():
    manager = RotorDamageManager()
    assert run(manager, 100) == []
    np.testing.assert_array_equal(manager.mu, np.ones(4))
    assert manager.event_log == ()


def test_loss_fires_in_window_and_stays():
    manager = RotorDamageManager(LANZON_M1_LOSS)
    fired = run(manager, 1000)
    assert len(fired) == 1
    t_fired, events = fired[0]
    assert events == list(LANZON_M1_LOSS.events)
    assert t_fired == pytest.approx(5.0)
    np.testing.assert_array_equal(manager.mu, [0.0, 1.0, 1.0, 1.0])
    (entry,) = manager.event_log
    assert (entry.time, entry.rotor_id, entry.label) == (5.0, 0, "m1_full_loss")


def test_window_is_open_left_closed_right():
    manager = RotorDamageManager(DamageProfile([RotorDamageEvent(1.0, 1, mu=0.5)]))
    manager.update(0.5, 0.0, 0.5)
    assert manager.update(1.0, 0.5, 0.5) != []  # trigger == t_current fires
    manager.reset()
    manager.update(1.0, 0.0, 1.0)
    assert manager.update(1.5, 1.0, 0.5) == []  # already fired, never twice


def test_partial_loss_keeps_decay_running():
    profile = DamageProfile(
        [
            MotorEfficiencyDecay(1.0, 0, tau=2.0, mu_floor=0.2),
            RotorDamageEvent(3.0, 0, mu=0.5),
        ]
    )
    manager = RotorDamageManager(profile)
    run(manager, 500)
    t = 5.0
    expected = 0.2 + (0.5 - 0.2) * math.exp(-(t - 3.0) / 2.0)
    assert manager.mu[0] == pytest.approx(expected, abs=1e-14)


def test_loss_stops_decay_and_decay_leaves_mu_unchanged():
    profile = DamageProfile(
        [
            RotorDamageEvent(0.5, 2, mu=0.8),
            MotorEfficiencyDecay(1.0, 2, tau=1.0, mu_floor=0.0),
            RotorLossEvent(2.0, 2),
        ]
    )
    manager = RotorDamageManager(profile)
    manager.update(1.0, 0.0, 1.0)
    assert manager.mu_at(1.0)[2] == 0.8  # the decay starts from the current mu
    assert manager.mu_at(1.5)[2] == pytest.approx(0.8 * math.exp(-0.5), abs=1e-15)
    manager.update(2.0, 1.0, 1.0)
    manager.update(10.0, 2.0, 8.0)
    assert manager.mu[2] == 0.0
    assert not manager.state.decaying[2]


def test_decay_replaces_running_decay():
    profile = DamageProfile(
        [
            MotorEfficiencyDecay(0.0, 1, tau=1.0, mu_floor=0.0),
            MotorEfficiencyDecay(1.0, 1, tau=4.0, mu_floor=0.5),
        ]
    )
    manager = RotorDamageManager(profile)
    run(manager, 300)
    mu1 = math.exp(-1.0)
    expected = 0.5 + (mu1 - 0.5) * math.exp(-(3.0 - 1.0) / 4.0)
    assert manager.mu[1] == pytest.approx(expected, abs=1e-14)


@pytest.mark.parametrize("dt_over_tau", [0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0])
def test_decay_exact_against_closed_form(dt_over_tau):
    manager = RotorDamageManager(WEAR_DEGRADATION_M3)
    tau = 8.0
    dt = dt_over_tau * tau
    t_prev = 0.0
    for k in range(1, 400):
        t = k * dt
        pieces = [*manager.next_event_times(t_prev, t), t]
        a = t_prev
        for b in pieces:
            manager.update(b, a, b - a)
            a = b
        expected = 1.0 if t <= 2.0 else 0.3 + 0.7 * math.exp(-(t - 2.0) / tau)
        assert abs(manager.mu[2] - expected) <= 1e-14
        for s in (t_prev, 0.5 * (t_prev + t), t):
            stage = 1.0 if s <= 2.0 else 0.3 + 0.7 * math.exp(-(s - 2.0) / tau)
            if s >= 2.0 or not manager.event_log:
                assert abs(manager.mu_at(s)[2] - stage) <= 1e-14
        t_prev = t


def test_event_at_time_zero_fires_once_per_episode_at_the_start():
    profile = DamageProfile([RotorDamageEvent(0.0, 3, mu=0.4, label="t0")])
    manager = RotorDamageManager(profile)
    for _ in range(3):
        assert manager.update(0.0, 0.0, 0.0) == list(profile.events)
        assert manager.event_log[0].time == 0.0
        assert run(manager, 20) == []
        assert manager.mu[3] == 0.4
        manager.reset()
        assert manager.mu[3] == 1.0


def test_event_at_time_zero_without_a_start_call_fires_on_the_first_step():
    manager = RotorDamageManager(DamageProfile([MotorEfficiencyDecay(0.0, 0, tau=1.0)]))
    ((t, events),) = run(manager, 1)
    assert t == DT and len(events) == 1
    assert manager.event_log[0].time == 0.0
    assert manager.mu[0] == pytest.approx(math.exp(-DT), abs=1e-15)


def test_next_event_times_strictly_inside_sorted_distinct():
    profile = DamageProfile(
        [
            RotorLossEvent(0.3, 0),
            RotorDamageEvent(0.1, 1, mu=0.5),
            RotorDamageEvent(0.3, 2, mu=0.5),
            RotorDamageEvent(0.0, 3, mu=0.9),
            RotorDamageEvent(1.0, 3, mu=0.9),
        ]
    )
    manager = RotorDamageManager(profile)
    assert manager.next_event_times(0.0, 1.0) == [0.1, 0.3]
    assert manager.next_event_times(0.1, 0.3) == []
    assert manager.next_event_times(0.05, 0.3000001) == [0.1, 0.3]
    manager.update(0.2, 0.0, 0.2)
    assert manager.next_event_times(0.2, 2.0) == [0.3, 1.0]


def test_split_integration_makes_each_event_take_effect_at_its_time():
    profile = DamageProfile([MotorEfficiencyDecay(0.0123, 0, tau=0.5, mu_floor=0.0)])
    manager = RotorDamageManager(profile)
    a, t1 = 0.01, 0.02
    manager.update(a, 0.0, a)
    cuts = manager.next_event_times(a, t1)
    assert cuts == [0.0123]
    manager.update(cuts[0], a, cuts[0] - a)
    assert manager.event_log[0].time == 0.0123
    manager.update(t1, cuts[0], t1 - cuts[0])
    assert manager.mu[0] == pytest.approx(math.exp(-(t1 - 0.0123) / 0.5), abs=1e-15)


def test_ties_keep_profile_order_then_injection_order():
    first = RotorDamageEvent(1.0, 0, mu=0.3, label="first")
    second = RotorDamageEvent(1.0, 0, mu=0.6, label="second")
    manager = RotorDamageManager(DamageProfile([first, second]))
    injected = RotorDamageEvent(1.0, 0, mu=0.9, label="injected")
    injected_later = RotorLossEvent(1.0, 0, label="injected_later")
    manager.inject_event(injected)
    manager.inject_event(injected_later)
    fired = manager.update(2.0, 0.0, 2.0)
    assert [e.label for e in fired] == ["first", "second", "injected", "injected_later"]
    assert manager.mu[0] == 0.0


def test_events_fire_in_time_order_whatever_the_profile_order():
    late = RotorDamageEvent(0.8, 0, mu=0.2)
    early = RotorDamageEvent(0.2, 0, mu=0.7)
    manager = RotorDamageManager(DamageProfile([late, early]))
    assert manager.update(1.0, 0.0, 1.0) == [early, late]
    assert manager.mu[0] == 0.2


def test_injection_in_the_future_and_in_the_past():
    manager = RotorDamageManager()
    run(manager, 100)  # t = 1.0
    manager.inject_event(RotorLossEvent(1.505, 1, label="future"))
    manager.inject_event(MotorEfficiencyDecay(0.2, 2, tau=1.0, label="past"))
    fired = manager.update(1.01, 1.0, DT)
    assert [e.name for e in fired] == ["past"]
    assert manager.event_log[0].time == 1.0  # the start of the step, no retroactive decay
    assert manager.mu_at(1.5)[2] == pytest.approx(math.exp(-0.5), abs=1e-15)
    assert manager.next_event_times(1.5, 1.51) == [1.505]
    ((t, events),) = run(manager, 60, t0=1.01)
    assert [e.name for e in events] == ["future"] and t == pytest.approx(1.51)
    assert manager.event_log[1].time == 1.505


def test_reset_clears_injections_and_replays_the_profile():
    manager = RotorDamageManager(LU_M1_50PCT_LOSS)
    manager.inject_event(RotorLossEvent(0.5, 3))
    first = run(manager, 700)
    log_first = manager.event_log
    manager.reset(seed=123)
    np.testing.assert_array_equal(manager.mu, np.ones(4))
    assert manager.event_log == () and manager.time is None
    second = run(manager, 700)
    assert [e for _, es in first for e in es][1:] == [e for _, es in second for e in es]
    assert manager.event_log == log_first[1:]
    np.testing.assert_array_equal(manager.mu, [0.5, 1.0, 1.0, 1.0])


def test_reset_with_an_episode_profile_overrides_once():
    manager = RotorDamageManager(LANZON_M1_LOSS)
    manager.reset(profile=WEAR_DEGRADATION_M3)
    assert manager.pending_events == WEAR_DEGRADATION_M3.events
    manager.reset()
    assert manager.pending_events == LANZON_M1_LOSS.events


def test_callback_once_per_event_with_a_frozen_snapshot():
    calls = []
    profile = DamageProfile(
        [MotorEfficiencyDecay(0.5, 0, tau=1.0, mu_floor=0.0), RotorLossEvent(0.5, 1)]
    )
    manager = RotorDamageManager(profile, callback=lambda e, s: calls.append((e, s, s.mu)))
    run(manager, 300)
    assert [c[0] for c in calls] == list(profile.events)
    _event, snap, mu_then = calls[0]
    assert snap.read_only and snap.time == 0.5
    np.testing.assert_array_equal(mu_then, [1.0, 1.0, 1.0, 1.0])
    np.testing.assert_array_equal(calls[1][1].mu, [1.0, 0.0, 1.0, 1.0])
    np.testing.assert_array_equal(snap.mu, mu_then)  # later steps did not change it
    assert manager.mu[0] < 0.1
    with pytest.raises(ValueError, match="read-only"):
        snap.set_effectiveness(0, 1.0)


def test_state_property_is_a_snapshot():
    manager = RotorDamageManager(LANZON_M1_LOSS)
    state = manager.state
    run(manager, 600)
    np.testing.assert_array_equal(state.mu, np.ones(4))
    assert manager.state.mu[0] == 0.0 and manager.time == pytest.approx(6.0)


def test_more_rotors():
    profile = DamageProfile([RotorLossEvent(0.1, 5)], n_rotors=6)
    manager = RotorDamageManager(profile, n_rotors=6)
    manager.update(1.0, 0.0, 1.0)
    np.testing.assert_array_equal(manager.mu, [1, 1, 1, 1, 1, 0])


def snapshot_of(manager):
    return (
        manager.pending_events,
        manager.event_log,
        manager.time,
        tuple(a.tobytes() for a in manager.state.decay_arrays()),
    )


BAD_CALLS = [
    (
        "inject_rotor_range",
        lambda m: m.inject_event(RotorLossEvent(1.0, 4)),
        ValueError,
        "n_rotors=4",
    ),
    ("inject_type", lambda m: m.inject_event("loss"), TypeError, "event"),
    ("update_nan", lambda m: m.update(math.nan, 0.5, 0.1), ValueError, "t_current"),
    ("update_inf", lambda m: m.update(math.inf, 0.5, 0.1), ValueError, "t_current"),
    ("update_prev_nan", lambda m: m.update(1.0, math.nan, 0.1), ValueError, "t_previous"),
    ("update_text", lambda m: m.update("1.0", 0.5, 0.5), TypeError, "t_current"),
    ("update_negative_dt", lambda m: m.update(1.0, 0.5, -0.5), ValueError, "dt"),
    ("update_nan_dt", lambda m: m.update(1.0, 0.5, math.nan), ValueError, "dt"),
    ("update_reversed", lambda m: m.update(0.6, 0.7, 0.1), ValueError, "t_previous must be <="),
    ("update_back_in_time", lambda m: m.update(0.6, 0.4, 0.2), ValueError, "must not go back"),
    ("reset_seed", lambda m: m.reset(seed=-1), ValueError, "seed"),
    ("reset_profile", lambda m: m.reset(profile=[RotorLossEvent(1.0, 0)]), TypeError, "profile"),
    (
        "reset_profile_range",
        lambda m: m.reset(profile=DamageProfile([RotorLossEvent(1.0, 5)], n_rotors=6)),
        ValueError,
        r"profile\.events\[0\]\.rotor_id",
    ),
    ("next_times_nan", lambda m: m.next_event_times(math.nan, 10.0), ValueError, "t_previous"),
]


@pytest.mark.parametrize(("case", "call", "exc", "match"), BAD_CALLS, ids=[c[0] for c in BAD_CALLS])
def test_bad_calls_name_the_argument_and_change_nothing(case, call, exc, match):
    profile = DamageProfile([RotorLossEvent(0.25, 0), MotorEfficiencyDecay(2.0, 1, tau=1.0)])
    manager = RotorDamageManager(profile)
    manager.update(0.5, 0.0, 0.5)
    before = snapshot_of(manager)
    with pytest.raises(exc, match=match):
        call(manager)
    assert snapshot_of(manager) == before


@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        ({"profile": DamageProfile([RotorLossEvent(1.0, 4)], n_rotors=5)}, ValueError, "rotor_id"),
        ({"n_rotors": 0}, ValueError, "n_rotors"),
        ({"n_rotors": 4.0}, TypeError, "n_rotors"),
        ({"callback": 3}, TypeError, "callback"),
        ({"profile": LANZON_M1_LOSS.events}, TypeError, "profile"),
    ],
)
def test_bad_construction(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        RotorDamageManager(**kwargs)
