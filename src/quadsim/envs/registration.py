"""Registration of quadsim's environment ids with Gymnasium (idempotent)."""

from __future__ import annotations

import gymnasium as gym

__all__ = ["ENV_IDS", "register_envs"]

ENV_IDS: dict[str, tuple[str, str]] = {
    "NonlinearQuadrotor-v0": (
        "quadsim.envs.quadrotor:NonlinearQuadrotorEnv",
        "quadsim.envs.vector:NonlinearQuadrotorVectorEnv",
    ),
    "QuadrotorHover-v0": (
        "quadsim.envs.tasks:QuadrotorHoverEnv",
        "quadsim.envs.vector:QuadrotorHoverVectorEnv",
    ),
    "QuadrotorFaultRecovery-v0": (
        "quadsim.envs.tasks:QuadrotorFaultRecoveryEnv",
        "quadsim.envs.vector:QuadrotorFaultRecoveryVectorEnv",
    ),
}
"""Environment id -> (entry point, vector entry point)."""


def register_envs() -> None:
    """Register every id of :data:`ENV_IDS` that Gymnasium does not know yet."""
    for env_id, (entry_point, vector_entry_point) in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point, vector_entry_point=vector_entry_point)
