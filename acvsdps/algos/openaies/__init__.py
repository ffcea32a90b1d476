"""OpenAI-ES (Salimans et al. 2017) in the ask-evaluate-tell family.

This module is the algorithm's registry entry; it imports neither torch nor numba.  ``settings.py``: its
settings, their ranges, memory and cost; ``backend.py``: the strategy (mirrored sampling, centred ranks,
Adam with weight decay).
"""

from __future__ import annotations

from acvsdps.algos.openaies.settings import DEFAULT_OPENAIES_GENERATIONS, OPENAIES_RANGES, OpenAIESSettings, openaies_cost, openaies_memory
from acvsdps.algos.settings import CONTROLLER_FLAGS, CONTROLLER_GRID, CONTROLLER_NEUTRAL, EVAL_EPISODES_FLAG, EVAL_EVERY_FLAG, generations_flag, popsize_flag
from acvsdps.core.registry import Algorithm, register

ENTRY = register(
    Algorithm(
        name="openaies",
        display="OpenAI-ES",
        backend="acvsdps.algos.openaies.backend:OpenAIES",
        settings=OpenAIESSettings,
        protocols={
            "paper": {},
            # the 2016 code's controller (spec §4, as CMA-ES's original protocol); the fitness is already undiscounted
            "original": {"activation": "softplus", "actor_output": "linear"},
        },
        default_budget=None,  # 200 generations (OpenAIESSettings.generations)
        paper_phase="eval",
        episodes={"paper": "mean", "train": "candidates", "eval": "mean", "candidates": "candidates", "mean": "mean"},
        memory=openaies_memory,
        cost=openaies_cost,
        # added after runs were published (the controller): left out of the configuration's hash at these values
        id_neutral=CONTROLLER_NEUTRAL,
        grid_settings=CONTROLLER_GRID,
        flags=(generations_flag(DEFAULT_OPENAIES_GENERATIONS), popsize_flag("the even number at or above floor(4 + 3 ln n)"),
               EVAL_EVERY_FLAG, EVAL_EPISODES_FLAG, *CONTROLLER_FLAGS),
        budget_flag=True,
        budget_note=f", {DEFAULT_OPENAIES_GENERATIONS} generations",
    )
)

__all__ = ["ENTRY", "OPENAIES_RANGES", "OpenAIESSettings", "openaies_memory"]
