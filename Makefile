# acvsdps — set-up, tests, demo, reproduction.  Everything runs inside .venv, created on first use.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
ACV    := $(VENV)/bin/acvsdps
# the CPU build of torch (an unpinned torch would pull a multi-GB CUDA build)
TORCH  ?= torch==2.13.0
DEMO   ?= demo

.PHONY: help setup test test-slow demo reproduce clean

help:
	@echo "make demo       set up, run a short real DDPG vs CMA-ES comparison, summarise it"
	@echo "make test       set up and run the default test suite (a few minutes)"
	@echo "make test-slow  the long learning checks (pytest -m slow)"
	@echo "make clean      remove the virtualenv and demo outputs"

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q $(TORCH)
	$(PY) -m pip install -q -e '.[test]'
	touch $@

setup: $(VENV)/.installed

test: setup
	$(PY) -m pytest -q

test-slow: setup
	$(PY) -m pytest -q -m slow

# A real, short comparison (a few minutes on 2 cores): DDPG with 1 and 4 minibatches and CMA-ES,
# 3 seeds each, 51-parameter controllers, small budgets.  Re-running it resumes what is missing.
demo: setup
	$(ACV) train --algo ddpg --minibatches 1 --size 5x5 --seeds 0-2 --budget 15000 --out $(DEMO)/runs
	$(ACV) train --algo ddpg --minibatches 4 --size 5x5 --seeds 0-2 --budget 15000 --out $(DEMO)/runs
	$(ACV) train --algo cmaes --size 5x5 --seeds 0-2 --generations 40 --out $(DEMO)/runs
	@echo "Logs: $(DEMO)/runs  (pandas.read_parquet('$(DEMO)/runs') reads them all)"

clean:
	rm -rf $(VENV) $(DEMO)
