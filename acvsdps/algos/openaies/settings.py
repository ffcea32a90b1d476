"""OpenAI-ES's settings (Salimans et al. 2017; openai/evolution-strategies-starter ``es_distributed/es.py``
and ``optimizers.py`` at commit 951f199), their ranges, the memory a seed needs and a job's cost.

Defaults from the reference's configuration ``configurations/humanoid.json`` (the paper's MuJoCo humanoid):
``noise_stdev 0.02`` (line 7), ``l2coeff 0.005`` (line 6), Adam with ``stepsize 0.01`` (lines 15-19),
``return_proc_mode centered_rank`` (line 10); Adam's ``beta1 0.9, beta2 0.999, epsilon 1e-8`` are
``optimizers.py:35``'s defaults.  The population is not the reference's (deviation 56).

Plain data: this module imports neither torch nor numba (the registry, the CLI and the analysis read it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from acvsdps.algos.pycma_strategy import default_popsize
from acvsdps.algos.settings import SEARCH_RANGES, SearchSettings
from acvsdps.config import TrainSpec
from acvsdps.core.ranges import Check, integer, number

DEFAULT_OPENAIES_GENERATIONS = 200  # the search family's (CMA-ES's, spec §4); the reference runs until stopped
ADAM_BETA1, ADAM_BETA2, ADAM_EPSILON = 0.9, 0.999, 1e-08  # optimizers.py:35, Adam's defaults (not in the configuration)


def default_openaies_popsize(n: int) -> int:
    """The even number at or above pycma's floor(4 + 3 ln n) (mirrored pairs): 16 for 51 parameters, 20 for 281."""
    return 2 * math.ceil(default_popsize(n) / 2)


#: The range of every setting: a test and the rule as the error says it.
OPENAIES_RANGES: dict[str, Check] = {
    **SEARCH_RANGES,
    "popsize": (lambda v: v is None or (integer(2)(v) and v % 2 == 0),
                "an even integer >= 2 (mirrored pairs), or none for the even number at or above floor(4 + 3 ln n)"),  # fmt: skip
    "noise_stdev": (number(0, lo_open=True), "a finite number > 0 (the standard deviation of the parameter noise)"),
    "stepsize": (number(0, lo_open=True), "a finite number > 0 (Adam's step size)"),
    "l2coeff": (number(0), "a finite number >= 0 (the L2 weight decay's coefficient)"),
}


@dataclass(frozen=True)
class OpenAIESSettings(SearchSettings):
    """OpenAI's evolution strategy (the fields of :class:`acvsdps.algos.search.SearchSettings`, and its own).

    Per generation (es.py:228-249, 354-367): ``N = popsize / 2`` directions ``eps_i ~ N(0, I)``, candidates
    ``theta + noise_stdev eps_i`` and ``theta - noise_stdev eps_i``; their returns' centred ranks
    ``R`` (all ``2N`` together, in ``[-0.5, 0.5]``); ``g = sum_i (R_i+ - R_i-) eps_i / (2N)``;
    Adam on ``-g + l2coeff theta``."""

    RANGES: ClassVar[dict[str, Check]] = OPENAIES_RANGES

    popsize: int | None = None
    """Candidates per generation, an even number (``popsize / 2`` mirrored pairs); ``None``: the even number at or
    above pycma's floor(4 + 3 ln n), 16 for 51 parameters and 20 for 281 (the reference: 10,000 episodes, humanoid.json:4)."""
    noise_stdev: float = 0.02
    """The parameter noise's standard deviation sigma (humanoid.json:7)."""
    stepsize: float = 0.01
    """Adam's step size (humanoid.json:17)."""
    l2coeff: float = 0.005
    """L2 weight decay: ``l2coeff * theta`` is added to the (descent) gradient Adam takes (humanoid.json:6, es.py:249)."""
    generations: int = DEFAULT_OPENAIES_GENERATIONS
    """Stop after this many generations (or at the interaction budget, whichever comes first)."""

    def __post_init__(self):
        super().__post_init__()


def openaies_memory(spec: TrainSpec) -> int:
    """One seed: a population of vectors and its noise, and Adam's moments (a few ``n``-vectors)."""
    n = spec.n_params
    popsize = spec.settings.popsize or default_openaies_popsize(n)
    return 3 * popsize * n * 8 + 8 * n * 8


def openaies_cost(spec: TrainSpec) -> float:
    """Rough relative cost of a job (microseconds on one core), for sweep's balancing only."""
    popsize = spec.settings.popsize or default_openaies_popsize(spec.n_params)
    return spec.settings.generations * len(spec.seeds) * (200.0 + 0.05 * popsize * spec.n_params)
