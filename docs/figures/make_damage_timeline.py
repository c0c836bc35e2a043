"""Draw mu(t) of the three damage presets to docs/figures/damage_timeline.png.

Run: .venv/bin/python docs/figures/make_damage_timeline.py
"""

from __future__ import annotations

from itertools import pairwise
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from quadsim import (
    LANZON_M1_LOSS,
    LU_M1_50PCT_LOSS,
    WEAR_DEGRADATION_M3,
    RotorDamageManager,
)

OUTPUT = Path(__file__).with_name("damage_timeline.png")
PRESETS = (
    ("LANZON_M1_LOSS", LANZON_M1_LOSS),
    ("LU_M1_50PCT_LOSS", LU_M1_50PCT_LOSS),
    ("WEAR_DEGRADATION_M3", WEAR_DEGRADATION_M3),
)


def trace(profile, t_end=20.0, dt=0.01):
    """Step a manager as an environment does; return times (s) and mu, shape (N, n_rotors)."""
    manager = RotorDamageManager(profile)
    times = np.arange(round(t_end / dt) + 1) * dt
    mu = [manager.mu]
    for a, b in pairwise(times):
        manager.update(float(b), float(a), float(b - a))
        mu.append(manager.mu)
    return times, np.array(mu)


def main() -> None:
    """Write the figure."""
    fig, axes = plt.subplots(len(PRESETS), 1, figsize=(7.0, 6.0), sharex=True)
    for ax, (name, profile) in zip(axes, PRESETS, strict=True):
        times, mu = trace(profile)
        for rotor in range(mu.shape[1]):
            ax.plot(
                times,
                mu[:, rotor],
                lw=2.0 if rotor in {e.rotor_id for e in profile} else 1.0,
                label=f"rotor {rotor} (M{rotor + 1})",
            )
        for event in profile:
            ax.axvline(event.trigger_time, color="0.5", ls="--", lw=0.8)
            ax.annotate(
                event.name,
                (event.trigger_time, 0.08),
                xytext=(4, 0),
                textcoords="offset points",
                fontsize=8,
                color="0.3",
            )
        ax.set_title(name, fontsize=10, loc="left")
        ax.set_ylim(-0.05, 1.08)
        ax.set_ylabel("mu")
        ax.grid(alpha=0.3)
    axes[0].legend(
        ncol=2,
        fontsize=8,
        loc="center right",
        title="healthy rotors overlap at 1",
        title_fontsize=8,
    )
    axes[-1].set_xlabel("time, s")
    fig.suptitle("Rotor effectiveness mu(t) of the damage presets", fontsize=11)
    fig.tight_layout()
    fig.savefig(OUTPUT, dpi=120)


if __name__ == "__main__":
    main()
