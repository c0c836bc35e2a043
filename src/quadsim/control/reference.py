r"""Flat-output references: position, its derivatives and yaw, in NED (batched over time).

A :class:`Reference` is one sample (or a batch of samples) of a trajectory: position, velocity,
acceleration and jerk in earth NED (m, m/s, m/s^2, m/s^3) and the heading ``yaw`` (rad) with its
rate (rad/s). The heading gives Lee's desired body x axis ``b1d = (cos yaw, sin yaw, 0)``.

The trajectory functions take a time ``t`` (s, scalar or array of any shape ``S``) and return
a :class:`Reference` of batch shape ``S``, each derivative in closed form:

* :func:`hover_reference` and :func:`step_reference`: a fixed point (a step at ``t_step``);
* :func:`helix_reference`: Lee, Leok and McClamroch's helix (CDC 2010), ``x_d = (0.4 t,
  0.4 sin(pi t), 0.6 cos(pi t))`` m with ``b1d = (cos(pi t), sin(pi t), 0)``;
* :func:`circle_reference`: a horizontal circle at constant speed;
* :func:`lemniscate_reference`: a horizontal lemniscate of Gerono (a figure eight).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from quadsim._validation import as_finite_vector, check_finite_real, check_positive

__all__ = [
    "Reference",
    "circle_reference",
    "helix_reference",
    "hover_reference",
    "lemniscate_reference",
    "step_reference",
]


class Reference(NamedTuple):
    """A trajectory sample (arrays with a common batch shape ``S``).

    Attributes
    ----------
    pos : numpy.ndarray
        Position, NED, m, ``S + (3,)``.
    vel : numpy.ndarray
        Velocity, NED, m/s, ``S + (3,)``.
    acc : numpy.ndarray
        Acceleration, NED, m/s^2, ``S + (3,)``.
    jerk : numpy.ndarray
        Jerk, NED, m/s^3, ``S + (3,)``.
    yaw : numpy.ndarray
        Heading, rad, shape ``S``: desired body x axis ``(cos yaw, sin yaw, 0)`` in NED.
    yaw_rate : numpy.ndarray
        Heading rate, rad/s, shape ``S``.
    """

    pos: np.ndarray
    vel: np.ndarray
    acc: np.ndarray
    jerk: np.ndarray
    yaw: np.ndarray
    yaw_rate: np.ndarray


def _times(t: float | np.ndarray) -> np.ndarray:
    times = np.asarray(t, dtype=np.float64)
    if not np.isfinite(times).all():
        raise ValueError(f"t must be finite, got {t!r}")
    return times


def hover_reference(
    t: float | np.ndarray, position_ned: np.ndarray | tuple = (0.0, 0.0, 0.0), yaw: float = 0.0
) -> Reference:
    """Hold ``position_ned`` (m, NED) at heading ``yaw`` (rad); batch shape of ``t``."""
    times = _times(t)
    pos = as_finite_vector(position_ned, "position_ned", 3)
    zeros = np.zeros((*times.shape, 3))
    return Reference(
        zeros + pos,
        zeros,
        zeros.copy(),
        zeros.copy(),
        np.full(times.shape, check_finite_real(yaw, "yaw")),
        np.zeros(times.shape),
    )


def step_reference(
    t: float | np.ndarray,
    start_ned: np.ndarray | tuple,
    end_ned: np.ndarray | tuple,
    t_step: float,
    yaw: float = 0.0,
) -> Reference:
    """Hold ``start_ned`` until ``t_step`` (s), then ``end_ned`` (m, NED): a position step."""
    times = _times(t)
    start = as_finite_vector(start_ned, "start_ned", 3)
    end = as_finite_vector(end_ned, "end_ned", 3)
    after = (times >= check_finite_real(t_step, "t_step"))[..., None]
    ref = hover_reference(times, start, yaw)
    return ref._replace(pos=np.where(after, end, start))


def helix_reference(t: float | np.ndarray) -> Reference:
    """Lee, Leok and McClamroch's helix (CDC 2010, section V), NED (their e3 points down).

    ``x_d(t) = (0.4 t, 0.4 sin(pi t), 0.6 cos(pi t))`` m and ``b1d = (cos(pi t), sin(pi t),
    0)``, i.e. ``yaw = pi t``.
    """
    times = _times(t)
    w = np.pi
    s, c = np.sin(w * times), np.cos(w * times)
    zero = np.zeros_like(times)
    pos = np.stack([0.4 * times, 0.4 * s, 0.6 * c], axis=-1)
    vel = np.stack([0.4 + zero, 0.4 * w * c, -0.6 * w * s], axis=-1)
    acc = np.stack([zero, -0.4 * w**2 * s, -0.6 * w**2 * c], axis=-1)
    jerk = np.stack([zero, -0.4 * w**3 * c, 0.6 * w**3 * s], axis=-1)
    return Reference(pos, vel, acc, jerk, w * times, np.full(times.shape, w))


def circle_reference(
    t: float | np.ndarray,
    radius: float = 1.0,
    period: float = 6.0,
    center_ned: np.ndarray | tuple = (0.0, 0.0, 0.0),
) -> Reference:
    """Horizontal circle ``center + radius (cos wt - 1, sin wt, 0)``, ``w = 2 pi / period``.

    Starts at ``center`` with zero velocity error on the tangent (m, s, NED); yaw held at 0.
    """
    times = _times(t)
    r = check_positive(radius, "radius")
    w = 2.0 * np.pi / check_positive(period, "period")
    center = as_finite_vector(center_ned, "center_ned", 3)
    s, c = np.sin(w * times), np.cos(w * times)
    zero = np.zeros_like(times)
    pos = center + np.stack([r * (c - 1.0), r * s, zero], axis=-1)
    vel = np.stack([-r * w * s, r * w * c, zero], axis=-1)
    acc = np.stack([-r * w**2 * c, -r * w**2 * s, zero], axis=-1)
    jerk = np.stack([r * w**3 * s, -r * w**3 * c, zero], axis=-1)
    return Reference(pos, vel, acc, jerk, zero, zero.copy())


def lemniscate_reference(
    t: float | np.ndarray,
    size: float = 1.0,
    period: float = 8.0,
    center_ned: np.ndarray | tuple = (0.0, 0.0, 0.0),
) -> Reference:
    """Lemniscate of Gerono ``center + size (sin wt, sin wt cos wt, 0)``, ``w = 2 pi / period``.

    A horizontal figure eight through ``center`` (m, s, NED); yaw held at 0.
    """
    times = _times(t)
    a = check_positive(size, "size")
    w = 2.0 * np.pi / check_positive(period, "period")
    center = as_finite_vector(center_ned, "center_ned", 3)
    s, c = np.sin(w * times), np.cos(w * times)
    s2, c2 = np.sin(2.0 * w * times), np.cos(2.0 * w * times)
    zero = np.zeros_like(times)
    pos = center + np.stack([a * s, 0.5 * a * s2, zero], axis=-1)
    vel = np.stack([a * w * c, a * w * c2, zero], axis=-1)
    acc = np.stack([-a * w**2 * s, -2.0 * a * w**2 * s2, zero], axis=-1)
    jerk = np.stack([-a * w**3 * c, -4.0 * a * w**3 * c2, zero], axis=-1)
    return Reference(pos, vel, acc, jerk, zero, zero.copy())
