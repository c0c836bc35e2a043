# The two commands of the README: `make demo` and `make test`. Each builds .venv on first use.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
# A CPU build of PyTorch for the rl extra (an unpinned torch would pull a multi-GB CUDA build).
TORCH_VERSION ?= 2.13.0

.PHONY: demo test bench lint clean mutation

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

test: lint
	$(PY) -m pytest -n 2 -q

bench: $(STAMP)
	$(PY) benchmarks/run_all.py

# Mutation score of the physics modules (slow, outside `make test`): tools/mutation.py,
# report in out/mutation/report.md. MUTANTS per module, SEED, JOBS parallel mutants.
MUTANTS ?= 15
SEED ?= 2026
JOBS ?= 1
mutation: $(STAMP)
	$(PY) tools/mutation.py --per-module $(MUTANTS) --seed $(SEED) -j $(JOBS) --out out/mutation

clean:
	rm -rf $(VENV) build dist src/*.egg-info .pytest_cache .ruff_cache .hypothesis
