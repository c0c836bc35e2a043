"""Peer simulators on the same hover workload, where they are installed (never a dependency).

Workload: one vehicle hovering at rest, 1000 steps of 0.01 s with a constant command, timed per
step (median over runs, after a warm-up), with quadsim's ``NonlinearQuadrotor`` (RK4) and
``NonlinearQuadrotorEnv`` (rotor commands) in the same process for the ratio.

Peers timed when importable:

- RotorPy (``pip install rotorpy``): ``Multirotor.step`` of its Hummingbird model with
  ``cmd_motor_speeds`` at hover, aerodynamics off; it integrates each step with SciPy's
  ``solve_ivp`` (its default RK45, adaptive), so the per-step cost includes the adaptive
  integrator. Its vehicle (0.5 kg) is not the spec's; the workload (hold hover for 10 s) is the
  same.
"""

from __future__ import annotations

import importlib.util

import numpy as np
from timing import Timing, measure, print_table, row

from quadsim import NonlinearQuadrotor, NonlinearQuadrotorEnv

STEPS = 1000
DT = 0.01


def _per_step(t: Timing) -> Timing:
    return Timing(t.median / STEPS, t.low / STEPS, t.high / STEPS)


def _quadsim_model() -> Timing:
    model = NonlinearQuadrotor(np.zeros(12), dt=DT)
    u = np.array([model.hover_thrust, 0.0, 0.0, 0.0])

    def episode():
        model.restart()
        for _ in range(STEPS):
            model.run_step(u)

    return _per_step(measure(episode, calls=3, runs=5))


def _quadsim_env_rotor() -> Timing:
    env = NonlinearQuadrotorEnv(np.zeros(12), STEPS, dt=DT, action_space="rotor")
    w2 = np.full(4, env.params.hover_thrust / (4 * env.allocator.k_T))

    def episode():
        env.reset()
        for _ in range(STEPS):
            env.step(w2)

    return _per_step(measure(episode, calls=3, runs=5))


def _rotorpy() -> Timing:
    from rotorpy.vehicles.hummingbird_params import quad_params
    from rotorpy.vehicles.multirotor import Multirotor

    vehicle = Multirotor(quad_params, aero=False)
    hover_speed = np.sqrt(quad_params["mass"] * 9.81 / (4 * quad_params["k_eta"]))
    control = {"cmd_motor_speeds": np.full(4, hover_speed)}
    start = {
        "x": np.zeros(3), "v": np.zeros(3), "q": np.array([0.0, 0.0, 0.0, 1.0]),
        "w": np.zeros(3), "wind": np.zeros(3), "rotor_speeds": np.full(4, hover_speed),
    }  # fmt: skip

    def episode():
        state = {key: value.copy() for key, value in start.items()}
        for _ in range(STEPS):
            state = vehicle.step(state, control, DT)

    return _per_step(measure(episode, calls=1, runs=3))


def rows() -> list[str]:
    """Benchmark rows; peers that are not installed get a row saying so."""
    ours = _quadsim_model()
    env = _quadsim_env_rotor()
    out = [
        row("quadsim NonlinearQuadrotor.run_step, hover", 1, ours, "µs", 1e6),
        row("quadsim NonlinearQuadrotorEnv.step, rotor commands, hover", 1, env, "µs", 1e6),
    ]
    if importlib.util.find_spec("rotorpy") is None:
        out.append("| RotorPy Multirotor.step, hover | 1 | not installed | - | - |")
    else:
        peer = _rotorpy()
        out.append(row("RotorPy Multirotor.step, hover (solve_ivp RK45)", 1, peer, "µs", 1e6,
                       f"quadsim model {peer.median / ours.median:.0f}x faster, "
                       f"env {peer.median / env.median:.0f}x"))  # fmt: skip
    return out


def main() -> None:
    print_table(rows)


if __name__ == "__main__":
    main()
