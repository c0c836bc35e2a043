import dataclasses
import math

import numpy as np
import pytest

from quadsim import BatchQuadrotor, NonlinearQuadrotor, NonlinearQuadrotorEnv, QuadrotorParameters
from quadsim.airframes import (
    DEFAULT_OMEGA_MAX,
    Airframe,
    available_airframes,
    load_airframe,
    rotor_defaults,
)
from quadsim.allocation.frames import MultirotorAllocator
from quadsim.allocation.xconfig import XConfigAllocator

PARAM_FIELDS = {f.name for f in dataclasses.fields(QuadrotorParameters)}
ROTOR_FIELDS = {"k_T", "k_M", "torque_to_thrust", "omega_max", "motor_tau", "rotor_inertia"}


def test_the_issue_presets_are_all_there():
    assert available_airframes() == (
        "spec_default",
        "crazyflie2",
        "bebop2",
        "f450",
        "mueller_dandrea",
    )


def test_spec_default_is_the_library_default():
    frame = load_airframe("spec_default")
    assert frame.params == QuadrotorParameters()
    assert (frame.k_T, frame.k_M, frame.omega_max) == (7.5e-6, 1.2e-7, 1000.0)
    alloc = frame.allocator()
    np.testing.assert_array_equal(alloc.mix(np.full(4, 1000.0**2)), [30.0, 0.0, 0.0, 0.0])


def test_bebop2_and_mueller_dandrea_figures_are_the_literatures():
    bebop = load_airframe("bebop2")
    # Silano, Oppido and Iannelli (IEEE SMC 2019), as LADAC's Bebop 2 file gives them.
    assert (bebop.params.m, bebop.params.Jx, bebop.params.Jy, bebop.params.Jz) == (
        0.5,
        1.92e-3,
        1.85e-3,
        3.34e-3,
    )
    assert bebop.rotor_inertia == 1.1e-5
    # TU Delft's rotor constants (Sun et al.).
    assert (bebop.k_T, bebop.k_M, bebop.omega_max) == (1.9e-6, 1.9e-8, 1200.0)
    assert bebop.motor_tau == pytest.approx(1.0 / 30.0, rel=1e-15)
    md = load_airframe("mueller_dandrea")
    assert (md.params.m, md.params.arm_length, md.params.Jx, md.params.Jz) == (
        0.5,
        0.17,
        3.2e-3,
        5.5e-3,
    )
    assert (md.torque_to_thrust, md.motor_tau, md.rotor_inertia, md.yaw_damping) == (
        1.69e-2,
        0.015,
        1.5e-5,
        2.75e-3,
    )
    # The thrust coefficient and the 3.8 N running-thrust limit of the ICRA 2014 paper.
    assert (md.k_T, md.k_M, md.omega_max) == (6.41e-6, 1.08329e-7, 770.0)
    assert md.k_T * md.omega_max**2 == pytest.approx(3.8, rel=1e-3)
    assert md.allocator() == XConfigAllocator(k_T=6.41e-6, k_M=1.08329e-7, arm_length=0.17)
    ratio_only = dataclasses.replace(md, k_T=None, k_M=None)
    with pytest.raises(ValueError, match="no k_T"):
        ratio_only.allocator()


def test_crazyflie_coefficients_are_the_rpm_figures_converted():
    frame = load_airframe("crazyflie2")
    rpm_per_rad_s = 60.0 / (2.0 * math.pi)
    assert frame.k_T == pytest.approx(3.16e-10 * rpm_per_rad_s**2, rel=2e-3)
    assert frame.k_M == pytest.approx(7.94e-12 * rpm_per_rad_s**2, rel=2e-3)
    # gym-pybullet-drones's bound: sqrt(thrust2weight m g / (4 k_T)) with its 2.25, m 27 g,
    # g 9.8 and 3.16e-10 N/rpm^2.
    max_rpm = math.sqrt(2.25 * 0.027 * 9.8 / (4 * 3.16e-10))
    assert frame.omega_max == pytest.approx(max_rpm / rpm_per_rad_s, rel=1e-4)
    ratio = 4 * frame.k_T * frame.omega_max**2 / frame.params.hover_thrust
    assert ratio == pytest.approx(2.25, rel=3e-3)


def test_bebop2_rotors_sit_where_they_are_not_on_a_symmetric_x():
    """+-0.088 m along x, +-0.115 m along y: the roll lever is 0.115 m, the pitch 0.088 m."""
    frame = load_airframe("bebop2")
    alloc = frame.allocator()
    assert isinstance(alloc, MultirotorAllocator)
    np.testing.assert_array_equal(
        alloc.rotor_positions[:, :2], [[0.088, 0.115], [-0.088, -0.115], [0.088, -0.115],
                                       [-0.088, 0.115]]
    )  # fmt: skip
    np.testing.assert_array_equal(alloc.rotor_spin, [1, 1, -1, -1])
    w2 = np.zeros(4)
    w2[0] = 1.0
    thrust, roll, pitch, yaw = alloc.mix(w2)
    assert (thrust, roll, pitch, yaw) == pytest.approx(
        (1.9e-6, -0.115 * 1.9e-6, 0.088 * 1.9e-6, 1.9e-8), rel=1e-12
    )
    # A symmetric X of the same hub distance would give both levers 0.1024 m: roll 11 % short.
    assert frame.params.arm_length / math.sqrt(2) == pytest.approx(0.1024, abs=1e-4)
    # torque_max is the pitch authority: front pair full, rear pair stopped.
    full = frame.omega_max**2
    assert frame.params.torque_max == pytest.approx(
        alloc.mix(np.array([full, 0.0, full, 0.0]))[2], rel=1e-12
    )
    # The env takes it as the preset's default mixer.
    env = NonlinearQuadrotorEnv(np.zeros(12), 5, action_space="rotor", airframe="bebop2")
    np.testing.assert_array_equal(env.allocator.matrix, alloc.matrix)


def test_geometry_is_validated():
    with pytest.raises(ValueError, match="go together"):
        Airframe(name="t", params=QuadrotorParameters(), rotor_positions=((0.1, 0.1),) * 4)
    with pytest.raises(ValueError, match="4 rows"):
        Airframe(name="t", params=QuadrotorParameters(), rotor_positions=((0.1, 0.1),) * 3,
                 rotor_spin=(1.0, 1.0, -1.0))  # fmt: skip
    with pytest.raises(ValueError, match="entries of \\+1 or -1"):
        Airframe(name="t", params=QuadrotorParameters(), rotor_positions=((0.1, 0.1),) * 4,
                 rotor_spin=(1.0, 1.0, -1.0, 0.5))  # fmt: skip


def test_f450_figures_are_the_courses_and_agree_with_its_hover():
    """Quan, Dai and Wang's course model (docs/airframes.md): its slides' hover, 557.14 rad/s at
    throttle 0.6085 with g = 9.8, follows from the mass, c_T and the line 1148 sigma - 141.4."""
    frame = load_airframe("f450")
    p = frame.params
    assert (p.m, p.Jx, p.Jy, p.Jz, p.arm_length) == (1.4, 0.0211, 0.0219, 0.0366, 0.225)
    assert (frame.k_T, frame.k_M, frame.motor_tau, frame.rotor_inertia) == (
        1.105e-5,
        1.779e-7,
        0.02,
        1.287e-4,
    )
    slope, offset = 1148.0, -141.4
    assert frame.omega_max == pytest.approx(slope + offset, rel=1e-15)
    hover_speed = math.sqrt(p.m * 9.8 / (4 * frame.k_T))
    assert hover_speed == pytest.approx(557.14, abs=0.005)
    assert (hover_speed - offset) / slope == pytest.approx(0.6085, abs=5e-5)


def test_f450_inertia_against_the_component_estimate():
    """68 g motor+prop at 0.225 m, 25 g ESC at 0.12 m, 45 g arm from 0.05 m, the rest of 1.4 kg
    a 140 x 140 x 60 mm box: the course's inertia is 1.89x, 1.96x and 1.68x it (the docs)."""
    frame = load_airframe("f450")
    hub = frame.params.m - 4 * (0.068 + 0.025 + 0.045)
    arm = 0.045 * (0.225**3 - 0.05**3) / (3 * (0.225 - 0.05))
    ixx = 2 * 0.068 * 0.225**2 + 2 * 0.025 * 0.12**2 + 2 * arm + hub * (0.14**2 + 0.06**2) / 12
    izz = 4 * 0.068 * 0.225**2 + 4 * 0.025 * 0.12**2 + 4 * arm + hub * 2 * 0.14**2 / 12
    assert (ixx, izz) == pytest.approx((0.01118, 0.02184), abs=5e-6)
    ratios = (frame.params.Jx / ixx, frame.params.Jy / ixx, frame.params.Jz / izz)
    assert ratios == pytest.approx((1.89, 1.96, 1.68), abs=5e-3)
    propeller = 0.013 * 0.254**2 / 12
    assert propeller == pytest.approx(7.0e-5, rel=5e-3)
    assert frame.rotor_inertia / propeller == pytest.approx(1.84, abs=5e-3)


@pytest.mark.parametrize("name", available_airframes())
def test_every_preset_is_sourced_flyable_and_consistent(name):
    frame = load_airframe(name)
    assert isinstance(frame, Airframe)
    assert frame.name == name
    assert frame.description and frame.source
    assert set(frame.check) <= PARAM_FIELDS | ROTOR_FIELDS
    # Enough thrust to hover, with margin for control.
    assert frame.params.thrust_max > 1.5 * frame.params.hover_thrust
    if frame.k_T is not None and frame.omega_max is not None:
        full = frame.k_T * frame.omega_max**2
        assert frame.params.thrust_max == pytest.approx(4 * full, rel=1e-12)
        hover_speed = math.sqrt(frame.params.hover_thrust / (4 * frame.k_T))
        assert hover_speed < frame.omega_max
    if frame.k_T is not None and frame.k_M is not None:
        assert frame.torque_to_thrust == pytest.approx(frame.k_M / frame.k_T, rel=1e-12)
    # The model flies it: hover is an equilibrium.
    model = NonlinearQuadrotor(np.zeros(12), params=frame.params)
    for _ in range(50):
        model.run_step([model.hover_thrust, 0.0, 0.0, 0.0])
    assert np.max(np.abs(model.current_state)) < 1e-12


def test_derived_torque_bound_is_the_x_frame_roll_authority():
    frame = load_airframe("f450")
    alloc = frame.allocator()
    w2 = frame.omega_max**2
    roll = alloc.mix(np.array([0.0, w2, w2, 0.0]))[1]
    assert frame.params.torque_max == pytest.approx(roll, rel=1e-12)


def test_presets_are_frozen_and_fresh():
    frame = load_airframe("bebop2")
    with pytest.raises(dataclasses.FrozenInstanceError):
        frame.k_T = 1.0  # type: ignore[misc]
    assert load_airframe("bebop2") == frame


@pytest.mark.parametrize("bad", ["Crazyflie", "", "hummingbird", 3, None])
def test_unknown_name_lists_the_presets(bad):
    with pytest.raises(ValueError, match=r"spec_default.*crazyflie2.*mueller_dandrea"):
        load_airframe(bad)


@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        ({"k_T": 0.0}, ValueError, "k_T must be > 0"),
        ({"k_M": -1e-8}, ValueError, "k_M must be > 0"),
        ({"omega_max": float("inf")}, ValueError, "omega_max must be finite"),
        ({"motor_tau": float("nan")}, ValueError, "motor_tau must be finite"),
        ({"rotor_inertia": "1e-5"}, TypeError, "rotor_inertia must be a real number"),
        ({"yaw_damping": 0.0}, ValueError, "yaw_damping must be > 0"),
        ({"k_T": 1e-5, "k_M": 1e-7, "torque_to_thrust": 0.02}, ValueError, "disagrees"),
        ({"params": {"m": 1.0}}, TypeError, "params must be a QuadrotorParameters"),
    ],
)
def test_bad_rotor_constants_are_refused(kwargs, exc, match):
    kwargs = {"params": QuadrotorParameters(), **kwargs}
    with pytest.raises(exc, match=match):
        Airframe(name="test", **kwargs)


@pytest.mark.parametrize("name", available_airframes())
def test_models_envs_and_batch_take_an_airframe_by_name(name):
    frame = load_airframe(name)
    x0 = np.zeros(12)
    u = [frame.params.hover_thrust, 0.0, 0.0, 0.0]
    by_name = NonlinearQuadrotor(x0, airframe=name)
    by_params = NonlinearQuadrotor(x0, params=frame.params)
    assert by_name.params == frame.params
    np.testing.assert_array_equal(by_name.run_step(u), by_params.run_step(u))
    env = NonlinearQuadrotorEnv(x0, 5, airframe=name)
    batch = BatchQuadrotor(3, x0, airframe=name)
    assert env.params == frame.params and batch.params == frame.params
    np.testing.assert_array_equal(env.step(u)[0], by_params.current_state)
    np.testing.assert_array_equal(batch.step(u)[1], by_params.current_state)


def test_rotor_path_defaults_come_from_the_airframe():
    frame = load_airframe("crazyflie2")
    env = NonlinearQuadrotorEnv(np.zeros(12), 5, action_space="rotor", airframe="crazyflie2")
    assert env.allocator == frame.allocator()
    assert env.omega_bounds == (0.0, frame.omega_max)
    hover_w2 = np.full(4, frame.params.hover_thrust / (4 * frame.k_T))
    np.testing.assert_allclose(env.step(hover_w2)[0], np.zeros(12), atol=1e-12)
    batch = BatchQuadrotor(2, np.zeros(12), command="rotor", airframe="crazyflie2")
    np.testing.assert_allclose(batch.step(hover_w2), np.zeros((2, 12)), atol=1e-12)
    # Without a k_T the spec's coefficients are used with the preset's arm length.
    md = load_airframe("mueller_dandrea")
    ratio_only = dataclasses.replace(md, k_T=None, k_M=None, omega_max=None)
    assert rotor_defaults(md.params, ratio_only) == (
        XConfigAllocator(arm_length=0.17),
        DEFAULT_OMEGA_MAX,
    )
    mueller = NonlinearQuadrotorEnv(
        np.zeros(12), 5, action_space="rotor", airframe="mueller_dandrea"
    )
    assert mueller.allocator == md.allocator()
    assert mueller.omega_bounds == (0.0, 770.0)
    # Without an airframe nothing changes.
    assert NonlinearQuadrotorEnv(np.zeros(12), 5).omega_bounds == (0.0, 1000.0)


@pytest.mark.parametrize(
    "make",
    [
        lambda p: NonlinearQuadrotor(np.zeros(12), params=p, airframe="bebop2"),
        lambda p: NonlinearQuadrotorEnv(np.zeros(12), 5, params=p, airframe="bebop2"),
        lambda p: BatchQuadrotor(2, np.zeros(12), params=p, airframe="bebop2"),
    ],
    ids=["model", "env", "batch"],
)
def test_params_and_airframe_together_are_refused(make):
    with pytest.raises(TypeError, match="params and airframe are mutually exclusive"):
        make(QuadrotorParameters())


def test_unknown_airframe_is_refused_everywhere():
    for make in (
        lambda: NonlinearQuadrotor(np.zeros(12), airframe="nope"),
        lambda: NonlinearQuadrotorEnv(np.zeros(12), 5, airframe="nope"),
        lambda: BatchQuadrotor(2, np.zeros(12), airframe="nope"),
    ):
        with pytest.raises(ValueError, match="airframe must be one of"):
            make()


def _thrust_coefficient_from_relaxed_hover(f_pair, f_single, yaw_rate, n_inplane, n_vertical):
    """k_T that a published relaxed hover (rotor 4 lost) implies, Mueller & D'Andrea's vehicle.

    The in-plane rate ``q = r n_inplane / n_vertical`` balances ``l f2 = ((J_z - J_x) r - J_r
    |Omega_sum|) q`` (the propellers' momentum, ``|Omega_sum| = (2 sqrt f1 - sqrt f2) /
    sqrt k_T``), solved for ``k_T`` (docs/airframes.md)."""
    frame = load_airframe("mueller_dandrea")
    p = frame.params
    q = yaw_rate * n_inplane / n_vertical
    momentum = (p.Jz - p.Jx) * yaw_rate - p.arm_length * f_single / q  # J_r |Omega_sum|
    return ((2 * math.sqrt(f_pair) - math.sqrt(f_single)) * frame.rotor_inertia / momentum) ** 2


def test_mueller_thrust_coefficient_and_the_papers_relaxed_hover():
    """The inversion returns the preset's k_T from the library's own relaxed hover; the paper's
    hover as summarised (r about 18.8 rad/s, axis about (0.27, 0.96), 2.04 N; the last digit
    rounded) brackets k_T from 5.8e-6 to 8.8e-6, which holds 6.41e-6 but does not pin it."""
    from quadsim import (
        RotationalDamping,
        multirotor_frame,
        quad_relaxed_hover_ratios,
        solve_relaxed_hover,
    )

    frame = load_airframe("mueller_dandrea")
    plus = multirotor_frame("quad_plus", arm_length=0.17, k_T=frame.k_T, k_M=frame.k_M)
    damping = RotationalDamping(c_p=0.0, c_q=0.0, c_r=frame.yaw_damping)
    ratios = quad_relaxed_hover_ratios(plus, 3, rho=0.5)
    eq = solve_relaxed_hover(plus, frame.params, damping, ratios, rotor_inertia=frame.rotor_inertia)
    f = eq.rotor_thrusts
    inplane, vertical = math.hypot(eq.axis_up[0], eq.axis_up[1]), abs(eq.axis_up[2])
    k_t = _thrust_coefficient_from_relaxed_hover(f[0], f[2], eq.yaw_rate, inplane, vertical)
    assert k_t == pytest.approx(6.41e-6, rel=1e-9)
    bracket = [
        _thrust_coefficient_from_relaxed_hover(f1, f1 / 2, r, ny, nz)
        for f1 in (2.035, 2.045)
        for r in (18.75, 18.85)
        for ny in (0.265, 0.275)
        for nz in (0.955, 0.965)
    ]
    assert min(bracket) == pytest.approx(5.80e-6, rel=5e-3)
    assert max(bracket) == pytest.approx(8.77e-6, rel=5e-3)


@pytest.mark.parametrize(
    ("thrust", "thrust_halfwidth", "speed"),
    # Mueller & D'Andrea's published equilibria with a thrust (N) and a rotor speed (rad/s), as
    # quoted in docs/airframes.md: ICRA 2014 two and three rotors lost (thrust rounded to 0.01
    # N); IJRR 2016 hover (m g / 4) and two rotors lost (m g / 2 at the air-relative speed
    # 643 - 24.5 rad/s), whose thrust is as uncertain as the mass's 0.50 kg (+- 0.005 kg).
    [
        (2.45, 0.005, 619.0),
        (5.37, 0.005, 915.0),
        (0.5 * 9.81 / 4, 0.005 * 9.81 / 4, 438.0),
        (0.5 * 9.81 / 2, 0.005 * 9.81 / 2, 643.0 - 24.5),
    ],
)
def test_mueller_thrust_coefficient_is_what_the_papers_operating_points_imply(
    thrust, thrust_halfwidth, speed
):
    """T / Omega^2 of each published point is the preset's k_T to 0.35 %, and the interval its
    rounding allows (last digits +- half) holds it."""
    k_t = load_airframe("mueller_dandrea").k_T
    assert thrust / speed**2 == pytest.approx(k_t, rel=3.5e-3)
    low = (thrust - thrust_halfwidth) / (speed + 0.5) ** 2
    high = (thrust + thrust_halfwidth) / (speed - 0.5) ** 2
    assert low <= k_t <= high


@pytest.mark.parametrize(
    ("name", "thrust_to_weight", "hover_speed", "hover_fraction"),
    # docs/airframes.md, "Plausibility": 4 k_T omega_max^2 / (m g), sqrt(m g / (4 k_T)) and the
    # hover speed over omega_max.
    [("f450", 3.261, 557.4, 0.554), ("mueller_dandrea", 3.099, 437.4, 0.568)],
)
def test_plausibility_figures_of_the_docs(name, thrust_to_weight, hover_speed, hover_fraction):
    frame = load_airframe(name)
    weight = frame.params.m * frame.params.g
    assert 4 * frame.k_T * frame.omega_max**2 / weight == pytest.approx(thrust_to_weight, abs=1e-3)
    speed = math.sqrt(weight / (4 * frame.k_T))
    assert speed == pytest.approx(hover_speed, abs=0.1)
    assert speed / frame.omega_max == pytest.approx(hover_fraction, abs=1e-3)
