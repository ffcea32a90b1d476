"""DDPG (spec §3) in the off-policy actor-critic family.

This module is the algorithm's registry entry; it imports neither torch nor numba.  ``settings.py``:
its settings, their ranges, the memory and cost of a job; ``backend.py``: its networks and update on
the family's loop.
"""

from __future__ import annotations

from ...algorithms import Algorithm, register
from ...config import DEFAULT_DDPG_BUDGET
from .settings import DDPG_RANGES, DDPGSettings, ddpg_cost, ddpg_memory

ENTRY = register(
    Algorithm(
        name="ddpg",
        display="DDPG",
        backend="acvsdps.algos.ddpg.backend:DDPG",
        settings=DDPGSettings,
        protocols={
            "paper": {},
            # spec §3, the 2016 code: softplus, a linear actor output with inverting gradients, swapped rates
            "original": {"activation": "softplus", "actor_output": "linear", "inverting_gradients": True, "critic_lr": 0.01, "actor_lr": 0.005},
        },
        default_budget=DEFAULT_DDPG_BUDGET,
        label_settings=(("minibatches", "x{}"),),
        grid_settings=("minibatches",),
        paper_phase="train",
        memory=ddpg_memory,
        cost=ddpg_cost,
        warm_up="acvsdps.algos.ddpg.kernels:warm_up",
    )
)

__all__ = ["DDPG_RANGES", "DDPGSettings", "ENTRY", "ddpg_memory"]
