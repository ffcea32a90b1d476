"""sep-CMA-ES's settings (Ros & Hansen 2008, through pycma's ``CMA_diagonal=True``), their ranges, the
memory a seed needs and a job's cost.

Plain data: this module imports neither pycma nor torch (the registry, the CLI and the analysis read it).
"""

from __future__ import annotations

from dataclasses import dataclass

from acvsdps.algos.pycma_strategy import default_popsize
from acvsdps.algos.settings import SEARCH_RANGES
from acvsdps.config import TrainSpec
from acvsdps.core.ranges import Check, check_ranges, integer, number

DEFAULT_SEPCMAES_GENERATIONS = 200  # as CMA-ES (spec §4: "stop: 200 generations"); the budget ends a run first if given

#: The range of every setting: a test and the rule as the error says it.
SEPCMAES_RANGES: dict[str, Check] = {
    **SEARCH_RANGES,
    "sigma0": (number(0, lo_open=True), "a finite number > 0 (the initial step size)"),
    "popsize": (lambda v: v is None or integer(2)(v), "an integer >= 2, or none for pycma's default floor(4 + 3 ln n)"),
}


@dataclass(frozen=True)
class SepCMAESSettings:
    """sep-CMA-ES: CMA-ES with a diagonal covariance (the fields of :class:`acvsdps.algos.search.SearchSettings`,
    and CMA-ES's own but ``diagonal``, which is always on).  The defaults are CMA-ES's (spec §4)."""

    sigma0: float = 0.5
    """Initial step size (CMA-ES's, spec §4)."""
    popsize: int | None = None
    """Population size; ``None`` means pycma's default floor(4 + 3 ln n): 15 for 51 parameters, 20 for 281."""
    fitness: str = "discounted"
    """``discounted``: -sum_t gamma^t r_t (the paper's, as CMA-ES); ``undiscounted``: 100 - sum_t r_t (original code)."""
    gamma: float = 0.99
    generations: int = DEFAULT_SEPCMAES_GENERATIONS
    """Stop after this many generations (or at the interaction budget, whichever comes first)."""
    activation: str = "relu"
    """Controller hidden-layer-1 activation (paper relu, original softplus)."""
    actor_output: str = "tanh"
    """Controller output (paper tanh, original linear)."""
    episodes_per_candidate: int = 1
    """Noise-free episodes per candidate, every one counted; its fitness is their mean (the paper: 1)."""
    eval_episodes: int = 0
    """K test episodes from fixed starts (``reset(seed=0..K-1)``), noise-free, not counted, logged as
    ``phase=test`` at each evaluation point and at the run's end (0 = none; :mod:`acvsdps.algos.settings`)."""
    eval_every: int = 0
    """The mean's test episodes (``eval_episodes``) at the first generation end at or after every this many
    counted interactions, and at the run's end (0: at the run's end only)."""

    controller: str = "mlp"
    """The controller searched: ``mlp`` (the paper's network, ``--size``), ``linear`` (``out(W x + b)``) or ``dmp``
    (an open-loop DMP; :mod:`acvsdps.core.controller`)."""
    basis: int = 10
    """The DMP's Gaussian basis functions per action (``controller = dmp``)."""
    dmp_steps: int = 200
    """The environment steps the DMP's movement lasts (its ``tau``); after them it settles on its goal."""

    def __post_init__(self):
        check_ranges(self, SEPCMAES_RANGES)


def sepcmaes_memory(spec: TrainSpec) -> int:
    """One seed: pycma's diagonal model (a few ``n``-vectors) and a population of vectors (linear in ``n``)."""
    n = spec.n_params
    popsize = spec.settings.popsize or default_popsize(n)
    return 16 * n * 8 + 4 * popsize * n * 8


def sepcmaes_cost(spec: TrainSpec) -> float:
    """Rough relative cost of a job (microseconds on one core), for sweep's balancing only."""
    return spec.settings.generations * len(spec.seeds) * (1000.0 + 2.0 * spec.n_params)  # pycma's O(n) diagonal tell
