"""CEM (the cross-entropy method of CEM-RL, Pourchot & Sigaud 2019; apourchot/CEM-RL ``ES.py`` class
``sepCEM``, lines 438-529 at commit 1a45822): a diagonal Gaussian, its mean the weighted elites, its
variance theirs plus an added variance that decays, in the ask-evaluate-tell family
(:mod:`acvsdps.algos.search`).  One :class:`acvsdps.algos.cem_strategy.CEMStrategy` per seed, drawing from the
seed's ``cem`` stream."""

from __future__ import annotations

import numpy as np

from acvsdps.algos.cem.settings import CEMSettings
from acvsdps.algos.cem_strategy import CEMStrategy, elite_weights, weighted_sum  # noqa: F401  (re-exported: the strategy, written once)
from acvsdps.algos.search import Search


class CEM(Search):
    """Independent sepCEM distributions, one per seed, evaluated in one batched rollout per generation."""

    stream = "cem"  # the N(0, 1) draws of the candidates
    display = "CEM's distribution"

    def __init__(self, spec, env_factory=None):
        assert isinstance(spec.settings, CEMSettings), "CEM needs CEMSettings"
        super().__init__(spec, env_factory)

    def make_strategy(self, x0: np.ndarray, rng: np.random.Generator) -> CEMStrategy:
        return CEMStrategy(x0, rng, self.s)
