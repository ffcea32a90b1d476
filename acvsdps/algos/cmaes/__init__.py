"""CMA-ES (spec §4) in the ask-evaluate-tell family: real pycma, one optimiser per seed.

This module is the algorithm's registry entry; it imports neither pycma nor torch.
``settings.py``: its settings, their ranges, pycma's options, memory and cost; ``backend.py``: the
strategy over pycma (:class:`~acvsdps.algos.cmaes.backend.PycmaStrategy`); ``state.py``: pycma's
optimiser captured and restored for checkpoints.
"""

from __future__ import annotations

from acvsdps.algos.cmaes.settings import (
    CMAES_RANGES,
    DEFAULT_CMAES_GENERATIONS,
    CMAESSettings,
    check_cmaes_spec,
    cmaes_cost,
    cmaes_memory,
    cmaes_options,
    default_popsize,
)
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
from acvsdps.core.registry import Algorithm, Flag, register

ENTRY = register(
    Algorithm(
        name="cmaes",
        display="CMA-ES",
        backend="acvsdps.algos.cmaes.backend:CMAES",
        settings=CMAESSettings,
        protocols={
            "paper": {},
            # spec §4, the 2016 code: undiscounted fitness 100 - sum r, softplus, a linear output
            "original": {"fitness": "undiscounted", "activation": "softplus", "actor_output": "linear"},
        },
        default_budget=None,  # 200 generations (CMAESSettings.generations)
        paper_phase="eval",
        episodes={"paper": "mean", "train": "candidates", "eval": "mean", "candidates": "candidates", "mean": "mean"},
        memory=cmaes_memory,
        cost=cmaes_cost,
        spec_check=check_cmaes_spec,
        # added after runs were published: left out of the configuration's hash at these values
        id_neutral={**CONTROLLER_NEUTRAL, "diagonal": False, "critic_runs": 0, "ranker": "critic", "episodes_per_candidate": 1, "eval_episodes": 0,
                    "eval_every": 0},
        grid_settings=CONTROLLER_GRID,
        flags=(
            generations_flag(DEFAULT_CMAES_GENERATIONS),
            popsize_flag("pycma's floor(4 + 3 ln n)"),
            Flag("diagonal", "--cma-diagonal", kind="switch",
                 train="{only}: pycma's separable CMA-ES (diagonal covariance, CMA_diagonal=True; linear memory, for large actors). [default: full covariance]",
                 sweep="{algo} jobs: pycma's separable CMA-ES (diagonal covariance). [default: full covariance]"),
            EVAL_EVERY_FLAG,
            EVAL_EPISODES_FLAG, *CONTROLLER_FLAGS,
        ),  # fmt: skip
        budget_flag=True,
        task_defaults=search_task_defaults,
        budget_note=f", {DEFAULT_CMAES_GENERATIONS} generations",
    )
)

__all__ = ["CMAES_RANGES", "CMAESSettings", "ENTRY", "cmaes_memory", "cmaes_options", "default_popsize"]
