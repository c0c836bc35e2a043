"""Exceptions raised by quadsim simulations.

Input validation raises the built-in ``ValueError`` / ``TypeError``; these classes are for the
physical and numerical reasons a simulation cannot go on.
"""

from __future__ import annotations

__all__ = ["GimbalLockError", "NonFiniteStateError", "SimulationError"]


class SimulationError(RuntimeError):
    """A step could not be taken; the model's state is left as it was before the step."""


class GimbalLockError(SimulationError):
    """The Euler-angle kinematics became singular: ``|cos(theta)|`` fell below the threshold.

    The ZYX Euler model divides by ``cos(theta)``; near ``|theta| = pi/2`` its rates diverge.
    Use a quaternion attitude model for manoeuvres through the vertical.
    """


class NonFiniteStateError(SimulationError):
    """A step produced NaN or infinite state entries (for example a diverging input)."""
