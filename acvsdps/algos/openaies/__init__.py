"""OpenAI-ES (Salimans et al. 2017) in the ask-evaluate-tell family.

This module is the algorithm's registry entry; it imports neither torch nor numba.  ``settings.py``: its
settings, their ranges, memory and cost; ``backend.py``: the strategy (mirrored sampling, centred ranks,
Adam with weight decay).
"""

from __future__ import annotations

from acvsdps.algos.openaies.settings import DEFAULT_OPENAIES_GENERATIONS, OPENAIES_RANGES, OpenAIESSettings, openaies_cost, openaies_memory
from acvsdps.algos.settings import search_entry

ENTRY = search_entry("openaies", "OpenAI-ES", OpenAIESSettings, "OpenAIES", generations=DEFAULT_OPENAIES_GENERATIONS,
                     popsize="the even number at or above floor(4 + 3 ln n)", memory=openaies_memory, cost=openaies_cost)

__all__ = ["ENTRY", "OPENAIES_RANGES", "OpenAIESSettings", "openaies_memory"]
