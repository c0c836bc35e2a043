"""Equations of motion, as pure functions over arrays."""

from quadsim.dynamics.euler6dof import (
    GIMBAL_LOCK_COS_THRESHOLD,
    body_to_earth_entries,
    euler6dof_rhs,
    euler6dof_rhs_trig,
    quadrotor_ode_6dof,
    rotation_body_to_earth,
)

__all__ = [
    "GIMBAL_LOCK_COS_THRESHOLD",
    "body_to_earth_entries",
    "euler6dof_rhs",
    "euler6dof_rhs_trig",
    "quadrotor_ode_6dof",
    "rotation_body_to_earth",
]
