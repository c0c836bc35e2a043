"""``python -m quadsim``: the ``quadsim`` command (see :mod:`quadsim.cli`)."""

import sys

from quadsim.cli import main

__all__: list[str] = []

if __name__ == "__main__":
    sys.exit(main())
