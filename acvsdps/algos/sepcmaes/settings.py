"""sep-CMA-ES's settings (Ros & Hansen 2008, through pycma's ``CMA_diagonal=True``), their ranges, the
memory a seed needs and a job's cost.

Plain data: this module imports neither pycma nor torch (the registry, the CLI and the analysis read it).
"""

from __future__ import annotations

from dataclasses import dataclass

from acvsdps.algos.pycma_strategy import default_popsize
from acvsdps.algos.settings import PYCMA_RANGES, PycmaSettings
from acvsdps.config import TrainSpec
from acvsdps.core.ranges import Check

DEFAULT_SEPCMAES_GENERATIONS = 200  # as CMA-ES (spec §4: "stop: 200 generations"); the budget ends a run first if given

#: The range of every setting: pycma's strategies' (sep-CMA-ES has no setting of its own).
SEPCMAES_RANGES: dict[str, Check] = PYCMA_RANGES


@dataclass(frozen=True)
class SepCMAESSettings(PycmaSettings):
    """sep-CMA-ES: CMA-ES with a diagonal covariance (the fields of :class:`acvsdps.algos.search.SearchSettings`,
    and CMA-ES's own but ``diagonal``, which is always on).  The defaults are CMA-ES's (spec §4)."""

    generations: int = DEFAULT_SEPCMAES_GENERATIONS
    """Stop after this many generations (or at the interaction budget, whichever comes first)."""


def sepcmaes_memory(spec: TrainSpec) -> int:
    """One seed: pycma's diagonal model (a few ``n``-vectors) and a population of vectors (linear in ``n``)."""
    n = spec.n_params
    popsize = spec.settings.popsize or default_popsize(n)
    return 16 * n * 8 + 4 * popsize * n * 8


def sepcmaes_cost(spec: TrainSpec) -> float:
    """Rough relative cost of a job (microseconds on one core), for sweep's balancing only."""
    return spec.settings.generations * len(spec.seeds) * (1000.0 + 2.0 * spec.n_params)  # pycma's O(n) diagonal tell
