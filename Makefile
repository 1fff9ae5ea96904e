# quadlab: the two commands of the README.
#   make run   the paper's case study end to end (figures, animations, exports in out/)
#   make test  the whole test suite (lint, types, unit and property tests, browser, notebooks via nbval)
#   make test-fast  the edit-test loop: no browser, Dask-cluster, Octave, notebook or Drake flight tests
#   make lab   JupyterLab on notebooks/ (localhost, with its token) and the project's kernel
#   make html  the notebooks executed and exported to build/html/, widgets drawn offline (snapshots)
# Each creates .venv and installs the package into it on first use.

PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp

.PHONY: run test test-fast lint bench lab html clean-venv

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/quadlab mission --out out

test: lint
	$(BIN)/python -m pytest

# ruff over the whole tree, mypy over the discrete core (pyproject.toml holds both configurations)
lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/mypy

test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 -m "not (browser or cluster or octave or drake or notebook)" tests quadlab

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_startup.py
	$(BIN)/python benchmarks/bench_environment.py
	$(BIN)/python benchmarks/bench_environment_graph.py
	$(BIN)/python benchmarks/bench_synthesis.py
	$(BIN)/python benchmarks/bench_automaton.py
	$(BIN)/python benchmarks/bench_probabilistic.py
	$(BIN)/python benchmarks/bench_simulation.py
	$(BIN)/python benchmarks/bench_campaign.py
	$(BIN)/python benchmarks/bench_persistent.py
	$(BIN)/python benchmarks/bench_team.py
	$(BIN)/python benchmarks/bench_team_flight.py
	$(BIN)/python benchmarks/bench_camera.py

NB_STAMP := $(VENV)/.notebook-stamp

$(NB_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[notebook]'
	$(BIN)/python -m ipykernel install --sys-prefix --name python3 --display-name "Python 3 (quadlab)"
	touch $(NB_STAMP)

# The kernel spec goes into the venv (--sys-prefix), not the user's account; the
# server listens on localhost only and keeps the token it prints in its URL.
# Kernels talk to the server (lab) or to the exporter (html) over Unix sockets
# (ZeroMQ's IPC transport, KernelManager.transport=ipc) in a private folder, so
# no kernel port is open and Jupyter has no reason to print its "Kernel is
# running over TCP without encryption" warning.
lab: $(NB_STAMP)
	$(BIN)/jupyter lab --ServerApp.ip=127.0.0.1 --KernelManager.transport=ipc --ServerApp.root_dir=notebooks $(if $(filter 0,$(shell id -u)),--allow-root)

# Pages in build/html/; the widget manager is fetched once with npm into build/html/_static/.
# The pages make no network request; their widgets are saved snapshots (each page says so).
html: $(NB_STAMP)
	$(BIN)/python -m quadlab.viz.notebook --out build/html notebooks/*.ipynb

clean-venv:
	rm -rf $(VENV)
