"""ARS's settings (Mania, Guy & Recht 2018, Algorithm 2; modestyachts/ARS), their ranges, memory and cost.

Plain data: this module imports neither torch nor numba (the registry, the CLI and the analysis read it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from acvsdps.algos.settings import SEARCH_RANGES, SearchSettings
from acvsdps.config import TrainSpec
from acvsdps.core.ranges import Check, SettingError, integer, number, one_of

DEFAULT_ARS_GENERATIONS = 1000  # modestyachts/ARS code/ars.py:390 (--n_iter, default 1000)

#: The four versions of the paper (Section 3): V1 and V2 (V2 normalises the states), "-t" keeping the top b directions.
VERSIONS = ("v1", "v1t", "v2", "v2t")

#: The range of every setting (issue 17): a test and the rule as the error says it.
ARS_RANGES: dict[str, Check] = {
    **SEARCH_RANGES,
    "version": (one_of(*VERSIONS), "one of v1, v1t, v2, v2t (V2: states normalised by their running mean and std; t: the top b directions)"),
    "step_size": (number(0, lo_open=True), "a finite number > 0 (the step size alpha)"),
    "directions": (integer(1), "a positive integer (N, directions per generation: 2N candidates)"),
    "top": (lambda v: v is None or integer(1)(v), "a positive integer (b, the top directions used), or none for all N"),
    "noise": (number(0, lo_open=True), "a finite number > 0 (nu, the exploration noise's standard deviation)"),
    "shift": (number(0), "a finite number >= 0 (subtracted from every reward of the candidates' episodes)"),
}


def used_directions(s: ARSSettings) -> int:
    """b: the directions the step uses (``top``, or all ``directions`` when it is none)."""
    return s.directions if s.top is None else s.top


def check_top(s: ARSSettings) -> None:
    """The rules between ``top``, ``directions`` and ``version`` (after each one's range): b <= N, and
    a version without "t" uses every direction."""
    if s.top is None:
        return
    if s.top > s.directions:
        raise SettingError(("top", "directions"), f"at most directions ({s.directions}; b of the N directions are used)", s.top)
    if not s.version.endswith("t") and s.top != s.directions:
        raise SettingError(("top", "version"), f"none or directions ({s.directions}) with version {s.version} (every direction is used; "
                           "v1t or v2t keep the top b)", s.top)  # fmt: skip


@dataclass(frozen=True)
class ARSSettings(SearchSettings):
    """ARS as the paper's Algorithm 2 (the fields of :class:`acvsdps.algos.search.SearchSettings`, and its own).

    The defaults of ``step_size``, ``directions``, ``top`` and ``noise`` are the paper's Swimmer row
    (Table 9; V1 and V2-t alike): alpha 0.02, nu 0.01, N = b = 1 (``docs/drafts/ars.md``)."""

    RANGES: ClassVar[dict[str, Check]] = ARS_RANGES

    generations: int = DEFAULT_ARS_GENERATIONS
    """Stop after this many generations (or at the interaction budget, whichever comes first)."""
    version: str = "v2t"
    """``v1``/``v1t``: raw states; ``v2``/``v2t``: states normalised by the running mean and std of every
    state of the candidates' episodes so far; ``t``: the top b directions by max(r+, r-)."""
    step_size: float = 0.02
    """alpha."""
    directions: int = 1
    """N: directions delta_k ~ N(0, I) per generation, each giving two candidates theta +- nu delta_k."""
    top: int | None = None
    """b: the top directions the step uses (``v1t``/``v2t``); none: all N."""
    noise: float = 0.01
    """nu: the standard deviation of the perturbations."""
    shift: float = 0.0
    """Subtracted from every reward of the candidates' episodes (the reference code's alive-bonus shift:
    0 for Swimmer and HalfCheetah, 1 for Hopper, Walker2d and Ant, 5 for Humanoid); the mean's evaluation
    logs its fitness with the same shift."""

    def __post_init__(self):
        super().__post_init__()
        check_top(self)
        if self.version.startswith("v2") and self.controller == "dmp":
            raise SettingError(("version", "controller"), f"v1 or v1t with controller dmp ({self.version} normalises the states the controller "
                               "reads; an open-loop DMP reads none)", self.version)  # fmt: skip


def ars_memory(spec: TrainSpec) -> int:
    """One ARS seed: theta, the N directions, the 2N candidates (and the rollout's copies of them)."""
    n = spec.n_params
    return (1 + spec.settings.directions + 4 * spec.settings.directions) * n * 8


def ars_cost(spec: TrainSpec) -> float:
    """Rough relative cost of a job (microseconds on one core), for sweep's balancing only."""
    return spec.settings.generations * len(spec.seeds) * 2 * spec.settings.directions * spec.settings.episodes_per_candidate * 200.0


def zoo_settings(hp: dict) -> tuple[dict, int | None, list[str], str | None]:
    """ARS's settings from rl-baselines3-zoo's hyperparameters ``hp`` (the zoo's entry over sb3-contrib's ARS
    defaults): ``n_delta`` directions, the top ``n_top`` (none: all), ``delta_std`` the noise, V2-t with the zoo's
    observation normalisation (``norm_obs``) and V1-t without, ``alive_bonus_offset`` as the reward shift (sb3-contrib
    adds it to every reward, the paper subtracts its shift), one episode per candidate; the budget (``n_timesteps``)
    ends the run, not a number of generations.

    The step: sb3-contrib divides ``learning_rate`` by ``n_top`` times the standard deviation of the ``2 n_top`` kept
    returns with ``ddof=1`` (and adds 1e-6), the paper's code (and this tool) with ``ddof=0``; so the step size here is
    ``learning_rate * sqrt((2b - 1) / (2b))``, ``b`` the directions kept, the same step (``learning_rate / sqrt(2)`` at
    ``n_top=1``).  The policy: its ``LinearPolicy`` is ``--controller linear`` with a linear output (clipped to the
    bounds, as sb3-contrib clips); its ``MlpPolicy`` the controller of its ``net_arch`` (relu, a tanh output, as
    sb3-contrib's ``ARSPolicy``), whose sizes are the ``--size`` this gives.  Not applied, and said: ``zero_policy``
    and the linear policy's missing bias."""
    directions = int(hp["n_delta"])
    top = hp.get("n_top")
    norm = "norm_obs=True" in str(hp.get("normalize", ""))
    budget = int(float(hp["n_timesteps"]))
    kept = directions if top is None else int(top)
    s = {
        "directions": directions, "top": None if top is None else int(top), "step_size": sb3_step_size(float(hp["learning_rate"]), kept),
        "noise": float(hp["delta_std"]), "version": "v2t" if norm else "v1t", "shift": -float(hp.get("alive_bonus_offset", 0)),
        "episodes_per_candidate": int(hp.get("n_eval_episodes", 1)), "fitness": "undiscounted", "generations": budget,
    }  # fmt: skip
    size = None
    if hp.get("policy") == "LinearPolicy":  # the paper's policy class: --controller linear (with a bias; decision 64)
        s.update(controller="linear", actor_output="linear")
        notes = ["policy: the linear controller (W x + b: the zoo's LinearPolicy has no bias)"]
    else:
        from acvsdps.algos.settings import sb3_net_arch

        size = "x".join(map(str, sb3_net_arch({"net_arch": [64, 64], **hp})[0]))  # sb3-contrib's ARSPolicy: [64, 64] by default
        s.update(activation="relu", later_activation="relu", actor_output="tanh")
        notes = ["initialisation: the tool's (output layer U(+-3e-4); sb3-contrib's PyTorch default)"]
    if hp.get("zero_policy", True):
        notes.append("zero_policy not applied (the search starts from the controller's initialisation, each parameter U(+-3e-4) on the linear one)")
    return s, budget, notes, size


def sb3_step_size(learning_rate: float, kept: int) -> float:
    """The step size that equals sb3-contrib's ``learning_rate`` with ``kept`` directions: its ``ddof=1`` standard
    deviation of the ``2 kept`` returns is ``sqrt(2 kept / (2 kept - 1))`` times the ``ddof=0`` one this tool divides by."""
    m = 2 * int(kept)
    return learning_rate * ((m - 1) / m) ** 0.5
