"""Ready-made damage profiles of the canonical fault-tolerant-control scenarios (immutable).

The profiles set up faults *in the setting of* the cited papers; they are not reproductions of
their experiments (fault times and vehicles differ).

- :data:`LANZON_M1_LOSS`: complete loss of rotor 0 (M1) at 5.0 s, the complete-rotor-failure
  case of A. Lanzon, A. Freddi and S. Longhi, J. Guidance, Control, and Dynamics (2014), and of
  P. Lu and E.-J. van Kampen, IEEE/RSJ IROS (2015).
- :data:`LU_M1_50PCT_LOSS`: 50 % effectiveness loss of rotor 0 (M1) at 5.0 s, the partial-loss
  setting of the INDI-based sliding-mode FTC of X. Wang, S. Sun, E.-J. van Kampen and Q. P. Chu,
  Aerospace Science and Technology 87 (2019). The name follows the specification.
- :data:`WEAR_DEGRADATION_M3`: exponential wear of rotor 2 (M3) from 2.0 s, time constant 8 s,
  toward ``mu = 0.3``.
"""

from __future__ import annotations

from quadsim.damage.events import MotorEfficiencyDecay, RotorDamageEvent, RotorLossEvent
from quadsim.damage.profile import DamageProfile

__all__ = ["LANZON_M1_LOSS", "LU_M1_50PCT_LOSS", "WEAR_DEGRADATION_M3"]

LANZON_M1_LOSS: DamageProfile = DamageProfile([RotorLossEvent(5.0, 0, label="m1_full_loss")])
"""Rotor 0 (M1) lost (``mu = 0``) at t = 5.0 s."""

LU_M1_50PCT_LOSS: DamageProfile = DamageProfile(
    [RotorDamageEvent(5.0, 0, label="m1_50pct", mu=0.5)]
)
"""Rotor 0 (M1) at half effectiveness (``mu = 0.5``) from t = 5.0 s."""

WEAR_DEGRADATION_M3: DamageProfile = DamageProfile(
    [MotorEfficiencyDecay(2.0, 2, label="m3_wear_decay", tau=8.0, mu_floor=0.3)]
)
"""Rotor 2 (M3) decays from t = 2.0 s: ``mu(t) = 0.3 + 0.7 * exp(-(t - 2) / 8)``."""
