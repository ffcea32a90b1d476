"""sep-CMA-ES (Ros & Hansen 2008) in the ask-evaluate-tell family: real pycma with ``CMA_diagonal=True``,
one optimiser per seed.

This module is the algorithm's registry entry; it imports neither pycma nor torch.  ``settings.py``: its
settings, their ranges, memory and cost; ``backend.py``: the strategy (the family-level
:mod:`acvsdps.algos.pycma_strategy`, shared with CMA-ES).
"""

from __future__ import annotations

from acvsdps.algos.sepcmaes.settings import DEFAULT_SEPCMAES_GENERATIONS, SEPCMAES_RANGES, SepCMAESSettings, sepcmaes_cost, sepcmaes_memory
from acvsdps.algos.settings import (
    CONTROLLER_FLAGS,
    CONTROLLER_GRID,
    CONTROLLER_NEUTRAL,
    EVAL_EPISODES_FLAG,
    EVAL_EVERY_FLAG,
    generations_flag,
    popsize_flag,
    search_task_defaults,
)
from acvsdps.core.registry import Algorithm, register

ENTRY = register(
    Algorithm(
        name="sepcmaes",
        display="sep-CMA-ES",
        backend="acvsdps.algos.sepcmaes.backend:SepCMAES",
        settings=SepCMAESSettings,
        protocols={
            "paper": {},
            # as CMA-ES's (spec §4, the 2016 code): undiscounted fitness 100 - sum r, softplus, a linear output
            "original": {"fitness": "undiscounted", "activation": "softplus", "actor_output": "linear"},
        },
        default_budget=None,  # 200 generations (SepCMAESSettings.generations)
        paper_phase="eval",
        episodes={"paper": "mean", "train": "candidates", "eval": "mean", "candidates": "candidates", "mean": "mean"},
        memory=sepcmaes_memory,
        cost=sepcmaes_cost,
        # added after runs were published (the controller): left out of the configuration's hash at these values
        id_neutral=CONTROLLER_NEUTRAL,
        grid_settings=CONTROLLER_GRID,
        flags=(generations_flag(DEFAULT_SEPCMAES_GENERATIONS), popsize_flag("pycma's floor(4 + 3 ln n)"), EVAL_EVERY_FLAG, EVAL_EPISODES_FLAG,
               *CONTROLLER_FLAGS),
        budget_flag=True,
        task_defaults=search_task_defaults,
        budget_note=f", {DEFAULT_SEPCMAES_GENERATIONS} generations",
    )
)

__all__ = ["ENTRY", "SEPCMAES_RANGES", "SepCMAESSettings", "sepcmaes_memory"]
