"""SAC (Haarnoja et al. 2018, "Soft Actor-Critic Algorithms and Applications": twin critics, a tanh-squashed
Gaussian policy, the entropy temperature tuned automatically) in the off-policy actor-critic family.

This module is the algorithm's registry entry; it imports neither torch nor numba.  ``settings.py``: its
settings, their ranges, the memory and cost of a job; ``backend.py``: its networks and update on the
family's loop; ``engines.py``: its learners on each engine (the torch engine's update its readable form); ``kernels.py``: its
numba update.
"""

from __future__ import annotations

from acvsdps.algos.sac.settings import DEFAULT_SAC_BUDGET, SAC_RANGES, SACSettings, sac_cost, sac_memory
from acvsdps.algos.settings import offpolicy_entry

ENTRY = offpolicy_entry("sac", "SAC", SACSettings, "SAC", default_budget=DEFAULT_SAC_BUDGET, memory=sac_memory, cost=sac_cost,
                        terminal_mask_default="on", presets={"zoo": "acvsdps.algos.sac.settings:zoo_settings"})

__all__ = ["ENTRY", "SAC_RANGES", "SACSettings", "sac_memory"]
