"""``tensoraerospace.aerospacemodel.quadrotor``: re-exports of quadsim's quadrotor model."""

from quadsim import (
    STATE_NAMES,
    NonlinearQuadrotor,
    QuadrotorParameters,
    XConfigAllocator,
    default_allocator,
    quadrotor_ode_6dof,
    set_initial_state,
)

__all__ = [
    "STATE_NAMES",
    "NonlinearQuadrotor",
    "QuadrotorParameters",
    "XConfigAllocator",
    "default_allocator",
    "quadrotor_ode_6dof",
    "set_initial_state",
]
