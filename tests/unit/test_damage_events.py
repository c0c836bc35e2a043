import dataclasses
import math

import numpy as np
import pytest

import quadsim
from quadsim import (
    LANZON_M1_LOSS,
    LU_M1_50PCT_LOSS,
    WEAR_DEGRADATION_M3,
    DamageEvent,
    DamageProfile,
    MotorEfficiencyDecay,
    RotorDamageEvent,
    RotorDamageState,
    RotorLossEvent,
)


def test_fields_after_rotor_id_are_keyword_only():
    with pytest.raises(TypeError):
        RotorDamageEvent(1.0, 0, 0.5)
    with pytest.raises(TypeError):
        MotorEfficiencyDecay(1.0, 0, "wear", 2.0)
    with pytest.raises(TypeError):
        RotorLossEvent(1.0, 0, "loss")
    event = RotorDamageEvent(1.0, 0, mu=0.5, label="half")
    assert (event.trigger_time, event.rotor_id, event.mu, event.label) == (1.0, 0, 0.5, "half")


def test_base_event_is_abstract():
    with pytest.raises(TypeError):
        DamageEvent(1.0, 0)


def test_name_is_label_or_class_name():
    assert RotorLossEvent(1.0, 0).name == "RotorLossEvent"
    assert RotorLossEvent(1.0, 0, label="m1").name == "m1"
    assert MotorEfficiencyDecay(0.0, 1).name == "MotorEfficiencyDecay"


def test_events_are_frozen_and_normalised():
    event = MotorEfficiencyDecay(np.float64(2), np.int64(1), tau=3, mu_floor=0)
    assert type(event.trigger_time) is float and type(event.rotor_id) is int
    assert type(event.tau) is float and type(event.mu_floor) is float
    with pytest.raises(dataclasses.FrozenInstanceError):
        event.tau = 1.0


BAD_EVENTS = [
    ("negative_time", lambda: RotorLossEvent(-1.0, 0), ValueError, "trigger_time"),
    ("nan_time", lambda: RotorLossEvent(math.nan, 0), ValueError, "trigger_time"),
    ("inf_time", lambda: RotorLossEvent(math.inf, 0), ValueError, "trigger_time"),
    ("text_time", lambda: RotorLossEvent("1", 0), TypeError, "trigger_time"),
    ("negative_rotor", lambda: RotorLossEvent(1.0, -1), ValueError, "rotor_id"),
    ("float_rotor", lambda: RotorLossEvent(1.0, 1.0), TypeError, "rotor_id"),
    ("bool_rotor", lambda: RotorLossEvent(1.0, True), TypeError, "rotor_id"),
    ("mu_above", lambda: RotorDamageEvent(1.0, 0, mu=1.5), ValueError, "mu"),
    ("mu_below", lambda: RotorDamageEvent(1.0, 0, mu=-0.1), ValueError, "mu"),
    ("mu_nan", lambda: RotorDamageEvent(1.0, 0, mu=math.nan), ValueError, "mu"),
    ("tau_zero", lambda: MotorEfficiencyDecay(1.0, 0, tau=0.0), ValueError, "tau"),
    ("tau_negative", lambda: MotorEfficiencyDecay(1.0, 0, tau=-2.0), ValueError, "tau"),
    ("tau_inf", lambda: MotorEfficiencyDecay(1.0, 0, tau=math.inf), ValueError, "tau"),
    ("tau_nan", lambda: MotorEfficiencyDecay(1.0, 0, tau=math.nan), ValueError, "tau"),
    ("floor_above", lambda: MotorEfficiencyDecay(1.0, 0, mu_floor=1.1), ValueError, "mu_floor"),
    ("floor_below", lambda: MotorEfficiencyDecay(1.0, 0, mu_floor=-1e-9), ValueError, "mu_floor"),
    ("label_type", lambda: RotorLossEvent(1.0, 0, label=3), TypeError, "label"),
    ("positional_mu", lambda: RotorDamageEvent(1.0, 0, 0.5), TypeError, "positional"),
]


@pytest.mark.parametrize(
    ("case", "make", "exc", "match"), BAD_EVENTS, ids=[c[0] for c in BAD_EVENTS]
)
def test_bad_event_table(case, make, exc, match):
    with pytest.raises(exc, match=match):
        make()


def test_mu_range_message_says_expected_and_got():
    with pytest.raises(ValueError, match=r"mu must be in \[0, 1\], got 1\.5"):
        RotorDamageEvent(1.0, 0, mu=1.5)


def test_profile_is_an_immutable_tuple():
    events = [RotorLossEvent(1.0, 0), RotorDamageEvent(0.5, 1, mu=0.2)]
    profile = DamageProfile(events)
    events.append(RotorLossEvent(2.0, 2))
    assert isinstance(profile.events, tuple) and len(profile) == 2
    assert list(profile) == events[:2]
    assert profile.names == ("RotorLossEvent", "RotorDamageEvent")
    with pytest.raises(dataclasses.FrozenInstanceError):
        profile.events = ()
    assert DamageProfile(e for e in events).events == tuple(events)


BAD_PROFILES = [
    ("single_event", lambda: DamageProfile(RotorLossEvent(1.0, 0)), TypeError, "events"),
    ("not_event", lambda: DamageProfile([RotorLossEvent(1.0, 0), 3]), TypeError, r"events\[1\]"),
    ("rotor_range", lambda: DamageProfile([RotorLossEvent(1.0, 4)]), ValueError, "n_rotors=4"),
    (
        "rotor_range_hexa",
        lambda: DamageProfile([RotorLossEvent(1.0, 6)], n_rotors=6),
        ValueError,
        r"events\[0\]\.rotor_id",
    ),
    ("zero_rotors", lambda: DamageProfile([], n_rotors=0), ValueError, "n_rotors"),
    ("string", lambda: DamageProfile("abc"), TypeError, "events"),
]


@pytest.mark.parametrize(
    ("case", "make", "exc", "match"), BAD_PROFILES, ids=[c[0] for c in BAD_PROFILES]
)
def test_bad_profile_table(case, make, exc, match):
    with pytest.raises(exc, match=match):
        make()


def test_profile_for_more_rotors():
    assert DamageProfile([RotorLossEvent(1.0, 5)], n_rotors=6).n_rotors == 6


def test_presets_are_as_decided():
    (loss,) = LANZON_M1_LOSS.events
    assert loss == RotorLossEvent(5.0, 0, label="m1_full_loss")
    (half,) = LU_M1_50PCT_LOSS.events
    assert half == RotorDamageEvent(5.0, 0, label="m1_50pct", mu=0.5)
    (wear,) = WEAR_DEGRADATION_M3.events
    assert wear == MotorEfficiencyDecay(2.0, 2, label="m3_wear_decay", tau=8.0, mu_floor=0.3)


@pytest.mark.parametrize("preset", [LANZON_M1_LOSS, LU_M1_50PCT_LOSS, WEAR_DEGRADATION_M3])
def test_presets_are_immutable(preset):
    with pytest.raises(dataclasses.FrozenInstanceError):
        preset.events = ()
    with pytest.raises(dataclasses.FrozenInstanceError):
        preset.events[0].trigger_time = 0.0
    with pytest.raises(TypeError):
        preset.events[0] = RotorLossEvent(0.0, 0)
    with pytest.raises(AttributeError):
        preset.events.append(RotorLossEvent(0.0, 0))


def test_presets_importable_from_spec_path():
    from tensoraerospace.aerospacemodel.quadrotor import damage

    assert damage.LANZON_M1_LOSS is quadsim.LANZON_M1_LOSS
    assert damage.RotorDamageManager is quadsim.RotorDamageManager
    assert set(damage.__all__) <= set(quadsim.__all__)


class TestState:
    def test_healthy_at_start(self):
        state = RotorDamageState()
        np.testing.assert_array_equal(state.mu, np.ones(4))
        assert state.n_rotors == 4 and state.time == 0.0 and not state.read_only

    @pytest.mark.parametrize("dt_over_tau", [0.01, 0.1, 0.5, 1.0, 3.0, 10.0, 100.0])
    def test_decay_is_exact_for_any_step(self, dt_over_tau):
        tau, floor, t0 = 0.7, 0.25, 1.3
        state = RotorDamageState()
        state.advance_to(t0)
        state.start_decay(1, tau, floor)
        dt = dt_over_tau * tau
        for k in range(1, 200):
            t = t0 + k * dt
            state.advance_to(t)
            expected = floor + (1.0 - floor) * math.exp(-(t - t0) / tau)
            assert abs(state.mu[1] - expected) <= 1e-14
            assert state.mu[0] == 1.0

    def test_mu_at_vectorised_over_times(self):
        state = RotorDamageState()
        state.advance_to(2.0)
        state.start_decay(2, 8.0, 0.3)
        times = np.array([[2.0, 3.0], [10.0, 50.0]])
        mu = state.mu_at(times)
        assert mu.shape == (2, 2, 4)
        for idx in np.ndindex(times.shape):
            np.testing.assert_array_equal(mu[idx], state.mu_at(float(times[idx])))
        np.testing.assert_allclose(mu[..., 2], 0.3 + 0.7 * np.exp(-(times - 2.0) / 8.0), atol=1e-15)

    def test_mu_at_rejects_non_finite(self):
        state = RotorDamageState()
        for bad in (math.nan, math.inf, [0.0, math.nan]):
            with pytest.raises(ValueError, match="t must be finite"):
                state.mu_at(bad)
        with pytest.raises(TypeError, match="t"):
            state.mu_at("1.0")

    def test_decay_arrays_are_copies_with_branch_free_convention(self):
        state = RotorDamageState()
        state.advance_to(1.0)
        state.set_effectiveness(0, 0.6)
        state.start_decay(3, 2.0, 0.1)
        mu_anchor, t_anchor, mu_floor, tau, decaying = state.decay_arrays()
        np.testing.assert_array_equal(decaying, [False, False, False, True])
        np.testing.assert_array_equal(tau[:3], np.inf)
        np.testing.assert_array_equal(mu_floor[:3], mu_anchor[:3])
        assert mu_anchor.dtype == np.float64 and decaying.dtype == bool
        mu_anchor[:] = 0.0
        assert state.mu[0] == 0.6
        t = 4.0
        formula = mu_floor + (state.decay_arrays()[0] - mu_floor) * np.exp(-(t - t_anchor) / tau)
        np.testing.assert_array_equal(formula, state.mu_at(t))

    def test_snapshot_is_read_only_and_detached(self):
        state = RotorDamageState()
        state.advance_to(1.0)
        state.start_decay(0, 1.0, 0.0)
        snap = state.snapshot()
        before = snap.mu_at(3.0)
        state.advance_to(2.0)
        state.stop_rotor(0)
        np.testing.assert_array_equal(snap.mu_at(3.0), before)
        assert snap.read_only and snap.time == 1.0
        with pytest.raises(ValueError, match="read-only"):
            snap.stop_rotor(1)
        with pytest.raises(ValueError, match="read-only"):
            snap.advance_to(5.0)
        assert "snapshot" in repr(snap)

    @pytest.mark.parametrize(
        ("call", "exc", "match"),
        [
            (lambda s: s.set_effectiveness(4, 0.5), ValueError, "rotor_id must be < n_rotors=4"),
            (lambda s: s.set_effectiveness(0, 2.0), ValueError, "mu"),
            (lambda s: s.start_decay(0, -1.0, 0.0), ValueError, "tau"),
            (lambda s: s.start_decay(0, 1.0, 1.5), ValueError, "mu_floor"),
            (lambda s: s.stop_rotor(-1), ValueError, "rotor_id"),
            (lambda s: s.advance_to(math.nan), ValueError, "time"),
        ],
    )
    def test_bad_state_calls_change_nothing(self, call, exc, match):
        state = RotorDamageState()
        state.advance_to(1.0)
        state.start_decay(1, 2.0, 0.2)
        before = state.decay_arrays(), state.time
        with pytest.raises(exc, match=match):
            call(state)
        after = state.decay_arrays(), state.time
        for a, b in zip(before[0], after[0], strict=True):
            np.testing.assert_array_equal(a, b)
        assert before[1] == after[1]
