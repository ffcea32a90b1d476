"""The analysis options: one typed, validated, frozen object (:class:`Options`), the stay rule among it.

Every layer of :mod:`acvsdps.analysis` takes what it needs from one :class:`Options`; the CLI builds it
from its flags (``Options.make(threshold=150, stat="iqm")``), and :meth:`Options.describe` gives the
wording the report prints.  A bad value raises :class:`AnalysisError` (a
:class:`acvsdps.core.errors.ConfigError`: the CLI prints its one line and exits 2).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field, replace
from typing import Any

from acvsdps.core.errors import ConfigError


class AnalysisError(ConfigError):
    """An invalid analysis option or input; a :class:`acvsdps.core.errors.ConfigError`, so the CLI prints
    its one-line message and exits with code 2."""


#: Episode views; which of an algorithm's logged episodes each one uses is said by its registry entry
#: (:attr:`acvsdps.core.registry.Algorithm.episodes`).  DDPG and CMA-ES:
#:  ``paper`` (default): DDPG training episodes (noisy; what the paper logs) and CMA-ES's noise-free
#:  episode of the distribution mean after each generation;  ``train``: every counted episode (DDPG
#:  training episodes, CMA-ES candidates);  ``eval``: every noise-free evaluation episode (DDPG's
#:  optional evals, CMA-ES's mean);  ``candidates`` and ``mean`` are aliases of ``train`` and ``eval``
#:  named after what CMA-ES logs.  Another algorithm without ``episodes``: its ``paper_phase`` in ``paper``.
#:  ``test``: every algorithm's test episodes of ``--eval-episodes K`` (fixed starts), one row per
#:  evaluation point: the mean of its K episodes (:func:`acvsdps.analysis.episodes.evaluation_points`).
EPISODE_VIEWS: tuple[str, ...] = ("paper", "train", "eval", "candidates", "mean", "test")

EPISODE_DESCRIPTIONS = {
    "paper": "DDPG: training episodes (with exploration noise); CMA-ES: noise-free episode of the distribution mean after each generation",
    "train": "every counted episode: DDPG training episodes (with noise), CMA-ES candidate episodes",
    "eval": "noise-free evaluation episodes: DDPG evals (only if --eval-every was set), CMA-ES distribution mean",
    "candidates": "every counted episode: DDPG training episodes (with noise), CMA-ES candidate episodes",
    "mean": "noise-free evaluation episodes: DDPG evals (only if --eval-every was set), CMA-ES distribution mean",
    "test": "the test episodes of --eval-episodes K (noise-free, fixed starts), each evaluation point as the mean of its K "
            "(reached the goal: all K did)",
}

#: What each kind of logged episode is, in words (:meth:`acvsdps.core.registry.Algorithm.episode_kind` of a view).
KIND_WORDS = {
    "train": "training episodes (with exploration noise)",
    "eval": "noise-free evaluation episodes (only if --eval-every was set)",
    "candidates": "candidate episodes (every counted one)",
    "mean": "noise-free episode of the distribution mean after each generation",
    "test": EPISODE_DESCRIPTIONS["test"],
}


def episodes_words(view: str, algos) -> str:
    """What episode view ``view`` takes of each algorithm among ``algos`` (registry names), grouped by what it takes:
    ``DDPG, TD3: training episodes (with exploration noise); CMA-ES, ARS: noise-free episode of the distribution mean
    after each generation``.  Algorithms the registry does not know are left out; none known: the generic words."""
    from acvsdps.core import registry

    groups: dict[str, list[str]] = {}
    for a in dict.fromkeys(algos):
        try:
            entry = registry.get(a)
        except ConfigError:  # an unknown algorithm's runs: said generically below
            continue
        groups.setdefault(entry.episode_kind(view), []).append(entry.display)
    if not groups:
        return EPISODE_DESCRIPTIONS[view]
    return "; ".join(f"{', '.join(names)}: {KIND_WORDS[kind]}" for kind, names in groups.items())


STATS = ("mean", "median", "iqm")
STAT_NAMES = {"mean": "mean", "median": "median", "iqm": "IQM (25% trimmed mean)"}
METRICS = {"length": "time per episode (steps)", "episode_return": "reward per episode"}
MEASURES = ("first_success", "stay")
VIEWS = ("per-run", "pooled")
#: The two-sample tests of the report's p-values (``--test``): ``mann-whitney`` (the default: ranks, censored runs
#: ranked last), ``log-rank`` (censored times; on uncensored values every value is an event) and ``welch`` (Welch's
#: t-test on means; a censored time counts as its censoring time, the common horizon: a restricted mean).
#: :mod:`acvsdps.analysis.significance` computes them, docs/analysis.md defines them.
TESTS = ("mann-whitney", "log-rank", "welch")
#: Each test's name in the report's tables and prose.
TEST_NAMES = {"mann-whitney": "Mann-Whitney", "log-rank": "log-rank", "welch": "Welch"}
TEST_LONG = {"mann-whitney": "two-sided Mann-Whitney U", "log-rank": "two-sided log-rank", "welch": "two-sided Welch's t"}
#: Each test's abbreviation in the claims' statistics ("MWU p=0.014").
TEST_SHORT = {"mann-whitney": "MWU", "log-rank": "log-rank", "welch": "Welch"}
#: The x axis of the curve and Kaplan-Meier figures: counted ``interactions`` (``env_steps``), or wall-clock ``time``
#: (each seed's share of its job's clock, :mod:`acvsdps.analysis.walltime`).
X_AXES = ("interactions", "time")


def _choice(value: str, choices, what: str) -> str:
    """``value`` if it is one of ``choices``, else the one-line error naming ``what`` and the choices."""
    if value not in choices:
        raise AnalysisError(f"unknown {what} {value!r}: choose one of {', '.join(choices)}")
    return value


def check_episodes(episodes: str) -> str:
    return _choice(episodes, EPISODE_VIEWS, "episode view")


def check_x(x: str) -> str:
    return _choice(x, X_AXES, "--x")


def check_test(test: str) -> str:
    return _choice(test, TESTS, "test")


def check_stat(stat: str) -> str:
    return _choice(stat, STATS, "statistic")


def check_measure(measure: str) -> str:
    return _choice(measure, MEASURES, "measure")


@dataclass(frozen=True)
class StayRule:
    """When a run "stays" at or under a threshold (see :func:`acvsdps.analysis.stay_index`); validated
    on creation (bad values raise AnalysisError), numbers normalised (``threshold``, ``stay_frac`` float;
    ``min_after``, ``stay_window`` int).  ``StayRule()`` is the report's default rule; :meth:`strict`
    the strict one."""

    threshold: float = 200
    """Episode length (steps) a chosen episode must be at or under to be *ok*."""
    min_after: int = 5
    """A run stays only over a final stretch of at least this many chosen episodes (and at least ``stay_window``)."""
    stay_frac: float = 0.5
    """A window is good when at least this fraction of its episodes are ok, in (0, 1]."""
    stay_window: int = 20
    """Episodes per window, >= 1 (1: every episode must be ok, the strict rule)."""

    def __post_init__(self) -> None:
        if not (float(self.threshold) > 0):
            raise AnalysisError(f"threshold must be a positive number of steps, got {self.threshold}")
        if int(self.min_after) < 1:
            raise AnalysisError(f"min_after must be at least 1, got {self.min_after}")
        if int(self.stay_window) < 1:
            raise AnalysisError(f"stay window must be at least 1 episode, got {self.stay_window}")
        if not (0.0 < float(self.stay_frac) <= 1.0):
            raise AnalysisError(f"stay fraction must be in (0, 1], got {self.stay_frac}")
        for name, kind in (("threshold", float), ("min_after", int), ("stay_frac", float), ("stay_window", int)):
            object.__setattr__(self, name, kind(getattr(self, name)))

    @property
    def need(self) -> int:
        """The fewest episodes a good stretch holds: ``max(min_after, stay_window)``."""
        return max(self.min_after, self.stay_window)

    def strict(self) -> StayRule:
        """The strict variant: every episode of the final stretch (of at least ``min_after``) is ok."""
        return replace(self, stay_window=1, stay_frac=1.0)

    def describe(self, short: bool = False, to_end: bool = True) -> str:
        """The rule in words: "at least half of every 20 consecutive chosen episodes <= 200 steps, over >=
        20 episodes to the end"; ``short``: "half of every 20 episodes"; ``to_end=False``: a good
        stretch, without " to the end"."""
        W, q, L = self.stay_window, self.stay_frac, self.threshold
        end = " to the end" if to_end else ""
        if W == 1:  # a one-episode window is good only if that episode is ok, whatever the fraction
            return "every episode" if short else f"every chosen episode <= {L:g} steps, over >= {self.need} episodes{end}"
        frac = "half" if abs(q - 0.5) < 1e-9 else ("all" if q >= 1 else f"{q:.0%}")
        if short:
            return f"{frac} of every {W} episodes"
        return f"at least {frac} of every {W} consecutive chosen episodes <= {L:g} steps, over >= {self.need} episodes{end}"


def parse_task_thresholds(given: Any) -> tuple[tuple[str, float], ...]:
    """Task thresholds from a mapping, pairs, or ``"gym:ID=R"`` strings (the CLI's
    ``--task-threshold``), sorted by task; AnalysisError (one line) for a malformed one."""
    if isinstance(given, dict):
        given = list(given.items())
    out: dict[str, float] = {}
    for item in given or ():
        if isinstance(item, str):
            task, sep, value = item.rpartition("=")
            if not sep or not task:
                raise AnalysisError(f"malformed --task-threshold {item!r}: write TASK=RETURN, e.g. gym:Pendulum-v1=-150")
            item = (task, value)
        task, value = item
        if not str(task).startswith("gym:"):
            raise AnalysisError(f"--task-threshold {task}={value}: only Gymnasium tasks (gym:<ID>) have a return threshold; "
                                "the paper's cars use --threshold (steps)")
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise AnalysisError(f"malformed --task-threshold {task}={value}: the threshold must be a number") from None
        if v != v or v in (float("inf"), float("-inf")):
            raise AnalysisError(f"--task-threshold {task}={value}: the threshold must be a finite number")
        out[str(task)] = v
    return tuple(sorted(out.items()))


#: The :class:`StayRule` fields :meth:`Options.make` also takes one by one (as the CLI gives them).
STAY_FIELDS = tuple(f.name for f in dataclasses.fields(StayRule))


@dataclass(frozen=True)
class Options:
    """Every option of an analysis (curves, sample complexity, comparisons, outcomes, claims, figures),
    validated on creation.  ``Options()`` is the report's default."""

    episodes: str = "paper"
    """Which episodes curves and sample complexity use (:data:`EPISODE_VIEWS`)."""
    stat: str = "mean"
    """Aggregate of the curves over runs: ``mean``, ``median`` or ``iqm``."""
    stay: StayRule = field(default_factory=StayRule)
    """When a run stays at or under the threshold (sample complexity ``stay``, outcomes)."""
    measure: str = "stay"
    """The sample-complexity measure the claims use for "converges" (:data:`MEASURES`)."""
    log_x: bool = False
    """Interactions on a log scale (figures; the curves' grid is geometric)."""
    x: str = "interactions"
    """The x axis of the curve and Kaplan-Meier figures (:data:`X_AXES`): counted interactions, or each seed's
    wall-clock seconds (:mod:`acvsdps.analysis.walltime`); tables and claims stay in interactions."""
    seed: int | None = None
    """The seed Fig. 1 shows (None: the median run among those that learned)."""
    view: str = "per-run"
    """``per-run`` curves with bootstrap bands, or ``pooled`` (the original code's view)."""
    window: int = 50
    """Sliding-window size (episodes) of the pooled view, >= 1."""
    n_resamples: int = 1000
    """Bootstrap resamples, >= 10."""
    boot_seed: int = 0
    """Seed of the bootstrap generator, >= 0."""
    confidence: float = 0.95
    """Confidence level of every interval, in (0, 1)."""
    n_points: int = 300
    """Points of the curves' common interaction grid, >= 2."""
    min_frac: float = 0.5
    """A curve is drawn (dashed) where at least this fraction of its runs have data, in (0, 1]."""
    show_runs: bool = True
    """Draw each run faintly under the aggregate curve."""
    protocol: str = "paper"
    """The protocol whose configurations a study's grid names."""
    env: str = "mountaincar"
    """The environment whose configurations a study's grid names."""
    alpha: float = 0.05
    """Significance level of the two-sided tests, in (0, 1)."""
    test: str = "mann-whitney"
    """The two-sample test of every p-value (:data:`TESTS`): comparisons, claims, power."""
    min_runs: int = 5
    """Fewer runs than this in a configuration is thin: flagged, and a claim that needs it is inconclusive."""
    task_thresholds: tuple[tuple[str, float], ...] = ()
    """Return thresholds of Gymnasium tasks, ``(("gym:Pendulum-v1", -150.0), ...)``: an episode succeeds
    when its return reaches it (default: the task's own, :mod:`acvsdps.analysis.success`)."""
    study: str | None = None
    """The study whose claims and figures the report shows: None picks the one whose grid the runs are
    (:func:`acvsdps.studies.pick`), ``"none"`` reports the runs generically."""

    def __post_init__(self) -> None:
        check_episodes(self.episodes)
        check_stat(self.stat)
        check_measure(self.measure)
        check_x(self.x)
        check_test(self.test)
        if self.view not in VIEWS:
            raise AnalysisError(f"unknown view {self.view!r}: choose one of {', '.join(VIEWS)}")
        if not isinstance(self.stay, StayRule):
            raise AnalysisError(f"stay must be a StayRule, got {type(self.stay).__name__}")
        checks = (
            ("window", int(self.window) >= 1, f"window must be a positive number of episodes, got {self.window}"),
            ("n_resamples", int(self.n_resamples) >= 10, f"--resamples must be at least 10, got {self.n_resamples}"),
            ("boot_seed", int(self.boot_seed) >= 0, f"--boot-seed must be >= 0, got {self.boot_seed}"),
            ("confidence", 0.0 < float(self.confidence) < 1.0, f"confidence must be in (0, 1), got {self.confidence}"),
            ("n_points", int(self.n_points) >= 2, f"n_points must be at least 2, got {self.n_points}"),
            ("min_frac", 0.0 < float(self.min_frac) <= 1.0, f"min_frac must be in (0, 1], got {self.min_frac}"),
            ("alpha", 0.0 < float(self.alpha) < 1.0, f"alpha must be in (0, 1), got {self.alpha}"),
            ("min_runs", int(self.min_runs) >= 1, f"min_runs must be at least 1, got {self.min_runs}"),
        )
        for _, ok, message in checks:
            if not ok:
                raise AnalysisError(message)
        for name, kind in (("window", int), ("n_resamples", int), ("boot_seed", int), ("n_points", int), ("min_runs", int),
                           ("confidence", float), ("min_frac", float), ("alpha", float), ("log_x", bool), ("show_runs", bool)):
            object.__setattr__(self, name, kind(getattr(self, name)))
        if self.seed is not None:
            object.__setattr__(self, "seed", int(self.seed))
        object.__setattr__(self, "task_thresholds", parse_task_thresholds(self.task_thresholds))

    @classmethod
    def make(cls, **kw: Any) -> Options:
        """Options from keywords as the CLI gives them: unknown names raise AnalysisError; ``None`` means
        the default (but ``seed=None`` is a value); the stay rule as ``stay`` (a StayRule) or as its
        fields (``threshold=150``: the default rule with that threshold), not both."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(kw) - names - set(STAY_FIELDS)
        if unknown:
            raise AnalysisError(f"unknown option(s): {', '.join(sorted(unknown))}")
        given = {k: v for k, v in kw.items() if v is not None or k in ("seed", "study")}
        fields = {k: given.pop(k) for k in STAY_FIELDS if k in given}
        if fields and "stay" in given:
            raise AnalysisError(f"give the stay rule as stay= or as {', '.join(sorted(fields))}, not both")
        if fields:
            given["stay"] = StayRule(**fields)  # validates; unnamed fields keep their defaults
        return cls(**given)

    def replace(self, **kw: Any) -> Options:
        """A copy with ``kw`` changed (validated again)."""
        return replace(self, **kw)

    def stay_words(self, by_return: bool = False) -> str:
        """The stay rule in words; ``by_return`` (a Gymnasium task among the runs): "ok" is each task's own success."""
        st = self.stay
        if not by_return:
            return st.describe()
        return (f"{st.describe(short=True)} ok (on the paper's cars: <= {st.threshold:g} steps; on a Gymnasium task: its return at "
                f"or above the task's threshold), over >= {st.need} episodes to the end")

    def describe(self, by_return: bool = False, algos=None) -> list[str]:
        """The options in words, one line each (the report's "Analysis options"); ``by_return``: a Gymnasium
        task is among the runs, whose episodes succeed by their return (:meth:`stay_words`); ``algos``: the runs'
        algorithms, whose episodes the view's words name (:func:`episodes_words`)."""
        pooled = f" (window {self.window} episodes)" if self.view == "pooled" else ""
        first = ("first chosen episode that succeeds (on the paper's cars: reaches the goal; on a Gymnasium task: its return reaches "
                 "the task's threshold)" if by_return else "first chosen episode reaching the goal")
        within = "" if by_return else " (within the threshold)"
        return [
            f"episodes: {self.episodes} - {EPISODE_DESCRIPTIONS[self.episodes] if algos is None else episodes_words(self.episodes, algos)}",
            f"curve statistic: {STAT_NAMES[self.stat]}, {int(self.confidence * 100)}% percentile bootstrap over runs, "
            f"{self.n_resamples} resamples, seed {self.boot_seed}; view: {self.view}{pooled}",
            f"sample complexity: first success = {first}; stay = first episode{within} "
            f"of the final stretch with {self.stay_words(by_return)}; runs that never get there are right-censored at their last interaction",
            f"claims: measure {self.measure}, significance: {TEST_LONG[self.test]} p < {self.alpha:g}, inconclusive below "
            f"{self.min_runs} runs per configuration",
            "definitions: docs/analysis.md",
        ]

    def learned_text(self) -> str:
        """What "learned" means under the measure, as a verb phrase ("stay <= 200 steps")."""
        return f"stay <= {self.stay.threshold:g} steps" if self.measure == "stay" else "reached the goal"

    def learned_rule(self) -> str:
        """When a run counts as learned under the measure, as a clause."""
        return f"it stays: {self.stay.describe()}" if self.measure == "stay" else "one of its chosen episodes reached the goal"

    def measure_text(self, measure: str | None = None) -> str:
        """The measure in words ("time to stay <= 200 steps", "time to first success")."""
        if (measure or self.measure) == "stay":
            return f"time to stay <= {self.stay.threshold:g} steps"
        return "time to first success"

    def episodes_text(self, algos=None) -> str:
        """The episode view in a figure's caption: what it takes of each of ``algos`` (the figure's algorithms; None:
        the generic words, DDPG's and CMA-ES's)."""
        return f"episodes ({self.episodes}): {EPISODE_DESCRIPTIONS[self.episodes] if algos is None else episodes_words(self.episodes, algos)}"
