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
	@echo "make reproduce  the paper's full grid, figures and report (about an hour)"
	@echo "make clean      remove the virtualenv and demo outputs"

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q $(TORCH)
	$(PY) -m pip install -q -e '.[test]'
	touch $@

setup: $(VENV)/.installed

test: setup
	$(PY) -m pytest -q

test-slow: setup
	$(PY) -m pytest -q -m slow

# A real, short comparison (a few minutes on 2 cores): DDPG with 1 and 4 minibatches and CMA-ES,
# 5 seeds each, 51-parameter controllers, small budgets; ends in a report.  Re-running resumes.
demo: setup
	$(ACV) sweep --algos ddpg,cmaes --minibatches 1,4 --sizes 5x5 --seeds 0-4 --budget-ddpg 15000 --generations 40 --out $(DEMO)/runs
	$(ACV) report $(DEMO)/runs --out $(DEMO)/report
	@echo "Report: $(DEMO)/report/report.md and $(DEMO)/report/report.html"

# The paper's full grid at the paper's budgets (10 seeds; about an hour on 2 cores), then figures and report.
RUNS ?= runs
RESULTS ?= docs/results
reproduce: setup
	$(ACV) sweep --algos ddpg,cmaes --minibatches 1,4 --sizes 5x5,20x10 --seeds 0-9 --out $(RUNS)
	$(ACV) plot $(RUNS) --out $(RESULTS)/figures
	$(ACV) report $(RUNS) --out $(RESULTS)

clean:
	rm -rf $(VENV) $(DEMO)
