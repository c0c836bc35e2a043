"""Relaxed hover: closed forms, Mueller & D'Andrea's published figures, and open-loop flight."""

import math

import numpy as np
import pytest

from quadsim import (
    AeroOptions,
    ExtendedQuadrotor,
    RotationalDamping,
    XConfigAllocator,
    load_airframe,
)
from quadsim.allocation.frames import multirotor_frame
from quadsim.control.relaxed_hover import quad_relaxed_hover_ratios, solve_relaxed_hover
from quadsim.dynamics.rotors import MotorLag

GAMMA = 2.75e-3
KAPPA = 1.69e-2
J_ROTOR = 1.5e-5  # kg m^2, the paper's propeller inertia
K_T = 6.41e-6  # N/(rad/s)^2, the paper's thrust coefficient


@pytest.fixture(scope="module")
def vehicle():
    params = load_airframe("mueller_dandrea").params
    # Their vehicle is a '+' frame; only kappa = k_M / k_T enters the forces (k_T sets speeds).
    alloc = multirotor_frame("quad_plus", arm_length=0.17, k_T=1e-5, k_M=KAPPA * 1e-5)
    return params, alloc


def paper_frame():
    """Their '+' frame with their thrust coefficient (it sets the propeller speeds)."""
    return multirotor_frame("quad_plus", arm_length=0.17, k_T=K_T, k_M=KAPPA * K_T)


def closed_form(params, rho):
    """Axisymmetric '+' quad, rotor 4 lost, f1 = f3, f2 = rho f1, yaw drag only, no drag.

    r = kappa (2 - rho) f1 / gamma; the in-plane rate is P = l rho gamma / ((Jz - Jx) kappa
    (2 - rho)) whatever f1; (2 + rho) f1 n_z = m g with n_z = r / sqrt(P^2 + r^2) is a
    quadratic in f1^2.
    """
    a = KAPPA * (2 - rho) / GAMMA
    p = 0.17 * rho * GAMMA / ((params.Jz - params.Jx) * KAPPA * (2 - rho))
    b = 2 + rho
    mg = params.m * params.g
    f1_sq = (mg**2 * a**2 + math.sqrt(mg**4 * a**4 + 4 * b**2 * a**2 * mg**2 * p**2)) / (
        2 * b**2 * a**2
    )
    f1 = math.sqrt(f1_sq)
    return f1, a * f1, p


@pytest.mark.parametrize("rho", [0.3, 0.5, 0.8])
def test_single_loss_against_the_closed_form(vehicle, rho):
    params, alloc = vehicle
    damping = RotationalDamping(c_p=0.0, c_q=0.0, c_r=GAMMA)
    eq = solve_relaxed_hover(alloc, params, damping, quad_relaxed_hover_ratios(alloc, 3, rho))
    f1, r, p = closed_form(params, rho)
    # PX4 '+' order: M1 right, M2 left (the pair), M3 front (rho), M4 rear (lost).
    np.testing.assert_allclose(eq.rotor_thrusts, [f1, f1, rho * f1, 0.0], rtol=1e-10)
    assert eq.yaw_rate == pytest.approx(r, rel=1e-10)
    assert abs(eq.body_rates[0]) == pytest.approx(p, rel=1e-9)
    assert abs(eq.body_rates[1]) < 1e-9
    n_z = r / math.hypot(p, r)
    assert -eq.axis_up[2] == pytest.approx(n_z, rel=1e-10)
    assert eq.rotor_thrusts.sum() * n_z == pytest.approx(params.m * params.g, rel=1e-10)


def test_opposing_pair_lost_closed_form(vehicle):
    params, alloc = vehicle
    eq = solve_relaxed_hover(
        alloc, params, RotationalDamping(c_r=GAMMA), quad_relaxed_hover_ratios(alloc, [2, 3])
    )
    f = params.m * params.g / 2
    np.testing.assert_allclose(eq.rotor_thrusts, [f, f, 0.0, 0.0], rtol=1e-12)
    np.testing.assert_allclose(eq.body_rates, [0.0, 0.0, 2 * KAPPA * f / GAMMA], atol=1e-9)
    assert eq.thrust_tilt == pytest.approx(0.0, abs=1e-9)


def test_published_figures_of_mueller_dandrea(vehicle):
    """Their rho = 0.5 case: r ~ 18.8 rad/s, n ~ (0, 0.27, 0.96), f1 = f3 ~ 2.04 N (1.23 N nominal).

    With their propeller inertia (1.5e-5 kg m^2) and thrust coefficient (6.41e-6 N/(rad/s)^2,
    which sets the propeller speeds and so their angular momentum) every figure agrees within
    2 %; without the propellers' momentum the in-plane part of n is 0.21, 22 % short.
    """
    params, _ = vehicle
    alloc = paper_frame()
    damping = RotationalDamping(c_p=0.0, c_q=0.0, c_r=GAMMA)
    ratios = quad_relaxed_hover_ratios(alloc, 3, 0.5)
    eq = solve_relaxed_hover(alloc, params, damping, ratios, rotor_inertia=J_ROTOR)
    assert eq.yaw_rate == pytest.approx(18.8, rel=0.02)
    assert eq.rotor_thrusts[0] == pytest.approx(2.04, rel=0.02)
    assert eq.rotor_thrusts[1] == eq.rotor_thrusts[0]
    assert -eq.axis_up[2] == pytest.approx(0.96, rel=0.02)
    # PX4 '+': the axis leans toward M3 (front), the rotor opposite the lost one, as the
    # paper's n leans toward its rotor 2.
    assert eq.axis_up[0] == pytest.approx(0.27, rel=0.02)
    assert abs(eq.axis_up[1]) < 1e-9
    assert params.m * params.g / 4 == pytest.approx(1.23, rel=0.01)
    without = solve_relaxed_hover(alloc, params, damping, ratios)
    assert math.hypot(*without.axis_up[:2]) == pytest.approx(0.212, abs=0.005)


def test_propeller_momentum_against_a_one_dimensional_root(vehicle):
    """The '+' quad's balance with the propellers' momentum, solved as one equation in f1.

    Pitch balance (PX4 '+', rotor M4 lost): ``l rho f1 = P ((J_z - J_x) r - J_r W)`` with the
    net propeller speed ``W = (2 - sqrt(rho)) sqrt(f1 / k_T)`` (the pair spins against the
    yaw rate), ``r = kappa (2 - rho) f1 / gamma`` and ``(2 + rho) f1 r / |omega| = m g``:
    bisection on f1, independent of the solver's Newton iterations in seven unknowns.
    """
    params, _ = vehicle
    alloc = paper_frame()
    damping = RotationalDamping(c_r=GAMMA)
    for rho in (0.3, 0.5, 0.8):
        eq = solve_relaxed_hover(
            alloc, params, damping, quad_relaxed_hover_ratios(alloc, 3, rho),
            rotor_inertia=J_ROTOR,
        )  # fmt: skip

        def rates(f1, rho=rho):
            r = KAPPA * (2 - rho) * f1 / GAMMA
            w = (2 - math.sqrt(rho)) * math.sqrt(f1 / K_T)
            return r, 0.17 * rho * f1 / ((params.Jz - params.Jx) * r - J_ROTOR * w)

        def vertical(f1, rho=rho):
            r, p = rates(f1)
            return (2 + rho) * f1 * r / math.hypot(r, p) - params.m * params.g

        low, high = 1.0, 4.0
        for _ in range(200):
            mid = 0.5 * (low + high)
            low, high = (mid, high) if vertical(mid) < 0 else (low, mid)
        f1 = 0.5 * (low + high)
        r, p = rates(f1)
        assert eq.rotor_thrusts[0] == pytest.approx(f1, rel=1e-10)
        assert eq.yaw_rate == pytest.approx(r, rel=1e-10)
        assert abs(eq.body_rates[0]) == pytest.approx(p, rel=1e-9)


def test_rotor_inertia_is_validated(vehicle):
    params, alloc = vehicle
    ratios = quad_relaxed_hover_ratios(alloc, 3, 0.5)
    for bad in (-1e-5, math.nan, math.inf):
        with pytest.raises(ValueError, match="rotor_inertia"):
            solve_relaxed_hover(alloc, params, RotationalDamping(c_r=GAMMA), ratios,
                                rotor_inertia=bad)  # fmt: skip


def test_equilibrium_with_propeller_momentum_flies_open_loop_in_the_full_model(vehicle):
    """The paper's vehicle on an X frame, rotor M1 lost, in ExtendedQuadrotor with motor lag
    (15 ms), rotor inertia 1.5e-5 kg m^2 and yaw drag, commanded the solution's rotor speeds.

    Over 2 s the body rates, roll and pitch (the thrust axis) and the altitude stay at the
    solution to 1e-9. The equilibrium solved without the propellers' momentum is not one in
    this model: flown the same way its rates move by more than 1 rad/s within the 2 s.
    """
    params, _ = vehicle
    alloc = XConfigAllocator(k_T=K_T, k_M=KAPPA * K_T, arm_length=0.17)
    damping = RotationalDamping(c_r=GAMMA)
    ratios = quad_relaxed_hover_ratios(alloc, 0, 0.5)
    drift = []
    for inertia in (J_ROTOR, 0.0):
        eq = solve_relaxed_hover(alloc, params, damping, ratios, rotor_inertia=inertia)
        speeds = np.sqrt(eq.omega_squared)
        model = ExtendedQuadrotor(
            eq.initial_state(), dt=0.002, params=params,
            aero=AeroOptions(rotational_damping=damping),
            motor=MotorLag(tau=0.015, omega_max=770.0), command="omega", allocator=alloc,
            rotor_inertia=J_ROTOR, rotor_speed0=speeds,
        )  # fmt: skip
        states = np.array([model.run_step(speeds) for _ in range(1000)])
        drift.append(np.abs(states[:, 9:12] - eq.body_rates).max())
        if inertia:
            assert drift[0] < 1e-9
            np.testing.assert_allclose(states[:, 6:8], np.broadcast_to(eq.roll_pitch, (1000, 2)),
                                       atol=1e-9)  # fmt: skip
            assert np.abs(states[:, 2]).max() < 1e-9
    assert drift[1] > 1.0


def fly(params, alloc, damping, x0, command, dt, steps):
    model = ExtendedQuadrotor(
        x0, dt=dt, params=params, aero=AeroOptions(rotational_damping=damping)
    )
    states = np.empty((steps, 12))
    for k in range(steps):
        states[k] = model.run_step(command)
    return states


def test_open_loop_flight_from_the_equilibrium_stays_there(vehicle):
    params, alloc = vehicle
    damping = RotationalDamping(c_p=0.0, c_q=0.0, c_r=GAMMA)
    eq = solve_relaxed_hover(alloc, params, damping, quad_relaxed_hover_ratios(alloc, 3, 0.5))
    states = fly(params, alloc, damping, eq.initial_state(), alloc.mix(eq.omega_squared),
                 0.002, 2500)  # fmt: skip
    rates = states[:, 9:12]
    np.testing.assert_allclose(rates, np.broadcast_to(eq.body_rates, rates.shape), atol=1e-9)
    # Hover on average: no climb, the centre of mass on a circle of radius |v| / |omega|.
    assert np.abs(states[:, 2]).max() < 1e-9
    radius = np.linalg.norm(eq.vel_body) / eq.spin_rate
    assert np.hypot(states[:, 0], states[:, 1]).max() < 2.01 * radius
    np.testing.assert_allclose(states[:, 6:8], np.broadcast_to(eq.roll_pitch, (2500, 2)),
                               atol=1e-9)  # fmt: skip


def test_open_loop_flight_settles_to_the_computed_spin(vehicle):
    """From 70 % of the equilibrium body rates, with roll/pitch damping so nutation decays."""
    params, alloc = vehicle
    damping = RotationalDamping(c_p=2e-3, c_q=2e-3, c_r=GAMMA)
    eq = solve_relaxed_hover(alloc, params, damping, quad_relaxed_hover_ratios(alloc, 3, 0.5))
    x0 = eq.initial_state()
    x0[3:6] = 0.0
    x0[9:12] *= 0.7
    states = fly(params, alloc, damping, x0, alloc.mix(eq.omega_squared), 0.004, 3000)
    rates = states[-1, 9:12]
    assert rates[2] == pytest.approx(eq.yaw_rate, rel=0.05)
    axis = -rates / np.linalg.norm(rates)
    assert np.linalg.norm(axis - eq.axis_up) < 0.05
    tilt = math.acos(-axis[2])
    assert tilt == pytest.approx(eq.thrust_tilt, rel=0.05)
    # The start was 30 % off; the settled error is well inside the 5 % band.
    assert abs(rates[2] / eq.yaw_rate - 1.0) < 0.01


def test_solver_validation(vehicle):
    params, alloc = vehicle
    ratios = quad_relaxed_hover_ratios(alloc, 3, 0.5)
    with pytest.raises(ValueError, match="c_r must be > 0"):
        solve_relaxed_hover(alloc, params, RotationalDamping(c_r=0.0), ratios)
    with pytest.raises(ValueError, match="no yaw torque"):
        solve_relaxed_hover(alloc, params, RotationalDamping(), np.ones(4))
    with pytest.raises(ValueError, match="thrust_ratios must be >= 0"):
        solve_relaxed_hover(alloc, params, RotationalDamping(), [-1.0, 1.0, 1.0, 0.0])
    with pytest.raises(ValueError, match="opposite"):
        quad_relaxed_hover_ratios(alloc, [0, 2])
    with pytest.raises(ValueError, match="4 rotors"):
        quad_relaxed_hover_ratios(multirotor_frame("hexa_x"), 0)
    with pytest.raises(TypeError, match="damping must be"):
        solve_relaxed_hover(alloc, params, 2.75e-3, ratios)


def test_hexacopter_with_two_rotors_lost_has_a_relaxed_hover():
    """Any frame: a hexa X without M1 and M5 (its two front-right rotors) and ratios chosen."""
    params = load_airframe("spec_default").params
    hexa = multirotor_frame("hexa_x")
    ratios = np.array([0.0, 1.0, 1.0, 0.6, 0.0, 1.0])
    eq = solve_relaxed_hover(hexa, params, RotationalDamping(c_r=5e-3), ratios)
    torque = hexa.mix(eq.omega_squared)[1:]
    omega = eq.body_rates
    balance = torque - np.cross(omega, params.inertia * omega) - np.array([0, 0, 5e-3]) * omega
    np.testing.assert_allclose(balance, 0.0, atol=1e-12)
