"""Every Python code block in README.md and docs/*.md runs, and every example's main() runs.

The blocks of one page run in order in one namespace, as a reader would run them, with the
working directory set to a temporary folder.
"""

import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
# Pages of the site: docs/figures holds generated artefacts (a benchmark's table.md), not pages.
PAGES = [
    ROOT / "README.md",
    *sorted(p for p in (ROOT / "docs").rglob("*.md") if "figures" not in p.parts),
]
FENCE = re.compile(r"^```python\n(.*?)^```", re.MULTILINE | re.DOTALL)
EXAMPLES = sorted((ROOT / "examples").glob("*.py"))
# Examples whose defaults are a full benchmark run get a short run here.
EXAMPLE_ARGS = {"train_hover_ppo.py": ["--timesteps", "512", "--envs", "2", "--episodes", "1"]}


def python_blocks(page: Path) -> list[str]:
    return FENCE.findall(page.read_text(encoding="utf-8"))


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_page_code_blocks_run(page, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "__docs__"}
    for i, block in enumerate(python_blocks(page)):
        code = compile(block, f"{page.name}[block {i}]", "exec")
        exec(code, namespace)


def test_pages_with_code_are_found():
    pages = {p.name for p in PAGES if python_blocks(p)}
    assert {"README.md", "quickstart.md", "theory.md"} <= pages


def test_quickstart_prints_what_the_page_says(capsys, monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    blocks = python_blocks(ROOT / "docs" / "quickstart.md")
    exec(compile(blocks[0], "hover", "exec"), {})
    assert capsys.readouterr().out.strip() == "Final state (max |x|): 0.00e+00"
    exec(compile(blocks[1], "roll", "exec"), {})
    assert capsys.readouterr().out.strip() == "Final roll angle: -2.9406°"


@pytest.mark.parametrize("script", EXAMPLES, ids=lambda p: p.name)
def test_examples_main_runs(script, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    spec = importlib.util.spec_from_file_location(script.stem, script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    if script.name in EXAMPLE_ARGS:
        module.main(EXAMPLE_ARGS[script.name])
    else:
        module.main()
