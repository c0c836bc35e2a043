"""quadsim.viz: every figure is drawn, with labelled axes in units, and the 3-D view upright."""

import numpy as np
import pytest

import quadsim
from quadsim.cli import build_scenario, fly
from quadsim.viz import (
    animate_flight,
    plot_effectiveness,
    plot_overview,
    plot_rotor_commands,
    plot_states,
    plot_trajectory,
)
from quadsim.viz._mpl import ned_to_display
from quadsim.viz.animation import frame_indices


@pytest.fixture(scope="module")
def log():
    scenario = build_scenario(
        {
            "name": "wear",
            "damage": "wear_degradation_m3",
            "duration": 4.0,
            "dt": 0.02,
            "initial_state": {"z_e": -10.0, "x_e": 3.0},
        }
    )
    return fly(scenario)


def labels(figure):
    return [ax.get_ylabel() for ax in figure.axes if ax.get_visible()]


def test_state_panels_have_units(log, tmp_path):
    figure = plot_states(log)
    assert labels(figure) == [
        "position, NED (m)",
        "velocity, body (m/s)",
        "attitude (deg, ±180)",
        "body rates (deg/s)",
    ]
    assert figure.axes[-1].get_xlabel() == "time (s)"
    line = figure.axes[0].get_lines()[2]
    assert np.array_equal(line.get_ydata(), log.state("z_e"))
    figure.savefig(tmp_path / "s.png")
    assert (tmp_path / "s.png").stat().st_size > 10_000


def test_attitude_is_wrapped_without_vertical_jumps():
    log_m1 = fly(build_scenario({"damage": "lanzon_m1_loss", "duration": 6.3}))
    roll = plot_states(log_m1).axes[2].get_lines()[0].get_ydata()
    finite = roll[np.isfinite(roll)]
    assert finite.min() >= -180.0 and finite.max() < 180.0
    assert np.isnan(roll).any()  # the roll goes round: broken lines, not jumps
    assert np.nanmax(np.abs(np.diff(roll))) < 180.0


def test_effectiveness_marks_the_events(log):
    figure = plot_effectiveness(log)
    ax = figure.axes[0]
    assert ax.get_ylabel() == "rotor effectiveness μ (-)"
    m3 = ax.get_lines()[2]
    assert m3.get_label() == "M3"
    assert np.array_equal(m3.get_ydata(), log.mu[:, 2])
    assert [t.get_text().strip() for t in ax.texts] == ["m3_wear_decay (M3)"]
    event_lines = [line for line in ax.get_lines() if line.get_linestyle() == "--"]
    assert [line.get_xdata()[0] for line in event_lines] == [2.0]


def test_trajectory_is_upright_and_not_mirrored(log):
    points = ned_to_display(np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]]))
    north, east, up = points
    assert np.array_equal(up, [0.0, 0.0, 1.0])  # altitude -z_e up
    assert np.dot(np.cross(east, north), up) == 1.0  # (east, north, up) is right-handed
    figure = plot_trajectory(log)
    ax = figure.axes[0]
    assert (ax.get_xlabel(), ax.get_ylabel(), ax.get_zlabel()) == (
        "east y_e (m)",
        "north x_e (m)",
        "altitude −z_e (m)",
    )
    x, y, z = ax.get_lines()[0].get_data_3d()
    assert np.array_equal(x, log.state("y_e"))
    assert np.array_equal(z, -log.state("z_e"))
    assert np.array_equal(y, log.state("x_e"))
    assert not ax.zaxis_inverted() and not ax.xaxis_inverted() and not ax.yaxis_inverted()


def test_rotor_commands_and_overview(log, tmp_path):
    figure = plot_rotor_commands(log)
    axes = [ax for ax in figure.axes if ax.get_visible()]
    assert [ax.get_title() for ax in axes] == ["M1", "M2", "M3", "M4"]
    assert axes[0].get_ylabel() == "ω² ((rad/s)²)"
    delivered = axes[2].get_lines()[1].get_ydata()
    assert np.allclose(delivered[-1], log.mu[-2, 2] * log.rotor_commands[-1, 2])
    overview = plot_overview(log)
    assert "position (m)" in labels(overview)
    overview.savefig(tmp_path / "o.png", dpi=40)


def test_animation_frames_and_gif(log, tmp_path):
    from PIL import Image

    indices = frame_indices(log, fps=2.0, speed=1.0)
    assert indices.tolist() == [0, 25, 50, 75, 100, 125, 150, 175, 200]
    path = animate_flight(log, tmp_path / "w.gif", fps=1.0, speed=2.0, dpi=30)
    with Image.open(path) as image:
        assert image.n_frames == 3


def test_bad_input():
    with pytest.raises(TypeError, match="log must be a FlightLog"):
        plot_states(np.zeros((3, 12)))
    scenario = build_scenario({"duration": 0.1})
    with pytest.raises(ValueError, match="path must end in one of"):
        animate_flight(fly(scenario), "x.avi")
    with pytest.raises(ValueError, match="fps must be > 0"):
        frame_indices(fly(scenario), fps=0.0, speed=1.0)


def test_viz_import_does_not_need_matplotlib_until_drawing():
    import subprocess
    import sys

    code = "import sys, quadsim.viz; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout
    assert out.strip() == "False"
    assert quadsim.__version__
