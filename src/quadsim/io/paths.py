"""Output names and paths: a name read from a file is a name, and no output overwrites an input.

A scenario's ``name`` becomes the default log file ``NAME.npz`` in the working folder, so it
must not be able to point anywhere else: :func:`check_file_name` refuses path separators,
``.``/``..``, NUL and control characters, and over-long names. :func:`check_distinct` refuses
an output that is also an input, or two outputs that are the same file, before any work is
done. See docs/cli.md.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["MAX_NAME_LENGTH", "check_distinct", "check_file_name", "same_file"]

MAX_NAME_LENGTH = 128
"""Longest accepted name, in characters (room is left for suffixes within the usual 255-byte
file-name limit)."""


def check_file_name(value: Any, name: str) -> str:
    r"""Return ``value`` if it can be used as a file name on its own, else raise ValueError.

    Parameters
    ----------
    value : str
        The candidate name (for example a flight name that becomes ``NAME.npz``).
    name : str
        How the message names it.

    Raises
    ------
    TypeError
        If ``value`` is not a str.
    ValueError
        If it is empty, longer than :data:`MAX_NAME_LENGTH`, ``.`` or ``..``, starts with
        ``.``, or holds a ``/`` or ``\\``, a NUL or another control character.
    """
    if not isinstance(value, str):
        raise TypeError(f"{name} must be a str, got {type(value).__name__}")
    shown = repr(value) if len(value) <= 60 else repr(value[:57] + "...")
    if not value or len(value) > MAX_NAME_LENGTH:
        raise ValueError(
            f"{name} must be 1 to {MAX_NAME_LENGTH} characters, got {len(value)} ({shown})"
        )
    if "/" in value or "\\" in value or value.startswith("."):
        raise ValueError(
            f"{name} must be a file name, not a path (no '/', '\\\\', leading '.' or '..'); "
            f"got {shown}"
        )
    if any(ord(c) < 32 or ord(c) == 127 for c in value):
        raise ValueError(f"{name} must not hold NUL or control characters, got {shown}")
    return value


def same_file(a: Path, b: Path) -> bool:
    """Whether ``a`` and ``b`` are the same file (links and hard links included)."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return Path(os.path.abspath(a)).resolve() == Path(os.path.abspath(b)).resolve()


def check_distinct(outputs: Mapping[str, Path], inputs: Mapping[str, Path]) -> None:
    """Raise ValueError if an output is an input, one file twice, or not a regular file.

    An output that exists must be a regular file (not a folder, a device, a FIFO).

    Parameters
    ----------
    outputs, inputs : mapping
        What each file is (``"--csv"``, ``"scenario file"``) -> its path.
    """
    named = list(outputs.items())
    for what, path in named:
        if path.exists() and not path.is_file():
            raise ValueError(f"{what} {str(path)!r} exists and is not a regular file")
    for i, (what, path) in enumerate(named):
        for source, input_path in inputs.items():
            if same_file(path, input_path):
                raise ValueError(
                    f"{what} {str(path)!r} would overwrite the {source} {str(input_path)!r}; "
                    "choose another output"
                )
        for other, other_path in named[i + 1 :]:
            if same_file(path, other_path):
                raise ValueError(
                    f"{what} and {other} are the same file {str(path)!r}; choose two names"
                )
