"""``tensoraerospace.aerospacemodel.quadrotor.nonlinear``: the spec's model module path."""

from quadsim import (
    STATE_NAMES,
    ModelBase,
    NonlinearQuadrotor,
    QuadrotorParameters,
    quadrotor_ode_6dof,
    set_initial_state,
)

__all__ = [
    "STATE_NAMES",
    "ModelBase",
    "NonlinearQuadrotor",
    "QuadrotorParameters",
    "quadrotor_ode_6dof",
    "set_initial_state",
]
