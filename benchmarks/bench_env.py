"""``NonlinearQuadrotorEnv.step`` against a straightforward NumPy implementation of the spec env."""

from __future__ import annotations

import numpy as np
from naive_reference import NaiveEnvStep
from timing import Timing, measure, print_table, row

from quadsim import WEAR_DEGRADATION_M3, NonlinearQuadrotorEnv

STEPS = 1000  # one 10 s episode per timed call


def _per_step(t: Timing) -> Timing:
    return Timing(t.median / STEPS, t.low / STEPS, t.high / STEPS)


def rows() -> list[str]:
    """Benchmark rows for the table of ``make bench``."""
    x0 = np.zeros(12)
    u = np.array([1.5 * 9.81, 0.001, 0.0, 0.0])
    out = []
    for damaged in (False, True):
        profile = WEAR_DEGRADATION_M3 if damaged else None
        env = NonlinearQuadrotorEnv(x0, STEPS, damage_profile=profile)

        def episode(env=env):
            env.reset()
            for _ in range(STEPS):
                env.step(u)

        def naive_episode(damaged=damaged):
            naive = NaiveEnvStep(x0, decay=(2.0, 2, 8.0, 0.3) if damaged else None)
            for _ in range(STEPS):
                naive.step(u)

        ref = _per_step(measure(naive_episode, calls=1, runs=5))
        ours = _per_step(measure(episode, calls=3, runs=7))
        what = "with wear damage" if damaged else "virtual, no damage"
        out.append(row(f"naive NumPy spec env step, {what}", 1, ref, "µs", 1e6, "1x"))
        out.append(
            row(f"NonlinearQuadrotorEnv.step, {what}", 1, ours, "µs", 1e6,
                f"{ref.median / ours.median:.0f}x faster")
        )  # fmt: skip
    return out


def main() -> None:
    print_table(rows)


if __name__ == "__main__":
    main()
