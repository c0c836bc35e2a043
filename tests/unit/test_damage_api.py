"""Damage API details: the events' default arguments, the smallest vehicle, the state's repr."""

import numpy as np
import pytest

from quadsim import (
    DamageProfile,
    MotorEfficiencyDecay,
    RotorDamageEvent,
    RotorDamageManager,
    RotorDamageState,
    RotorLossEvent,
)


def test_event_defaults_are_a_no_op_change_and_a_one_second_decay_to_zero():
    assert RotorDamageEvent(1.0, 0).mu == 1.0
    decay = MotorEfficiencyDecay(1.0, 2)
    assert (decay.tau, decay.mu_floor) == (1.0, 0.0)
    state = RotorDamageState(4)
    decay.apply(state)
    state.advance_to(1.0)  # one time constant later: mu = exp(-1)
    assert state.mu[2] == pytest.approx(np.exp(-1.0), rel=1e-15)


@pytest.mark.parametrize("n_rotors", [1, 2])
def test_a_one_or_two_rotor_vehicle_is_valid(n_rotors):
    state = RotorDamageState(n_rotors)
    np.testing.assert_array_equal(state.mu, np.ones(n_rotors))
    profile = DamageProfile([RotorLossEvent(0.5, n_rotors - 1)], n_rotors=n_rotors)
    assert profile.n_rotors == n_rotors
    manager = RotorDamageManager(profile, n_rotors=n_rotors)
    manager.update(1.0, 0.0, 1.0)
    assert manager.state.mu[n_rotors - 1] == 0.0
    for bad in (0, -1):
        with pytest.raises(ValueError, match="n_rotors"):
            RotorDamageState(bad)
        with pytest.raises(ValueError, match="n_rotors"):
            DamageProfile([], n_rotors=bad)
        with pytest.raises(ValueError, match="n_rotors"):
            RotorDamageManager(n_rotors=bad)


def test_state_repr_shows_mu_to_six_digits():
    state = RotorDamageState(4)
    state.set_effectiveness(1, 0.123456789)
    assert (
        repr(state)
        == "RotorDamageState(time=0.0, mu=[1.      , 0.123457, 1.      , 1.      ], live)"
    )
