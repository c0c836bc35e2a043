"""``tensoraerospace.envs``: the spec's environment import path (re-exports only)."""

from quadsim.envs import NonlinearQuadrotorEnv

__all__ = ["NonlinearQuadrotorEnv"]
