"""Make the figures of docs/cli.md: python docs/figures/make_cli_figures.py (from the repo root).

They are the figures `quadsim demo` and `quadsim plot` draw for the LANZON_M1_LOSS flight.
"""

from pathlib import Path

from quadsim.cli import build_scenario, fly
from quadsim.viz import plot_overview, plot_states

HERE = Path(__file__).resolve().parent


def main() -> None:
    """Fly the M1 loss from 10 m up and save its overview and state figures."""
    scenario = build_scenario(
        {"name": "lanzon_m1_loss", "damage": "lanzon_m1_loss", "initial_state": {"z_e": -10.0}}
    )
    log = fly(scenario)
    plot_overview(log).savefig(HERE / "cli_overview_m1_loss.png", dpi=80)
    plot_states(log).savefig(HERE / "cli_states_m1_loss.png", dpi=80)


if __name__ == "__main__":
    main()
