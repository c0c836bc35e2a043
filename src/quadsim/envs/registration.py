"""Registration of quadsim's environment ids with Gymnasium (idempotent)."""

from __future__ import annotations

import gymnasium as gym

__all__ = ["ENV_IDS", "register_envs"]

ENV_IDS: dict[str, str] = {
    "NonlinearQuadrotor-v0": "quadsim.envs.quadrotor:NonlinearQuadrotorEnv",
    "QuadrotorHover-v0": "quadsim.envs.tasks:QuadrotorHoverEnv",
    "QuadrotorFaultRecovery-v0": "quadsim.envs.tasks:QuadrotorFaultRecoveryEnv",
}
"""Environment id -> entry point."""


def register_envs() -> None:
    """Register every id of :data:`ENV_IDS` that Gymnasium does not know yet."""
    for env_id, entry_point in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point)
