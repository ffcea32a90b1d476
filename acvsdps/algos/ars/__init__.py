"""ARS, Augmented Random Search (Mania, Guy & Recht 2018) in the ask-evaluate-tell family: V1, V1-t, V2, V2-t.

This module is the algorithm's registry entry; it imports neither torch nor numba.
``settings.py``: its settings, their ranges, memory and cost; ``backend.py``: the strategy
(:class:`~acvsdps.algos.ars.backend.ARSStrategy`, V2's state normalisation folded into each controller's
first layer) and the family subclass.
"""

from __future__ import annotations

from acvsdps.algos.ars.settings import ARS_RANGES, DEFAULT_ARS_GENERATIONS, ARSSettings, ars_cost, ars_memory
from acvsdps.algos.settings import CONTROLLER_FLAGS, CONTROLLER_GRID, CONTROLLER_NEUTRAL, EVAL_EPISODES_FLAG, EVAL_EVERY_FLAG, generations_flag
from acvsdps.core.registry import Algorithm, register

ENTRY = register(
    Algorithm(
        name="ars",
        display="ARS",
        backend="acvsdps.algos.ars.backend:ARS",
        settings=ARSSettings,
        protocols={
            "paper": {},
            # the acvsdps paper's original protocol (spec §4, the 2016 code): softplus, a linear output; ARS's fitness is undiscounted in both
            "original": {"activation": "softplus", "actor_output": "linear"},
        },
        default_budget=None,  # 1000 generations (ARSSettings.generations)
        paper_phase="eval",
        episodes={"paper": "mean", "train": "candidates", "eval": "mean", "candidates": "candidates", "mean": "mean"},
        label_settings=(("version", "{}"),),
        memory=ars_memory,
        cost=ars_cost,
        # added after runs were published (the controller): left out of the configuration's hash at these values
        id_neutral=CONTROLLER_NEUTRAL,
        grid_settings=CONTROLLER_GRID,
        flags=(generations_flag(DEFAULT_ARS_GENERATIONS), EVAL_EVERY_FLAG, EVAL_EPISODES_FLAG, *CONTROLLER_FLAGS),
        budget_flag=True,
        presets={"zoo": "acvsdps.algos.ars.settings:zoo_settings"},
        budget_note=f", {DEFAULT_ARS_GENERATIONS} generations",
    )
)

__all__ = ["ARS_RANGES", "ARSSettings", "ENTRY", "ars_memory"]
