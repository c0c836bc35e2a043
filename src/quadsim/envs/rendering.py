"""Frames of the vehicle for ``env.render()``: arms and rotors in 3-D, failed rotors marked.

Matplotlib is the ``viz`` extra; it is imported only when a frame is drawn.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from quadsim.dynamics.euler6dof import rotation_body_to_earth

__all__ = ["close_figure", "draw_vehicle_frame"]

_FRAME_INCHES = (5.0, 5.0)
_DPI = 96
_ROTOR_RADIUS_FRACTION = 0.35  # propeller disc radius as a fraction of the arm length


def _matplotlib() -> Any:
    try:
        import matplotlib
    except ImportError as exc:
        raise ImportError(
            "rendering needs matplotlib: install the 'viz' extra (pip install 'quadsim[viz]')"
        ) from exc
    return matplotlib


def _to_display(points_ned: np.ndarray) -> np.ndarray:
    """NED (north, east, down) -> plot axes (north, east, up): the picture is the right way up."""
    return points_ned * np.array([1.0, 1.0, -1.0])


def draw_vehicle_frame(
    state: np.ndarray,
    allocator: Any,
    mu: np.ndarray,
    time: float,
    *,
    figure: Any = None,
    show: bool = False,
) -> tuple[np.ndarray, Any]:
    """Draw the vehicle at ``state``; return ``(frame, figure)``.

    Parameters
    ----------
    state : numpy.ndarray
        12-element state (NED position m, ZYX Euler angles rad at indices 6-8).
    allocator : XConfigAllocator
        Gives the rotor positions (body FRD, m) and spin directions.
    mu : numpy.ndarray
        Rotor effectiveness (n_rotors,): discs are coloured from green (1) to red (0); a rotor
        with ``mu < 0.05`` is drawn as lost (a red cross).
    time : float
        Simulation time, s (shown in the title).
    figure : matplotlib Figure, optional
        A figure from an earlier call, reused.
    show : bool
        Show the figure in a window (``render_mode="human"``).

    Returns
    -------
    frame : numpy.ndarray
        uint8 RGB image, shape (480, 480, 3).
    figure : matplotlib Figure
    """
    mpl = _matplotlib()
    if figure is None:
        if show:
            import matplotlib.pyplot as plt

            figure = plt.figure(figsize=_FRAME_INCHES, dpi=_DPI)
        else:
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure

            figure = Figure(figsize=_FRAME_INCHES, dpi=_DPI)
            FigureCanvasAgg(figure)
    figure.clear()
    ax = figure.add_subplot(projection="3d")
    position = state[0:3]
    rotation = rotation_body_to_earth(state[6], state[7], state[8])
    rotors_body = allocator.rotor_positions
    arm = float(np.max(np.linalg.norm(rotors_body, axis=1)))
    radius = _ROTOR_RADIUS_FRACTION * arm
    cmap = mpl.colormaps["RdYlGn"]
    angles = np.linspace(0.0, 2.0 * np.pi, 40)
    circle = np.stack([np.cos(angles), np.sin(angles), np.zeros_like(angles)], axis=1) * radius
    for i, hub in enumerate(rotors_body):
        hub_e = _to_display(position + rotation @ hub)
        centre = _to_display(position)
        ax.plot(*zip(centre, hub_e, strict=True), color="0.2", linewidth=3)
        disc = _to_display(position + (rotation @ (hub + circle).T).T)
        lost = mu[i] < 0.05
        color = "red" if lost else cmap(float(np.clip(mu[i], 0.0, 1.0)))
        ax.plot(disc[:, 0], disc[:, 1], disc[:, 2], color=color, linewidth=2)
        if lost:
            ax.scatter(*hub_e, marker="x", s=200, color="red", linewidths=3)
        ax.text(*hub_e, f" M{i + 1}", fontsize=9)
    nose = _to_display(position + rotation @ np.array([1.4 * arm, 0.0, 0.0]))
    ax.plot(*zip(_to_display(position), nose, strict=True), color="tab:blue", linewidth=2)
    span = 2.0 * arm
    centre = _to_display(position)
    ax.set_xlim(centre[0] - span, centre[0] + span)
    ax.set_ylim(centre[1] - span, centre[1] + span)
    ax.set_zlim(centre[2] - span, centre[2] + span)
    ax.locator_params(nbins=4)
    ax.set_xlabel("north, m")
    ax.set_ylabel("east, m")
    ax.set_zlabel("up, m")
    ax.invert_yaxis()  # seen from the south-west with east to the right of north
    mu_text = " ".join(f"{m:.2f}" for m in mu)
    ax.set_title(f"t = {time:.2f} s   mu = [{mu_text}]\nblue: nose (body x)", fontsize=10)
    figure.canvas.draw()
    frame = np.asarray(figure.canvas.buffer_rgba())[..., :3].copy()
    if show:
        import matplotlib.pyplot as plt

        plt.pause(0.001)
    return frame, figure


def close_figure(figure: Any) -> None:
    """Close a figure made by :func:`draw_vehicle_frame`."""
    import matplotlib.pyplot as plt

    plt.close(figure)
