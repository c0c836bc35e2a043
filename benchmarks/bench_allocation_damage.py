"""The allocator and the damage manager's per-step cost.

Rows: ``RotorDamageManager.update`` on a step with no pending event; ``mix``/``unmix`` on one
vehicle against a bare ``matrix @ w2`` (NumPy, no checks); and on batches, with the effective
bandwidth (bytes read + written per call over time). The bandwidth reference is
``np.multiply(w2, 2.0)`` of the same batch (STREAM's "scale": the same bytes in and out, one
multiply each, ordinary stores, a new output array as ``mix`` makes), next to ``np.copy`` (which
may use non-temporal stores that a computing loop does not). At N = 1e4 the 640 kB of input and
output stay in the core's 2 MB L2 cache: that row is the kernel's compute rate, which a
memory-bound N = 1e6 call must stay below.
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


def _bandwidth(nbytes: int, t: Timing) -> float:
    return nbytes / t.median / 1e9


def rows() -> list[str]:
    """Benchmark rows for the table of ``make bench``."""
    alloc = XConfigAllocator()
    rng = np.random.default_rng(0)
    one = rng.uniform(0.0, 1e6, size=4)
    one_virtual = alloc.mix(one)
    matrix = alloc.matrix
    bare = measure(lambda: matrix @ one, calls=50_000)
    out = [
        row("RotorDamageManager.update, no pending event", 1, _manager_update(), "µs", 1e6),
        row("NumPy matrix @ w2, no checks (reference)", 1, bare, "µs", 1e6, "1x"),
    ]
    for name, function, value in (("mix", alloc.mix, one), ("unmix", alloc.unmix, one_virtual)):
        t = measure(lambda function=function, value=value: function(value), calls=50_000)
        ratio = f"{t.median / bare.median:.2f}x the reference's time"
        out.append(row(f"XConfigAllocator.{name}", 1, t, "µs", 1e6, ratio))
    for n, calls in ((10_000, 200), (1_000_000, 1)):
        batch = rng.uniform(0.0, 1e6, size=(n, 4))
        virtual = alloc.mix(batch)
        nbytes = 2 * batch.nbytes
        label = f"1e{len(str(n)) - 1}"
        scale = measure(lambda batch=batch: np.multiply(batch, 2.0), calls=calls, runs=9)
        copy = measure(lambda batch=batch: np.copy(batch), calls=calls, runs=9)
        reference = _bandwidth(nbytes, scale)
        out.append(
            row("np.multiply(w2, 2.0) (bandwidth reference)", label, scale, "ms", 1e3,
                f"{reference:.1f} GB/s; np.copy {_bandwidth(nbytes, copy):.1f} GB/s")
        )  # fmt: skip
        for name, function, value in (("mix", alloc.mix, batch), ("unmix", alloc.unmix, virtual)):
            t = measure(lambda function=function, value=value: function(value), calls=calls, runs=9)
            achieved = _bandwidth(nbytes, t)
            ratio = f"{achieved:.1f} GB/s = {achieved / reference:.2f}x the reference"
            out.append(row(f"XConfigAllocator.{name}", label, t, "ms", 1e3, ratio))
    return out


def main() -> None:
    print_table(rows)


if __name__ == "__main__":
    main()
