"""CMA-ES (spec §4): real pycma, one :class:`PycmaStrategy` per seed in the ask-evaluate-tell family
(:mod:`acvsdps.algos.search`).  pycma's own termination criteria are not applied (the paper runs a
fixed number of generations)."""

from __future__ import annotations

import cma
import numpy as np

from acvsdps.algos.cmaes.settings import CMAESSettings, default_popsize
from acvsdps.algos.pycma_strategy import PycmaStrategy, make_es
from acvsdps.algos.search import Search

__all__ = ["CMAES", "PycmaStrategy", "make_es"]  # the strategy and make_es: the family-level acvsdps.algos.pycma_strategy (sep-CMA-ES shares them)


class CMAES(Search):
    """Independent pycma optimisers, one per seed, evaluated in one batched rollout per generation."""

    stream = "cmaes"  # pycma's N(0, 1) samples
    display = "pycma's optimiser"

    def __init__(self, spec, env_factory=None):
        assert isinstance(spec.settings, CMAESSettings), "CMA-ES needs CMAESSettings"
        super().__init__(spec, env_factory)
        if self.s.critic_runs:  # the factor ladder's critic rung (issue 20): candidates pre-selected by a critic (its rules: check_cmaes_spec)
            from acvsdps.algos.critic_rank import CriticRanking, RandomRanking

            if self.s.ranker == "random":  # its control: the same pre-selection in a random order, no critic
                self.ranking = RandomRanking(self.seeds, self.s.critic_runs, self.popsize)
            else:
                self.ranking = CriticRanking(self.seeds, self.controller, self.s.gamma, self.s.critic_runs, self.popsize)

    def make_strategy(self, x0: np.ndarray, rng: np.random.Generator) -> PycmaStrategy:
        popsize = self.s.popsize or default_popsize(len(x0))
        return PycmaStrategy(make_es(x0, self.s.sigma0, popsize, rng, self.s.diagonal), popsize)

    @property
    def es(self) -> list[cma.CMAEvolutionStrategy]:
        """The seeds' pycma optimisers."""
        return [st.es for st in self.strategies]

    @property
    def es_rngs(self) -> list[np.random.Generator]:
        return self.rngs
