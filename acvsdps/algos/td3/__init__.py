"""TD3 (Fujimoto, van Hoof & Meger 2018): twin critics, clipped double Q, delayed actor and target updates, target
policy smoothing.  The registry entry (no torch, no numba); ``settings.py``, ``backend.py`` (the update, stated),
``engines.py`` (its torch form, autograd) and ``kernels.py`` (its numba form)."""

from __future__ import annotations

from acvsdps.algos.settings import offpolicy_entry
from acvsdps.algos.td3.settings import DEFAULT_TD3_BUDGET, TD3_RANGES, TD3Settings, td3_cost, td3_memory

ENTRY = offpolicy_entry(
    "td3", "TD3", TD3Settings, "TD3", default_budget=DEFAULT_TD3_BUDGET, memory=td3_memory, cost=td3_cost, terminal_mask_default="on",
    # sfujim/TD3's current defaults (main.py:41,45; TD3.py:83,87): batch 256, Adam 3e-4, 25,000 random steps
    protocols={"paper": {}, "original": {"batch_size": 256, "actor_lr": 3e-4, "critic_lr": 3e-4, "random_steps": 25_000, "learning_starts": 25_000}},
    presets={"zoo": "acvsdps.algos.td3.settings:zoo_settings"},
)  # fmt: skip

__all__ = ["ENTRY", "TD3_RANGES", "TD3Settings", "td3_memory"]
