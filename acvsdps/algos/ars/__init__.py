"""ARS, Augmented Random Search (Mania, Guy & Recht 2018) in the ask-evaluate-tell family: V1, V1-t, V2, V2-t.

This module is the algorithm's registry entry; it imports neither torch nor numba.
``settings.py``: its settings, their ranges, memory and cost; ``backend.py``: the strategy
(:class:`~acvsdps.algos.ars.backend.ARSStrategy`, V2's state normalisation folded into each controller's
first layer) and the family subclass.
"""

from __future__ import annotations

from acvsdps.algos.ars.settings import ARS_RANGES, DEFAULT_ARS_GENERATIONS, ARSSettings, ars_cost, ars_memory
from acvsdps.algos.settings import search_entry

ENTRY = search_entry("ars", "ARS", ARSSettings, "ARS", generations=DEFAULT_ARS_GENERATIONS, label_settings=(("version", "{}"),),
                     memory=ars_memory, cost=ars_cost, presets={"zoo": "acvsdps.algos.ars.settings:zoo_settings"})

__all__ = ["ARS_RANGES", "ARSSettings", "ENTRY", "ars_memory"]
