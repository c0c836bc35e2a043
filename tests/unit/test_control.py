"""Unit tests of quadsim.control: geometry helpers, references, mixing, gains, bad input."""

import numpy as np
import pytest

from quadsim import default_allocator, default_parameters, euler_to_quaternion
from quadsim.control import (
    CascadeGains,
    GeometricGains,
    cascade_control,
    cascade_init,
    circle_reference,
    helix_reference,
    hover_point,
    hover_reference,
    kinematic_state,
    lemniscate_reference,
    linearize,
    torque_authority,
    virtual_to_rotor,
)
from quadsim.control.geometry import (
    hat,
    quat_from_rotation,
    quat_multiply,
    quat_rotation_between,
    vee,
)
from quadsim.dynamics.euler6dof import rotation_body_to_earth
from quadsim.dynamics.quaternion import rotation_from_quaternion

RNG = np.random.default_rng(20240609)


def test_hat_vee_cross_product():
    a, b = RNG.normal(size=(5, 3)), RNG.normal(size=(5, 3))
    np.testing.assert_allclose(np.einsum("nij,nj->ni", hat(a), b), np.cross(a, b), atol=1e-14)
    np.testing.assert_array_equal(vee(hat(a)), a)


def test_quat_from_rotation_round_trip_all_branches():
    # Angles that make each of the four Shepperd candidates the largest.
    angles = np.vstack([RNG.uniform(-3, 3, size=(50, 3)), [[np.pi, 0, 0], [0, 3.1, 0]]])
    angles[:, 1] = np.clip(angles[:, 1], -1.5, 1.5)
    rot = rotation_body_to_earth(angles[:, 0], angles[:, 1], angles[:, 2])
    q = quat_from_rotation(rot)
    np.testing.assert_allclose(rotation_from_quaternion(q), rot, atol=1e-13)
    reference = euler_to_quaternion(angles[:, 0], angles[:, 1], angles[:, 2])
    np.testing.assert_allclose(np.abs(np.sum(q * reference, axis=1)), 1.0, atol=1e-13)


def test_rotation_between_maps_a_onto_b_and_antiparallel():
    a = RNG.normal(size=(20, 3))
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b = RNG.normal(size=(20, 3))
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    b[0] = -a[0]
    rot = rotation_from_quaternion(quat_rotation_between(a, b))
    np.testing.assert_allclose(np.einsum("nij,nj->ni", rot, a), b, atol=1e-12)


def test_quat_multiply_composes_rotations():
    q1 = euler_to_quaternion(0.3, -0.2, 1.0)
    q2 = euler_to_quaternion(-0.5, 0.4, -2.0)
    expected = rotation_from_quaternion(q1) @ rotation_from_quaternion(q2)
    np.testing.assert_allclose(
        rotation_from_quaternion(quat_multiply(q1, q2)), expected, atol=1e-14
    )


def test_kinematic_state_euler_and_quaternion_agree():
    x = RNG.normal(size=(4, 12))
    xq = np.concatenate(
        [x[:, :6], euler_to_quaternion(x[:, 6], x[:, 7], x[:, 8]), x[:, 9:]], axis=1
    )
    a, b = kinematic_state(x), kinematic_state(xq)
    for left, right in zip(a, b, strict=True):
        np.testing.assert_allclose(left, right, atol=1e-13)
    with pytest.raises(ValueError, match=r"\(\.\.\., 12\) or \(\.\.\., 13\)"):
        kinematic_state(np.zeros(11))


@pytest.mark.parametrize(
    "trajectory",
    [helix_reference, circle_reference, lemniscate_reference],
    ids=lambda f: f.__name__,
)
def test_reference_derivatives_match_central_differences(trajectory):
    t = np.linspace(0.1, 5.0, 40)
    h = 1e-5
    ref, up, down = trajectory(t), trajectory(t + h), trajectory(t - h)
    for value, derivative in (("pos", "vel"), ("vel", "acc"), ("acc", "jerk")):
        numeric = (getattr(up, value) - getattr(down, value)) / (2 * h)
        np.testing.assert_allclose(getattr(ref, derivative), numeric, atol=1e-6)
    np.testing.assert_allclose(ref.yaw_rate, (up.yaw - down.yaw) / (2 * h), atol=1e-6)


def test_helix_is_lees():
    ref = helix_reference(np.array([0.0, 0.5]))
    np.testing.assert_allclose(ref.pos[0], [0.0, 0.0, 0.6])
    np.testing.assert_allclose(ref.pos[1], [0.2, 0.4, 0.0], atol=1e-15)
    np.testing.assert_allclose(ref.yaw, [0.0, np.pi / 2])


def test_virtual_to_rotor_inverts_the_allocator_inside_limits():
    alloc = default_allocator()
    command = np.array([14.0, 0.1, -0.05, 0.01])
    omega_sq = virtual_to_rotor(command, alloc, 1000.0)
    np.testing.assert_allclose(alloc.mix(omega_sq), command, rtol=1e-12)


def test_virtual_to_rotor_gives_up_yaw_first():
    alloc = default_allocator()
    command = np.array([14.7, 0.3, 0.0, 5.0])  # yaw far beyond authority
    omega_sq = virtual_to_rotor(command, alloc, 1000.0)
    assert omega_sq.max() <= 1000.0**2 and omega_sq.min() >= 0.0
    achieved = alloc.mix(omega_sq)
    np.testing.assert_allclose(achieved[:3], command[:3], rtol=1e-12, atol=1e-12)
    assert 0.0 < achieved[3] < command[3]


def test_torque_authority_closed_form():
    alloc = default_allocator()
    np.testing.assert_allclose(
        torque_authority(alloc, 1000.0),
        [2 * 7.5e-6 * 0.225 / np.sqrt(2) * 1e6] * 2 + [2 * 1.2e-7 * 1e6],
    )


def test_hover_point_is_an_equilibrium_and_linearize_checks_input():
    params = default_parameters()
    x, u = hover_point(params, (1.0, 2.0, -3.0), yaw=0.4)
    from quadsim import quadrotor_ode_6dof

    np.testing.assert_allclose(quadrotor_ode_6dof(x, u, 0.0, params), 0.0, atol=1e-15)
    with pytest.raises(ValueError, match="x"):
        linearize(np.zeros(11), u, params)
    with pytest.raises(ValueError, match="u"):
        linearize(x, np.array([np.nan, 0, 0, 0]), params)


def test_gains_are_frozen_and_validated():
    gains = CascadeGains.px4_defaults(0.002, default_allocator(), 1000.0)
    with pytest.raises(AttributeError):
        gains.dt = 0.01
    with pytest.raises(ValueError):
        gains.pos_p[0] = 2.0
    with pytest.raises(ValueError, match="dt must be > 0"):
        CascadeGains(dt=0.0, torque_max=(1, 1, 1))
    with pytest.raises(ValueError, match=r"vel_p must be >= 0 per axis"):
        CascadeGains(dt=0.01, torque_max=(1, 1, 1), vel_p=(1, -1, 1))
    with pytest.raises(ValueError, match="k_R must be > 0"):
        GeometricGains(dt=0.01, k_x=1, k_v=1, k_R=0, k_omega=1)


def test_cascade_is_batched_row_by_row():
    params = default_parameters()
    gains = CascadeGains.px4_defaults(0.002, default_allocator(), 1000.0)
    x = RNG.normal(scale=0.2, size=(3, 12))
    ref = hover_reference(np.zeros(3), (0.5, -0.2, -1.0))
    batch, _ = cascade_control(x, ref, cascade_init((3,)), gains, params)
    for i in range(3):
        one = hover_reference(0.0, (0.5, -0.2, -1.0))
        single, _ = cascade_control(x[i], one, cascade_init(), gains, params)
        np.testing.assert_allclose(batch[i], single, rtol=1e-13, atol=1e-13)


def test_cascade_level_hover_commands_weight_only():
    params = default_parameters()
    gains = CascadeGains.px4_defaults(0.002, default_allocator(), 1000.0)
    command, _ = cascade_control(np.zeros(12), hover_reference(0.0), cascade_init(), gains, params)
    np.testing.assert_allclose(command, [params.hover_thrust, 0, 0, 0], atol=1e-12)
