"""The rotor-effectiveness decay law, written once for Python callers and compiled kernels."""

from __future__ import annotations

import numpy as np
from numba.extending import register_jitable

__all__ = ["decayed_effectiveness"]


@register_jitable
def decayed_effectiveness(mu_anchor, t_anchor, mu_floor, tau, t):
    """Effectiveness of a decaying rotor at time ``t`` (s): the exact exponential.

    ``mu(t) = mu_floor + (mu_anchor - mu_floor) * exp((t_anchor - t) / tau)``, the solution of
    ``mu' = -(mu - mu_floor) / tau`` through ``mu(t_anchor) = mu_anchor``. Floats or
    broadcastable arrays; ``tau = inf`` gives the constant ``mu_anchor`` when
    ``mu_floor = mu_anchor``.
    """
    return mu_floor + (mu_anchor - mu_floor) * np.exp((t_anchor - t) / tau)
