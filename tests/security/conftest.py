"""Shared helpers of the hostile-input suite: run the CLI, fingerprint a folder, craft logs."""

import json
import os
from pathlib import Path

import numpy as np
import pytest

from quadsim.cli import main


def fingerprint(folder: Path) -> dict[str, tuple[bytes, int]]:
    """Every file under ``folder`` -> (bytes, mtime in ns): 'nothing changed on disk'."""
    return {
        str(p.relative_to(folder)): (p.read_bytes(), p.stat().st_mtime_ns)
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.fixture
def cli(capsys):
    def run(*argv):
        code = main([str(a) for a in argv])
        out, err = capsys.readouterr()
        return code, out, err

    return run


@pytest.fixture(scope="session")
def log_bytes(tmp_path_factory):
    """A small valid flight log (20 steps, a rotor damaged at 0.1 s), as bytes."""
    folder = tmp_path_factory.mktemp("good")
    event = "damage:trigger_time=0.1,rotor_id=1,mu=0.5"
    argv = ["simulate", "--duration", "0.2", "--init", "z_e=-10", "--event", event, "-o",
            str(folder / "g.npz"), "-q"]  # fmt: skip
    assert main(argv) == 0
    return (folder / "g.npz").read_bytes()


def log_parts(data: bytes, folder: Path) -> tuple[dict[str, np.ndarray], dict]:
    """The arrays and metadata of a log file's bytes (read with NumPy, for crafting)."""
    path = folder / "_parts.npz"
    path.write_bytes(data)
    with np.load(path, allow_pickle=False) as archive:
        arrays = {name: archive[name] for name in archive.files}
    os.remove(path)
    metadata = json.loads(str(arrays.pop("metadata")))
    return arrays, metadata


def write_parts(path: Path, arrays: dict, metadata: dict | str) -> Path:
    """Write arrays and metadata as an .npz archive (no checks: for crafting bad logs)."""
    text = metadata if isinstance(metadata, str) else json.dumps(metadata)
    np.savez(path, metadata=np.array(text), **arrays)
    return path
