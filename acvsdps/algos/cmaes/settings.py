"""CMA-ES's settings (spec §4), their ranges and the memory a seed needs (pycma's options: :mod:`acvsdps.algos.pycma_strategy`).

Plain data: this module imports neither pycma nor torch (the registry, the CLI and the analysis read it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from acvsdps.algos.pycma_strategy import default_popsize
from acvsdps.algos.settings import PYCMA_RANGES, PycmaSettings
from acvsdps.config import TrainSpec
from acvsdps.core.errors import ConfigError
from acvsdps.core.ranges import Check, flag, integer, one_of

DEFAULT_CMAES_GENERATIONS = 200  # spec §4: "stop: 200 generations"


#: The range of every setting (issue 17): a test and the rule as the error says it.
CMAES_RANGES: dict[str, Check] = {
    **PYCMA_RANGES,
    "diagonal": (flag, "true or false (pycma's separable CMA-ES)"),
    "critic_runs": (integer(0), "an integer >= 0 (candidates run per generation, the ones a critic ranks best; 0 = all, no critic)"),
    "ranker": (one_of("critic", "random"), "critic or random (what ranks the candidates with critic_runs: the critic, or a random order: the control)"),
}


@dataclass(frozen=True)
class CMAESSettings(PycmaSettings):
    """CMA-ES as spec §4 (the fields of :class:`acvsdps.algos.search.SearchSettings`, and its own)."""

    RANGES: ClassVar[dict[str, Check]] = CMAES_RANGES

    generations: int = DEFAULT_CMAES_GENERATIONS
    """Stop after this many generations (or at the interaction budget, whichever comes first)."""
    diagonal: bool = False
    """pycma's separable CMA-ES (option ``CMA_diagonal=True``): a diagonal covariance, linear time and
    memory in the parameter count, instead of the full ``n x n`` matrix (the paper: full).  Not a
    protocol difference; for large actors, where the full matrix does not fit (``acvsdps bench --cma-scaling``)."""

    critic_runs: int = 0
    """0 (the paper): every candidate is run.  K >= 1: after the first generation only the K candidates that a critic
    learned from all the seed's transitions ranks best are run, the others ranked by the critic alone (surrogate
    pre-selection; DDPG's critic and its update; the factor ladder's critic rung, :mod:`acvsdps.algos.critic_rank`,
    ``docs/deviations.md`` 93-96).  Numba engine, ``controller=mlp``, one episode per candidate, K < popsize."""
    ranker: str = "critic"
    """What ranks the candidates with ``critic_runs``: ``critic`` (its mean Q) or ``random`` (the control: a uniformly random
    order, no critic learned; what running K of the candidates does without the critic's information)."""


def check_cmaes_spec(spec: TrainSpec) -> None:
    """The rules of ``critic_runs`` with the rest of the spec: fewer runs than candidates, the paper's network
    controller, the numba engine (DDPG's critic kernel), one episode per candidate."""
    s = spec.settings
    k = s.critic_runs
    if not k:
        if s.ranker != "critic":
            raise ConfigError(f"ranker={s.ranker} ranks the candidates of critic_runs=K: give critic_runs too")
        return
    popsize = s.popsize or default_popsize(spec.n_params)
    if k >= popsize:
        raise ConfigError(f"critic_runs={k}: at most popsize - 1 ({popsize - 1}) candidates are run per generation (0: all, no critic)")
    if s.episodes_per_candidate != 1:
        raise ConfigError(f"critic_runs runs one episode per candidate (episodes_per_candidate=1, not {s.episodes_per_candidate})")
    if s.ranker == "critic" and (s.controller != "mlp" or spec.engine != "numba"):
        raise ConfigError("critic_runs with its critic needs the paper's network controller (controller=mlp) and the numba engine")


def cmaes_memory(spec: TrainSpec) -> int:
    """One CMA-ES seed: pycma's ``n x n`` float64 matrices (C, B and two temporaries of their size in
    ``tell``; ``n`` with the diagonal variant) and a population of vectors."""
    n = spec.n_params
    s = spec.settings
    popsize = s.popsize or default_popsize(n)
    critic = 0
    if s.critic_runs and s.ranker == "critic":  # the critic's replay holds every transition: popsize + (generations - 1) K episodes of at most 999 steps,
        # rows of 7 floats, in an array grown by doubling
        critic = 2 * (popsize + (s.generations - 1) * s.critic_runs) * 999 * 7 * 4
    return (n if s.diagonal else 4 * n * n) * 8 + 4 * popsize * n * 8 + critic


def cmaes_cost(spec: TrainSpec) -> float:
    """Rough relative cost of a job (microseconds on one core), for sweep's balancing only."""
    s = spec.settings
    per_gen = 1000.0 + 0.06 * spec.n_params**2  # pycma's O(n^2) tell and decomposition dominate
    if s.critic_runs and s.ranker == "critic":  # a critic update (about 8 us) and a Python step (about 30 us for the batch) per interaction of the K episodes
        per_gen += s.critic_runs * 600 * 10.0
    return s.generations * len(spec.seeds) * per_gen


def cmaes_settings(protocol: str = "paper", **overrides) -> CMAESSettings:
    """The CMA-ES settings of a protocol (spec §4), with optional overrides (unknown names raise)."""
    from acvsdps.core.registry import get

    return get("cmaes").make_settings(protocol, overrides)
