"""``tensoraerospace.aerospacemodel.quadrotor.damage``: the spec's damage module path."""

from quadsim.damage import (
    LANZON_M1_LOSS,
    LU_M1_50PCT_LOSS,
    WEAR_DEGRADATION_M3,
    DamageEvent,
    DamageLogEntry,
    DamageProfile,
    MotorEfficiencyDecay,
    RotorDamageEvent,
    RotorDamageManager,
    RotorDamageState,
    RotorLossEvent,
)

__all__ = [
    "LANZON_M1_LOSS",
    "LU_M1_50PCT_LOSS",
    "WEAR_DEGRADATION_M3",
    "DamageEvent",
    "DamageLogEntry",
    "DamageProfile",
    "MotorEfficiencyDecay",
    "RotorDamageEvent",
    "RotorDamageManager",
    "RotorDamageState",
    "RotorLossEvent",
]
