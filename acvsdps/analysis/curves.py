"""Layer 2 - curves and intervals: per-run step curves on a common grid of interactions, their
aggregate over seeds with percentile-bootstrap bands (as rliable), and the original code's pooled view.

Every bootstrap takes a ``seed``: the same inputs and seed give the same interval."""

from __future__ import annotations

import warnings
from collections.abc import Callable

import numpy as np
import pandas as pd
from scipy import stats

from acvsdps.analysis.episodes import RUN_KEYS, ordered_episodes, ordered_labels, run_table, select_episodes, with_labels
from acvsdps.analysis.options import AnalysisError, check_stat


def interaction_grid(df: pd.DataFrame, n_points: int = 300, log: bool = False, episodes: str = "paper", x: str = "env_steps") -> np.ndarray:
    """A grid of counted interactions covering every run in ``df``: ``n_points`` points from 0 (log:
    from the first chosen episode's count) to the largest run end, linear or geometric, as integers.
    With ``x`` another column (:mod:`acvsdps.analysis.walltime`'s seconds), the same grid over its values,
    not rounded (``log``: from the first chosen episode's value, at least 1e-3)."""
    runs = run_table(df, x)
    if runs.empty:
        return np.zeros(0, dtype=np.int64)
    hi = float(runs["end"].max())
    floor = 1.0 if x == "env_steps" else 1e-3
    if log:
        sel = select_episodes(df, episodes)
        lo = float(max(floor, sel[x].min() if len(sel) else floor))
        grid = np.geomspace(lo, max(hi, lo + floor), n_points)
    else:
        grid = np.linspace(0.0, hi, n_points)
    return np.unique(np.round(grid).astype(np.int64)) if x == "env_steps" else np.unique(grid)


def run_curves(
    df: pd.DataFrame,
    metric: str = "length",
    episodes: str = "paper",
    grid: np.ndarray | None = None,
    n_points: int = 300,
    log: bool = False,
    x: str = "env_steps",
    last: int = 1,
) -> pd.DataFrame:
    """Per-run step curves of ``metric`` on a common grid of counted interactions.

    At grid point ``x`` a run's value is the ``metric`` of its last chosen episode that finished at or
    before ``x`` (``env_steps <= x``); NaN before its first chosen episode and past the run's end
    (``x > end``, the run's final interaction count).  Runs of unequal length therefore simply stop.
    With ``last`` > 1, the mean ``metric`` of its last ``last`` chosen episodes finished by then (fewer at
    the start).  ``x``: the column the grid is on (``env_steps``, or :mod:`acvsdps.analysis.walltime`'s
    seconds); the episodes keep the order they finished in.

    Returns a long table: ``label, <config keys>, seed, <x>, value`` (``<x>`` = grid point).
    """
    if metric not in df.columns:
        raise AnalysisError(f"unknown metric {metric!r}")
    df = with_labels(df)
    runs = run_table(df, x)
    if grid is None:
        grid = interaction_grid(df, n_points=n_points, log=log, episodes=episodes, x=x)
    grid = np.asarray(grid)
    sel = select_episodes(df, episodes)
    parts = []
    by_run = {k: g for k, g in sel.groupby(list(RUN_KEYS), sort=False)}
    for r in runs.itertuples(index=False):
        key = tuple(getattr(r, k) for k in RUN_KEYS)
        vals = np.full(len(grid), np.nan)
        g = by_run.get(key)
        if g is not None and len(g):
            g = ordered_episodes(g)
            at = g[x].to_numpy()
            y = g[metric].to_numpy(dtype=float)
            if last > 1:
                y = pd.Series(y).rolling(last, min_periods=1).mean().to_numpy()
            idx = np.searchsorted(at, grid, side="right") - 1  # last episode finished at or before x
            vals = np.where(idx >= 0, y[np.clip(idx, 0, None)], np.nan)
        vals[grid > r.end] = np.nan  # past the run's end
        part = pd.DataFrame({x: grid, "value": vals})
        for k in ("label",) + RUN_KEYS:
            part[k] = getattr(r, k)
        parts.append(part)
    cols = ["label", *RUN_KEYS, x, "value"]
    if not parts:
        return pd.DataFrame(columns=cols)
    return pd.concat(parts, ignore_index=True)[cols]


def _iqm(x: np.ndarray, axis: int = -1) -> np.ndarray:
    return stats.trim_mean(x, 0.25, axis=axis)


STAT_FUNCS: dict[str, Callable[..., np.ndarray]] = {
    "mean": lambda x, axis=-1: np.mean(x, axis=axis),
    "median": lambda x, axis=-1: np.median(x, axis=axis),
    "iqm": _iqm,
}


def statistic(values: np.ndarray, stat: str = "mean", axis: int = 0) -> np.ndarray:
    """``mean``, ``median`` or ``iqm`` (``scipy.stats.trim_mean(x, 0.25)``: drop ``floor(n/4)`` values
    at each end, average the rest) of ``values`` along ``axis`` (no NaN allowed)."""
    return STAT_FUNCS[check_stat(stat)](np.asarray(values, dtype=float), axis=axis)


def bootstrap_ci(
    values: np.ndarray, stat: str = "mean", confidence: float = 0.95, n_resamples: int = 1000, seed: int | np.random.Generator = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Percentile-bootstrap CI of ``stat`` over the runs axis (axis 0) of ``values [n_runs, k]``
    (``scipy.stats.bootstrap``, resampling runs with replacement).  NaN when ``n_runs < 2``."""
    v = np.asarray(values, dtype=float)
    if v.ndim == 1:
        v = v[:, None]
    if v.shape[0] < 2:
        nan = np.full(v.shape[1], np.nan)
        return nan, nan.copy()
    fn = STAT_FUNCS[check_stat(stat)]
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = stats.bootstrap(
            (v,), lambda x, axis: fn(x, axis=axis), axis=0, vectorized=True, n_resamples=n_resamples,
            confidence_level=confidence, method="percentile", rng=rng,
        )
    return np.asarray(res.confidence_interval.low), np.asarray(res.confidence_interval.high)


def aggregate_curves(
    curves: pd.DataFrame,
    stat: str = "mean",
    confidence: float = 0.95,
    n_resamples: int = 1000,
    seed: int = 0,
    x: str = "env_steps",
) -> pd.DataFrame:
    """Aggregate per-run curves (from :func:`run_curves`) over seeds, per configuration and grid point.

    At each grid point only the runs that have a value there are used; ``n`` says how many.
    ``value`` is the ``stat`` over those runs; ``lo, hi`` its ``confidence`` percentile-bootstrap CI
    (runs resampled with replacement, ``n_resamples`` times, generator seeded by ``seed``; NaN when
    ``n < 2``).  Grid points that share the same set of runs are bootstrapped together.

    Returns ``label, <x>, n, n_runs, value, lo, hi`` (``n_runs``: runs of the configuration; ``<x>``: the
    curves' grid column, ``env_steps`` by default).
    """
    check_stat(stat)
    rng = np.random.default_rng(seed)
    out = []
    for label in ordered_labels(curves) if len(curves) else []:
        c = curves[curves["label"] == label]
        wide = c.pivot_table(index="seed", columns=x, values="value", aggfunc="first", dropna=False)
        grid = np.asarray(wide.columns)
        M = wide.to_numpy(dtype=float)
        have = ~np.isnan(M)
        n = have.sum(axis=0)
        value = np.full(len(grid), np.nan)
        lo = np.full(len(grid), np.nan)
        hi = np.full(len(grid), np.nan)
        patterns: dict[bytes, list[int]] = {}
        for j in range(len(grid)):
            if n[j]:
                patterns.setdefault(have[:, j].tobytes(), []).append(j)
        for cols in patterns.values():
            rows = have[:, cols[0]]
            block = M[np.ix_(rows, cols)]
            value[cols] = statistic(block, stat, axis=0)
            l, h = bootstrap_ci(block, stat, confidence, n_resamples, rng)
            lo[cols], hi[cols] = l, h
        out.append(pd.DataFrame({"label": label, x: grid, "n": n, "n_runs": M.shape[0], "value": value, "lo": lo, "hi": hi}))
    if not out:
        return pd.DataFrame(columns=["label", x, "n", "n_runs", "value", "lo", "hi"])
    return pd.concat(out, ignore_index=True)


def pooled_curve(df: pd.DataFrame, metric: str = "length", episodes: str = "paper", window: int = 50, x: str = "env_steps") -> pd.DataFrame:
    """The original code's view (spec §6): per configuration, all chosen episodes of all runs pooled
    into one sequence, sorted by counted interactions (ties: seed, then episode), cut at the shortest
    run's final interaction count (episodes with ``env_steps > min(end)`` dropped), then smoothed by a
    trailing sliding mean over ``window`` consecutive pooled episodes (fewer at the start).

    Returns ``label, <x>, value, raw, n_runs`` (``x``: the column the episodes are sorted, cut and drawn by).
    """
    if window < 1:
        raise AnalysisError(f"window must be a positive number of episodes, got {window}")
    df = with_labels(df)
    runs = run_table(df, x)
    sel = select_episodes(df, episodes)
    out = []
    for label in ordered_labels(runs):
        cut = runs.loc[runs["label"] == label, "end"].min()
        s = sel[(sel["label"] == label) & (sel[x] <= cut)]
        s = s.sort_values([x, "seed", "episode"], kind="stable")
        raw = s[metric].to_numpy(dtype=float)
        smooth = pd.Series(raw).rolling(window, min_periods=1).mean().to_numpy()
        out.append(pd.DataFrame({"label": label, x: s[x].to_numpy(), "value": smooth, "raw": raw,
                                 "n_runs": int((runs["label"] == label).sum())}))
    if not out:
        return pd.DataFrame(columns=["label", x, "value", "raw", "n_runs"])
    return pd.concat(out, ignore_index=True)
