"""quadsim against the independent matrix-form implementation of the spec, on random manoeuvres."""

import numpy as np
import pytest
from naive_reference import NaiveQuadrotor

from quadsim import NonlinearQuadrotor


@pytest.mark.parametrize("integrator", ["rk4", "euler"])
@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_random_manoeuvres_agree(integrator, seed):
    rng = np.random.default_rng(seed)
    x0 = rng.normal(size=12) * [5, 5, 5, 2, 2, 2, 0.4, 0.3, 2.0, 1.0, 1.0, 2.0]
    model = NonlinearQuadrotor(x0, dt=0.005, integrator=integrator)
    naive = NaiveQuadrotor(x0, dt=0.005, integrator=integrator)
    us = rng.normal(size=(400, 4)) * [3.0, 0.05, 0.05, 0.02] + [14.7, 0, 0, 0]
    for u in us:
        model.run_step(u)
        naive.run_step(u)
    ref = np.array(naive.history)
    scale = np.maximum(np.abs(ref), 1.0)
    assert np.max(np.abs(model.state_history - ref) / scale) < 1e-12
