# The two commands of the README: `make demo` and `make test`. Each builds .venv on first use.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
# A CPU build of PyTorch for the rl extra (an unpinned torch would pull a multi-GB CUDA build).
TORCH_VERSION ?= 2.13.0
# The HTML report's tests open it in Debian's Chromium (driven by playwright; no browser download).
CHROMIUM := /usr/bin/chromium

.PHONY: demo test bench lint clean ftc-benchmark fdi-figures mutation

$(CHROMIUM):
	@if [ "$$(id -u)" != 0 ]; then echo "$(CHROMIUM) is missing: run 'make test' as root, or 'apt-get install chromium'" >&2; exit 1; fi
	DEBIAN_FRONTEND=noninteractive apt-get update -qq
	DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet "torch==$(TORCH_VERSION)"
	$(PY) -m pip install --quiet -e ".[test,rl]"
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/quadsim demo --out out/demo

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

test: lint $(CHROMIUM)
	$(PY) -m pytest -n 2 -q

bench: $(STAMP)
	$(PY) benchmarks/run_all.py

# The FTC benchmark's table and figures in docs/ (minutes; the tests run only --quick).
ftc-benchmark: $(STAMP)
	$(VENV)/bin/quadsim benchmark-ftc --out docs/figures/ftc --record docs/ftc-benchmark.md

# The rotor fault detector's figures (docs/ftc-benchmark.md, "Fault detection").
fdi-figures: $(STAMP)
	$(PY) -m quadsim.scenarios.fdi

# Mutation score of the physics modules (slow, outside `make test`): tools/mutation.py,
# report in out/mutation/report.md. MUTANTS per module, SEED, JOBS parallel mutants.
MUTANTS ?= 15
SEED ?= 2026
JOBS ?= 1
mutation: $(STAMP)
	$(PY) tools/mutation.py --per-module $(MUTANTS) --seed $(SEED) -j $(JOBS) --out out/mutation

clean:
	rm -rf $(VENV) build dist src/*.egg-info .pytest_cache .ruff_cache .hypothesis
