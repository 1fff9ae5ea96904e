# quadlab: the two commands of the README.
#   make run   the paper's case study end to end (figures, animations, exports in out/)
#   make test  the whole test suite (unit tests, property tests, notebooks via nbval)
# Each creates .venv and installs the package into it on first use.

PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp

.PHONY: run test bench clean-venv

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/quadlab mission --out out

test: $(STAMP)
	$(BIN)/python -m pytest

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_environment_graph.py
	$(BIN)/python benchmarks/bench_synthesis.py
	$(BIN)/python benchmarks/bench_automaton.py
	$(BIN)/python benchmarks/bench_simulation.py

clean-venv:
	rm -rf $(VENV)
