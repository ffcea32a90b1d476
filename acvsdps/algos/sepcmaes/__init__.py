"""sep-CMA-ES (Ros & Hansen 2008) in the ask-evaluate-tell family: real pycma with ``CMA_diagonal=True``,
one optimiser per seed.

This module is the algorithm's registry entry; it imports neither pycma nor torch.  ``settings.py``: its
settings, their ranges, memory and cost; ``backend.py``: the strategy (the family-level
:mod:`acvsdps.algos.pycma_strategy`, shared with CMA-ES).
"""

from __future__ import annotations

from acvsdps.algos.sepcmaes.settings import DEFAULT_SEPCMAES_GENERATIONS, SEPCMAES_RANGES, SepCMAESSettings, sepcmaes_cost, sepcmaes_memory
from acvsdps.algos.settings import search_entry, search_task_defaults

# as CMA-ES's original protocol: the 2016 code's fitness 100 - sum r
ENTRY = search_entry("sepcmaes", "sep-CMA-ES", SepCMAESSettings, "SepCMAES", generations=DEFAULT_SEPCMAES_GENERATIONS,
                     popsize="pycma's floor(4 + 3 ln n)", original={"fitness": "undiscounted"}, memory=sepcmaes_memory, cost=sepcmaes_cost,
                     task_defaults=search_task_defaults)

__all__ = ["ENTRY", "SEPCMAES_RANGES", "SepCMAESSettings", "sepcmaes_memory"]
