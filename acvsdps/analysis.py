"""Analysis of a runs folder: plain functions on tidy DataFrames (no torch).

Data flows one way, as in rliable: **estimators on arrays -> interval estimates -> plots**
(:mod:`acvsdps.plots`) **-> report** (:mod:`acvsdps.report`).  Every function here takes the tidy
per-episode table of :func:`acvsdps.logs.read_runs` (one row per episode) or a table derived from it,
and returns a new table; nothing is modified in place.  Every statistic is defined in
``docs/analysis.md``; the docstrings below repeat the exact definitions.

Vocabulary: a *configuration* is everything but the seed (``algo, minibatches, size, protocol, env,
cfg``); a *run* is a configuration x a seed; *interactions* are counted environment transitions
(``env_steps``, spec §5).  Randomness: every bootstrap takes a ``seed``; the same inputs and seed give
the same interval.
"""

from __future__ import annotations

import math
import warnings
import zlib
from dataclasses import dataclass, replace
from typing import Any, Callable, Iterable, Sequence

import numpy as np
import pandas as pd
from scipy import stats

from . import controller
from .config import ConfigError, cmaes_options, default_popsize, parse_size
from .env import GOAL_POSITION, MAX_STEPS, OBSERVATIONS, PAPER_START, make_env

# ---------------------------------------------------------------------------------------------------
# configurations: keys, labels, colours, order
# ---------------------------------------------------------------------------------------------------

#: Columns that identify a configuration (a run is a configuration x a seed).
CONFIG_KEYS = ("algo", "minibatches", "size", "protocol", "env", "cfg")
RUN_KEYS = CONFIG_KEYS + ("seed",)

#: The paper's grid of configurations (protocol ``paper``, env ``mountaincar``): Figs. 2-4.
PAPER_GRID = ("DDPG x1 5x5", "DDPG x4 5x5", "DDPG x1 20x10", "CMA-ES 5x5", "CMA-ES 20x10")

#: Fixed colours of the paper's configurations (the same in every figure).
_FIXED_COLORS = {
    "DDPG x1 5x5": "#1f77b4",  # blue
    "DDPG x4 5x5": "#2ca02c",  # green
    "DDPG x1 20x10": "#17becf",  # cyan
    "DDPG x4 20x10": "#7f7f00",  # olive
    "CMA-ES 5x5": "#d62728",  # red
    "CMA-ES 20x10": "#ff7f0e",  # orange
}
#: Colours for any other configuration, picked by a stable hash (crc32) of its label.
_OTHER_COLORS = ("#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#393b79", "#637939", "#8c6d31", "#843c39",
                 "#7b4173", "#3182bd", "#31a354", "#756bb1", "#e6550d", "#636363")


def config_label(algo: str, minibatches: int = 0, size: str = "5x5", protocol: str = "paper", env: str = "mountaincar") -> str:
    """A configuration's stable label: ``"DDPG x1 5x5"``, ``"DDPG x4 20x10"``, ``"CMA-ES 5x5"``;
    ``" (original)"``, ``" (gymnasium)"`` or ``" (original, gymnasium)"`` is appended when the
    protocol is not ``paper`` or the env not ``mountaincar``."""
    base = " ".join(x for x in (*_algo_label(algo, minibatches), size) if x)
    extra = [x for x, d in ((protocol, "paper"), (env, "mountaincar")) if x != d]
    return base + (f" ({', '.join(extra)})" if extra else "")


def _algo_label(algo: str, minibatches: int) -> tuple[str, str]:
    """The registry's display name and label settings (:mod:`acvsdps.algorithms`; only those that are
    partition columns of the logs, i.e. ``minibatches``); the bare name of an unregistered algorithm."""
    from .algorithms import find

    entry = find(str(algo))
    if entry is None:
        return str(algo), ""
    parts = [fmt.format(int(minibatches)) for name, fmt in entry.label_settings if name == "minibatches"]
    return entry.display, " ".join(parts)


def config_color(label: str) -> str:
    """A fixed colour per configuration label (hex).  The paper's grid has hand-picked colours; any
    other label gets one by a stable hash, so a configuration has the same colour in every figure.
    A ``[cfg]`` suffix (see :func:`with_labels`) is ignored."""
    base = label.split(" [")[0]
    if base in _FIXED_COLORS:
        return _FIXED_COLORS[base]
    return _OTHER_COLORS[zlib.crc32(base.encode()) % len(_OTHER_COLORS)]


def _size_params(size: str) -> int:
    """Parameters of an ``AxB`` controller (0 for a size that does not parse): orders sizes."""
    try:
        return controller.n_params(parse_size(size))
    except ConfigError:
        return 0


def config_sort_key(label: str) -> tuple:
    """Order of configurations in tables and legends: DDPG before CMA-ES, then network size,
    minibatches, then protocol/env variants."""
    parts = label.split(" [")[0].split(" (")
    words = parts[0].split()
    algo = 0 if words[0] == "DDPG" else 1
    mb = int(words[1][1:]) if algo == 0 and len(words) > 1 and words[1].startswith("x") else 0
    size = words[-1]
    return (len(parts) > 1, parts[1] if len(parts) > 1 else "", algo, _size_params(size), mb, label)


def ordered_labels(labels: Iterable[str]) -> list[str]:
    return sorted(set(labels), key=config_sort_key)


def with_labels(df: pd.DataFrame) -> pd.DataFrame:
    """``df`` with a ``label`` column (see :func:`config_label`).  When several configuration hashes
    (``cfg``) share a label (e.g. two budgets), each gets ``" [cfg]"`` appended, so that different
    settings are never pooled."""
    if "label" in df.columns:
        return df
    out = df.copy()
    if out.empty:
        out["label"] = pd.Series(dtype=str)
        return out
    keys = out[list(CONFIG_KEYS)].drop_duplicates()
    keys["label"] = [config_label(r.algo, r.minibatches, r.size, r.protocol, r.env) for r in keys.itertuples()]
    dup = keys.groupby("label")["cfg"].transform("nunique") > 1
    keys.loc[dup, "label"] = keys.loc[dup, "label"] + " [" + keys.loc[dup, "cfg"].astype(str) + "]"
    return out.merge(keys, on=list(CONFIG_KEYS), how="left")


def meta_label(meta: dict[str, Any]) -> str:
    """The label of a run from its ``_run.json`` (see :func:`config_label`)."""
    c = meta.get("config", {})
    return config_label(c.get("algo", "?"), c.get("minibatches", 0), c.get("size", "?"), c.get("protocol", "paper"), c.get("env", "mountaincar"))


# ---------------------------------------------------------------------------------------------------
# which episodes a curve uses
# ---------------------------------------------------------------------------------------------------

#: Episode views: for each, which DDPG episodes and which CMA-ES episodes are used.
#:  ``paper`` (default): DDPG training episodes (noisy; what the paper logs) and CMA-ES's noise-free
#:  episode of the distribution mean after each generation;  ``train``: every counted episode (DDPG
#:  training episodes, CMA-ES candidates);  ``eval``: every noise-free evaluation episode (DDPG's
#:  optional evals, CMA-ES's mean);  ``candidates`` and ``mean`` are aliases of ``train`` and ``eval``
#:  named after what CMA-ES logs.
EPISODE_VIEWS: dict[str, dict[str, str]] = {
    "paper": {"ddpg": "train", "cmaes": "mean"},
    "train": {"ddpg": "train", "cmaes": "candidates"},
    "eval": {"ddpg": "eval", "cmaes": "mean"},
    "candidates": {"ddpg": "train", "cmaes": "candidates"},
    "mean": {"ddpg": "eval", "cmaes": "mean"},
}

EPISODE_DESCRIPTIONS = {
    "paper": "DDPG: training episodes (with exploration noise); CMA-ES: noise-free episode of the distribution mean after each generation",
    "train": "every counted episode: DDPG training episodes (with noise), CMA-ES candidate episodes",
    "eval": "noise-free evaluation episodes: DDPG evals (only if --eval-every was set), CMA-ES distribution mean",
    "candidates": "every counted episode: DDPG training episodes (with noise), CMA-ES candidate episodes",
    "mean": "noise-free evaluation episodes: DDPG evals (only if --eval-every was set), CMA-ES distribution mean",
}

STATS = ("mean", "median", "iqm")
STAT_NAMES = {"mean": "mean", "median": "median", "iqm": "IQM (25% trimmed mean)"}
METRICS = {"length": "time per episode (steps)", "episode_return": "reward per episode"}
MEASURES = ("first_success", "stay")


class AnalysisError(ConfigError):
    """An invalid analysis option or input; a :class:`acvsdps.config.ConfigError`, so the CLI prints
    its one-line message and exits with code 2."""


def check_episodes(episodes: str) -> str:
    if episodes not in EPISODE_VIEWS:
        raise AnalysisError(f"unknown episode view {episodes!r}: choose one of {', '.join(EPISODE_VIEWS)}")
    return episodes


def check_stat(stat: str) -> str:
    if stat not in STATS:
        raise AnalysisError(f"unknown statistic {stat!r}: choose one of {', '.join(STATS)}")
    return stat


def _generic_view(algo: str, episodes: str) -> str:
    from .algorithms import find

    if episodes == "paper":
        entry = find(algo)
        return entry.paper_phase if entry is not None else "train"
    return "eval" if episodes in ("eval", "mean") else "train"


def select_episodes(df: pd.DataFrame, episodes: str = "paper") -> pd.DataFrame:
    """The episodes a curve or a sample-complexity measure uses (see :data:`EPISODE_VIEWS`)."""
    view = dict(EPISODE_VIEWS[check_episodes(episodes)])
    for algo in df["algo"].unique() if len(df) else ():
        if algo not in view:  # another registered algorithm: its paper phase, or the phase the view names
            view[algo] = _generic_view(str(algo), episodes)
    masks = []
    for algo, kind in view.items():
        a = df["algo"] == algo
        if kind == "train":
            masks.append(a & (df["phase"] == "train"))
        elif kind == "eval":
            masks.append(a & (df["phase"] == "eval"))
        elif kind == "candidates":
            masks.append(a & (df["phase"] == "train"))
        elif kind == "mean":
            masks.append(a & (df["phase"] == "eval") & (df["candidate"] == -1))
    mask = np.logical_or.reduce(masks) if masks else np.zeros(len(df), bool)
    other = ~df["algo"].isin(list(view))  # an unknown backend: its training episodes
    return df[mask | (other & (df["phase"] == "train"))]


def run_table(df: pd.DataFrame) -> pd.DataFrame:
    """One row per run: configuration keys, ``label``, ``seed``, ``n_params`` and ``end`` (the run's
    final counted interaction count = the largest ``env_steps`` of any of its episodes)."""
    df = with_labels(df)
    if df.empty:
        return pd.DataFrame(columns=list(RUN_KEYS) + ["label", "n_params", "end"])
    g = df.groupby(list(RUN_KEYS) + ["label"], sort=False)
    out = g.agg(n_params=("n_params", "first"), end=("env_steps", "max")).reset_index()
    return _sort_runs(out)


def _sort_runs(t: pd.DataFrame) -> pd.DataFrame:
    if t.empty:
        return t.reset_index(drop=True)
    order = {lab: i for i, lab in enumerate(ordered_labels(t["label"]))}
    return t.assign(_o=t["label"].map(order)).sort_values(["_o", "seed"]).drop(columns="_o").reset_index(drop=True)


def _ordered_episodes(g: pd.DataFrame) -> pd.DataFrame:
    """A run's episodes in the order they finished (by counted interactions, then episode index)."""
    return g.sort_values(["env_steps", "episode"], kind="stable")


# ---------------------------------------------------------------------------------------------------
# curves on a common grid of interactions
# ---------------------------------------------------------------------------------------------------


def interaction_grid(df: pd.DataFrame, n_points: int = 300, log: bool = False, episodes: str = "paper") -> np.ndarray:
    """A grid of counted interactions covering every run in ``df``: ``n_points`` points from 0 (log:
    from the first chosen episode's count) to the largest run end, linear or geometric, as integers."""
    runs = run_table(df)
    if runs.empty:
        return np.zeros(0, dtype=np.int64)
    hi = float(runs["end"].max())
    if log:
        sel = select_episodes(df, episodes)
        lo = float(max(1.0, sel["env_steps"].min() if len(sel) else 1.0))
        grid = np.geomspace(lo, max(hi, lo + 1), n_points)
    else:
        grid = np.linspace(0.0, hi, n_points)
    return np.unique(np.round(grid).astype(np.int64))


def run_curves(
    df: pd.DataFrame,
    metric: str = "length",
    episodes: str = "paper",
    grid: np.ndarray | None = None,
    n_points: int = 300,
    log: bool = False,
) -> pd.DataFrame:
    """Per-run step curves of ``metric`` on a common grid of counted interactions.

    At grid point ``x`` a run's value is the ``metric`` of its last chosen episode that finished at or
    before ``x`` (``env_steps <= x``); NaN before its first chosen episode and past the run's end
    (``x > end``, the run's final interaction count).  Runs of unequal length therefore simply stop.

    Returns a long table: ``label, <config keys>, seed, env_steps, value`` (``env_steps`` = grid point).
    """
    if metric not in df.columns:
        raise AnalysisError(f"unknown metric {metric!r}")
    df = with_labels(df)
    runs = run_table(df)
    if grid is None:
        grid = interaction_grid(df, n_points=n_points, log=log, episodes=episodes)
    grid = np.asarray(grid)
    sel = select_episodes(df, episodes)
    parts = []
    by_run = {k: g for k, g in sel.groupby(list(RUN_KEYS), sort=False)}
    for r in runs.itertuples(index=False):
        key = tuple(getattr(r, k) for k in RUN_KEYS)
        vals = np.full(len(grid), np.nan)
        g = by_run.get(key)
        if g is not None and len(g):
            g = _ordered_episodes(g)
            x = g["env_steps"].to_numpy()
            y = g[metric].to_numpy(dtype=float)
            idx = np.searchsorted(x, grid, side="right") - 1  # last episode finished at or before x
            vals = np.where(idx >= 0, y[np.clip(idx, 0, None)], np.nan)
        vals[grid > r.end] = np.nan  # past the run's end
        part = pd.DataFrame({"env_steps": grid, "value": vals})
        for k in ("label",) + RUN_KEYS:
            part[k] = getattr(r, k)
        parts.append(part)
    cols = ["label", *RUN_KEYS, "env_steps", "value"]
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
) -> pd.DataFrame:
    """Aggregate per-run curves (from :func:`run_curves`) over seeds, per configuration and grid point.

    At each grid point only the runs that have a value there are used; ``n`` says how many.
    ``value`` is the ``stat`` over those runs; ``lo, hi`` its ``confidence`` percentile-bootstrap CI
    (runs resampled with replacement, ``n_resamples`` times, generator seeded by ``seed``; NaN when
    ``n < 2``).  Grid points that share the same set of runs are bootstrapped together.

    Returns ``label, env_steps, n, n_runs, value, lo, hi`` (``n_runs``: runs of the configuration).
    """
    check_stat(stat)
    rng = np.random.default_rng(seed)
    out = []
    for label in ordered_labels(curves["label"]) if len(curves) else []:
        c = curves[curves["label"] == label]
        wide = c.pivot_table(index="seed", columns="env_steps", values="value", aggfunc="first", dropna=False)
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
        out.append(pd.DataFrame({"label": label, "env_steps": grid, "n": n, "n_runs": M.shape[0], "value": value, "lo": lo, "hi": hi}))
    if not out:
        return pd.DataFrame(columns=["label", "env_steps", "n", "n_runs", "value", "lo", "hi"])
    return pd.concat(out, ignore_index=True)


def pooled_curve(df: pd.DataFrame, metric: str = "length", episodes: str = "paper", window: int = 50) -> pd.DataFrame:
    """The original code's view (spec §6): per configuration, all chosen episodes of all runs pooled
    into one sequence, sorted by counted interactions (ties: seed, then episode), cut at the shortest
    run's final interaction count (episodes with ``env_steps > min(end)`` dropped), then smoothed by a
    trailing sliding mean over ``window`` consecutive pooled episodes (fewer at the start).

    Returns ``label, env_steps, value, raw, n_runs``.
    """
    if window < 1:
        raise AnalysisError(f"window must be a positive number of episodes, got {window}")
    df = with_labels(df)
    runs = run_table(df)
    sel = select_episodes(df, episodes)
    out = []
    for label in ordered_labels(runs["label"]):
        cut = runs.loc[runs["label"] == label, "end"].min()
        s = sel[(sel["label"] == label) & (sel["env_steps"] <= cut)]
        s = s.sort_values(["env_steps", "seed", "episode"], kind="stable")
        raw = s[metric].to_numpy(dtype=float)
        smooth = pd.Series(raw).rolling(window, min_periods=1).mean().to_numpy()
        out.append(pd.DataFrame({"label": label, "env_steps": s["env_steps"].to_numpy(), "value": smooth, "raw": raw,
                                 "n_runs": int((runs["label"] == label).sum())}))
    if not out:
        return pd.DataFrame(columns=["label", "env_steps", "value", "raw", "n_runs"])
    return pd.concat(out, ignore_index=True)


# ---------------------------------------------------------------------------------------------------
# sample complexity: time to first success, time to stay under a threshold (right-censored)
# ---------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class StayRule:
    """When a run "stays" at or under a threshold (see :func:`stay_index`); validated on creation
    (bad values raise AnalysisError), numbers normalised (``threshold``, ``stay_frac`` float;
    ``min_after``, ``stay_window`` int).  ``StayRule()`` is the report's default rule;
    :meth:`strict` the strict one."""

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


def _stretches(lengths: np.ndarray, rule: StayRule) -> tuple[int | None, bool]:
    """The core of the "stay" rule (see :func:`stay_index`): ``(stay index or None, learned)``.

    ``ok_j = length_j <= threshold``; a window is ``stay_window`` consecutive episodes, *good* when at
    least ``stay_frac`` of them are ok.  A *good stretch* starting at ``i`` is a run of episodes
    ``i .. e-1`` with ``ok_i``, ``e - i >= max(min_after, stay_window)``, and every window that lies
    inside it good.  ``stay`` = the first ``i`` whose good stretch reaches the last episode;
    ``learned`` = some good stretch exists.
    """
    L = np.asarray(lengths, dtype=float)
    m = len(L)
    W = rule.stay_window
    need = rule.need
    if m < need:
        return None, False
    ok = L <= rule.threshold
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
    return _stretches(lengths, rule)[0]


def sample_complexity(
    df: pd.DataFrame,
    episodes: str = "paper",
    stay: StayRule = StayRule(),
) -> pd.DataFrame:
    """Per run: interactions until the first success and until the chosen episodes stay under a threshold.

    * ``first_success``: ``env_steps`` (counted interactions at the end of the episode) of the run's
      first chosen episode that reached the goal.
    * ``stay``: ``env_steps`` of episode ``i`` from :func:`stay_index` with the rule ``stay`` - the first episode (itself
      within ``threshold``) of the final stretch of at least ``max(min_after, stay_window)`` chosen
      episodes in which every ``stay_window`` consecutive episodes have at least a fraction
      ``stay_frac`` within ``threshold`` (default: half of every 20).
    * A run where the event does not happen is right-censored at its final interaction count ``end``
      (``<measure>`` = ``end``, ``<measure>_observed`` = False): never dropped.

    Runs with no chosen episode at all (e.g. DDPG with ``episodes="eval"`` but no evals) have
    ``n_episodes = 0`` and NaN times; tables leave them out.

    Returns ``label, <config keys>, seed, n_params, end, n_episodes, first_success,
    first_success_observed, stay, stay_observed``.
    """
    df = with_labels(df)
    runs = run_table(df)
    sel = select_episodes(df, episodes)
    by_run = {k: _ordered_episodes(g) for k, g in sel.groupby(list(RUN_KEYS), sort=False)}
    rows = []
    for r in runs.itertuples(index=False):
        key = tuple(getattr(r, k) for k in RUN_KEYS)
        g = by_run.get(key)
        row = {k: getattr(r, k) for k in ("label",) + RUN_KEYS + ("n_params", "end")}
        if g is None or not len(g):
            row.update(n_episodes=0, first_success=np.nan, first_success_observed=False, stay=np.nan, stay_observed=False)
            rows.append(row)
            continue
        x = g["env_steps"].to_numpy()
        goal = g["reached_goal"].to_numpy(dtype=bool)
        i_goal = int(np.argmax(goal)) if goal.any() else None
        i_stay = stay_index(g["length"].to_numpy(), stay)
        row.update(
            n_episodes=len(g),
            first_success=float(x[i_goal]) if i_goal is not None else float(r.end),
            first_success_observed=i_goal is not None,
            stay=float(x[i_stay]) if i_stay is not None else float(r.end),
            stay_observed=i_stay is not None,
        )
        rows.append(row)
    cols = ["label", *RUN_KEYS, "n_params", "end", "n_episodes", "first_success", "first_success_observed", "stay", "stay_observed"]
    return pd.DataFrame(rows, columns=cols)


def _check_measure(measure: str) -> str:
    if measure not in MEASURES:
        raise AnalysisError(f"unknown measure {measure!r}: choose one of {', '.join(MEASURES)}")
    return measure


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


def km_quantile(times: np.ndarray, observed: np.ndarray, q: float = 0.5) -> float:
    """The KM ``q``-quantile: smallest time with F(t) >= q, NaN if not reached (see :class:`KM`)."""
    return kaplan_meier(times, observed).quantile(q)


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
    _check_measure(measure)
    rows = []
    sc = sc[sc["n_episodes"] > 0]
    for label in ordered_labels(sc["label"]):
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


def compare_configs(sc: pd.DataFrame, measure: str = "stay", labels: Sequence[str] | None = None, common_horizon: bool = True) -> pd.DataFrame:
    """Pairwise comparisons of configurations on a sample-complexity measure (one row per pair A, B
    in table order).  Censored times count as larger than any observed time.

    ``common_horizon`` (default): both configurations are first censored at ``horizon`` = the shorter
    of their shortest runs (:func:`at_horizon`), so that a configuration with a larger budget does not
    win only because its runs went on longer (e.g. DDPG's 200k interactions vs CMA-ES's 200
    generations, ~3M): an event after the horizon counts as "not within the horizon" for both.

    ``p_a_better``: probability of improvement P(T_A < T_B) + 0.5 P(T_A = T_B) (A needs fewer
    interactions); ``mwu_p``: two-sided Mann-Whitney U p-value; ``median_a, median_b``: KM medians
    (each from all of its configuration's data, no horizon); ``ratio``: ``median_b / median_a`` ("B
    needs ``ratio`` times the interactions of A"), NaN when a median is not reached; ``ratio_lower``:
    when only B's median is not reached, B's median is beyond its longest run, so the ratio is at least
    ``max_end_b / median_a``.
    """
    _check_measure(measure)
    sc = sc[sc["n_episodes"] > 0]
    labels = [l for l in (labels or ordered_labels(sc["label"])) if (sc["label"] == l).any()]
    data = {}
    for l in labels:
        s = sc[sc["label"] == l]
        t, obs = s[measure].to_numpy(float), s[f"{measure}_observed"].to_numpy(bool)
        data[l] = (t, obs, km_quantile(t, obs), float(s["end"].min()), float(s["end"].max()), len(s))
    rows = []
    for i, a in enumerate(labels):
        for b in labels[i + 1 :]:
            ta, oa, ma, sa, ea, na = data[a]
            tb, ob, mb, sb, eb, nb = data[b]
            horizon = min(sa, sb) if common_horizon else float("inf")
            xa = censored_values(*at_horizon(ta, oa, horizon))
            xb = censored_values(*at_horizon(tb, ob, horizon))
            ratio = mb / ma if not (math.isnan(ma) or math.isnan(mb)) else float("nan")
            lower = float("nan")
            if not math.isnan(ma) and math.isnan(mb):
                lower = eb / ma
            rows.append({"a": a, "b": b, "n_a": na, "n_b": nb, "horizon": horizon, "p_a_better": probability_of_improvement(xa, xb),
                         "mwu_p": mann_whitney_p(xa, xb), "median_a": ma, "median_b": mb, "ratio": ratio, "ratio_lower": lower})
    cols = ["a", "b", "n_a", "n_b", "horizon", "p_a_better", "mwu_p", "median_a", "median_b", "ratio", "ratio_lower"]
    return pd.DataFrame(rows, columns=cols)


# ---------------------------------------------------------------------------------------------------
# run outcomes (spec §7)
# ---------------------------------------------------------------------------------------------------

STAYED = "learned and stayed"
STUCK = "stuck at a saturated or constant action"
COLLAPSED = "learned then collapsed"
REACHED = "reached the goal, never learned"
NEVER = "never reached the goal"
#: Outcome labels, in the order they are tested (the first that applies is the run's label).
OUTCOMES = (STAYED, COLLAPSED, STUCK, REACHED, NEVER)


def outcome_labels(
    df: pd.DataFrame,
    episodes: str = "paper",
    stay: StayRule = StayRule(),
    saturated: float = 0.9,
    still: float = 0.05,
) -> pd.DataFrame:
    """Label every run's outcome from its chosen episodes (in the order they finished), with
    ``L = stay.threshold``, a *good stretch* as in :func:`stay_index` (the :class:`StayRule` ``stay``)
    and ``k = stay.need = max(min_after, stay_window)``.  The first rule that applies is the label:

    1. ``learned and stayed``: the run stays (:func:`stay_index` finds an index: a good stretch
       reaches its last episode).
    2. ``learned then collapsed``: a good stretch existed earlier, but none reaches the end (whatever
       the final action looks like: a run that learned and then fell into a pinned action collapsed).
    3. ``stuck at a saturated or constant action``: never learned, and over its last ``k`` chosen
       episodes the mean ``saturated_frac`` is ``>= saturated`` (the policy output is pinned at
       |a| >= 0.99 on that share of steps, where a tanh output has no gradient) or the mean
       ``action_abs_mean`` is ``<= still`` (a constant action near 0: the "do not move" optimum of the
       action cost).
    4. ``reached the goal, never learned``: some chosen episode reached the goal, but there was never
       a good stretch.
    5. ``never reached the goal``: no chosen episode reached the goal.

    With ``stay.strict()`` (``stay_window=1, stay_frac=1``) a good stretch is ``min_after`` consecutive episodes all
    within ``L``.  Runs with no chosen episode get ``outcome = NaN``.  Returns ``label, <config
    keys>, seed, outcome, final_length`` (mean length of the last ``k`` chosen episodes),
    ``final_saturated``, ``final_abs_action``.
    """
    df = with_labels(df)
    runs = run_table(df)
    sel = select_episodes(df, episodes)
    by_run = {k: _ordered_episodes(g) for k, g in sel.groupby(list(RUN_KEYS), sort=False)}
    rows = []
    for r in runs.itertuples(index=False):
        key = tuple(getattr(r, k) for k in RUN_KEYS)
        g = by_run.get(key)
        row = {k: getattr(r, k) for k in ("label",) + RUN_KEYS}
        if g is None or not len(g):
            row.update(outcome=np.nan, final_length=np.nan, final_saturated=np.nan, final_abs_action=np.nan)
            rows.append(row)
            continue
        L = g["length"].to_numpy(dtype=float)
        tail = g.iloc[-stay.need:]
        sat = float(tail["saturated_frac"].mean())
        act = float(tail["action_abs_mean"].mean())
        i_stay, learned = _stretches(L, stay)
        if i_stay is not None:
            out = STAYED
        elif learned:
            out = COLLAPSED
        elif sat >= saturated or act <= still:
            out = STUCK
        elif g["reached_goal"].to_numpy(dtype=bool).any():
            out = REACHED
        else:
            out = NEVER
        row.update(outcome=out, final_length=float(tail["length"].mean()), final_saturated=sat, final_abs_action=act)
        rows.append(row)
    cols = ["label", *RUN_KEYS, "outcome", "final_length", "final_saturated", "final_abs_action"]
    return pd.DataFrame(rows, columns=cols)


def outcome_counts(outcomes: pd.DataFrame) -> pd.DataFrame:
    """Runs per configuration (rows, in table order) and outcome (columns, :data:`OUTCOMES` order)."""
    o = outcomes.dropna(subset=["outcome"])
    labels = ordered_labels(o["label"])
    t = pd.crosstab(o["label"], o["outcome"]) if len(o) else pd.DataFrame()
    t = t.reindex(index=labels, columns=list(OUTCOMES), fill_value=0).fillna(0).astype(int)
    t["total"] = t.sum(axis=1)
    t.index.name = "label"
    return t


# ---------------------------------------------------------------------------------------------------
# the paper's claims (spec §6)
# ---------------------------------------------------------------------------------------------------

CLAIMS = {
    1: "DDPG converges in fewer interactions than CMA-ES, with less variance across runs.",
    2: "The best CMA-ES evaluation is slightly better than DDPG's, but not significantly.",
    3: "DDPG with 4 minibatches per step needs fewer interactions than with 1.",
    4: "The 281-parameter actor changes nothing for DDPG, and is slightly worse for CMA-ES in convergence and stability.",
    5: "CMA-ES is slower to converge with larger actors and its memory grows quadratically with the parameter count.",
    6: "The policy found with DDPG shows a better generalization outside the illustrated trajectory than the one found with CMA-ES (Fig. 1).",
}
SUPPORTED, NOT_SUPPORTED, INCONCLUSIVE = "supported", "not supported", "inconclusive"


def cmaes_memory_bytes(n: int, popsize: int | None = None) -> int:
    """Bytes that a pycma ``CMAEvolutionStrategy`` in ``n`` dimensions, made with training's options
    (:func:`acvsdps.config.cmaes_options`, full covariance, pycma's default population unless
    ``popsize``), holds after one ask/tell (``tracemalloc``; numpy reports its buffers to it).  Its
    covariance matrix alone is ``n^2`` float64 = ``8 n^2`` bytes."""
    import tracemalloc

    import cma

    opts = cmaes_options(popsize or default_popsize(n), False, np.random.default_rng(0))  # training's options
    tracemalloc.start()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            es = cma.CMAEvolutionStrategy(np.zeros(n), 0.5, opts)
            X = es.ask()
            es.tell(X, [float(np.sum(np.square(x))) for x in X])
        current, _ = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    del es
    return int(current)


def find_label(labels: Iterable[str], base: str, protocol: str = "paper", env: str = "mountaincar", df: pd.DataFrame | None = None) -> tuple[str | None, str]:
    """The label among ``labels`` for a base label of the paper's grid (e.g. ``"DDPG x1 5x5"``) at a
    protocol/env, and the wanted label.  When several configuration hashes share it (``" [cfg]"``
    labels), the one with the most runs in ``df`` (rows of :func:`sample_complexity` or episodes)."""
    want = config_label(*_parse_base(base), protocol=protocol, env=env)
    cands = sorted(l for l in set(labels) if l.split(" [")[0] == want)
    if not cands:
        return None, want
    if len(cands) == 1 or df is None:
        return cands[0], want
    counts = {l: int(df.loc[df["label"] == l, "seed"].nunique()) for l in cands}
    return max(cands, key=lambda l: (counts[l], l)), want


def _find(sc: pd.DataFrame, base: str, protocol: str, env: str) -> tuple[str | None, str]:
    return find_label(sc["label"].unique(), base, protocol, env, sc)


def _parse_base(base: str) -> tuple[str, int, str]:
    w = base.split()
    if w[0] == "DDPG":
        return "ddpg", int(w[1][1:]), w[2]
    return "cmaes", 0, w[1]


def format_count(x: Any, none: str = "not reached") -> str:
    """An interaction or step count as the reports print it - ``12,345``; NaN: "not reached"; +inf:
    "unbounded" (e.g. a confidence interval's open end); ``None``: ``none`` - the one formatter of
    counts (claims, tables and report)."""
    if x is None:
        return none
    try:
        xf = float(x)
    except (TypeError, ValueError):
        return str(x)
    if math.isnan(xf):
        return "not reached"
    if math.isinf(xf):
        return "unbounded"
    return f"{xf:,.0f}"





def _p(x: float) -> str:
    return "nan" if math.isnan(x) else (f"{x:.2g}" if x < 0.001 else f"{x:.3f}")


def test_claims(
    df: pd.DataFrame,
    episodes: str = "paper",
    stay: StayRule = StayRule(),
    measure: str = "stay",
    alpha: float = 0.05,
    min_runs: int = 5,
    protocol: str = "paper",
    env: str = "mountaincar",
    memory: bool = True,
    sc: pd.DataFrame | None = None,
    gen: pd.DataFrame | None = None,
) -> pd.DataFrame:
    """Test the paper's six claims (spec §6; the sixth is its reading of Fig. 1) on the data; one row per claim.

    Columns: ``claim`` (1-6), ``text``, ``verdict`` (``supported`` / ``not supported`` /
    ``inconclusive``), ``statistic`` (the numbers behind the verdict), ``n`` (runs per configuration
    used), ``explanation`` (one line).  A claim is ``inconclusive`` when a configuration it needs is
    missing or has fewer than ``min_runs`` runs, or its statistic cannot be computed.  "Converges"
    means the sample-complexity ``measure`` (default ``stay``: time until the chosen episodes stay at
    or under ``stay.threshold`` steps, :class:`StayRule`), both configurations censored at their common horizon (the shorter
    of their shortest runs, see :func:`compare_configs`), censored runs ranked last; "significant" means a two-sided
    Mann-Whitney U p-value < ``alpha``; PoI is the probability of improvement.  The exact tests:

    1. DDPG x1 5x5 vs CMA-ES 5x5.  Faster: PoI(T_DDPG < T_CMA) > 0.5 and p < alpha.  Less variance:
       the KM interquartile range q75 - q25 of T is smaller for DDPG (a configuration whose q75 is not
       reached has IQR > max_end - q25; inconclusive if that cannot decide it).  Supported iff both.
    2. Per run, the best episode = the shortest ``length`` among all its logged episodes (every phase:
       DDPG training and eval episodes, every CMA-ES candidate and mean).  CMA-ES 5x5 vs DDPG x1 5x5:
       supported iff PoI(best_CMA < best_DDPG) > 0.5 and p >= alpha (better, not significantly).
    3. DDPG x4 5x5 vs DDPG x1 5x5: supported iff PoI(T_x4 < T_x1) > 0.5 and p < alpha.
    4. (a) DDPG x1 20x10 vs DDPG x1 5x5: no significant difference in T (p >= alpha);
       (b) CMA-ES 20x10 worse than CMA-ES 5x5 in convergence, PoI(T_5x5 < T_20x10) > 0.5, and in
       long-run stability, PoI(s_5x5 < s_20x10) > 0.5 with s = the standard deviation of the lengths
       of the last quarter of the run's chosen episodes ("slightly": the direction is required,
       significance is not).  Supported iff (a) and (b).
    5. (a) CMA-ES 20x10 slower than CMA-ES 5x5: PoI(T_5x5 < T_20x10) > 0.5 and p < alpha;
       (b) memory: the log-log slope of pycma's retained memory (:func:`cmaes_memory_bytes`) between
       281 and 1000 parameters is >= 1.8 (quadratic); with ``memory=False`` the covariance's known
       ``8 n^2`` bytes is used (slope 2).  Supported iff (a) and (b).
    6. ``gen``: every final policy run from a grid of start states over the whole state plane
       (:func:`acvsdps.generalization.policy_generalization`; without it the claim is inconclusive).
       DDPG x1 5x5 vs CMA-ES 5x5 on ``success_frac``, the fraction of the grid's starts from which the
       policy reaches the goal (:func:`compare_generalization`): supported iff PoI(s_DDPG > s_CMA) > 0.5
       and p < alpha; inconclusive when fewer than ``min_runs`` runs of either have a final policy.
    """
    _check_measure(measure)
    df = with_labels(df)
    if sc is None:
        sc = sample_complexity(df, episodes, stay)
    sc = sc[sc["n_episodes"] > 0]
    rows: list[dict[str, Any]] = []

    def get(base: str):
        lab, want = _find(sc, base, protocol, env)
        if lab is None:
            return None, want, None
        s = sc[sc["label"] == lab]
        return lab, want, s

    def need(*bases: str):
        found, ns, problems = [], [], []
        for b in bases:
            lab, want, s = get(b)
            if lab is None:
                problems.append(f"{want} missing")
                ns.append(f"{want}: 0")
                found.append(None)
                continue
            ns.append(f"{lab}: {len(s)}")
            if len(s) < min_runs:
                problems.append(f"{lab} has {len(s)} runs (< {min_runs})")
            found.append((lab, s))
        return found, "; ".join(ns), problems

    def km_of(s):
        return kaplan_meier(s[measure].to_numpy(float), s[f"{measure}_observed"].to_numpy(bool))

    what = "time to stay <= %g steps" % stay.threshold if measure == "stay" else "time to first success"

    def add(claim, verdict, statistic, n, explanation):
        rows.append({"claim": claim, "text": CLAIMS[claim], "verdict": verdict, "statistic": statistic, "n": n, "explanation": explanation})

    def thin(claim, n, problems):
        add(claim, INCONCLUSIVE, "", n, "; ".join(problems))

    hz: list[float] = []  # the horizon of the last comparison

    def faster(a, b):
        """PoI(T_a < T_b), p (both censored at the common horizon, see compare_configs), KM medians."""
        horizon = min(float(a["end"].min()), float(b["end"].min()))
        xa = censored_values(*at_horizon(a[measure].to_numpy(float), a[f"{measure}_observed"].to_numpy(bool), horizon))
        xb = censored_values(*at_horizon(b[measure].to_numpy(float), b[f"{measure}_observed"].to_numpy(bool), horizon))
        hz.append(horizon)
        return probability_of_improvement(xa, xb), mann_whitney_p(xa, xb), km_of(a).quantile(0.5), km_of(b).quantile(0.5)

    # -- claim 1 ---------------------------------------------------------------------------------
    (f, n, problems) = need("DDPG x1 5x5", "CMA-ES 5x5")
    if problems:
        thin(1, n, problems)
    else:
        (ld, d), (lc, c) = f
        poi, p, md, mc = faster(d, c)
        iqr = []
        for s in (d, c):
            km = km_of(s)
            q25, q75 = km.quantile(0.25), km.quantile(0.75)
            if math.isnan(q25):
                iqr.append((float("nan"), "undefined"))
            elif math.isnan(q75):
                iqr.append((float(s["end"].max()) - q25, "lower bound"))
            else:
                iqr.append((q75 - q25, "exact"))
        (vd, kd), (vc, kc) = iqr
        # an IQR from an unreached q75 is only a lower bound on the spread: decide only what it can decide
        if kd == "exact" and kc == "exact":
            less_var = vd < vc
        elif kd == "exact" and kc == "lower bound":
            less_var = True if vd < vc else None
        elif kd == "lower bound" and kc == "exact":
            less_var = False if vd >= vc else None
        else:
            less_var = None
        fast = poi > 0.5 and p < alpha
        stat = (f"{what}: KM median {ld} {format_count(md)} vs {lc} {format_count(mc)}; PoI(DDPG<CMA-ES)={poi:.2f}, MWU p={_p(p)} (within {format_count(hz[-1])}); "
                f"KM IQR {format_count(vd)}{' (>=)' if kd == 'lower bound' else ''} vs {format_count(vc)}{' (>=)' if kc == 'lower bound' else ''}")
        if not fast:
            why = "DDPG is not significantly faster" if poi > 0.5 else "DDPG is not faster"
            add(1, NOT_SUPPORTED, stat, n, f"{why} (PoI={poi:.2f}, p={_p(p)})")
        elif less_var is None:
            add(1, INCONCLUSIVE, stat, n, "DDPG is significantly faster, but the spread across runs cannot be compared (KM quartiles not reached)")
        elif less_var:
            add(1, SUPPORTED, stat, n, "DDPG is significantly faster and its runs spread less")
        else:
            add(1, NOT_SUPPORTED, stat, n, "DDPG is significantly faster, but its runs do not spread less than CMA-ES's")

    # -- claim 2 ---------------------------------------------------------------------------------
    (f, n, problems) = need("CMA-ES 5x5", "DDPG x1 5x5")
    if problems:
        thin(2, n, problems)
    else:
        (lc, c), (ld, d) = f
        best = df.groupby(list(RUN_KEYS))["length"].min()

        def bests(s):
            idx = pd.MultiIndex.from_frame(s[list(RUN_KEYS)])
            return best.reindex(idx).to_numpy(dtype=float)

        bc, bd = bests(c), bests(d)
        poi = probability_of_improvement(bc, bd)
        p = mann_whitney_p(bc, bd)
        stat = (f"best episode length (all logged episodes): median {lc} {np.median(bc):.0f} (min {bc.min():.0f}) vs "
                f"{ld} {np.median(bd):.0f} (min {bd.min():.0f}); PoI(CMA-ES<DDPG)={poi:.2f}, MWU p={_p(p)}")
        if poi > 0.5 and p >= alpha:
            add(2, SUPPORTED, stat, n, "CMA-ES's best episodes tend to be shorter than DDPG's, and the difference is not significant")
        elif poi > 0.5:
            add(2, NOT_SUPPORTED, stat, n, "CMA-ES's best episodes are significantly shorter than DDPG's (the paper says: not significantly)")
        else:
            add(2, NOT_SUPPORTED, stat, n, "CMA-ES's best episodes are not shorter than DDPG's")

    # -- claim 3 ---------------------------------------------------------------------------------
    (f, n, problems) = need("DDPG x4 5x5", "DDPG x1 5x5")
    if problems:
        thin(3, n, problems)
    else:
        (l4, d4), (l1, d1) = f
        poi, p, m4, m1 = faster(d4, d1)
        stat = f"{what}: KM median {l4} {format_count(m4)} vs {l1} {format_count(m1)}; PoI(x4<x1)={poi:.2f}, MWU p={_p(p)} (within {format_count(hz[-1])})"
        if poi > 0.5 and p < alpha:
            add(3, SUPPORTED, stat, n, "4 minibatches per step need significantly fewer interactions than 1")
        elif poi > 0.5:
            add(3, NOT_SUPPORTED, stat, n, f"4 minibatches tend to need fewer interactions, but not significantly (p={_p(p)})")
        else:
            add(3, NOT_SUPPORTED, stat, n, "4 minibatches do not need fewer interactions than 1")

    # -- claim 4 ---------------------------------------------------------------------------------
    (f, n, problems) = need("DDPG x1 5x5", "DDPG x1 20x10", "CMA-ES 5x5", "CMA-ES 20x10")
    if problems:
        thin(4, n, problems)
    else:
        (ld5, d5), (ld20, d20), (lc5, c5), (lc20, c20) = f
        poi_d, p_d, md5, md20 = faster(d5, d20)
        hz_d = hz[-1]
        poi_c, p_c, mc5, mc20 = faster(c5, c20)
        hz_c = hz[-1]
        stab = _stability(df, episodes)

        def stab_of(s):
            idx = pd.MultiIndex.from_frame(s[list(RUN_KEYS)])
            return stab.reindex(idx).to_numpy(dtype=float)

        s5, s20 = stab_of(c5), stab_of(c20)
        s5, s20 = s5[~np.isnan(s5)], s20[~np.isnan(s20)]
        poi_s = probability_of_improvement(s5, s20)
        p_s = mann_whitney_p(s5, s20)
        a_ok = p_d >= alpha
        b_conv = poi_c > 0.5
        b_stab = poi_s > 0.5
        stat = (f"DDPG {what}: KM median 5x5 {format_count(md5)} vs 20x10 {format_count(md20)}, PoI(5x5<20x10)={poi_d:.2f}, p={_p(p_d)} (within {format_count(hz_d)}); "
                f"CMA-ES: KM median 5x5 {format_count(mc5)} vs 20x10 {format_count(mc20)}, PoI(5x5<20x10)={poi_c:.2f}, p={_p(p_c)} (within {format_count(hz_c)}); "
                f"CMA-ES long-run length SD: median 5x5 {np.median(s5) if len(s5) else float('nan'):.0f} vs 20x10 "
                f"{np.median(s20) if len(s20) else float('nan'):.0f}, PoI(5x5<20x10)={poi_s:.2f}, p={_p(p_s)}")
        failed = []
        if not a_ok:
            failed.append(f"the 20x10 actor significantly changes DDPG's {what} (p={_p(p_d)})")
        if not b_conv:
            failed.append("CMA-ES 20x10 does not converge later than 5x5")
        if not b_stab:
            failed.append("CMA-ES 20x10 is not less stable on the long run than 5x5")
        if failed:
            add(4, NOT_SUPPORTED, stat, n, "; ".join(failed))
        else:
            add(4, SUPPORTED, stat, n, f"no significant change for DDPG (p={_p(p_d)}, which with n this small is weak evidence of no effect); "
                                       "CMA-ES 20x10 converges later and varies more on the long run")

    # -- claim 5 ---------------------------------------------------------------------------------
    (f, n, problems) = need("CMA-ES 5x5", "CMA-ES 20x10")
    if problems:
        thin(5, n, problems)
    else:
        (lc5, c5), (lc20, c20) = f
        poi, p, m5, m20 = faster(c5, c20)
        n5, n20 = int(c5["n_params"].iloc[0]), int(c20["n_params"].iloc[0])
        cov5, cov20 = 8 * n5 * n5, 8 * n20 * n20
        if memory:
            sizes = (n20, 1000) if n20 < 1000 else (n5, n20)
            m_lo, m_hi = cmaes_memory_bytes(sizes[0]), cmaes_memory_bytes(sizes[1])
            slope = math.log(m_hi / m_lo) / math.log(sizes[1] / sizes[0])
            mem = (f"pycma memory measured {m_lo / 1e6:.2f} MB at n={sizes[0]}, {m_hi / 1e6:.2f} MB at n={sizes[1]}: "
                   f"log-log slope {slope:.2f}")
        else:
            slope = 2.0
            mem = "memory not measured: covariance n^2 float64 (slope 2 by construction)"
        stat = (f"CMA-ES {what}: KM median {lc5} {format_count(m5)} vs {lc20} {format_count(m20)}, PoI(5x5<20x10)={poi:.2f}, MWU p={_p(p)} (within {format_count(hz[-1])}); "
                f"covariance {cov5 / 1e3:.1f} kB (n={n5}) vs {cov20 / 1e3:.1f} kB (n={n20}); {mem}")
        slower = poi > 0.5 and p < alpha
        quad = slope >= 1.8
        if slower and quad:
            add(5, SUPPORTED, stat, n, "the larger actor converges significantly later and memory grows ~quadratically")
        elif quad:
            why = "tends to converge later, but not significantly" if poi > 0.5 else "does not converge later"
            add(5, NOT_SUPPORTED, stat, n, f"memory grows ~quadratically, but the larger actor {why} (p={_p(p)})")
        else:
            add(5, NOT_SUPPORTED, stat, n, f"measured memory does not grow quadratically (slope {slope:.2f})")

    # -- claim 6 ---------------------------------------------------------------------------------
    (f, n, problems) = need("DDPG x1 5x5", "CMA-ES 5x5")
    if problems:
        thin(6, n, problems)
    elif gen is None:
        add(6, INCONCLUSIVE, "", n, "the final policies were not run from the start grid (no run metadata)")
    else:
        (ld, d), (lc, c) = f
        r = compare_generalization(gen, d, c, "success_frac")
        verdict, why = generalization_verdict(r, alpha, min_runs)
        r_len = compare_generalization(gen, d, c, "mean_length")
        grid = gen.attrs.get("grid", {})
        starts = f"{grid['n_pos'] * grid['n_vel']} starts ({grid['n_pos']} x {grid['n_vel']})" if grid else "the grid's starts"
        stat = (f"fraction of {starts} over the whole plane from which the final policy reaches the goal: median {ld} "
                f"{r['median_a']:.0%} (mean {r['mean_a']:.0%}; {r['full_a']}/{r['n_a']} from every start) vs {lc} {r['median_b']:.0%} "
                f"(mean {r['mean_b']:.0%}; {r['full_b']}/{r['n_b']}); PoI(DDPG>CMA-ES)={r['poi']:.2f}, MWU p={_p(r['p'])}; "
                f"mean episode length over the grid (a failure counts 999): median {r_len['median_a']:.0f} vs {r_len['median_b']:.0f} steps")
        poi, p = r["poi"], r["p"]
        explanation = {
            "thin": f"only {r['n_a']} {ld} / {r['n_b']} {lc} runs have a final policy to run (< {min_runs})",
            "better": "DDPG's final policies reach the goal from significantly more of the plane than CMA-ES's",
            "not significantly": f"DDPG's final policies tend to reach the goal from more of the plane, but not significantly (p={_p(p)})",
            "worse": f"CMA-ES's final policies reach the goal from significantly more of the plane than DDPG's (PoI={poi:.2f}, p={_p(p)})",
            "not better": f"DDPG's final policies do not reach the goal from more of the plane than CMA-ES's (PoI={poi:.2f}, p={_p(p)})",
        }[why]
        add(6, verdict, stat if why != "thin" or min(r["n_a"], r["n_b"]) else "", n, explanation)
    return pd.DataFrame(rows, columns=["claim", "text", "verdict", "statistic", "n", "explanation"])


test_claims.__test__ = False  # not a pytest test despite its name


def _stability(df: pd.DataFrame, episodes: str) -> pd.Series:
    """Per run: the standard deviation (ddof 1) of the lengths of the last quarter of its chosen
    episodes (the last ``ceil(m / 4)`` of ``m``, at least 2); NaN with fewer than 2 chosen episodes."""
    sel = select_episodes(df, episodes)
    out = {}
    for key, g in sel.groupby(list(RUN_KEYS), sort=False):
        x = _ordered_episodes(g)["length"].to_numpy(float)
        x = x[-max(2, math.ceil(len(x) / 4)):]
        out[key] = float(np.std(x, ddof=1)) if len(x) >= 2 else float("nan")
    s = pd.Series(out, dtype=float)
    if len(s):
        s.index = pd.MultiIndex.from_tuples(list(out), names=list(RUN_KEYS))
    return s


# ---------------------------------------------------------------------------------------------------
# claim 6: generalization of the final policies over the state plane (acvsdps.generalization)
# ---------------------------------------------------------------------------------------------------

#: Per-policy measures of :func:`acvsdps.generalization.policy_generalization` that claim 6 compares,
#: and whether a larger value is better.
GEN_MEASURES = {"success_frac": True, "mean_length": False}


def generalization_values(gen: pd.DataFrame, runs: pd.DataFrame, column: str = "success_frac") -> np.ndarray:
    """``column`` of ``gen`` (one row per run) for the runs of ``runs`` (rows with the run keys, e.g.
    of :func:`sample_complexity`) that have a row there, in ``runs``' order."""
    if runs.empty or gen.empty:
        return np.zeros(0)
    g = gen.drop_duplicates(list(RUN_KEYS)).set_index(list(RUN_KEYS))[column]
    x = g.reindex(pd.MultiIndex.from_frame(runs[list(RUN_KEYS)])).to_numpy(dtype=float)
    return x[~np.isnan(x)]


def compare_generalization(gen: pd.DataFrame, a: pd.DataFrame, b: pd.DataFrame, column: str = "success_frac") -> dict[str, Any]:
    """Runs ``a`` vs runs ``b`` on a per-policy generalization measure (:data:`GEN_MEASURES`), with the
    comparison every claim uses: ``poi`` = P(A better) + 0.5 P(tie) over all pairs of one policy of each
    (:func:`probability_of_improvement`; better = larger ``success_frac``, smaller ``mean_length``),
    ``p`` = two-sided Mann-Whitney U (:func:`mann_whitney_p`).  Also ``n``, ``median``, ``mean`` and
    ``full`` (policies that reach the goal from every start) of each, suffixed ``_a`` / ``_b``."""
    higher = GEN_MEASURES[column]
    xa, xb = generalization_values(gen, a, column), generalization_values(gen, b, column)
    out: dict[str, Any] = {"column": column}
    for k, x in (("a", xa), ("b", xb)):
        out.update({f"n_{k}": len(x), f"median_{k}": float(np.median(x)) if len(x) else float("nan"),
                    f"mean_{k}": float(np.mean(x)) if len(x) else float("nan"),
                    f"full_{k}": int(np.sum(x >= 1.0)) if column == "success_frac" else 0})
    out["poi"] = probability_of_improvement(-xa, -xb) if higher else probability_of_improvement(xa, xb)
    out["p"] = mann_whitney_p(xa, xb)
    return out


def generalization_verdict(r: dict[str, Any], alpha: float = 0.05, min_runs: int = 5) -> tuple[str, str]:
    """Claim 6's verdict on :func:`compare_generalization` of DDPG (A) vs CMA-ES (B), and why:
    ``(inconclusive, thin)`` with fewer than ``min_runs`` policies on a side; ``(supported, better)`` iff
    PoI > 0.5 and p < alpha; else not supported: ``not significantly`` (PoI > 0.5), ``worse`` (PoI < 0.5
    and p < alpha: B significantly better), ``not better``."""
    if min(r["n_a"], r["n_b"]) < min_runs:
        return INCONCLUSIVE, "thin"
    if r["poi"] > 0.5 and r["p"] < alpha:
        return SUPPORTED, "better"
    if r["poi"] > 0.5:
        return NOT_SUPPORTED, "not significantly"
    if r["poi"] < 0.5 and r["p"] < alpha:
        return NOT_SUPPORTED, "worse"
    return NOT_SUPPORTED, "not better"


#: Claim 6's sensitivity variants: (key, DDPG configuration, CMA-ES configuration, measure, only runs that learned).
GEN_VARIANTS = (
    ("claim", "DDPG x1 5x5", "CMA-ES 5x5", "success_frac", False),
    ("steps", "DDPG x1 5x5", "CMA-ES 5x5", "mean_length", False),
    ("learned", "DDPG x1 5x5", "CMA-ES 5x5", "success_frac", True),
    ("20x10", "DDPG x1 20x10", "CMA-ES 20x10", "success_frac", False),
)


def generalization_sensitivity(
    gen: pd.DataFrame, sc: pd.DataFrame, measure: str = "stay", alpha: float = 0.05, min_runs: int = 5,
    protocol: str = "paper", env: str = "mountaincar",
) -> pd.DataFrame:
    """Claim 6's test (:func:`test_claims`) and its variants (:data:`GEN_VARIANTS`): the mean episode
    length over the grid instead of the success fraction; only the runs that learned (``measure``
    observed in ``sc``, e.g. the run stays at or under the threshold); the 20x10 actors.  One row per
    variant: ``variant, a, b, column, learned_only`` and the numbers of :func:`compare_generalization`
    (NaN when a configuration is missing), ``verdict`` and ``why`` (:func:`generalization_verdict`;
    ``missing`` when a configuration is)."""
    _check_measure(measure)
    sc = sc[sc["n_episodes"] > 0]
    rows = []
    for key, base_a, base_b, column, learned in GEN_VARIANTS:
        la, want_a = _find(sc, base_a, protocol, env)
        lb, want_b = _find(sc, base_b, protocol, env)
        row: dict[str, Any] = {"variant": key, "a": la or want_a, "b": lb or want_b, "column": column, "learned_only": learned}
        if la is None or lb is None:
            rows.append({**row, "verdict": INCONCLUSIVE, "why": "missing"})
            continue
        a, b = sc[sc["label"] == la], sc[sc["label"] == lb]
        if learned:
            a, b = a[a[f"{measure}_observed"].astype(bool)], b[b[f"{measure}_observed"].astype(bool)]
        r = compare_generalization(gen, a, b, column)
        verdict, why = generalization_verdict(r, alpha, min_runs)
        rows.append({**row, **{k: v for k, v in r.items() if k != "column"}, "verdict": verdict, "why": why})
    cols = ["variant", "a", "b", "column", "learned_only", "n_a", "n_b", "median_a", "median_b", "mean_a", "mean_b",
            "full_a", "full_b", "poi", "p", "verdict", "why"]
    return pd.DataFrame(rows).reindex(columns=cols)


# ---------------------------------------------------------------------------------------------------
# the final policy (Fig. 1): the action over the state plane, the trajectory (acvsdps.controller.forward)
# ---------------------------------------------------------------------------------------------------

def _meta_policy(meta: dict[str, Any], which: str = "final") -> tuple[np.ndarray, tuple[int, int], str, str, str]:
    c = meta["config"]
    s = c.get("settings", {})
    params = meta.get("best_params") if which == "best" else meta.get("final_params")
    if params is None:
        raise AnalysisError(f"run {meta.get('path', '?')} has no {which}_params")
    params, hidden = np.asarray(params, float).ravel(), tuple(c["hidden"])
    if params.size != controller.n_params(hidden):
        raise AnalysisError(f"run {meta.get('path', '?')}: {which}_params has {params.size} entries, a {hidden[0]}x{hidden[1]} controller needs {controller.n_params(hidden)}")
    return params, hidden, s.get("activation", "relu"), s.get("actor_output", "tanh"), c.get("env", "mountaincar")


def policy_map(meta: dict[str, Any], n_pos: int = 201, n_vel: int = 141, which: str = "final",
               positions: tuple[float, float] = (-1.4, 0.6), velocities: tuple[float, float] = (-0.07, 0.07)) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A run's policy over the (position, velocity) plane: ``(p [n_pos], v [n_vel], action [n_vel, n_pos])``
    on a grid of positions [-1.4, 0.6] x velocities [-0.07, 0.07], through the run's environment's
    observation (:data:`acvsdps.env.OBSERVATIONS`, what its ``observe()`` returns) and the NumPy
    controller (:func:`acvsdps.controller.forward`)."""
    params, hidden, act, out, env = _meta_policy(meta, which)
    p = np.linspace(*positions, n_pos)
    v = np.linspace(*velocities, n_vel)
    P, V = np.meshgrid(p, v)
    a = controller.forward(params, hidden, OBSERVATIONS[env](P.ravel(), V.ravel()), act, out).reshape(n_vel, n_pos)
    return p, v, a


def policy_trajectory(meta: dict[str, Any], which: str = "final", max_steps: int = MAX_STEPS) -> pd.DataFrame:
    """The noise-free episode of a run's policy from the paper's start state (-0.5, 0) in the run's
    environment (``acvsdps.env``; Gymnasium's random start is replaced by -0.5 as well).

    Returns one row per state visited: ``t, p, v, action`` (action taken there; NaN at the last state)
    and the attrs ``reached_goal`` and ``length``."""
    params, hidden, act, out, env_name = _meta_policy(meta, which)
    env = make_env(env_name, 1, max_steps=max_steps)
    env.reset(None, PAPER_START[0])
    ps, vs, acts = [float(env.p[0])], [float(env.v[0])], []
    goal = False
    while True:
        a = controller.forward(params, hidden, env.observe(), act, out)
        _, _, term, trunc = env.step(a)
        acts.append(float(a[0]))
        ps.append(float(env.p[0]))
        vs.append(float(env.v[0]))
        if term[0] or trunc[0]:
            goal = bool(term[0])
            break
    acts.append(float("nan"))
    t = pd.DataFrame({"t": np.arange(len(ps)), "p": ps, "v": vs, "action": acts})
    t.attrs.update(reached_goal=goal, length=len(ps) - 1, goal_position=GOAL_POSITION)
    return t


def representative_seed(sc: pd.DataFrame, label: str, measure: str = "stay", seed: int | None = None, learned_only: bool = False) -> int | None:
    """The seed shown for a configuration in Fig. 1: ``seed`` if given (and present), else the run with
    the median sample complexity: runs sorted by ``measure`` (censored = +inf), ties broken by the other
    measure (``first_success`` <-> ``stay``, censored = +inf), then by seed; the element at index
    ``(n - 1) // 2`` (the lower median).  ``learned_only``: the median among the runs whose ``measure``
    was observed (those that learned, see :func:`learned_runs`) when there is one, so that a
    configuration where fewer than half the runs learn is shown by a run that learned, not by a stuck
    one.  ``None`` if the configuration has no runs."""
    s = sc[sc["label"] == label]
    if s.empty:
        return None
    if seed is not None:
        return int(seed) if (s["seed"] == seed).any() else None
    if learned_only and s[f"{measure}_observed"].astype(bool).any():
        s = s[s[f"{measure}_observed"].astype(bool)]
    other = "first_success" if measure == "stay" else "stay"
    key = censored_values(s[measure].to_numpy(float), s[f"{measure}_observed"].to_numpy(bool))
    if other in s.columns and f"{other}_observed" in s.columns:
        key2 = censored_values(s[other].to_numpy(float), s[f"{other}_observed"].to_numpy(bool))
    else:
        key2 = np.zeros(len(s))
    order = np.lexsort((s["seed"].to_numpy(), key2, key))
    return int(s["seed"].to_numpy()[order[(len(order) - 1) // 2]])


def learned_runs(sc: pd.DataFrame, label: str, measure: str = "stay") -> tuple[int, int]:
    """``(runs that learned, runs)`` of a configuration: runs with at least one chosen episode, and
    among them those whose ``measure`` was observed (``stay``: the run stays at or under the threshold)."""
    s = sc[(sc["label"] == label) & (sc["n_episodes"] > 0)] if "n_episodes" in sc.columns else sc[sc["label"] == label]
    return int(s[f"{measure}_observed"].astype(bool).sum()), len(s)


# ---------------------------------------------------------------------------------------------------
# metadata summaries (for the report)
# ---------------------------------------------------------------------------------------------------


def metas_table(metas: list[dict[str, Any]]) -> pd.DataFrame:
    """One row per run folder's ``_run.json``: label, seed, status, complete, config_id, budget,
    env_steps, wall_time_s, started_at, code_revision, path."""
    rows = []
    for m in metas:
        c = m.get("config", {})
        rows.append({
            "label": meta_label(m), "algo": c.get("algo"), "size": c.get("size"), "protocol": c.get("protocol"), "env": c.get("env"),
            "minibatches": c.get("minibatches"), "seed": m.get("seed"), "status": m.get("status", "?"), "complete": bool(m.get("complete", False)),
            "config_id": m.get("config_id"), "budget": c.get("budget"), "generations": (c.get("settings") or {}).get("generations"),
            "env_steps": m.get("env_steps"), "wall_time_s": m.get("wall_time_s"), "started_at": m.get("started_at"),
            "code_revision": m.get("code_revision", "unknown"), "path": m.get("path"),
        })
    return pd.DataFrame(rows)


def wall_time_table(metas: list[dict[str, Any]]) -> pd.DataFrame:
    """Wall time per configuration (``label, config_id``).  Seeds of one ``train`` job run together as
    one batch, and each run's ``wall_time_s`` is the time from the job's start to that seed's end, so a
    job's time is its slowest seed's; a configuration's time is the sum over its jobs (``config_id,
    started_at``).  Complete runs only."""
    t = metas_table(metas)
    cols = ["label", "config_id", "jobs", "runs", "wall_time_s"]
    if t.empty or not t["complete"].any():
        return pd.DataFrame(columns=cols)
    t = t[t["complete"]]
    jobs = t.groupby(["label", "config_id", "started_at"], dropna=False).agg(runs=("seed", "size"), wall=("wall_time_s", "max")).reset_index()
    out = jobs.groupby(["label", "config_id"], dropna=False).agg(jobs=("wall", "size"), runs=("runs", "sum"), wall_time_s=("wall", "sum")).reset_index()
    order = {l: i for i, l in enumerate(ordered_labels(out["label"]))}
    return out.sort_values("label", key=lambda s: s.map(order), kind="stable").reset_index(drop=True)[cols]
