"""Single-vehicle ``NonlinearQuadrotor.run_step`` against the naive pure-NumPy spec model."""

from __future__ import annotations

import numpy as np
from naive_reference import NaiveQuadrotor
from timing import Timing, measure, print_table, row

from quadsim import NonlinearQuadrotor, set_initial_state

STEPS = 1000  # one 10 s episode per timed call, from the same start each time


def per_step(t: Timing, steps: int) -> Timing:
    """Per-step figures from per-episode ones."""
    return Timing(t.median / steps, t.low / steps, t.high / steps)


def rows() -> list[str]:
    """Benchmark rows for the table of ``make bench``."""
    x0 = set_initial_state(phi=0.05, theta=-0.03, p=0.1, q=-0.05)
    out = []
    for integrator in ("rk4", "euler"):
        model = NonlinearQuadrotor(x0, dt=0.01, integrator=integrator)
        naive = NaiveQuadrotor(x0, dt=0.01, integrator=integrator)
        u = np.array([model.hover_thrust, 0.001, 0.0, 0.0])

        def episode(model=model, naive=naive, u=u, steps=STEPS):
            model.restart()
            for _ in range(steps):
                model.run_step(u)

        def naive_episode(naive=naive, u=u, steps=STEPS):
            naive.x = x0.copy()
            naive.history = [naive.x.copy()]
            for _ in range(steps):
                naive.run_step(u)

        ref = measure(naive_episode, calls=1, runs=5)
        ours = measure(episode, calls=5, runs=7)
        ref, ours = per_step(ref, STEPS), per_step(ours, STEPS)
        out.append(row(f"naive NumPy spec model, {integrator} step", 1, ref, "µs", 1e6, "1x"))
        out.append(
            row(f"NonlinearQuadrotor.run_step, {integrator}", 1, ours, "µs", 1e6,
                f"{ref.median / ours.median:.0f}x faster")
        )  # fmt: skip
    model = NonlinearQuadrotor(x0)
    for _ in range(100_000):
        model.run_step([model.hover_thrust, 0.0, 0.0, 0.0])  # level hover: stays at rest
    bytes_per_step = (model._states.nbytes + model._controls.nbytes) / model._controls.shape[0]
    out.append(f"| history memory per step (capacity {model._controls.shape[0]}) | 1 | "
               f"{bytes_per_step:.0f} B | - | 16 doubles = 128 B |")  # fmt: skip
    return out


def main() -> None:
    print_table(rows)


if __name__ == "__main__":
    main()
