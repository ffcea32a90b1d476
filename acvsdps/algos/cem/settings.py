"""CEM's settings (the cross-entropy method of CEM-RL, Pourchot & Sigaud 2019: apourchot/CEM-RL ``ES.py``,
class ``sepCEM``), their ranges, the memory a seed needs and a job's cost.

Defaults from the reference code at commit 1a45822 (the paper's Section 5 uses them): ``es_grad.py``
lines 326-331 (``--pop_size 10``, ``--sigma_init 1e-3``, ``--damp 1e-3``, ``--damp_limit 1e-5``),
line 400 (``parents=pop_size // 2``, ``antithetic=not pop_size % 2``), ``ES.py`` line 465
(``self.tau = 0.95``, the decay of the added noise).

Plain data: this module imports neither torch nor numba (the registry, the CLI and the analysis read it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from acvsdps.algos.cem_strategy import elites  # noqa: F401  (the strategy's rule; re-exported)
from acvsdps.algos.settings import SEARCH_RANGES, SearchSettings
from acvsdps.config import TrainSpec
from acvsdps.core.ranges import Check, SettingError, flag, integer, number, one_of

DEFAULT_CEM_GENERATIONS = 200  # the search family's (CMA-ES's, spec §4); CEM-RL runs to an interaction budget (es_grad.py:336)

#: The range of every setting: a test and the rule as the error says it.
CEM_RANGES: dict[str, Check] = {
    **SEARCH_RANGES,
    "popsize": (integer(2), "an integer >= 2 (candidates per generation)"),
    "elite_frac": (number(0, 1, lo_open=True), "a number in (0, 1] (the fraction of the population that are elites)"),
    "sigma_init": (number(0, lo_open=True), "a finite number > 0 (the initial variance of every parameter)"),
    "damp": (number(0), "a finite number >= 0 (the initial variance added after each update)"),
    "damp_limit": (number(0), "a finite number >= 0 (the variance the added noise decays to)"),
    "damp_tau": (number(0, 1), "a number in [0, 1] (the added noise's decay per generation)"),
    "antithetic": (flag, "true or false (mirrored sampling: the second half of the population is the first's mirror)"),
    "update": (one_of("code", "paper"), "code or paper (the variance update: CEM-RL's code, with an extra 1/K, or its paper's formula)"),
}

#: ``update`` at CEM-RL's code, the only update before it existed: left out of a configuration's hash there, so that
#: runs published before keep their ids
CEM_NEUTRAL = {"update": "code"}


@dataclass(frozen=True)
class CEMSettings(SearchSettings):
    """sepCEM as CEM-RL (the fields of :class:`acvsdps.algos.search.SearchSettings`, and its own).

    Per generation (``ES.py`` 487-522): ``x_k = mu + eps_k * sqrt(cov)``; the ``K = floor(elite_frac * popsize)``
    best ``x_(i)`` give ``mu' = sum_i lambda_i x_(i)`` with ``lambda_i ~ log((K + 1) / i)`` normalised,
    ``damp <- damp_tau damp + (1 - damp_tau) damp_limit`` and
    ``cov' = (1 / K) sum_i lambda_i (x_(i) - mu)^2 + damp`` (elementwise; ``mu`` the mean before the update), or with
    ``update = "paper"`` the CEM-RL paper's ``cov' = sum_i lambda_i (x_(i) - mu)^2 + damp``."""

    RANGES: ClassVar[dict[str, Check]] = CEM_RANGES

    popsize: int = 10
    """Candidates per generation (es_grad.py:326 ``--pop_size 10``)."""
    elite_frac: float = 0.5
    """Elites: the best ``floor(elite_frac * popsize)`` candidates (es_grad.py:400 ``parents=pop_size // 2``)."""
    sigma_init: float = 1e-3
    """The initial *variance* of every parameter, ``cov = sigma_init`` (es_grad.py:329; ES.py:466 ``cov = sigma * ones``)."""
    damp: float = 1e-3
    """The variance added to ``cov`` at the first update, before its decay (es_grad.py:330)."""
    damp_limit: float = 1e-5
    """What the added variance decays to (es_grad.py:331)."""
    damp_tau: float = 0.95
    """The added variance's factor per generation (ES.py:465 ``self.tau = 0.95``, not an option there)."""
    antithetic: bool = True
    """Mirrored sampling: ``eps`` of the second half of the population is minus the first half's (ES.py:491-493;
    es_grad.py:400 turns it on for an even population, as the default 10).  Needs an even ``popsize``."""
    update: str = "code"
    """The variance update: ``code``, CEM-RL's code (ES.py:517-518), ``cov' = (1/K) sum_i lambda_i z_i^2 + damp``;
    ``paper``, the CEM-RL paper's formula without the ``1/K`` (the weights sum to 1 already).  The code's shrinks the
    variance about ``K`` times (5 by default) per generation more, down to about ``damp`` within a few generations."""
    generations: int = DEFAULT_CEM_GENERATIONS
    """Stop after this many generations (or at the interaction budget, whichever comes first)."""

    def __post_init__(self):
        super().__post_init__()
        if elites(self) < 1:
            raise SettingError(("elite_frac", "popsize"), f"at least 1 / popsize ({1 / self.popsize:g}; floor(elite_frac * popsize) elites, at least one)",
                               self.elite_frac)  # fmt: skip
        if self.antithetic and self.popsize % 2:
            raise SettingError(("popsize", "antithetic"), "even with antithetic sampling (mirrored pairs; antithetic=false for an odd population)",
                               self.popsize)  # fmt: skip


def cem_memory(spec: TrainSpec) -> int:
    """One seed: a population of vectors (and its noise) and a few ``n``-vectors."""
    n = spec.n_params
    return 3 * spec.settings.popsize * n * 8 + 8 * n * 8


def cem_cost(spec: TrainSpec) -> float:
    """Rough relative cost of a job (microseconds on one core), for sweep's balancing only."""
    return spec.settings.generations * len(spec.seeds) * (200.0 + 0.05 * spec.settings.popsize * spec.n_params)
