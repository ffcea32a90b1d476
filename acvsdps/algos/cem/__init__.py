"""CEM (the cross-entropy method of CEM-RL, Pourchot & Sigaud 2019) in the ask-evaluate-tell family.

This module is the algorithm's registry entry; it imports neither torch nor numba.  ``settings.py``: its
settings, their ranges, memory and cost; ``backend.py``: the strategy (CEM-RL's ``sepCEM``).
"""

from __future__ import annotations

from acvsdps.algos.cem.settings import CEM_RANGES, DEFAULT_CEM_GENERATIONS, CEMSettings, cem_cost, cem_memory
from acvsdps.algos.settings import CONTROLLER_FLAGS, CONTROLLER_GRID, CONTROLLER_NEUTRAL, EVAL_EPISODES_FLAG, EVAL_EVERY_FLAG, generations_flag, popsize_flag
from acvsdps.core.registry import Algorithm, register

ENTRY = register(
    Algorithm(
        name="cem",
        display="CEM",
        backend="acvsdps.algos.cem.backend:CEM",
        settings=CEMSettings,
        protocols={
            "paper": {},
            # the 2016 code's controller (spec §4, as CMA-ES's original protocol); the fitness is already undiscounted
            "original": {"activation": "softplus", "actor_output": "linear"},
        },
        default_budget=None,  # 200 generations (CEMSettings.generations)
        paper_phase="eval",
        episodes={"paper": "mean", "train": "candidates", "eval": "mean", "candidates": "candidates", "mean": "mean"},
        memory=cem_memory,
        cost=cem_cost,
        # added after runs were published (the controller): left out of the configuration's hash at these values
        id_neutral=CONTROLLER_NEUTRAL,
        grid_settings=CONTROLLER_GRID,
        flags=(generations_flag(DEFAULT_CEM_GENERATIONS), popsize_flag("10"), EVAL_EVERY_FLAG, EVAL_EPISODES_FLAG, *CONTROLLER_FLAGS),
        budget_flag=True,
        budget_note=f", {DEFAULT_CEM_GENERATIONS} generations",
    )
)

__all__ = ["CEMSettings", "CEM_RANGES", "ENTRY", "cem_memory"]
