"""The documentation site builds with ``mkdocs build --strict`` (broken links fail it)."""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_mkdocs_build_strict(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"},
    )
    assert result.returncode == 0, result.stderr[-4000:]
    api = (tmp_path / "api" / "index.html").read_text(encoding="utf-8")
    assert "FlightLog" in api and "NonlinearQuadrotorEnv" in api
    theory = (tmp_path / "theory" / "index.html").read_text(encoding="utf-8")
    assert theory.count('class="arithmatex"') >= 5
    assert (tmp_path / "cli" / "index.html").exists()
