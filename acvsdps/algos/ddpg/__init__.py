"""DDPG (spec §3) in the off-policy actor-critic family.

This module is the algorithm's registry entry; it imports neither torch nor numba.  ``settings.py``:
its settings, their ranges, the memory and cost of a job; ``backend.py``: its networks and update on
the family's loop.
"""

from __future__ import annotations

from acvsdps.algos.ddpg.settings import DDPG_RANGES, DEFAULT_DDPG_BUDGET, DDPGSettings, ddpg_cost, ddpg_memory
from acvsdps.algos.settings import offpolicy_entry

ENTRY = offpolicy_entry(
    "ddpg", "DDPG", DDPGSettings, "DDPG", default_budget=DEFAULT_DDPG_BUDGET, memory=ddpg_memory, cost=ddpg_cost, terminal_mask_default="off",
    warm_up="acvsdps.algos.ddpg.kernels:warm_up",  # its batch-norm and gradient-free actor variants too
    # spec §3, the 2016 code: softplus, a linear actor output with inverting gradients, swapped rates
    protocols={"paper": {}, "original": {"activation": "softplus", "actor_output": "linear", "inverting_gradients": True, "critic_lr": 0.01,
                                         "actor_lr": 0.005}},
    # added after runs were published (with the family's): left out of the configuration's hash at these values
    id_neutral={"random_steps": 0, "sigma_schedule": True, "clip_actions": False, "eval_episodes": 0, "optimizer": "adam", "actor_update": "gradient",
                "actor_popsize": 10, "batch_norm": False},
    presets={"zoo": "acvsdps.algos.ddpg.settings:zoo_settings"},
)  # fmt: skip

__all__ = ["DDPG_RANGES", "DDPGSettings", "ENTRY", "ddpg_memory"]
