r"""Batched rotation and quaternion helpers shared by the controllers (NED earth, FRD body).

Every function works on arrays with any leading batch shape: vectors are ``(..., 3)``,
rotation matrices ``(..., 3, 3)`` and quaternions ``(..., 4)`` (scalar first, body to earth,
so that ``v_e = R(q) v_b``, the convention of :mod:`quadsim.dynamics.quaternion`).

:func:`kinematic_state` reads a vehicle state of the Euler model (12 entries,
:data:`quadsim.state.STATE_NAMES`) or of the quaternion model (13 entries,
:data:`quadsim.dynamics.quaternion.QUATERNION_STATE_NAMES`) into the quantities every controller
uses: NED position and velocity, the body-to-earth rotation ``R_eb`` and the body rates.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from quadsim.dynamics.euler6dof import rotation_body_to_earth
from quadsim.dynamics.quaternion import rotation_from_quaternion

__all__ = [
    "KinematicState",
    "hat",
    "kinematic_state",
    "quat_conjugate",
    "quat_from_rotation",
    "quat_multiply",
    "quat_rotation_between",
    "vee",
]


class KinematicState(NamedTuple):
    """What a controller reads from a vehicle state (arrays with a common batch shape ``S``).

    Attributes
    ----------
    pos_ned : numpy.ndarray
        Position, earth NED, m, shape ``S + (3,)``.
    vel_ned : numpy.ndarray
        Velocity, earth NED, m/s, shape ``S + (3,)``.
    rot_eb : numpy.ndarray
        Body-to-earth rotation ``R_eb`` (``v_e = R_eb v_b``), shape ``S + (3, 3)``.
    omega_b : numpy.ndarray
        Body rates ``(p, q, r)``, body FRD, rad/s, shape ``S + (3,)``.
    """

    pos_ned: np.ndarray
    vel_ned: np.ndarray
    rot_eb: np.ndarray
    omega_b: np.ndarray


def kinematic_state(x: np.ndarray) -> KinematicState:
    """Read an Euler (12) or quaternion (13) model state into a :class:`KinematicState`.

    Parameters
    ----------
    x : array_like
        State, shape ``S + (12,)`` (NED position, body velocity, ZYX Euler angles, body rates)
        or ``S + (13,)`` (the Euler angles replaced by the unit quaternion ``q_w, q_x, q_y,
        q_z``).

    Returns
    -------
    KinematicState
        Position and velocity in NED, ``R_eb`` and body rates.

    Raises
    ------
    ValueError
        If the last axis of ``x`` is not 12 or 13 long.
    """
    x = np.asarray(x, dtype=np.float64)
    if x.ndim == 0 or x.shape[-1] not in (12, 13):
        raise ValueError(f"x must have shape (..., 12) or (..., 13), got shape {x.shape}")
    if x.shape[-1] == 12:
        rot = rotation_body_to_earth(x[..., 6], x[..., 7], x[..., 8])
        omega = x[..., 9:12]
    else:
        rot = rotation_from_quaternion(x[..., 6:10])
        omega = x[..., 10:13]
    vel = np.einsum("...ij,...j->...i", rot, x[..., 3:6])
    return KinematicState(x[..., 0:3], vel, rot, omega)


def hat(v: np.ndarray) -> np.ndarray:
    """Skew-symmetric matrix ``hat(v)`` with ``hat(v) @ w = v x w``; ``(..., 3) -> (..., 3, 3)``."""
    v = np.asarray(v, dtype=np.float64)
    zero = np.zeros_like(v[..., 0])
    rows = (
        (zero, -v[..., 2], v[..., 1]),
        (v[..., 2], zero, -v[..., 0]),
        (-v[..., 1], v[..., 0], zero),
    )
    return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)


def vee(m: np.ndarray) -> np.ndarray:
    """Inverse of :func:`hat` on the skew part: ``(..., 3, 3) -> (..., 3)``."""
    m = np.asarray(m, dtype=np.float64)
    return np.stack([m[..., 2, 1], m[..., 0, 2], m[..., 1, 0]], axis=-1)


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a (x) b`` of scalar-first quaternions, ``(..., 4)``."""
    aw, ax, ay, az = np.moveaxis(np.asarray(a, dtype=np.float64), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b, dtype=np.float64), -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """Conjugate (inverse of a unit quaternion), ``(..., 4)``."""
    q = np.asarray(q, dtype=np.float64)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_from_rotation(rot: np.ndarray) -> np.ndarray:
    """Return the unit quaternion (scalar first, ``q_w >= 0``) of rotation matrices ``(..., 3, 3)``.

    Shepperd's method: the largest of the four candidates is used, so it is accurate for any
    rotation (no division by a small number).
    """
    rot = np.asarray(rot, dtype=np.float64)
    m00, m11, m22 = rot[..., 0, 0], rot[..., 1, 1], rot[..., 2, 2]
    trace = m00 + m11 + m22
    candidates = np.stack([trace, m00, m11, m22], axis=-1)
    pick = np.argmax(candidates, axis=-1)
    s = np.sqrt(np.maximum(1.0 + 2.0 * np.take_along_axis(candidates, pick[..., None], -1)[
        ..., 0] - trace, 1e-300))  # fmt: skip
    d21 = rot[..., 2, 1] - rot[..., 1, 2]
    d02 = rot[..., 0, 2] - rot[..., 2, 0]
    d10 = rot[..., 1, 0] - rot[..., 0, 1]
    s01 = rot[..., 0, 1] + rot[..., 1, 0]
    s02 = rot[..., 0, 2] + rot[..., 2, 0]
    s12 = rot[..., 1, 2] + rot[..., 2, 1]
    options = np.stack(
        [
            np.stack([s * s, d21, d02, d10], axis=-1),
            np.stack([d21, s * s, s01, s02], axis=-1),
            np.stack([d02, s01, s * s, s12], axis=-1),
            np.stack([d10, s02, s12, s * s], axis=-1),
        ],
        axis=-2,
    )
    q = np.take_along_axis(options, pick[..., None, None], -2)[..., 0, :] / (2.0 * s[..., None])
    return q * np.where(q[..., :1] < 0.0, -1.0, 1.0)


def quat_rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Shortest-arc unit quaternion rotating unit vector ``a`` onto unit vector ``b``, ``(..., 4)``.

    For antiparallel vectors the rotation is by pi about an axis perpendicular to ``a``.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    cross = np.cross(a, b)
    dot = np.sum(a * b, axis=-1)
    q = np.concatenate([(1.0 + dot)[..., None], cross], axis=-1)
    # Antiparallel: any axis perpendicular to a (cross with the least-aligned basis vector).
    basis = np.eye(3)[np.argmin(np.abs(a), axis=-1)]
    perp = np.cross(a, basis)
    flip = np.concatenate([np.zeros_like(dot)[..., None], perp], axis=-1)
    q = np.where((1.0 + dot)[..., None] < 1e-12, flip, q)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)
