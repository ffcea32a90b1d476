"""CEM (the cross-entropy method of CEM-RL, Pourchot & Sigaud 2019) in the ask-evaluate-tell family.

This module is the algorithm's registry entry; it imports neither torch nor numba.  ``settings.py``: its
settings, their ranges, memory and cost; ``backend.py``: the strategy (CEM-RL's ``sepCEM``).
"""

from __future__ import annotations

from acvsdps.algos.cem.settings import CEM_NEUTRAL, CEM_RANGES, DEFAULT_CEM_GENERATIONS, CEMSettings, cem_cost, cem_memory
from acvsdps.algos.settings import search_entry

ENTRY = search_entry("cem", "CEM", CEMSettings, "CEM", generations=DEFAULT_CEM_GENERATIONS, popsize="10", memory=cem_memory, cost=cem_cost,
                     id_neutral=CEM_NEUTRAL)

__all__ = ["CEMSettings", "CEM_RANGES", "ENTRY", "cem_memory"]
