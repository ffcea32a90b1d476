# acvsdps — set-up, tests, demo, reproduction.  Everything runs inside .venv, created on first use.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
ACV    := $(VENV)/bin/acvsdps
# the CPU build of torch (an unpinned torch would pull a multi-GB CUDA build)
TORCH  ?= torch==2.13.0
DEMO   ?= demo
DEMO_SEEDS ?= 0-4

.PHONY: help setup test test-slow demo reproduce bench bench-quick clean

help:
	@echo "make demo       set up, run the paper's whole grid at the paper's budgets on 5 seeds, report it (about 4 minutes)"
	@echo "make test       set up and run the default test suite (a few minutes)"
	@echo "make test-slow  the long checks (pytest -m slow): learning, 28 real kill trials, sweeps stopped by signals (about 10 minutes)"
	@echo "make reproduce  the paper's full grid on 10 seeds, figures and report into docs/results (minutes)"
	@echo "make bench      acvsdps beside Stable-Baselines3 and pycma, same settings (installs the bench extra; ~8 min)"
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

# The real thing, smaller: the paper's whole grid (DDPG 1 and 4 minibatches, CMA-ES; 51 and 281 parameters)
# at the paper's budgets (DDPG 200,000 interactions, CMA-ES 200 generations) on DEMO_SEEDS seeds (5: the
# fewest the report tests the paper's claims on); ends in a report.  About 4 minutes on 2 cores from a fresh
# clone, set-up and the first compilation of the kernels included.  Re-running resumes.
demo: setup
	$(ACV) sweep --algos ddpg,cmaes --minibatches 1,4 --sizes 5x5,20x10 --seeds $(DEMO_SEEDS) --out $(DEMO)/runs
	$(ACV) report $(DEMO)/runs --out $(DEMO)/report
	@echo "Report: $(DEMO)/report/report.md and $(DEMO)/report/report.html"

# The paper's full grid at the paper's budgets (10 seeds; about 6 minutes on 2 cores), then figures and report.
# Jobs of 5 seeds balance the two cores better; a seed's results do not depend on the seeds beside it.
RUNS ?= runs
RESULTS ?= docs/results
reproduce: setup
	$(ACV) sweep --algos ddpg,cmaes --minibatches 1,4 --sizes 5x5,20x10 --seeds 0-9 --seeds-per-job 5 --out $(RUNS)
	$(ACV) plot $(RUNS) --out $(RESULTS)/figures
	$(ACV) report $(RUNS) --out $(RESULTS)

# acvsdps beside Stable-Baselines3 DDPG and pycma, same settings, one core each (docs/performance.md).
$(VENV)/.bench: $(VENV)/.installed
	$(PY) -m pip install -q -e '.[test,bench]'
	touch $@

bench: $(VENV)/.bench
	$(ACV) bench --json bench.json

bench-quick: $(VENV)/.bench
	$(ACV) bench --quick

clean:
	rm -rf $(VENV) $(DEMO)
