# acvsdps — set-up, tests, demo, reproduction.  Everything runs inside .venv, created on first use.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
ACV    := $(VENV)/bin/acvsdps
# the CPU build of torch (an unpinned torch would pull a multi-GB CUDA build)
TORCH  ?= torch==2.13.0
DEMO   ?= demo
DEMO_SEEDS ?= 0-4
# the default suite runs its test files on this many processes (pytest-xdist; 0: one process)
TEST_WORKERS ?= 2
# Python's bytecode cache stays on for everything make runs: some containers set PYTHONDONTWRITEBYTECODE=1,
# and then every process (each CLI call, sweep worker and Ray worker) compiles the package again and pytest
# rewrites every test file's asserts again in each of its workers (collection 9 s instead of 5.5 s here)
unexport PYTHONDONTWRITEBYTECODE

.PHONY: help setup compile lint test test-slow demo reproduce reproduce-decided reproduce-tasks reproduce-algorithms reproduce-factors bench bench-quick bench-ray bench-stats clean

help:
	@echo "make demo       set up, run the paper's whole grid at the paper's budgets on 5 seeds, report it (about 5 1/2 to 7 minutes from a fresh clone, set-up included; the set-up compiles nothing)"
	@echo "make lint       ruff, the layers' import contracts (import-linter) and the import-cycle check (tests/check_cycles.py); part of make test"
	@echo "make test       set up with the test extra, compile every kernel, lint and run the default suite (about 4 to 6 minutes on 2 cores, set-up excluded; TEST_WORKERS=0: one process)"
	@echo "make test-slow  the long checks (pytest -m slow): learning, 28 real kill trials, sweeps stopped by signals (about 10 minutes)"
	@echo "make reproduce  the paper's full grid on 10 seeds, figures and report into docs/results (minutes)"
	@echo "make reproduce-decided  the paper's grid with seeds added until each claim's comparison is decided (sequential test, 5 seeds a round from 0-4 to at most 30), report into docs/results/decided"
	@echo "make reproduce-tasks  DDPG and CMA-ES on gym:Pendulum-v1 (10 seeds) and gym:Swimmer-v5 (5 seeds), report into docs/results/tasks (installs the mujoco extra; about 6 minutes)"
	@echo "make reproduce-algorithms  TD3, SAC, sep-CMA-ES, CEM, ARS, OpenAI-ES beside DDPG and CMA-ES: defaults, zoo presets, ARS on Swimmer; reports into docs/results/algorithms (installs the mujoco extra)"
	@echo "make reproduce-factors  the factor ladder (docs/factors.md): every rung of the study factors on 10 seeds at the paper's budgets, report into docs/results/factors"
	@echo "make bench      acvsdps beside Stable-Baselines3 and pycma, same settings (installs the bench extra; ~8 min)"
	@echo "make bench-ray  sweep's Ray executor beside the local one on this machine: wall time, bytes per job, identical logs (~8 min)"
	@echo "make bench-stats  are the report's statistics right? 4,000 simulated comparisons per scenario, censored as the paper's grid: the sequential test's false positives (tested against alpha) and power, fixed-n power, the closed form (docs/results/stats; ~5 min)"
	@echo "make clean      remove the virtualenv and demo outputs"

# What a run needs (the demo, the reproductions): the CPU build of torch first, then the package, no extra.  pip
# writes no bytecode (--no-compile: its serial byte-compiling of torch's, pandas', scipy's... whole trees took about
# 35 of the set-up's 70 s here); Python writes it for the modules a run imports, on first import (about 7 s).
$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --no-compile $(TORCH)
	$(PY) -m pip install -q --no-compile -e .
	touch $@

# The test extra (pytest, hypothesis, gymnasium, Stable-Baselines3, Ray, ruff, import-linter): make test and make lint
# only.  Then the whole environment's bytecode, on every core (compileall -j 0), so that the suite's processes do not
# each compile the same libraries on first import (torch's one file of Python 3.12 syntax left out).  Bytecode is only
# a cache: a library file this Python cannot compile (pip skips those too) is left to be compiled, or not, on import;
# what failed is in its log.
$(VENV)/.test-extra: $(VENV)/.installed
	$(PY) -m pip install -q --no-compile -e '.[test]'
	$(PY) -m compileall -q -j 0 -x 'py312_intrinsics' $(VENV)/lib > $(VENV)/compileall.log || echo "compileall: some library files left to compile on import ($(VENV)/compileall.log)"
	touch $@

# The set-up compiles nothing: a run compiles (or loads from numba's on-disk cache, acvsdps/__pycache__/numba-<hash>)
# the kernels it runs when it first runs them, so the demo compiles DDPG's update, acting and the car's, never TD3's.
setup: $(VENV)/.installed

# Every registered algorithm's kernels at once (acvsdps.algos.warm_up), one process per core, each compiling one
# algorithm's (or the shared ones): for the test suite, whose two processes would otherwise compile the same kernels at
# once.  Its prerequisites are the modules the cache is keyed on (acvsdps._kernel_modules: the kernel modules and what
# they import), so it compiles again after a change of the kernels only.
$(VENV)/.compiled: $(VENV)/.installed $(shell $(PYTHON) -c "import sys; sys.path.insert(0, '.'); from acvsdps import _kernel_modules, PACKAGE; print(' '.join(str(p.relative_to(PACKAGE.parent)) for p in _kernel_modules(PACKAGE)))" 2>/dev/null || echo acvsdps/numerics/kernels.py)
	$(PY) -c "from acvsdps.algos import warm_up; warm_up(processes=None)"
	touch $@

compile: $(VENV)/.compiled

# ruff (pyproject.toml's [tool.ruff]), the layers' import contracts (its [tool.importlinter]; docs/design.md) and no
# import cycle, inside a layer either (tests/check_cycles.py: grimp's graph, imports inside functions counted)
lint: $(VENV)/.test-extra
	$(VENV)/bin/ruff check acvsdps tests
	$(VENV)/bin/lint-imports
	$(PY) tests/check_cycles.py

test: $(VENV)/.test-extra compile lint
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile --no-loadscope-reorder --durations=12

test-slow: $(VENV)/.test-extra compile
	$(PY) -m pytest -q -m slow

# The real thing, smaller: the paper's whole grid (DDPG 1 and 4 minibatches, CMA-ES; 51 and 281 parameters)
# at the paper's budgets (DDPG 200,000 interactions, CMA-ES 200 generations) on DEMO_SEEDS seeds (5: the
# fewest the report tests the paper's claims on); ends in a report.  One job per configuration: a DDPG job's Python
# step loop (about 20 s of its 200,000 steps) is paid once for all its seeds, and the longest job first (x4 20x10,
# 215 s) leaves the other core the rest: the sweep 270 s here, against 322 s in jobs of at most 3 seeds
# (docs/performance.md).  About 5 1/2 minutes on 2 cores from a fresh clone, set-up and the first compilation of the
# kernels included.  Re-running resumes.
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

# The paper's grid, decided (issue 21 part 5; docs/reproduce.md, docs/analysis.md "Adding seeds until decided"): the grid at
# the paper's budgets on seeds 0-4, then 5 more seeds a round to every configuration of a claim's comparison still
# undecided, to at most 30, each comparison tested after each round by the group-sequential test (error rate 0.05 over
# all the looks); the record DECIDED_RUNS/until_decided.json, then figures and report.  Resumes (complete runs are
# skipped, the decisions recomputed); the committed runs regenerate the report without running anything new.
DECIDED_RUNS ?= docs/results/decided/runs
DECIDED ?= docs/results/decided
reproduce-decided: setup
	$(ACV) sweep --study paper --seeds 0-4 --until-decided --max-seeds 30 --seeds-step 5 --seeds-per-job 5 --out $(DECIDED_RUNS)
	$(ACV) plot $(DECIDED_RUNS) --out $(DECIDED)/figures
	$(ACV) report $(DECIDED_RUNS) --out $(DECIDED)

# Does it learn beyond the mountain car? (issue 9; docs/learning.md)  DDPG and CMA-ES on Gymnasium's Pendulum-v1
# (10 seeds: DDPG 50,000 interactions; CMA-ES 100 generations of one episode per candidate, about 320,000, and
# 34 generations of three, about 330,000) and MuJoCo's Swimmer-v5 (5 seeds: DDPG 100,000; CMA-ES 30
# generations, about 520,000), then one report.  CMA-ES ranks by the task's return there (deviation 36).
TASK_RUNS ?= docs/results/tasks/runs
TASK_RESULTS ?= docs/results/tasks
$(VENV)/.mujoco: $(VENV)/.installed
	$(PY) -m pip install -q -e '.[mujoco]'
	touch $@

reproduce-tasks: $(VENV)/.mujoco
	$(ACV) sweep --algos ddpg,cmaes --envs gym:Pendulum-v1 --seeds 0-9 --seeds-per-job 5 --budget ddpg=50000 --generations 100 --out $(TASK_RUNS)
	$(ACV) train --algo cmaes --env gym:Pendulum-v1 --seeds 0-9 --generations 34 --set episodes_per_candidate=3 --out $(TASK_RUNS) --quiet
	$(ACV) sweep --algos ddpg,cmaes --envs gym:Swimmer-v5 --seeds 0-4 --budget ddpg=100000 --generations 30 --out $(TASK_RUNS)
	$(ACV) report $(TASK_RUNS) --out $(TASK_RESULTS)

# Does each of today's algorithms learn? (issue 19; docs/learning.md, "The successors")  Every algorithm at its
# defaults on the paper's car and on Gymnasium's (10 seeds); DDPG, TD3, SAC and ARS with rl-baselines3-zoo's
# settings (--preset zoo) on Pendulum-v1 and MountainCarContinuous-v0 at the zoo's budgets (ARS on Pendulum:
# 500,000 of its 2,000,000); ARS V1 and V2-t on MuJoCo's Swimmer-v5 (5 seeds, 1,000,000 interactions, the zoo's
# half).  Every run tests its policy on the same 10 fixed starts (--eval-episodes 10), at --eval-every points and
# at its end (not counted); one report per group, beside the zoo's published numbers.  The zoo runs are the zoo's
# hyperparameters on the tool's networks (5x5 controllers, the paper's 20x10 critic, tanh second layers: what
# --preset zoo gave before it gave the zoo's networks too; ZOO_TOOL_NETS keeps them, so that these configurations
# are the committed ones); ARS's step size is the zoo's learning_rate as the tool read it then.  zoo-nets: the zoo's
# whole configuration, its networks included (400x300 DDPG and TD3, 256x256 SAC), on Pendulum-v1 (about 40 minutes).
ALGO_RUNS ?= docs/results/algorithms
ALGO_SEEDS ?= 0-9
SWIMMER_SEEDS ?= 0-4
OFFPOLICY := ddpg,td3,sac
SEARCHES := cmaes,sepcmaes,cem,ars,openaies
TESTS := --eval-episodes 10
ZOO_TOOL_NETS := --sizes 5x5 --set critic_hidden=20,10 --set critic_action=hidden --set later_activation=tanh
ZOO_TOOL_ARS := --sizes 5x5 --set step_size=0.018 --set later_activation=tanh
reproduce-algorithms: setup $(VENV)/.mujoco
	$(ACV) sweep --algos $(OFFPOLICY) --envs mountaincar,gymnasium --seeds $(ALGO_SEEDS) --seeds-per-job 5 --eval-every 10000 $(TESTS) --out $(ALGO_RUNS)/defaults/runs
	$(ACV) sweep --algos $(SEARCHES) --envs mountaincar,gymnasium --seeds $(ALGO_SEEDS) --seeds-per-job 5 --eval-every 50000 $(TESTS) --out $(ALGO_RUNS)/defaults/runs
	$(ACV) sweep --algos $(OFFPOLICY) --envs gym:Pendulum-v1 --preset zoo $(ZOO_TOOL_NETS) --seeds $(ALGO_SEEDS) --seeds-per-job 5 --eval-every 2000 $(TESTS) --out $(ALGO_RUNS)/zoo/runs
	$(ACV) sweep --algos $(OFFPOLICY) --envs gym:MountainCarContinuous-v0 --preset zoo $(ZOO_TOOL_NETS) --seeds $(ALGO_SEEDS) --seeds-per-job 5 --eval-every 10000 $(TESTS) --out $(ALGO_RUNS)/zoo/runs
	$(ACV) sweep --algos ars --envs gym:Pendulum-v1,gym:MountainCarContinuous-v0 --preset zoo $(ZOO_TOOL_ARS) --seeds $(ALGO_SEEDS) --seeds-per-job 5 --eval-every 25000 $(TESTS) --out $(ALGO_RUNS)/zoo/runs
	$(ACV) sweep --algos $(OFFPOLICY) --envs gym:Pendulum-v1 --preset zoo --seeds $(ALGO_SEEDS) --seeds-per-job 5 --eval-every 2000 $(TESTS) --out $(ALGO_RUNS)/zoo-nets/runs
	$(ACV) sweep --algos ars --envs gym:Swimmer-v5 --set version=v1,v2t --controller mlp,linear --generations 500 --seeds $(SWIMMER_SEEDS) --eval-every 50000 $(TESTS) --out $(ALGO_RUNS)/swimmer/runs
	$(ACV) report $(ALGO_RUNS)/defaults/runs --study none --out $(ALGO_RUNS)/defaults
	$(ACV) report $(ALGO_RUNS)/zoo/runs --study none --out $(ALGO_RUNS)/zoo
	$(ACV) report $(ALGO_RUNS)/zoo-nets/runs --study none --out $(ALGO_RUNS)/zoo-nets
	$(ACV) report $(ALGO_RUNS)/swimmer/runs --study none --out $(ALGO_RUNS)/swimmer

# What explains DDPG's advantage? (issue 20; docs/factors.md)  The factor ladder, the study factors: each rung (CMA-ES on
# an open-loop DMP and on a linear controller, the paper's CMA-ES and DDPG, DDPG with each sample used once, with one
# sample per update, with plain SGD and with 4 minibatches per step) on FACTOR_SEEDS at the paper's budgets (DDPG
# 200,000 interactions, CMA-ES 200 generations) in one sweep (resumable), then the report: its section "What explains
# DDPG's advantage?" and the ladder figure.
# FACTOR_BUDGETS shrinks it for a check, e.g. make reproduce-factors FACTOR_SEEDS=0-1
# FACTOR_BUDGETS="--budget ddpg=3000 --generations 3" FACTOR_RUNS=/tmp/factors/runs FACTOR_RESULTS=/tmp/factors
FACTOR_RUNS ?= docs/results/factors/runs
FACTOR_RESULTS ?= docs/results/factors
FACTOR_SEEDS ?= 0-9
FACTOR_BUDGETS ?=
reproduce-factors: setup
	$(ACV) sweep --study factors --seeds $(FACTOR_SEEDS) --seeds-per-job 5 $(FACTOR_BUDGETS) --out $(FACTOR_RUNS)
	$(ACV) report $(FACTOR_RUNS) --study factors --out $(FACTOR_RESULTS)

# acvsdps beside Stable-Baselines3 DDPG and pycma, same settings, one core each (docs/performance.md).
$(VENV)/.bench: $(VENV)/.installed
	$(PY) -m pip install -q -e '.[bench]'
	touch $@

bench: $(VENV)/.bench
	$(ACV) bench --json bench.json

bench-quick: $(VENV)/.bench
	$(ACV) bench --quick

# sweep --executor ray beside the local executor: the paper's grid on 2 seeds at the paper's budgets, 3 sweeps
# each, alternately; median wall times, bytes per job, identical logs (docs/distributed.md).  Ray: the ray extra.
$(VENV)/.ray: $(VENV)/.installed
	$(PY) -m pip install -q -e '.[ray]'
	touch $@

bench-ray: $(VENV)/.ray
	$(PY) -m acvsdps.bench.executors --repeat 3 --json bench-ray.json

clean:
	rm -rf $(VENV) $(DEMO)

# Are the report's statistics right? (issue 21 part 3; docs/analysis.md, "Power and seeds needed")  Simulated comparisons
# drawn from the committed runs' sample complexity (docs/results/runs): the sequential procedure's false-positive rate
# under the null and its power under a known effect, the fixed-n tests, the bootstrap power, the closed form.
bench-stats: setup
	$(PY) -m acvsdps.bench.stats --out docs/results/stats
