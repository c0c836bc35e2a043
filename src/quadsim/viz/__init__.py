"""Figures and animations of flight logs (matplotlib, the ``viz`` extra, imported lazily).

Every function takes a :class:`~quadsim.logs.FlightLog` and returns a matplotlib ``Figure``
that is not registered with pyplot (no window, no global state); save it with
``fig.savefig(path)``. Importing this package does not import matplotlib; the first drawing
does, and raises an ``ImportError`` naming the ``viz`` extra when it is missing.

3-D views use the axes (east, north, up): NED positions are drawn with ``x = y_e``,
``y = x_e`` and ``z = -z_e`` (altitude), a right-handed set, so the picture is neither upside
down nor mirrored.
"""

from quadsim.viz.animation import animate_flight
from quadsim.viz.plots import (
    plot_effectiveness,
    plot_overview,
    plot_rotor_commands,
    plot_states,
    plot_trajectory,
)

__all__ = [
    "animate_flight",
    "plot_effectiveness",
    "plot_overview",
    "plot_rotor_commands",
    "plot_states",
    "plot_trajectory",
]
