"""The spec's two quick-start flights: a 10 s hover and a perturbed roll with P feedback.

Run with ``python examples/spec_quickstart.py`` (``make demo`` runs it).
"""

from __future__ import annotations

import numpy as np

from quadsim import NonlinearQuadrotor, set_initial_state


def hover(seconds: float = 10.0, dt: float = 0.01) -> float:
    """Hover at the origin with T = m g; return the largest |state| entry at the end."""
    model = NonlinearQuadrotor(x0=np.zeros(12), dt=dt, integrator="rk4")
    u_hover = np.array([model.hover_thrust, 0.0, 0.0, 0.0])
    for _ in range(round(seconds / dt)):
        model.run_step(u_hover)
    return float(np.max(np.abs(model.current_state)))


def perturbed_roll(steps: int = 2000, dt: float = 0.005, gain: float = 0.05) -> np.ndarray:
    """Start at 3 degrees roll, apply tau_x = -gain * phi; return the roll history in degrees."""
    model = NonlinearQuadrotor(x0=set_initial_state(phi=np.deg2rad(3.0)), dt=dt, integrator="rk4")
    for _ in range(steps):
        tau_x = -gain * model.current_state[6]
        model.run_step(np.array([model.hover_thrust, tau_x, 0.0, 0.0]))
    return np.rad2deg(model.state_history[:, 6])


def main() -> None:
    """Fly both scenarios and print their results."""
    print(f"hover, 10 s, RK4 dt=0.01: final max |x| = {hover():.2e} (exact equilibrium)")
    roll = perturbed_roll()
    print(
        f"perturbed roll, 10 s, RK4 dt=0.005, tau_x = -0.05 phi: final roll {roll[-1]:.4f} deg, "
        f"range [{roll.min():.4f}, {roll.max():.4f}] deg"
    )
    print(
        "  (P feedback without damping makes an oscillator of period 2*pi*sqrt(Jx/0.05) = "
        f"{2 * np.pi * np.sqrt(0.0211 / 0.05):.3f} s; sampling the feedback once per step "
        "makes it lag, so the amplitude creeps up slowly)"
    )


if __name__ == "__main__":
    main()
