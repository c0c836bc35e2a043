"""Plot batch RK4 throughput against N (docs/figures/batch_throughput.png).

Runs the throughput part of ``benchmarks/bench_batch.py`` (ours, the independent compiled
reference kernel and the NumPy reference, same process) and draws vehicle-steps per second
against the number of vehicles. Run from the repository root:
``.venv/bin/python docs/figures/make_batch_throughput.py``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1] / "benchmarks"))

from bench_batch import throughput_rows  # noqa: E402
from timing import machine  # noqa: E402


def main() -> None:
    """Run the throughput benchmark, print its rows and write the PNG."""
    lines, points = throughput_rows()
    for line in lines:
        print(line)
    n = [p[0] for p in points]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.loglog(n, [p[1] for p in points], "o-", label="BatchQuadrotor.rollout (SoA, SIMD sincos)")
    ax.loglog(n, [p[2] for p in points], "s--", label="reference: numba prange, libm sin/cos")
    numpy_pts = [(p[0], p[3]) for p in points if p[3] == p[3]]
    ax.loglog(*zip(*numpy_pts, strict=True), "^:", label="NumPy rk4_step on (N, 12)")
    ax.axhline(20e6, color="grey", lw=0.8, ls="-.", label="target 20 M/s")
    ax.set_xlabel("vehicles N")
    ax.set_ylabel("RK4 vehicle-steps per second")
    ax.set_title(f"Batch RK4 float64 throughput\n{machine()}", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(HERE / "batch_throughput.png", dpi=120)


if __name__ == "__main__":
    main()
