"""Gymnasium environments: the spec's ``NonlinearQuadrotor-v0`` and task environments."""

from quadsim.envs.quadrotor import ActionMode, NonlinearQuadrotorEnv, TerminationReason
from quadsim.envs.registration import ENV_IDS, register_envs
from quadsim.envs.tasks import (
    QuadrotorFaultRecoveryEnv,
    QuadrotorHoverEnv,
    RewardWeights,
    SafeSet,
)

__all__ = [
    "ENV_IDS",
    "ActionMode",
    "NonlinearQuadrotorEnv",
    "QuadrotorFaultRecoveryEnv",
    "QuadrotorHoverEnv",
    "RewardWeights",
    "SafeSet",
    "TerminationReason",
    "register_envs",
]

register_envs()
