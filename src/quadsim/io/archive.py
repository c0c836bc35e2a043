"""Read a NumPy ``.npz`` archive without trusting it: sizes from the headers first, no pickle.

:func:`read_npz` looks at the zip directory and at each array's ``.npy`` header (dtype and
shape) before it reads any array data, so a small archive that declares huge arrays is
refused without allocating them; a truncated or corrupted archive (bad zip, bad CRC, short
data) is refused with a one-line message. Object dtypes are never read (``allow_pickle`` is
never on). See docs/cli.md, "Flight logs are checked on load".
"""

from __future__ import annotations

import math
import os
import stat
import zipfile
import zlib
from collections.abc import Mapping
from pathlib import Path

import numpy as np

__all__ = ["MAX_ENTRIES", "ArchiveError", "check_regular_file", "read_npz"]

MAX_ENTRIES = 32
"""Most entries an archive may list (a flight log has 7)."""

_HEADER_LIMIT = 10_000  # bytes of an .npy header (NumPy's own default limit)


class ArchiveError(ValueError):
    """An archive that cannot be read safely; the message names the file and what is wrong."""


def check_regular_file(path: Path, what: str, max_bytes: int) -> int:
    """Return the size of ``path``; raise unless it is a regular file of at most ``max_bytes``.

    Devices, FIFOs and folders are refused before they are opened (reading ``/dev/zero`` or a
    FIFO would never end).

    Raises
    ------
    FileNotFoundError
        If there is no such file.
    ValueError
        If it is not a regular file, cannot be read, or is too big.
    """
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise
    except (OSError, ValueError) as exc:
        raise ValueError(f"{str(path)!r}: cannot read the {what} ({exc})") from exc
    if not stat.S_ISREG(info.st_mode):
        raise ValueError(f"{str(path)!r}: the {what} is not a regular file")
    if info.st_size > max_bytes:
        raise ValueError(
            f"{str(path)!r}: the {what} is {info.st_size} bytes, more than the limit of {max_bytes}"
        )
    return info.st_size


def _read_header(handle, entry: str, source: str) -> tuple[tuple[int, ...], bool, np.dtype]:
    fmt = np.lib.format
    try:
        version = fmt.read_magic(handle)
        if version == (1, 0):
            shape, fortran, dtype = fmt.read_array_header_1_0(handle, _HEADER_LIMIT)
        elif version == (2, 0):
            shape, fortran, dtype = fmt.read_array_header_2_0(handle, _HEADER_LIMIT)
        else:
            raise ArchiveError(f"{source}: entry {entry!r} has .npy version {version}")
    except ArchiveError:
        raise
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, SyntaxError, TypeError,
            zlib.error) as exc:  # fmt: skip
        raise ArchiveError(f"{source}: entry {entry!r} is not a valid .npy array ({exc})") from exc
    return tuple(int(n) for n in shape), bool(fortran), dtype


def read_npz(
    path: str | Path,
    entries: Mapping[str, tuple[str, int]],
    max_bytes: int,
) -> dict[str, np.ndarray]:
    """Read the named arrays of an ``.npz`` archive, checking everything before reading data.

    Parameters
    ----------
    path : str or Path
        The archive.
    entries : mapping
        Array name (without ``.npy``) -> ``(dtype kinds, ndim)``: the accepted
        :attr:`numpy.dtype.kind` letters (for example ``"f"``) and the number of axes. Every
        named array must be there; other entries are ignored (never read).
    max_bytes : int
        Most bytes the named arrays may hold together (read from their headers first); the
        file itself may not be bigger either.

    Returns
    -------
    dict
        Name -> array, native byte order, C order, writable.

    Raises
    ------
    FileNotFoundError
        If there is no such file.
    ArchiveError
        If the file is not a zip of ``.npy`` arrays, misses an array, an array has another
        dtype or number of axes, the arrays are bigger than ``max_bytes``, or the data are
        truncated or corrupted (CRC).
    """
    source = str(path)
    try:
        check_regular_file(Path(path), "archive", max_bytes + (1 << 20))
    except FileNotFoundError:
        raise
    except ValueError as exc:
        raise ArchiveError(str(exc)) from exc
    try:
        archive = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, zipfile.LargeZipFile, OSError, ValueError, EOFError) as exc:
        raise ArchiveError(f"{source}: not an .npz archive ({exc})") from exc
    with archive:
        infos = archive.infolist()
        if len(infos) > MAX_ENTRIES:
            raise ArchiveError(f"{source}: {len(infos)} entries, more than {MAX_ENTRIES}")
        by_name: dict[str, zipfile.ZipInfo] = {}
        for info in infos:
            if info.filename in by_name:
                raise ArchiveError(f"{source}: entry {info.filename!r} appears twice")
            by_name[info.filename] = info
        missing = [name for name in entries if f"{name}.npy" not in by_name]
        if missing:
            raise ArchiveError(f"{source}: missing entries {missing}")
        budget = max_bytes
        plans = []
        for name, (kinds, ndim) in entries.items():
            info = by_name[f"{name}.npy"]
            if info.flag_bits & 0x1:
                raise ArchiveError(f"{source}: entry {name!r} is encrypted")
            if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
                raise ArchiveError(
                    f"{source}: entry {name!r} uses compression method {info.compress_type} "
                    "(expected stored or deflated)"
                )
            if info.file_size > budget + _HEADER_LIMIT:
                raise ArchiveError(
                    f"{source}: entry {name!r} declares {info.file_size} bytes, more than the "
                    f"limit of {max_bytes} bytes for the arrays together"
                )
            try:
                handle = archive.open(info)
            except (
                zipfile.BadZipFile,
                OSError,
                ValueError,
                NotImplementedError,
                zlib.error,
            ) as exc:
                raise ArchiveError(f"{source}: entry {name!r} cannot be read ({exc})") from exc
            with handle:
                shape, fortran, dtype = _read_header(handle, name, source)
                if dtype.kind not in kinds or dtype.fields is not None or dtype.subdtype:
                    raise ArchiveError(
                        f"{source}: {name} has dtype {dtype.str!r}, expected kind "
                        f"{' or '.join(repr(k) for k in kinds)}"
                    )
                if len(shape) != ndim:
                    raise ArchiveError(f"{source}: {name} has shape {shape}, expected {ndim} axes")
                nbytes = math.prod(shape) * dtype.itemsize
                if nbytes > budget:
                    raise ArchiveError(
                        f"{source}: {name} of shape {shape} needs {nbytes} bytes, more than the "
                        f"limit of {max_bytes} bytes for the arrays together (load_log's "
                        "max_bytes)"
                    )
                budget -= nbytes
                plans.append((name, info, shape, fortran, dtype, nbytes))
        arrays = {}
        for name, info, shape, fortran, dtype, nbytes in plans:
            try:
                with archive.open(info) as handle:
                    _read_header(handle, name, source)
                    buffer = bytearray(nbytes)
                    view = memoryview(buffer)
                    done = 0
                    while done < nbytes:
                        got = handle.readinto(view[done:])
                        if not got:
                            break
                        done += got
                    trailing = handle.read(1)  # reaching the end checks the CRC
            except (zipfile.BadZipFile, OSError, EOFError, ValueError, zlib.error) as exc:
                raise ArchiveError(f"{source}: entry {name!r} is corrupted ({exc})") from exc
            if done != nbytes or trailing:
                raise ArchiveError(
                    f"{source}: entry {name!r} holds {'more' if trailing else 'fewer'} bytes "
                    f"than its header's shape {shape} (truncated or altered)"
                )
            array = np.frombuffer(buffer, dtype=dtype)
            array = array.reshape(shape[::-1]).T if fortran else array.reshape(shape)
            arrays[name] = array.astype(dtype.newbyteorder("="), order="C", copy=False)
    return arrays
