"""Instructions per ``NonlinearQuadrotorEnv.step``, counted by valgrind (free of timing noise).

Run it twice under callgrind, with ``N`` steps and with 0, and divide the difference of the
``Collected`` counts by ``N``::

    valgrind --tool=callgrind --callgrind-out-file=/dev/null python count_env_step.py plain 3000
    valgrind --tool=callgrind --callgrind-out-file=/dev/null python count_env_step.py plain 0

``plain`` (virtual actions, no damage) or ``damage`` (the wear preset). Run it once outside
valgrind first so that the compiled kernels are cached.
"""

from __future__ import annotations

import sys

import numpy as np

from quadsim import WEAR_DEGRADATION_M3, NonlinearQuadrotorEnv


def main() -> None:
    profile = WEAR_DEGRADATION_M3 if sys.argv[1] == "damage" else None
    n_steps = int(sys.argv[2])
    u = np.array([1.5 * 9.81, 0.001, 0.0, 0.0])
    env = NonlinearQuadrotorEnv(np.zeros(12), 5000, damage_profile=profile)
    env.reset()
    for _ in range(300):  # past the wear preset's start (2 s): every kernel compiled
        env.step(u)
    env.reset()
    for _ in range(n_steps):
        env.step(u)


if __name__ == "__main__":
    main()
