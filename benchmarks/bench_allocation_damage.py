"""Benchmark the allocator and the damage manager's per-step cost.

Run: .venv/bin/python benchmarks/bench_allocation_damage.py

Prints medians of 7 runs after a warm-up (which also compiles the allocator kernel):
``RotorDamageManager.update`` on a step with no pending event, ``mix``/``unmix`` on one vehicle,
and on 1e6 vehicles with the effective bandwidth (bytes read + written per call / time).
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from quadsim import LANZON_M1_LOSS, RotorDamageManager, XConfigAllocator

REPEATS = 7


def median_seconds(run, calls):
    run()
    samples = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        run()
        samples.append((time.perf_counter() - start) / calls)
    return statistics.median(samples)


def bench_update(calls=200_000):
    dt = 1e-6
    times = [k * dt for k in range(calls + 1)]

    def run():
        manager = RotorDamageManager(LANZON_M1_LOSS)
        manager.update(0.0, 0.0, 0.0)
        update = manager.update
        for k in range(calls):
            update(times[k + 1], times[k], dt)

    return median_seconds(run, calls)


def bench_single(function, value, calls=100_000):
    def run():
        for _ in range(calls):
            function(value)

    return median_seconds(run, calls)


def bench_batch(function, value):
    return median_seconds(lambda: function(value), 1)


def main():
    alloc = XConfigAllocator()
    rng = np.random.default_rng(0)
    one = rng.uniform(0.0, 1e6, size=4)
    batch = rng.uniform(0.0, 1e6, size=(1_000_000, 4))
    virtual = alloc.mix(batch)
    nbytes = 2 * batch.nbytes

    rows = [
        ("RotorDamageManager.update, no pending event", bench_update(), "us/call"),
        ("mix, one vehicle", bench_single(alloc.mix, one), "us"),
        ("unmix, one vehicle", bench_single(alloc.unmix, virtual[0]), "us"),
    ]
    for label, seconds, unit in rows:
        print(f"{label:<45} {seconds * 1e6:8.3f} {unit}")
    for name, function, value in (("mix", alloc.mix, batch), ("unmix", alloc.unmix, virtual)):
        seconds = bench_batch(function, value)
        print(
            f"{name + ', 1e6 vehicles':<45} {seconds * 1e3:8.3f} ms "
            f"({nbytes / seconds / 1e9:5.1f} GB/s effective, {nbytes / 1e6:.0f} MB moved)"
        )
    copy_seconds = bench_batch(np.copy, batch)
    print(
        f"{'reference: np.copy of the (1e6, 4) batch':<45} {copy_seconds * 1e3:8.3f} ms "
        f"({nbytes / copy_seconds / 1e9:5.1f} GB/s)"
    )


if __name__ == "__main__":
    main()
