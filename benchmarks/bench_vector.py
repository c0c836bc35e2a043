"""Native vector env throughput against Gymnasium's SyncVectorEnv of single envs (same id)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from timing import Timing, measure_block, print_table, row

import quadsim  # registers the ids; also gives the damage preset

STEPS = {False: 200, True: 50}  # env steps per timed call, without and with damage
SIZES = {False: [1, 64, 1024, 4096, 16384], True: [1, 64, 1024, 4096]}
SYNC_SIZES = [1, 64]


def _make(mode: str, n: int, damaged: bool) -> gym.vector.VectorEnv:
    kwargs = {"initial_state": np.zeros(12), "number_time_steps": 100_000}
    if damaged:
        kwargs["damage_profile"] = quadsim.WEAR_DEGRADATION_M3
    return gym.make_vec("NonlinearQuadrotor-v0", num_envs=n, vectorization_mode=mode, **kwargs)


def _env_steps_per_second(mode: str, n: int, damaged: bool) -> Timing:
    env = _make(mode, n, damaged)
    env.reset(seed=0)
    actions = np.tile([1.5 * 9.81, 0.001, 0.0, 0.0], (n, 1))

    steps = STEPS[damaged]

    def run():
        for _ in range(steps):
            env.step(actions)

    t = measure_block(run, runs=5, warmup=1)
    env.close()
    work = n * steps
    return Timing(work / t.median, work / t.high, work / t.low)


def rows() -> list[str]:
    """Benchmark rows for the table of ``make bench`` (throughputs in env-steps/s)."""
    out = []
    for damaged in (False, True):
        label = "wear damage" if damaged else "virtual, no damage"
        sync = {n: _env_steps_per_second("sync", n, damaged) for n in SYNC_SIZES}
        for n in SYNC_SIZES:
            out.append(row(f"SyncVectorEnv of single envs, {label}", n, sync[n], "M env-steps/s",
                           1e-6, "1x"))  # fmt: skip
        for n in SIZES[damaged]:
            native = _env_steps_per_second("vector_entry_point", n, damaged)
            ref = sync[min(n, SYNC_SIZES[-1])]
            out.append(row(f"native vector env, {label}", n, native, "M env-steps/s", 1e-6,
                           f"{native.median / ref.median:.1f}x SyncVectorEnv"))  # fmt: skip
    return out


def main() -> None:
    print_table(rows)


if __name__ == "__main__":
    main()
