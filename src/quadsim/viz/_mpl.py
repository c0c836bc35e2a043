"""Lazy matplotlib access for :mod:`quadsim.viz` (the ``viz`` extra)."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["ned_to_display", "new_figure", "require_matplotlib"]


def require_matplotlib() -> Any:
    """Import and return matplotlib, or raise an ImportError naming the ``viz`` extra."""
    try:
        import matplotlib
    except ImportError as exc:
        raise ImportError(
            "quadsim.viz needs matplotlib: install the 'viz' extra (pip install 'quadsim[viz]')"
        ) from exc
    return matplotlib


def new_figure(
    width: float, height: float, dpi: float = 100.0, layout: str | None = "constrained"
) -> Any:
    """Return a matplotlib Figure (inches, dots per inch) with an Agg canvas, not in pyplot."""
    require_matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width, height), dpi=dpi, layout=layout)
    FigureCanvasAgg(figure)
    return figure


def ned_to_display(points_ned: np.ndarray) -> np.ndarray:
    """Map NED points (..., 3) in m to the plot axes (east, north, up), m.

    (north, east, up) would be left-handed and show a mirrored picture; (east, north, up) is
    right-handed.
    """
    points = np.asarray(points_ned, dtype=np.float64)
    return np.stack([points[..., 1], points[..., 0], -points[..., 2]], axis=-1)
