"""Damage traces against an independent, deliberately naive model of the decided semantics.

The reference below never uses quadsim's damage code. It replays, for every query, the whole
list of events that have taken effect by then, rotor by rotor, in plain Python floats:

- an event takes effect at its trigger time, except one injected with a time already past,
  which takes effect when the next step starts; it fires in the step whose window
  (t_previous, t_current] holds that time (the first step for events at t = 0);
- equal times apply in profile order, then injection order;
- RotorDamageEvent sets mu (a running decay continues from it), RotorLossEvent sets 0 and stops
  the decay, MotorEfficiencyDecay starts/replaces the decay from the current mu.

A second, cruder check integrates dmu/dt = -(mu - floor)/tau with tiny Euler steps.
"""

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

N_ROTORS = 4


class Reference:
    """Naive replay: a flat list of (effect time, order key, event)."""

    def __init__(self, profile_events, injections, step_times):
        self.items = []
        for order, event in enumerate(profile_events):
            self.items.append((event.trigger_time, (event.trigger_time, order), event, 0))
        for j, (boundary, event) in enumerate(injections):
            t_known = step_times[boundary]
            effect = max(event.trigger_time, t_known)
            key = (event.trigger_time, len(profile_events) + j)
            self.items.append((effect, key, event, boundary))
        self.items.sort(key=lambda item: item[1])
        self.step_times = step_times
        fire_step = {id(item): self._fire_step(item) for item in self.items}
        self.applied = sorted(self.items, key=lambda it: (it[0], fire_step[id(it)], it[1]))

    def _fire_step(self, item):
        effect, _, _, boundary = item
        k = boundary + 1
        while self.step_times[k] < effect:
            k += 1
        return k

    def fired_in_step(self, k):
        """Events (in order) that fire in step k, window (t[k-1], t[k]]."""
        t_prev, t_cur = self.step_times[k - 1], self.step_times[k]
        out = []
        for effect, _, event, boundary in self.items:
            first_step = boundary + 1
            if k < first_step:
                continue
            if (k == first_step and effect <= t_cur) or (
                k > first_step and t_prev < effect <= t_cur
            ):
                out.append(event)
        return out

    def mu(self, rotor, t, include_at_t, step):
        """mu of ``rotor`` at ``t`` as seen during step ``step`` (later injections unknown)."""
        value, decay = 1.0, None
        for effect, _, event, boundary in self.applied:
            if event.rotor_id != rotor or boundary >= step:
                continue
            if effect > t or (effect == t and not include_at_t):
                break
            now = self._value(value, decay, effect)
            if isinstance(event, RotorLossEvent):
                value, decay = 0.0, None
            elif isinstance(event, RotorDamageEvent):
                value = event.mu
                if decay is not None:
                    decay = (effect, event.mu, decay[2], decay[3])
            elif isinstance(event, MotorEfficiencyDecay):
                value = now
                decay = (effect, now, event.tau, event.mu_floor)
        return self._value(value, decay, t)

    @staticmethod
    def _value(value, decay, t):
        if decay is None:
            return value
        t0, mu0, tau, floor = decay
        return floor + (mu0 - floor) * math.exp(-(t - t0) / tau)


def drive(profile, injections, dt, n_steps, split):
    """Run the manager like an env; return fired names per step and mu at stage/end times."""
    manager = RotorDamageManager(profile)
    times = [k * dt for k in range(n_steps + 1)]
    inject_at = {}
    for boundary, event in injections:
        inject_at.setdefault(boundary, []).append(event)
    fired_per_step, checks = [], []
    for k in range(1, n_steps + 1):
        for event in inject_at.get(k - 1, []):
            manager.inject_event(event)
        a, t1 = times[k - 1], times[k]
        fired = []
        if split:
            fired += manager.update(a, a, 0.0)
            cuts = [*manager.next_event_times(a, t1), t1]
        else:
            cuts = [t1]
        for b in cuts:
            if split:
                for s, inclusive in ((a, True), (0.5 * (a + b), True), (b, False)):
                    checks.append((k, s, inclusive, manager.mu_at(s)))
            fired += manager.update(b, a, b - a)
            a = b
        checks.append((k, t1, True, manager.mu))
        fired_per_step.append(fired)
    return manager, times, fired_per_step, checks


def compare(profile, injections, dt, n_steps, split):
    manager, times, fired_per_step, checks = drive(profile, injections, dt, n_steps, split)
    reference = Reference(profile.events, injections, times)
    for k, fired in enumerate(fired_per_step, start=1):
        assert fired == reference.fired_in_step(k), f"step {k}"
    for k, s, inclusive, mu in checks:
        expected = [reference.mu(i, s, inclusive, k) for i in range(N_ROTORS)]
        np.testing.assert_allclose(mu, expected, rtol=0, atol=1e-12, err_msg=f"t={s}")
    logged = [(e.time, e.event) for e in manager.event_log]
    expected_log = [(effect, event) for effect, _, event, _ in reference.applied]
    assert [event for _, event in logged] == [event for _, event in expected_log]
    np.testing.assert_allclose([t for t, _ in logged], [t for t, _ in expected_log], atol=0)
    return manager


@pytest.mark.parametrize("preset", [LANZON_M1_LOSS, LU_M1_50PCT_LOSS, WEAR_DEGRADATION_M3])
@pytest.mark.parametrize("dt", [0.01, 0.07, 1.3])
@pytest.mark.parametrize("split", [True, False])
def test_presets_match_reference(preset, dt, split):
    compare(preset, [], dt, math.ceil(12.0 / dt), split)


def random_event(rng, t_max):
    rotor = int(rng.integers(N_ROTORS))
    t = float(rng.choice([0.0, round(float(rng.uniform(0, t_max)), 2), rng.uniform(0, t_max)]))
    kind = int(rng.integers(3))
    if kind == 0:
        return RotorDamageEvent(t, rotor, mu=float(rng.uniform(0, 1)))
    if kind == 1:
        return RotorLossEvent(t, rotor)
    return MotorEfficiencyDecay(
        t, rotor, tau=float(rng.uniform(0.05, 5.0)), mu_floor=float(rng.uniform(0, 1))
    )


@pytest.mark.parametrize("seed", range(40))
def test_random_profiles_match_reference(seed):
    rng = np.random.default_rng(seed)
    dt = float(rng.choice([0.01, 0.05, 0.25]))
    n_steps = int(3.0 / dt)
    events = [random_event(rng, 3.0) for _ in range(int(rng.integers(0, 9)))]
    if events and rng.uniform() < 0.5:
        events.append(RotorDamageEvent(events[0].trigger_time, events[0].rotor_id, mu=0.42))
    injections = [
        (int(rng.integers(0, n_steps)), random_event(rng, 3.0))
        for _ in range(int(rng.integers(0, 5)))
    ]
    profile = DamageProfile(events)
    for split in (True, False):
        compare(profile, injections, dt, n_steps, split)


def test_reset_replays_identically():
    rng = np.random.default_rng(99)
    profile = DamageProfile([random_event(rng, 2.0) for _ in range(8)])
    manager = RotorDamageManager(profile)
    traces = []
    for _ in range(2):
        manager.reset()
        trace = []
        for k in range(1, 300):
            trace.append((manager.update(k * 0.01, (k - 1) * 0.01, 0.01), manager.mu))
        traces.append(trace)
    for (f1, mu1), (f2, mu2) in zip(*traces, strict=True):
        assert f1 == f2
        np.testing.assert_array_equal(mu1, mu2)


def test_wear_preset_against_brute_force_ode():
    """Euler-integrate dmu/dt = -(mu - floor)/tau with h = 1e-4 s; first order in h."""
    (event,) = WEAR_DEGRADATION_M3.events
    manager = RotorDamageManager(WEAR_DEGRADATION_M3)
    h, mu, t = 1e-4, 1.0, 0.0
    checkpoints = {round(x / h): x for x in (1.0, 2.0, 2.5, 5.0, 10.0, 20.0)}
    t_prev = 0.0
    for n in range(1, round(20.0 / h) + 1):
        if t >= event.trigger_time - 1e-12:
            mu += -h * (mu - event.mu_floor) / event.tau
        t = n * h
        if n in checkpoints:
            manager.update(t, t_prev, t - t_prev)
            t_prev = t
            assert manager.mu[event.rotor_id] == pytest.approx(mu, abs=2e-5)
