"""Measure the error of each analytic validation case; prints the table of docs/validation.md.

Run with ``python examples/validation_report.py``.
"""

from __future__ import annotations

import numpy as np

from quadsim import NonlinearQuadrotor, QuadrotorParameters, quadrotor_ode_6dof, set_initial_state


def hover_error() -> float:
    """Largest |state| over a 10 s hover (RK4, dt 0.01)."""
    model = NonlinearQuadrotor(np.zeros(12), dt=0.01)
    for _ in range(1000):
        model.run_step([model.hover_thrust, 0.0, 0.0, 0.0])
    return float(np.max(np.abs(model.state_history)))


def free_fall_error(drag: bool) -> float:
    """Largest relative error of z_e(t) over 5 s of free fall against the closed form."""
    params = QuadrotorParameters() if drag else QuadrotorParameters(kdx=0.0, kdy=0.0, kdz=0.0)
    model = NonlinearQuadrotor(np.zeros(12), dt=0.01, params=params)
    for _ in range(500):
        model.run_step(np.zeros(4))
    t = model.time_history[1:]
    if drag:
        tau = params.m / params.kdz
        v_inf = params.g * tau
        z = v_inf * t + v_inf * tau * (np.exp(-t / tau) - 1.0)
    else:
        z = 0.5 * params.g * t**2
    return float(np.max(np.abs(model.state_history[1:, 2] - z) / z))


def roll_torque_error() -> float:
    """Relative error of p after one step of tau_x = 0.1 N m against tau_x dt / Jx."""
    model = NonlinearQuadrotor(np.zeros(12), dt=0.01)
    p = model.run_step([model.hover_thrust, 0.1, 0.0, 0.0])[9]
    expected = 0.1 * 0.01 / model.params.Jx
    return abs(p - expected) / expected


def gyroscopic_error() -> float:
    """Relative error of p_dot at q = r = 1 against (Jy - Jz) q r / Jx."""
    params = QuadrotorParameters()
    p_dot = quadrotor_ode_6dof(set_initial_state(q=1.0, r=1.0), np.zeros(4), 0.0, params)[9]
    expected = (params.Jy - params.Jz) / params.Jx
    return abs(p_dot - expected) / abs(expected)


def main() -> None:
    """Print the validation table with the measured errors."""
    rows = [
        ("Hover equilibrium, 10 s", "max abs(x)", "< 1e-9", hover_error()),
        ("Free fall, no drag, 5 s", "relative error of z_e", "< 1e-3", free_fall_error(False)),
        ("Free fall with drag, 5 s", "relative error of z_e", "< 1e-3", free_fall_error(True)),
        ("Single-step roll torque", "relative error of p", "< 1e-9", roll_torque_error()),
        ("Gyroscopic coupling", "relative error of p_dot", "< 1e-12", gyroscopic_error()),
    ]
    print("| test | quantity | spec tolerance | measured |")
    print("|---|---|---|---|")
    for name, quantity, tol, value in rows:
        print(f"| {name} | {quantity} | {tol} | {value:.1e} |")


if __name__ == "__main__":
    main()
