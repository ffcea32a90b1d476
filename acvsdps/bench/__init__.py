"""``acvsdps bench``: acvsdps's speed beside the peers', one process on one core each.

Two studies:

* the **comparison** (:func:`run_bench`): for each configuration of the paper's grid (DDPG 5x5 / 20x10
  with 1 / 4 minibatches, CMA-ES 5x5 / 20x10) and of its successors (TD3, SAC, ARS, sep-CMA-ES, CEM,
  OpenAI-ES, 5x5), acvsdps's interactions/s beside a peer's, both run in fresh single-threaded
  subprocesses, with their peak resident memory.  The DDPG, TD3 and SAC peers are Stable-Baselines3's,
  the ARS peer sb3-contrib's, the CMA-ES and sep-CMA-ES peers pycma with a plain Python episode loop, the
  CEM and OpenAI-ES peers a few lines of NumPy with the same loop; all on the same mountain car
  (:mod:`acvsdps.bench.peers`).
* the **CMA-ES scaling** (:func:`run_cma_scaling`): time per generation and peak memory of pycma for
  actors of about 51, 281, 1k, 5k and 20k parameters, full and diagonal covariance, ask+tell alone and
  acvsdps's CMA-ES with its rollouts, each measurement in a subprocess with a time and memory limit.

acvsdps is measured only through its stable entry points, :func:`acvsdps.config.make_spec` and
:func:`acvsdps.run.runner.train` (the comparison) or the backend protocol (the scaling study), so that
whatever engine those run is what gets measured.  Interactions are counted as acvsdps counts them
(``RunSummary.env_steps`` summed over seeds: DDPG every training step; CMA-ES every step of every
candidate episode); interactions/s = interactions / wall time of the timed part.

The modules (no import cycle among them: none reads a name from this ``__init__``):

* :mod:`acvsdps.bench.compare`: the comparison: its configurations and budgets, :func:`run_bench`, the
  table, the JSON;
* :mod:`acvsdps.bench.scaling`: the CMA-ES scaling study: :func:`run_cma_scaling`, its rows and table;
* :mod:`acvsdps.bench.child`: the child side of every measurement (:func:`child_main`, ``python -m
  acvsdps.bench TASK``) and the parent's end (:func:`run_child`: the subprocess, its limits, its report);
* :mod:`acvsdps.bench.output`: what both studies share on their way out (the ``--json`` check, the console);
* :mod:`acvsdps.bench.peers`: the peers; :mod:`acvsdps.bench.executors`: local vs Ray executors.

Scripts beside them, each run as ``python -m acvsdps.bench.NAME`` and imported by nothing else:
:mod:`acvsdps.bench.compare_runs` (did learning change? two runs folders of the same grid compared
statistically), :mod:`acvsdps.bench.learning` (does it learn? a runs folder summarised) and
:mod:`acvsdps.bench.ddpg_scaling` (DDPG's cost per learner-step by seeds, actor size and minibatches, both
engines; ``docs/performance.md``), as is :mod:`acvsdps.bench.stats` (``make bench-stats``).

This ``__init__`` holds no code: it re-exports the public names of compare, scaling and child, so that
``acvsdps.bench.run_bench`` and the like keep their old address.
"""

from acvsdps.bench.child import ChildResult, acvsdps_spec, child_main, measure_acvsdps, measure_cma_asktell, measure_cma_rollout, run_child
from acvsdps.bench.compare import (
    BENCH_SETTINGS,
    CHILD_TIMEOUT,
    CONFIGS,
    FULL,
    JSON_KEYS,
    PEERS,
    PYCMA_PEER,
    QUICK,
    SB3_PEER,
    BenchConfig,
    Budgets,
    Row,
    bench_spec,
    check_extra,
    print_bench_table,
    run_bench,
    select_configs,
    tasks,
)
from acvsdps.bench.scaling import SCALING_SIZES, print_scaling_table, run_cma_scaling, scaling_row

__all__ = [
    # the comparison
    "BENCH_SETTINGS",
    "BenchConfig",
    "Budgets",
    "CHILD_TIMEOUT",
    "CONFIGS",
    "FULL",
    "JSON_KEYS",
    "PEERS",
    "PYCMA_PEER",
    "QUICK",
    "Row",
    "SB3_PEER",
    "bench_spec",
    "check_extra",
    "print_bench_table",
    "run_bench",
    "select_configs",
    "tasks",
    # the CMA-ES scaling study
    "SCALING_SIZES",
    "print_scaling_table",
    "run_cma_scaling",
    "scaling_row",
    # the child processes
    "ChildResult",
    "acvsdps_spec",
    "child_main",
    "measure_acvsdps",
    "measure_cma_asktell",
    "measure_cma_rollout",
    "run_child",
]
