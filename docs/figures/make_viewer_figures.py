"""Make the figure of docs/viewer.md: python docs/figures/make_viewer_figures.py (repo root).

It is a screenshot, in Debian's headless Chromium, of the top of the HTML report
(`quadsim report`) of the LANZON_M1_LOSS flight: the replay moved to 5.6 s, 0.6 s after M1 is
lost, the vehicle rolling over; the close-up, the whole path and the slider.
"""

import tempfile
from pathlib import Path

from playwright.sync_api import sync_playwright

from quadsim.cli import build_scenario, fly
from quadsim.viz.report import REPLAY_DIV_ID, write_report

HERE = Path(__file__).resolve().parent
FLAGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]  # fmt: skip
SHOWN_TIME = 5.6  # s: 0.6 s after the loss of M1


def main() -> None:
    """Fly the M1 loss from 10 m up, write its report, screenshot the replay at 5.6 s."""
    scenario = build_scenario(
        {"name": "lanzon_m1_loss", "damage": "lanzon_m1_loss", "initial_state": {"z_e": -10.0}}
    )
    log = fly(scenario)
    with tempfile.TemporaryDirectory() as folder:
        page_path = write_report(log, Path(folder) / "lanzon_m1_loss.html")
        with sync_playwright() as playwright:
            context = playwright.chromium.launch_persistent_context(
                str(Path(folder) / "profile"), executable_path="/usr/bin/chromium",
                args=FLAGS, viewport={"width": 1400, "height": 880},
            )  # fmt: skip
            page = context.new_page()
            page.goto(page_path.as_uri())
            page.wait_for_function(
                f"() => document.getElementById('{REPLAY_DIV_ID}')._fullLayout.scene._scene"
            )
            frames = page.evaluate(
                f"() => document.getElementById('{REPLAY_DIV_ID}')._transitionData._frames"
                ".map(f => f.name)"
            )
            shown = min(frames, key=lambda name: abs(float(name) - SHOWN_TIME))
            page.evaluate(
                f"() => {{ const g = document.getElementById('{REPLAY_DIV_ID}'); "
                f"const i = g.layout.sliders[0].steps.findIndex(s => s.args[0][0] === '{shown}'); "
                f"Plotly.relayout(g, {{'sliders[0].active': i}}); "
                f"return Plotly.animate(g, ['{shown}'], "
                "{frame: {duration: 0, redraw: true}, mode: 'immediate'}); }"
            )
            page.wait_for_timeout(500)
            page.screenshot(path=str(HERE / "viewer_report.png"))
            context.close()


if __name__ == "__main__":
    main()
