import dataclasses

import numpy as np
import pytest

from quadsim import QuadrotorParameters, default_parameters


def test_defaults_are_the_specs():
    p = QuadrotorParameters.default_parameters()
    assert p == default_parameters() == QuadrotorParameters()
    assert (p.m, p.g, p.Jx, p.Jy, p.Jz, p.arm_length) == (1.5, 9.81, 0.0211, 0.0211, 0.0366, 0.225)
    assert (p.kdx, p.kdy, p.kdz) == (0.1, 0.1, 0.2)
    assert (p.thrust_max, p.thrust_min, p.torque_max) == (30.0, 0.0, 1.5)
    assert p.hover_thrust == 1.5 * 9.81
    np.testing.assert_array_equal(p.inertia, [0.0211, 0.0211, 0.0366])
    np.testing.assert_array_equal(p.as_array(), [1.5, 9.81, 0.0211, 0.0211, 0.0366, 0.1, 0.1, 0.2])


def test_frozen():
    p = QuadrotorParameters()
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.m = 2.0  # type: ignore[misc]


@pytest.mark.parametrize(
    ("kwargs", "exc", "name"),
    [
        ({"m": 0.0}, ValueError, "m"),
        ({"m": -1.0}, ValueError, "m"),
        ({"m": float("nan")}, ValueError, "m"),
        ({"Jx": 0.0}, ValueError, "Jx"),
        ({"Jz": float("inf")}, ValueError, "Jz"),
        ({"kdx": -0.1}, ValueError, "kdx"),
        ({"g": -9.81}, ValueError, "g"),
        ({"arm_length": 0.0}, ValueError, "arm_length"),
        ({"torque_max": 0.0}, ValueError, "torque_max"),
        ({"thrust_min": 30.0}, ValueError, "thrust_min"),
        ({"m": "1.5"}, TypeError, "m"),
        ({"m": True}, TypeError, "m"),
    ],
)
def test_invalid_parameters_are_refused_with_the_field_named(kwargs, exc, name):
    with pytest.raises(exc, match=name):
        QuadrotorParameters(**kwargs)
