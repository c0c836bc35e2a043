"""Compatibility package: the import paths of the spec's documentation, re-exported from quadsim.

No logic lives here; see :mod:`quadsim`.
"""

import quadsim as _quadsim

__version__ = _quadsim.__version__
__all__ = ["__version__"]
