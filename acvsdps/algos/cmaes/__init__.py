"""CMA-ES (spec §4) in the ask-evaluate-tell family: real pycma, one optimiser per seed.

This module is the algorithm's registry entry; it imports neither pycma nor torch.
``settings.py``: its settings, their ranges, pycma's options, memory and cost; ``backend.py``: the
strategy over pycma (:class:`~acvsdps.algos.cmaes.backend.PycmaStrategy`); ``state.py``: pycma's
optimiser captured and restored for checkpoints.
"""

from __future__ import annotations

from acvsdps.algos.cmaes.settings import CMAES_RANGES, DEFAULT_CMAES_GENERATIONS, CMAESSettings, check_cmaes_spec, cmaes_cost, cmaes_memory
from acvsdps.algos.settings import search_entry, search_task_defaults
from acvsdps.core.registry import Flag

DIAGONAL_FLAG = Flag("diagonal", "--cma-diagonal", kind="switch",
    train="{only}: pycma's separable CMA-ES (diagonal covariance, CMA_diagonal=True; linear memory, for large actors). [default: full covariance]",
    sweep="{algo} jobs: pycma's separable CMA-ES (diagonal covariance). [default: full covariance]")  # fmt: skip

# the original protocol (spec §4, the 2016 code) ranks by the fitness 100 - sum r; the id_neutral settings came after runs were published
ENTRY = search_entry("cmaes", "CMA-ES", CMAESSettings, "CMAES", generations=DEFAULT_CMAES_GENERATIONS, popsize="pycma's floor(4 + 3 ln n)",
                     flags=(DIAGONAL_FLAG,), original={"fitness": "undiscounted"}, memory=cmaes_memory, cost=cmaes_cost, spec_check=check_cmaes_spec,
                     id_neutral={"diagonal": False, "critic_runs": 0, "ranker": "critic", "episodes_per_candidate": 1, "eval_episodes": 0, "eval_every": 0},
                     task_defaults=search_task_defaults)  # fmt: skip

__all__ = ["CMAES_RANGES", "CMAESSettings", "ENTRY", "cmaes_memory"]
