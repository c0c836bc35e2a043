"""The allocator and the damage manager's per-step cost.

Rows: ``RotorDamageManager.update`` on a step with no pending event; ``mix``/``unmix`` on one
vehicle; and on 1e6 vehicles, with the effective bandwidth (bytes read + written per call over
time) against ``np.copy`` of the same batch, the memory-bandwidth reference.
"""

from __future__ import annotations

import numpy as np
from timing import Timing, measure, measure_block, print_table, row

from quadsim import LANZON_M1_LOSS, RotorDamageManager, XConfigAllocator

UPDATE_CALLS = 100_000


def _manager_update() -> Timing:
    dt = 1e-6
    times = [k * dt for k in range(UPDATE_CALLS + 1)]

    def run():
        manager = RotorDamageManager(LANZON_M1_LOSS)
        manager.update(0.0, 0.0, 0.0)
        update = manager.update
        for k in range(UPDATE_CALLS):
            update(times[k + 1], times[k], dt)

    t = measure_block(run, runs=7)
    return Timing(t.median / UPDATE_CALLS, t.low / UPDATE_CALLS, t.high / UPDATE_CALLS)


def rows() -> list[str]:
    """Benchmark rows for the table of ``make bench``."""
    alloc = XConfigAllocator()
    rng = np.random.default_rng(0)
    one = rng.uniform(0.0, 1e6, size=4)
    batch = rng.uniform(0.0, 1e6, size=(1_000_000, 4))
    virtual = alloc.mix(batch)
    nbytes = 2 * batch.nbytes
    out = [
        row("RotorDamageManager.update, no pending event", 1, _manager_update(), "µs", 1e6),
        row("XConfigAllocator.mix", 1, measure(lambda: alloc.mix(one), calls=50_000), "µs", 1e6),
        row("XConfigAllocator.unmix", 1, measure(lambda: alloc.unmix(virtual[0]), calls=50_000),
            "µs", 1e6),
    ]  # fmt: skip
    copy = measure_block(lambda: np.copy(batch), runs=7)
    for name, function, value in (("mix", alloc.mix, batch), ("unmix", alloc.unmix, virtual)):
        t = measure_block(lambda function=function, value=value: function(value), runs=7)
        bandwidth = (
            f"{nbytes / t.median / 1e9:.1f} GB/s vs np.copy {nbytes / copy.median / 1e9:.1f}"
        )
        out.append(row(f"XConfigAllocator.{name}", "1e6", t, "ms", 1e3, bandwidth))
    return out


def main() -> None:
    print_table(rows)


if __name__ == "__main__":
    main()
