"""The rotor-loss controller flown in a plant written here, independent of quadsim's physics.

The plant integrates a rotation matrix, the earth-frame velocity, the body rates and the four
rotor speeds (RK4 at a quarter of the control step), from Newton-Euler with the propellers'
angular momentum ``h = -J_r sum(s_i Omega_i) e_z`` (body FRD, ``s_i = +1`` counter-clockwise
seen from above): ``J w' = tau - w x (J w + h) - h'``. Only the controller and the reference
come from quadsim; the vehicle is Mueller & D'Andrea's, typed in from docs/airframes.md.
"""

import math

import numpy as np
import pytest

from quadsim import DamageProfile, RotorLossEvent
from quadsim.control.reference import hover_reference
from quadsim.scenarios import make_controller
from quadsim.scenarios.runner import simulate
from quadsim.scenarios.vehicles import mueller_vehicle

MASS, G = 0.5, 9.81
INERTIA = np.diag([3.2e-3, 3.2e-3, 5.5e-3])
INERTIA_INV = np.linalg.inv(INERTIA)
K_T, KAPPA = 6.41e-6, 1.69e-2
J_R, GAMMA, TAU, OMEGA_MAX = 1.5e-5, 2.75e-3, 0.015, 770.0
_LEVER = 0.17 / math.sqrt(2)
# PX4 Quad-X: M1 front right and M2 rear left counter-clockwise, M3 front left and M4 rear right.
ROTOR_XY = np.array([[_LEVER, _LEVER], [-_LEVER, -_LEVER], [_LEVER, -_LEVER], [-_LEVER, _LEVER]])
SPIN = np.array([1.0, 1.0, -1.0, -1.0])
DT, SUBSTEPS, LOSS_AT, DURATION, ALTITUDE = 0.002, 4, 0.5, 4.0, 10.0


def _derivative(s, omega_cmd, mu, momentum):
    """``s``: position, earth velocity, R (row-major), body rates, rotor speeds (22)."""
    rot, rates, speeds = s[6:15].reshape(3, 3), s[15:18], s[18:22]
    speeds_dot = (omega_cmd - speeds) / TAU
    thrusts = mu * K_T * speeds**2
    torque = np.array(
        [
            -(ROTOR_XY[:, 1] * thrusts).sum(),
            (ROTOR_XY[:, 0] * thrusts).sum(),
            (SPIN * KAPPA * thrusts).sum() - GAMMA * rates[2],
        ]
    )
    h = np.array([0.0, 0.0, -(momentum * SPIN * speeds).sum()])
    h_dot = np.array([0.0, 0.0, -(momentum * SPIN * speeds_dot).sum()])
    rates_dot = INERTIA_INV @ (torque - np.cross(rates, INERTIA @ rates + h) - h_dot)
    accel = np.array([0.0, 0.0, G]) + rot @ np.array([0.0, 0.0, -thrusts.sum()]) / MASS
    skew = np.array([[0, -rates[2], rates[1]], [rates[2], 0, -rates[0]], [-rates[1], rates[0], 0]])
    return np.concatenate([s[3:6], accel, (rot @ skew).ravel(), rates_dot, speeds_dot])


def _rk4(s, h, *args):
    k1 = _derivative(s, *args)
    k2 = _derivative(s + h / 2 * k1, *args)
    k3 = _derivative(s + h / 2 * k2, *args)
    k4 = _derivative(s + h * k3, *args)
    out = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    u, _, vt = np.linalg.svd(out[6:15].reshape(3, 3))
    out[6:15] = (u @ vt).ravel()
    return out


def _library_state(s):
    """The controller's 12-state: NED position, body velocity, ZYX Euler angles, body rates."""
    rot = s[6:15].reshape(3, 3)
    phi = math.atan2(rot[2, 1], rot[2, 2])
    theta = -math.asin(min(1.0, max(-1.0, rot[2, 0])))
    psi = math.atan2(rot[1, 0], rot[0, 0])
    return np.concatenate([s[0:3], rot.T @ s[3:6], [phi, theta, psi], s[15:18]])


def _fly(rotor, delay, propeller_gone):
    """States (steps + 1, 12) of the ftc controller flying the plant; ``propeller_gone``: the
    lost rotor's momentum vanishes at the loss (else it spins on as commanded, as in quadsim)."""
    vehicle = mueller_vehicle()
    spec = make_controller("ftc", vehicle)
    ctrl = spec.init((1,))
    hover = math.sqrt(MASS * G / (4 * K_T))
    s = np.concatenate([[0, 0, -ALTITUDE], np.zeros(3), np.eye(3).ravel(), np.zeros(3)])
    s = np.concatenate([s, np.full(4, hover)])
    steps = round(DURATION / DT)
    states = [_library_state(s)]
    declared = False
    for k in range(steps):
        t = k * DT
        if not declared and t >= LOSS_AT + delay - 1e-12:
            ctrl = spec.on_rotor_loss(ctrl, np.array([True]), np.array([rotor]))
            declared = True
        ref = hover_reference(np.array([t]), (0.0, 0.0, -ALTITUDE))
        command, ctrl = spec.control(states[-1][None], ref, ctrl, spec.gains, vehicle.params)
        omega_cmd = np.sqrt(np.clip(command[0], 0.0, OMEGA_MAX**2))
        h = DT / SUBSTEPS
        for j in range(SUBSTEPS):
            lost = t + j * h >= LOSS_AT - 1e-12
            mu = np.ones(4)
            momentum = np.full(4, J_R)
            if lost:
                mu[rotor] = 0.0
                momentum[rotor] = 0.0 if propeller_gone else J_R
            s = _rk4(s, h, omega_cmd, mu, momentum)
        states.append(_library_state(s))
    return np.array(states)


@pytest.mark.slow
def test_the_runner_and_an_independent_plant_agree_after_a_rotor_loss():
    """Rotor M1 lost, declared 50 ms later: the benchmark's runner and this plant fly the same
    flight (altitude to 1 mm, rates to 0.02 rad/s), within the 3 m of the benchmark."""
    rotor, delay = 0, 0.05
    x0 = np.zeros((1, 12))
    x0[0, 2] = -ALTITUDE
    vehicle = mueller_vehicle()
    runner = simulate(
        vehicle, make_controller("ftc", vehicle), lambda t: hover_reference(t, (0, 0, -ALTITUDE)),
        x0, DURATION, DT, profiles=[DamageProfile([RotorLossEvent(LOSS_AT, rotor)])],
        detection_delay=delay,
    ).states[:, 0]  # fmt: skip
    plant = _fly(rotor, delay, propeller_gone=False)
    np.testing.assert_allclose(plant[:, 0:3], runner[:, 0:3], atol=1e-3)
    np.testing.assert_allclose(plant[:, 9:12], runner[:, 9:12], atol=0.02)
    altitude_error = np.abs(plant[:, 2] + ALTITUDE).max()
    assert altitude_error < 3.0
    # The relaxed hover's spin (18.8 rad/s) is reached.
    assert abs(plant[-1, 11]) == pytest.approx(18.8, rel=0.05)


@pytest.mark.slow
@pytest.mark.parametrize(("delay", "expected"), [(0.0, 0.601), (0.05, 0.410), (0.13, 0.942)])
def test_ftc_recovers_when_the_lost_propeller_takes_its_momentum_with_it(delay, expected):
    """A propeller that comes off takes its angular momentum at once; quadsim keeps a lost
    rotor's until the controller stops it. The controller still holds 3 m: 0.60, 0.41 and 0.94 m
    declared after 0, 50 and 130 ms (docs/ftc-benchmark.md), against quadsim's 0.28, 0.17 and
    0.15 m."""
    plant = _fly(2, delay, propeller_gone=True)
    altitude_error = np.abs(plant[:, 2] + ALTITUDE).max()
    assert altitude_error == pytest.approx(expected, abs=5e-3)
    assert abs(plant[-1, 11]) == pytest.approx(18.8, rel=0.05)
