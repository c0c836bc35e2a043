"""Physical invariants: energy and angular momentum without torque, speed decay with drag."""

import numpy as np

from quadsim import (
    NonlinearQuadrotor,
    QuadrotorParameters,
    rotation_body_to_earth,
    set_initial_state,
)


def test_torque_free_rotation_conserves_energy_and_earth_angular_momentum():
    params = QuadrotorParameters(kdx=0.0, kdy=0.0, kdz=0.0)
    x0 = set_initial_state(phi=0.2, theta=-0.3, psi=0.5, p=0.9, q=-0.4, r=2.0)
    model = NonlinearQuadrotor(x0, dt=0.001, params=params)
    u = np.array([params.hover_thrust, 0.0, 0.0, 0.0])
    for _ in range(2000):
        model.run_step(u)
    hist = model.state_history
    J = params.inertia
    omega = hist[:, 9:12]
    energy = 0.5 * np.sum(J * omega**2, axis=1)
    R = rotation_body_to_earth(hist[:, 6], hist[:, 7], hist[:, 8])
    h_earth = np.einsum("nij,nj->ni", R, J * omega)
    assert np.max(np.abs(energy - energy[0])) / energy[0] < 1e-10
    assert np.max(np.linalg.norm(h_earth - h_earth[0], axis=1)) / np.linalg.norm(h_earth[0]) < 1e-8
    # The rates do change (the check is not trivially satisfied).
    assert np.ptp(omega[:, 0]) > 0.1


def test_drag_without_input_makes_speed_decay():
    params = QuadrotorParameters(g=0.0)
    x0 = set_initial_state(u_b=5.0, v_b=-3.0, w_b=2.0, p=0.5, q=0.3, r=-0.7)
    model = NonlinearQuadrotor(x0, dt=0.01, params=params)
    for _ in range(500):
        model.run_step(np.zeros(4))
    speed = np.linalg.norm(model.state_history[:, 3:6], axis=1)
    assert np.all(np.diff(speed) < 0.0)
    # d|v|^2/dt = -2 v^T D v / m (omega x v is orthogonal to v): the speed is squeezed between
    # the slowest and the fastest exponential decay.
    t = model.time_history
    slow = speed[0] * np.exp(-min(params.drag) / params.m * t)
    fast = speed[0] * np.exp(-max(params.drag) / params.m * t)
    assert np.all(speed <= slow * (1 + 1e-9)) and np.all(speed >= fast * (1 - 1e-9))
    assert speed[-1] < 0.8 * speed[0]
