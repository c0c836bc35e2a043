import hashlib
import os
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# The benchmark scripts (and the independent naive model they hold) import each other by name.
sys.path.insert(0, str(ROOT / "benchmarks"))


def _numba_cache_for_these_sources() -> None:
    """Point Numba's cache at a folder named by a hash of ``src/quadsim``'s sources.

    Numba checks a cached kernel against its own file only, while the kernels inline functions
    of other files (``quadsim.dynamics``, other files of ``quadsim.kernels``): an edit there
    would leave the suite running the old compiled code. A new hash is a new, empty folder;
    older ones are removed. A ``NUMBA_CACHE_DIR`` given by the caller is left as it is.
    """
    if "NUMBA_CACHE_DIR" in os.environ:
        return
    src = ROOT / "src" / "quadsim"
    digest = hashlib.sha256()
    for path in sorted(src.rglob("*.py")):
        digest.update(path.relative_to(src).as_posix().encode())
        digest.update(path.read_bytes())
    base = ROOT / ".numba_cache"
    cache = base / digest.hexdigest()[:16]
    if base.is_dir():
        for old in base.iterdir():
            if old != cache:
                shutil.rmtree(old, ignore_errors=True)
    cache.mkdir(parents=True, exist_ok=True)
    os.environ["NUMBA_CACHE_DIR"] = str(cache)


_numba_cache_for_these_sources()
