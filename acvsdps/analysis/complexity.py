"""Layer 3 - censored sample complexity and comparisons.

Per run, the interactions until the first success and until the chosen episodes stay at or under a
threshold (:class:`acvsdps.analysis.StayRule`), right-censored at the run's end when it never gets
there; per configuration, Kaplan-Meier estimates, medians with bootstrap intervals and quartiles; per
pair of configurations, the one comparison every table and claim uses (:func:`compare_pair`):
probability of improvement and a two-sided Mann-Whitney U test, both censored at a common horizon."""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats

from acvsdps.analysis.episodes import RUN_KEYS, chosen_by_run, ordered_labels
from acvsdps.analysis.options import StayRule, check_measure, check_test
from acvsdps.analysis.significance import two_sample, value_p
from acvsdps.analysis.success import Success, episode_success, rule_of

# sample complexity: time to first success, time to stay under a threshold (right-censored)
# ---------------------------------------------------------------------------------------------------


def _stretches(ok: np.ndarray, rule: StayRule) -> tuple[int | None, bool]:
    """The core of the "stay" rule (see :func:`stay_index`): ``(stay index or None, learned)``.

    ``ok_j``: episode ``j`` is ok (on the paper's car ``length_j <= threshold``; on a Gymnasium task its
    return reaches the task's threshold, :mod:`acvsdps.analysis.success`); a window is ``stay_window`` consecutive episodes, *good* when at
    least ``stay_frac`` of them are ok.  A *good stretch* starting at ``i`` is a run of episodes
    ``i .. e-1`` with ``ok_i``, ``e - i >= max(min_after, stay_window)``, and every window that lies
    inside it good.  ``stay`` = the first ``i`` whose good stretch reaches the last episode;
    ``learned`` = some good stretch exists.
    """
    ok = np.asarray(ok, dtype=bool)
    m = len(ok)
    W = rule.stay_window
    need = rule.need
    if m < need:
        return None, False
    counts = np.convolve(ok.astype(np.int64), np.ones(W, dtype=np.int64), "valid")  # window starts 0 .. m-W
    good = counts >= rule.stay_frac * W - 1e-9
    # next_bad[i]: the first bad window start >= i (m - W + 1 if none), by a reverse scan
    starts = len(good)
    next_bad = np.full(m + 1, starts, dtype=np.int64)
    for j in range(starts - 1, -1, -1):
        next_bad[j] = j if not good[j] else next_bad[j + 1]
    for j in range(starts, m):
        next_bad[j] = starts
    idx = np.arange(m)
    nb = next_bad[:m]
    end = np.where(nb >= starts, m, nb + W - 1)  # exclusive end of the longest good stretch from i
    fits = ok & (end - idx >= need)
    stays = fits & (nb >= starts)
    return (int(np.argmax(stays)) if stays.any() else None), bool(fits.any())


def stay_index(lengths: np.ndarray, rule: StayRule = StayRule()) -> int | None:
    """Index ``i`` of the episode from which a run "stays" at or under ``rule.threshold``, or ``None``.

    With ``m`` episodes in the order they finished, ``i`` is the smallest index such that
      1. episode ``i`` has length ``<= threshold``,
      2. the episodes ``i, ..., m-1`` number at least ``max(min_after, stay_window)``, and
      3. in every ``stay_window`` consecutive episodes among them, at least a fraction ``stay_frac``
         have length ``<= threshold``.
    Default (20, 0.5): from ``i`` on, at least half of every 20 consecutive episodes are within the
    threshold (the typical episode is), so that rare failing episodes - DDPG's training episodes carry
    exploration noise - do not decide the result.  ``stay_window=1, stay_frac=1``: every episode
    from ``i`` on, at least ``min_after`` of them (the strict rule, :meth:`StayRule.strict`).
    """
    return _stretches(np.asarray(lengths, dtype=float) <= rule.threshold, rule)[0]


def sample_complexity(
    df: pd.DataFrame,
    episodes: str = "paper",
    stay: StayRule = StayRule(),
    success: Mapping[str, Success] | None = None,
    x: str = "env_steps",
) -> pd.DataFrame:
    """Per run: interactions until the first success and until the chosen episodes stay under a threshold.

    ``success``: each environment's success definition (:mod:`acvsdps.analysis.success`); without one,
    or for the paper's cars, an episode succeeds when it reaches the goal and is ok when it lasts at most
    ``stay.threshold`` steps; on a Gymnasium task both mean "its return reaches the task's threshold".

    * ``first_success``: ``env_steps`` (counted interactions at the end of the episode) of the run's
      first chosen episode that reached the goal.
    * ``stay``: ``env_steps`` of episode ``i`` from :func:`stay_index` with the rule ``stay`` - the first episode (itself
      within ``threshold``) of the final stretch of at least ``max(min_after, stay_window)`` chosen
      episodes in which every ``stay_window`` consecutive episodes have at least a fraction
      ``stay_frac`` within ``threshold`` (default: half of every 20).
    * A run where the event does not happen is right-censored at its final interaction count ``end``
      (``<measure>`` = ``end``, ``<measure>_observed`` = False): never dropped.

    ``x``: the column the times are read from (default ``env_steps``; :mod:`acvsdps.analysis.walltime`'s
    seconds for the wall-clock figures), ``end`` its largest value in the run.

    Runs with no chosen episode at all (e.g. DDPG with ``episodes="eval"`` but no evals) have
    ``n_episodes = 0`` and NaN times; tables leave them out.

    Returns ``label, <config keys>, seed, n_params, end, n_episodes, first_success,
    first_success_observed, stay, stay_observed``.
    """
    rows = []
    for r, g in chosen_by_run(df, episodes, x):
        row = {k: getattr(r, k) for k in ("label",) + RUN_KEYS + ("n_params", "end")}
        if g is None:
            row.update(n_episodes=0, first_success=np.nan, first_success_observed=False, stay=np.nan, stay_observed=False)
            rows.append(row)
            continue
        at = g[x].to_numpy()
        goal, ok = episode_success(g, stay, rule_of(success, r.env))
        i_goal = int(np.argmax(goal)) if goal.any() else None
        i_stay = _stretches(ok, stay)[0]
        row.update(
            n_episodes=len(g),
            first_success=float(at[i_goal]) if i_goal is not None else float(r.end),
            first_success_observed=i_goal is not None,
            stay=float(at[i_stay]) if i_stay is not None else float(r.end),
            stay_observed=i_stay is not None,
        )
        rows.append(row)
    cols = ["label", *RUN_KEYS, "n_params", "end", "n_episodes", "first_success", "first_success_observed", "stay", "stay_observed"]
    return pd.DataFrame(rows, columns=cols)


@dataclass
class KM:
    """A Kaplan-Meier estimate of F(t) = P(T <= t) (``scipy.stats.ecdf`` on right-censored data).

    ``t``: the distinct times (events and censorings), ``F``: the estimate just after each, ``lo, hi``:
    pointwise 95% CI (Greenwood, log-log; NaN where undefined)."""

    t: np.ndarray
    F: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    n: int
    n_events: int

    def at(self, x: float) -> float:
        """F(x): the estimate at ``x`` (0 before the first time)."""
        i = np.searchsorted(self.t, x, side="right") - 1
        return float(self.F[i]) if i >= 0 else 0.0

    def quantile(self, q: float) -> float:
        """Smallest time with F(t) >= q; NaN if F stays below q ("not reached")."""
        hit = np.nonzero(self.F >= q - 1e-9)[0]
        return float(self.t[hit[0]]) if len(hit) else float("nan")


def kaplan_meier(times: np.ndarray, observed: np.ndarray, confidence: float = 0.95) -> KM:
    """Kaplan-Meier estimate of the distribution of a right-censored time (``observed`` False =
    censored at ``times``), from ``scipy.stats.ecdf(scipy.stats.CensoredData.right_censored(...))``."""
    t = np.asarray(times, dtype=float)
    obs = np.asarray(observed, dtype=bool)
    keep = ~np.isnan(t)
    t, obs = t[keep], obs[keep]
    if len(t) == 0:
        e = np.zeros(0)
        return KM(e, e, e, e, 0, 0)
    if obs.any():
        res = stats.ecdf(stats.CensoredData.right_censored(t, ~obs))
        q, F = np.asarray(res.cdf.quantiles, dtype=float), np.asarray(res.cdf.probabilities, dtype=float)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ci = res.cdf.confidence_interval(confidence, method="log-log")
        lo, hi = np.asarray(ci.low.probabilities, dtype=float), np.asarray(ci.high.probabilities, dtype=float)
    else:  # no event at all: F = 0 everywhere observed
        q = np.unique(t)
        F = np.zeros(len(q))
        lo, hi = np.zeros(len(q)), np.full(len(q), np.nan)
    return KM(q, F, lo, hi, int(len(t)), int(obs.sum()))


def km_cdf(times: np.ndarray, observed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct times and the Kaplan-Meier F just after each, as :func:`kaplan_meier` has them (``KM.t``,
    ``KM.F``) but without its confidence band: ``scipy.stats.ecdf``'s arithmetic, operation for operation
    (``_ecdf_uncensored``'s ``cumsum(counts) / n`` when nothing is censored, ``_ecdf_right_censored``'s
    ``1 - cumprod((n - d) / n)`` otherwise), so the numbers are the same bit for bit (tested) at a small part of
    the cost: the bootstraps of the medians call it hundreds of thousands of times.  ``times`` without NaN."""
    t = np.asarray(times, dtype=float)
    obs = np.asarray(observed, dtype=bool)
    if not obs.any():
        u = np.unique(t)
        return u, np.zeros(len(u))
    if obs.all():
        x, counts = np.unique(t, return_counts=True)
        return x, np.cumsum(counts) / t.size
    times_s = np.concatenate((t[obs], t[~obs]))
    died = np.concatenate((np.ones(int(obs.sum()), dtype=np.int64), np.zeros(int((~obs).sum()), dtype=np.int64)))
    i = np.argsort(times_s, kind="stable")
    times_s, died = times_s[i], died[i]
    at_risk = np.arange(times_s.size, 0, -1)
    j = np.diff(times_s, prepend=-np.inf, append=np.inf) > 0
    n = at_risk[j[:-1]]
    d = np.diff(np.cumsum(died)[j[1:]], prepend=0)
    return times_s[j[:-1]], 1 - np.cumprod((n - d) / n)


def km_quantile(times: np.ndarray, observed: np.ndarray, q: float = 0.5) -> float:
    """The KM ``q``-quantile: smallest time with F(t) >= q, NaN if not reached (see :class:`KM`; from
    :func:`km_cdf`, the same numbers as ``kaplan_meier(times, observed).quantile(q)``)."""
    t = np.asarray(times, dtype=float)
    obs = np.asarray(observed, dtype=bool)
    keep = ~np.isnan(t)
    if not obs[keep].any():
        return float("nan")
    x, F = km_cdf(t[keep], obs[keep])
    hit = np.nonzero(F >= q - 1e-9)[0]
    return float(x[hit[0]]) if len(hit) else float("nan")


def km_median_ci(
    times: np.ndarray, observed: np.ndarray, confidence: float = 0.95, n_resamples: int = 1000, seed: int = 0
) -> tuple[float, float, float]:
    """KM median and its percentile-bootstrap CI over runs.

    Runs are resampled with replacement ``n_resamples`` times (``numpy`` generator seeded by
    ``seed``); each resample's KM median counts as +inf when not reached.  The CI ends are the
    ``(1 -/+ confidence)/2`` quantiles of those medians (inverted-CDF quantiles, so that +inf stays
    +inf: an upper end of +inf means "not bounded by the data").  ``scipy.stats.bootstrap`` is not used
    here because its intervals interpolate, which turns +inf into NaN.  Median NaN = "not reached".
    """
    t = np.asarray(times, dtype=float)
    obs = np.asarray(observed, dtype=bool)
    keep = ~np.isnan(t)
    t, obs = t[keep], obs[keep]
    n = len(t)
    if n == 0:
        return float("nan"), float("nan"), float("nan")
    med = km_quantile(t, obs)
    if n < 2:
        return med, float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    boots = np.empty(n_resamples)
    for b in range(n_resamples):
        idx = rng.integers(0, n, n)
        m = km_quantile(t[idx], obs[idx]) if obs[idx].any() else float("nan")
        boots[b] = np.inf if math.isnan(m) else m
    a = (1.0 - confidence) / 2.0
    lo, hi = np.quantile(boots, [a, 1.0 - a], method="inverted_cdf")
    return med, float(lo), float(hi)


def sample_complexity_table(
    sc: pd.DataFrame, measure: str = "stay", confidence: float = 0.95, n_resamples: int = 1000, seed: int = 0
) -> pd.DataFrame:
    """Per configuration, for one measure of :func:`sample_complexity` (``stay`` or ``first_success``):

    ``n`` runs (with at least one chosen episode), ``n_reached`` (event observed), ``frac_reached =
    n_reached / n``, ``km_final`` (KM estimate of P(T <= t) at the largest time of the configuration),
    ``median`` (KM median; NaN = not reached, i.e. the KM estimate stays under 1/2), ``median_lo,
    median_hi`` (bootstrap CI, see :func:`km_median_ci`; +inf = unbounded), ``q25, q75`` (KM
    quartiles), ``min_end, max_end`` (shortest and longest run, in interactions).
    """
    check_measure(measure)
    rows = []
    sc = sc[sc["n_episodes"] > 0]
    for label in ordered_labels(sc):
        s = sc[sc["label"] == label]
        t, obs = s[measure].to_numpy(float), s[f"{measure}_observed"].to_numpy(bool)
        km = kaplan_meier(t, obs)
        med, lo, hi = km_median_ci(t, obs, confidence, n_resamples, seed)
        rows.append({
            "label": label, "n": len(s), "n_reached": int(obs.sum()), "frac_reached": float(obs.mean()),
            "km_final": km.at(float(np.max(t))), "median": med, "median_lo": lo, "median_hi": hi,
            "q25": km.quantile(0.25), "q75": km.quantile(0.75),
            "min_end": float(s["end"].min()), "max_end": float(s["end"].max()),
        })
    cols = ["label", "n", "n_reached", "frac_reached", "km_final", "median", "median_lo", "median_hi", "q25", "q75", "min_end", "max_end"]
    return pd.DataFrame(rows, columns=cols)


@dataclass(frozen=True)
class KMCurve:
    """What a Kaplan-Meier figure draws for one configuration (:func:`km_curves`)."""

    label: str
    km: KM
    censored: np.ndarray
    """The censoring times (runs that never got there)."""
    at_censored: np.ndarray
    """The KM estimate at each censoring time (where the figure puts its tick)."""
    end: float
    """The longest run's end (the step curve runs on to there)."""
    n: int
    n_reached: int


def km_curves(sc: pd.DataFrame, measure: str = "stay", labels: Sequence[str] | None = None) -> list[KMCurve]:
    """Per configuration (``labels``, default all in table order) with at least one run with a chosen
    episode: the KM estimate of ``measure`` and its censored runs."""
    check_measure(measure)
    sc = sc[sc["n_episodes"] > 0]
    out = []
    for label in labels if labels is not None else ordered_labels(sc):
        s = sc[sc["label"] == label]
        if s.empty:
            continue
        t, obs = s[measure].to_numpy(float), s[f"{measure}_observed"].to_numpy(bool)
        km = kaplan_meier(t, obs)
        cens = t[~obs]
        out.append(KMCurve(label, km, cens, np.array([km.at(c) for c in cens]), float(s["end"].max()), len(s), int(obs.sum())))
    return out


def censored_values(times: np.ndarray, observed: np.ndarray) -> np.ndarray:
    """Times with the censored ones replaced by +inf: larger than any observed time (ties among them)."""
    t = np.asarray(times, dtype=float)
    return np.where(np.asarray(observed, dtype=bool), t, np.inf)


def probability_of_improvement(x: np.ndarray, y: np.ndarray) -> float:
    """P(X < Y) + 0.5 P(X = Y) over all pairs of one value of ``x`` and one of ``y`` (smaller is better;
    +inf, a censored value, is larger than any observed value and ties with another +inf).
    Equals ``1 - U_x / (n_x n_y)`` for the Mann-Whitney U statistic of ``x``."""
    x = np.asarray(x, dtype=float)[:, None]
    y = np.asarray(y, dtype=float)[None, :]
    if x.size == 0 or y.size == 0:
        return float("nan")
    return float(np.mean((x < y) + 0.5 * (x == y)))


def mann_whitney_p(x: np.ndarray, y: np.ndarray, alternative: str = "two-sided") -> float:
    """Mann-Whitney U test p-value (``scipy.stats.mannwhitneyu``; +inf allowed, ranked last).
    1.0 when every value is tied; NaN when a sample is empty."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if len(x) == 0 or len(y) == 0:
        return float("nan")
    allv = np.concatenate([x, y])
    if np.all(allv == allv[0]):
        return 1.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return float(stats.mannwhitneyu(x, y, alternative=alternative).pvalue)


def at_horizon(times: np.ndarray, observed: np.ndarray, horizon: float) -> tuple[np.ndarray, np.ndarray]:
    """Administrative censoring at a common ``horizon``: an event after it becomes censored at it
    (``t -> min(t, horizon)``, ``observed -> observed and t <= horizon``)."""
    t = np.asarray(times, dtype=float)
    obs = np.asarray(observed, dtype=bool)
    return np.minimum(t, horizon), obs & (t <= horizon)


@dataclass(frozen=True)
class Pair:
    """Configuration A vs B on one sample-complexity measure (:func:`compare_pair`)."""

    n_a: int
    n_b: int
    horizon: float
    """Both censored here: the shorter of their shortest runs (+inf without a common horizon)."""
    poi: float
    """P(T_A < T_B) + 0.5 P(T_A = T_B): A needs fewer interactions."""
    p: float
    """Two-sided p-value of ``test``."""
    median_a: float
    """KM median of A from all of its data (no horizon); NaN: not reached."""
    median_b: float
    ratio: float
    """``median_b / median_a``; NaN when a median is not reached."""
    ratio_lower: float
    """When only B's median is not reached: ``max_end_b / median_a``, a lower bound of the ratio."""
    test: str = "mann-whitney"
    """The test of ``p`` (:data:`acvsdps.analysis.options.TESTS`)."""
    mwu_p: float = float("nan")
    """The two-sided Mann-Whitney U p-value, whatever ``test`` is."""


Sides = tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray], float]


def horizon_sides(a: pd.DataFrame, b: pd.DataFrame, measure: str = "stay", common_horizon: bool = True) -> Sides:
    """The two sides of :func:`compare_pair` as it tests them: ``((times_a, observed_a), (times_b, observed_b),
    horizon)``, both censored at the common horizon (:func:`at_horizon`; +inf without one)."""
    check_measure(measure)
    ta, oa = a[measure].to_numpy(float), a[f"{measure}_observed"].to_numpy(bool)
    tb, ob = b[measure].to_numpy(float), b[f"{measure}_observed"].to_numpy(bool)
    horizon = min(float(a["end"].min()), float(b["end"].min())) if common_horizon else float("inf")
    return at_horizon(ta, oa, horizon), at_horizon(tb, ob, horizon), horizon


def compare_pair(a: pd.DataFrame, b: pd.DataFrame, measure: str = "stay", common_horizon: bool = True, test: str = "mann-whitney") -> Pair:
    """The one comparison of two configurations' runs (rows of :func:`sample_complexity`) on
    ``measure``, used by the pairwise table and by every claim: censored times count as larger than any
    observed one; with ``common_horizon`` (default) both are first censored at ``horizon`` = the shorter
    of their shortest runs (:func:`at_horizon`), so that a configuration with a larger budget does not
    win only because its runs went on longer (e.g. DDPG's 200k interactions vs CMA-ES's 200
    generations, ~3M): an event after the horizon counts as "not within the horizon" for both.
    ``test``: the test of ``p`` (default Mann-Whitney U; ``log-rank``, ``welch``:
    :mod:`acvsdps.analysis.significance`)."""
    check_test(test)
    (ta, oa), (tb, ob), horizon = horizon_sides(a, b, measure, common_horizon)
    xa, xb = censored_values(ta, oa), censored_values(tb, ob)
    ma = km_quantile(a[measure].to_numpy(float), a[f"{measure}_observed"].to_numpy(bool))
    mb = km_quantile(b[measure].to_numpy(float), b[f"{measure}_observed"].to_numpy(bool))
    ratio = mb / ma if not (math.isnan(ma) or math.isnan(mb)) else float("nan")
    lower = float(b["end"].max()) / ma if not math.isnan(ma) and math.isnan(mb) else float("nan")
    mwu = mann_whitney_p(xa, xb)
    p = mwu if test == "mann-whitney" else two_sample(test, (ta, oa), (tb, ob))[1]
    return Pair(len(a), len(b), horizon, probability_of_improvement(xa, xb), p, ma, mb, ratio, lower, test, mwu)


def compare_values(a: np.ndarray, b: np.ndarray, larger_is_better: bool = False, test: str = "mann-whitney") -> tuple[float, float]:
    """Per-run values of A vs B (no censoring): ``(PoI, p)`` with PoI = P(A better) + 0.5 P(tie)
    (better = smaller, or larger with ``larger_is_better``) and the two-sided p-value of ``test`` (default
    Mann-Whitney U; the log-rank test takes the better value as the earlier one)."""
    check_test(test)
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    poi = probability_of_improvement(-a, -b) if larger_is_better else probability_of_improvement(a, b)
    if test == "mann-whitney":
        return poi, mann_whitney_p(a, b)
    return poi, value_p(test, -a, -b) if larger_is_better else value_p(test, a, b)


def compare_configs(sc: pd.DataFrame, measure: str = "stay", labels: Sequence[str] | None = None, common_horizon: bool = True,
                    test: str = "mann-whitney", alpha: float = 0.05, power: bool = True, n_resamples: int = 1000, seed: int = 0) -> pd.DataFrame:  # fmt: skip
    """Pairwise comparisons of configurations on a sample-complexity measure (one row per pair A, B of
    the same task, in table order: interactions on two tasks are not comparable), each by
    :func:`compare_pair`: ``a, b`` and the fields of :class:`Pair`, with ``p_a_better`` for its ``poi``,
    ``mwu_p`` for its Mann-Whitney p-value and ``p`` for the p-value of ``test`` (the same with the default).
    With ``power``, also the power of ``test`` at ``alpha`` and the seeds per side for 80% of it
    (:func:`acvsdps.analysis.power.resampling_power`, ``n_resamples`` resamples from ``seed``): ``effect_name,
    effect, power, n_needed`` (None: more than ``n_max``), ``n_max``, ``target``; and ``test``, ``alpha``."""
    from acvsdps.analysis.power import N_MAX, TARGET, resampling_power

    check_measure(measure)
    check_test(test)
    sc = sc[sc["n_episodes"] > 0]
    labels = [l for l in (labels or ordered_labels(sc)) if (sc["label"] == l).any()]
    task = dict(zip(sc["label"], sc["env"]))
    rows = []
    for i, a in enumerate(labels):
        for b in labels[i + 1 :]:
            if task[a] != task[b]:
                continue
            sa, sb = sc[sc["label"] == a], sc[sc["label"] == b]
            r = compare_pair(sa, sb, measure, common_horizon, test)
            row = {"a": a, "b": b, "n_a": r.n_a, "n_b": r.n_b, "horizon": r.horizon, "p_a_better": r.poi, "mwu_p": r.mwu_p,
                   "median_a": r.median_a, "median_b": r.median_b, "ratio": r.ratio, "ratio_lower": r.ratio_lower, "test": test, "p": r.p,
                   "alpha": alpha}
            if power:
                side_a, side_b, _ = horizon_sides(sa, sb, measure, common_horizon)
                pw = resampling_power(side_a, side_b, test, alpha, resamples=n_resamples, seed=seed)
                row.update(effect_name=pw.effect_name, effect=pw.effect, power=pw.power, n_needed=pw.n_needed, n_max=pw.n_max, target=pw.target)
            else:
                row.update(effect_name=None, effect=float("nan"), power=float("nan"), n_needed=None, n_max=N_MAX, target=TARGET)
            rows.append(row)
    cols = ["a", "b", "n_a", "n_b", "horizon", "p_a_better", "mwu_p", "median_a", "median_b", "ratio", "ratio_lower", "test", "p", "alpha",
            "effect_name", "effect", "power", "n_needed", "n_max", "target"]
    return pd.DataFrame(rows, columns=cols)
