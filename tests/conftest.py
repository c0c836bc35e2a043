import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# The benchmark scripts (and the independent naive model they hold) import each other by name.
sys.path.insert(0, str(ROOT / "benchmarks"))
