"""Every shell example of the CLI in the docs runs, in page order, in an empty folder.

A page's ```sh lines and ```console ``$ `` lines that start with ``quadsim`` run through
:func:`quadsim.cli.main`; its ```python blocks run and its ```toml / ```yaml blocks whose first
line is ``# NAME`` are written to NAME, in page order, as a reader would go through them. A
``sh`` command must succeed; a ``console`` block's output must be what the page shows.
"""

import re
import shlex
from pathlib import Path

import pytest

from quadsim.cli import main

ROOT = Path(__file__).resolve().parents[2]
# Pages of the site: docs/figures holds generated artefacts (a benchmark's table.md), not pages.
PAGES = [
    ROOT / "README.md",
    *sorted(p for p in (ROOT / "docs").rglob("*.md") if "figures" not in p.parts),
]
FENCE = re.compile(r"^```(\w+)\n(.*?)^```", re.MULTILINE | re.DOTALL)


def blocks(page):
    return FENCE.findall(page.read_text(encoding="utf-8"))


def has_cli_example(page):
    for lang, body in blocks(page):
        lines = [line.removeprefix("$ ") for line in body.splitlines()]
        if lang in ("sh", "console") and any(line.startswith("quadsim ") for line in lines):
            return True
    return False


CLI_PAGES = [p for p in PAGES if has_cli_example(p)]


def test_the_cli_page_has_examples():
    assert ROOT / "docs" / "cli.md" in CLI_PAGES


@pytest.mark.parametrize("page", CLI_PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_cli_examples_run(page, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "__docs__"}
    ran = 0
    for lang, body in blocks(page):
        if lang == "python":
            exec(compile(body, f"{page.name}[python]", "exec"), namespace)
        elif lang in ("toml", "yaml") and body.startswith("# "):
            name = body.splitlines()[0][2:].strip()
            (tmp_path / name).write_text(body, encoding="utf-8")
        elif lang == "sh":
            for line in body.splitlines():
                if line.startswith("quadsim "):
                    capsys.readouterr()
                    code = main(shlex.split(line)[1:])
                    assert code == 0, f"{line!r} exited {code}: {capsys.readouterr().err}"
                    ran += 1
        elif lang == "console":
            lines = body.splitlines()
            for i, line in enumerate(lines):
                if line.startswith("$ quadsim "):
                    capsys.readouterr()
                    main(shlex.split(line[2:])[1:])
                    captured = capsys.readouterr()
                    shown = []
                    for follow in lines[i + 1 :]:
                        if follow.startswith("$ "):
                            break
                        shown.append(follow)
                    printed = (captured.out + captured.err).strip()
                    assert printed == "\n".join(shown).strip(), line
                    ran += 1
    assert ran > 0
