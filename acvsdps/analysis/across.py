"""Across tasks (issue 9 part 3): threshold-normalised scores and rliable's aggregates over several tasks.

Per run, its **score** is its final performance: the mean of the return (a Gymnasium task) or of the
length (the paper's cars) over its last ``last`` chosen episodes.  Per task it is **normalised** so
that 0 is where the runs started and 1 is the task's success threshold:

* a task judged by its return (:mod:`acvsdps.analysis.success`): ``(R - R0) / (R* - R0)``, with ``R*``
  the task's threshold and ``R0`` the median return of the runs' first chosen episode (untrained
  policies);
* the paper's cars (judged by the length): ``(L0 - L) / (L0 - L*)``, with ``L*`` the stay rule's
  threshold (200 steps) and ``L0`` the median length of the runs' first chosen episode.

Across the tasks, per **algorithm configuration** (the configuration without its task: algorithm,
minibatches, size, protocol), as rliable (Agarwal et al., 2021) aggregates:

* the **interquartile mean** (IQM, 25 % trimmed mean) of all its runs' normalised scores, with a
  percentile-bootstrap CI from a *stratified* bootstrap (runs resampled within each task);
* its **performance profile**: the fraction of runs whose normalised score exceeds ``tau``, over a grid
  of ``tau``, with the same bootstrap's pointwise CI;
* pairwise **probability of improvement**: the average over the tasks both ran of P(score_A > score_B)
  + 0.5 P(tie) (pairs of one run of each);
* its **sample-efficiency curve** (:func:`iqm_curves`, rliable's IQM against the training budget): at each
  point of a grid of interactions, each run's score so far (the mean of its last ``last`` chosen episodes
  finished by then) normalised as above, their IQM over the runs that have data there, and a stratified
  bootstrap CI (runs resampled within each task).

When one task has several configuration hashes of one algorithm configuration (other settings under
one label), the one with the most runs stands for it there, and :func:`across_tasks` says which were
left out.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy import stats

from acvsdps.analysis.complexity import probability_of_improvement
from acvsdps.analysis.curves import interaction_grid, run_curves
from acvsdps.analysis.episodes import config_label, config_order, ordered_episodes, select_episodes
from acvsdps.analysis.options import Options
from acvsdps.analysis.success import Success

#: The grid of ``tau`` of the performance profiles.
TAUS = np.linspace(0.0, 1.5, 61)


@dataclass
class AcrossTasks:
    """What :func:`across_tasks` computed (empty ``groups`` when the runs hold fewer than two tasks)."""

    tasks: pd.DataFrame
    """Per task: ``task, judged_by, start`` (R0 or L0), ``threshold`` (R* or L*), ``runs``."""
    scores: pd.DataFrame
    """Per run: ``group, task, label, seed, score, normalized``."""
    groups: pd.DataFrame
    """Per algorithm configuration: ``group, tasks, runs, iqm, iqm_lo, iqm_hi, median, mean``."""
    profiles: pd.DataFrame
    """``group, tau, fraction, lo, hi``."""
    poi: pd.DataFrame
    """Pairs: ``a, b, tasks, poi`` (average over the tasks both ran of P(score_a > score_b))."""
    left_out: list[str] = field(default_factory=list)
    curves: pd.DataFrame = field(default_factory=pd.DataFrame)
    """The sample-efficiency curves (:func:`iqm_curves`): ``label`` (the group), ``env_steps, n, n_runs, value,
    lo, hi`` - the shape :func:`acvsdps.analysis.aggregate_curves` returns, so that they draw alike."""


def _group(r) -> str:
    return config_label(r.algo, r.minibatches, r.size, r.protocol, "mountaincar")


def run_scores(df: pd.DataFrame, episodes: str, success: dict[str, Success], threshold_len: float, last: int = 10) -> pd.DataFrame:
    """Per run: its score (mean return or length of its last ``last`` chosen episodes), its first chosen
    episode's value, and how its task is judged (``return`` or ``length``)."""
    sel = select_episodes(df, episodes)
    rows = []
    for key, g in sel.groupby(["label", "algo", "minibatches", "size", "protocol", "env", "cfg", "seed"], sort=False):
        label, algo, mb, size, protocol, env, cfg, seed = key
        g = ordered_episodes(g)
        rule = success.get(str(env))
        by_return = rule is not None and rule.kind == "return"
        col = "episode_return" if by_return else "length"
        rows.append({"label": label, "algo": algo, "minibatches": mb, "size": size, "protocol": protocol, "task": env, "cfg": cfg, "seed": seed,
                     "judged_by": "return" if by_return else "length", "score": float(g[col].iloc[-last:].mean()), "first": float(g[col].iloc[0]),
                     "threshold": (rule.threshold if by_return else threshold_len)})
    return pd.DataFrame(rows)


def _iqm(x: np.ndarray) -> float:
    return float(stats.trim_mean(x, 0.25)) if len(x) else float("nan")


def stratified_resample(strata: np.ndarray, n_resamples: int, rng: np.random.Generator) -> np.ndarray:
    """``[n_resamples, len(strata)]`` row indices of a stratified bootstrap: in every resample, each
    position of stratum ``s`` holds a row of ``s`` drawn with replacement (each stratum keeps its size, no
    row is ever drawn into another stratum)."""
    strata = np.asarray(strata)
    out = np.empty((n_resamples, len(strata)), dtype=np.int64)
    for s in dict.fromkeys(strata.tolist()):
        rows = np.flatnonzero(strata == s)
        out[:, rows] = rows[rng.integers(0, len(rows), (n_resamples, len(rows)))]
    return out


def _normalised(v: np.ndarray, judged: str, start: float, threshold: float) -> np.ndarray:
    """Scores ``v`` on the task's scale (0: ``start``, 1: ``threshold``; a length is better when smaller)."""
    return (v - start) / (threshold - start) if judged == "return" else (start - v) / (start - threshold)


def iqm_curves(df: pd.DataFrame, ac: AcrossTasks, options: Options, last: int = 10) -> pd.DataFrame:
    """Per algorithm configuration of ``ac`` (the runs and each task's scale that :func:`across_tasks`
    kept), its IQM of normalised scores against interactions, as rliable's sample-efficiency curves.

    Grid: :func:`acvsdps.analysis.interaction_grid` over those runs (``options.n_points``, ``log_x``).  At
    grid point ``x`` a run's score is the mean ``episode_return`` (a task judged by its return) or
    ``length`` of its last ``last`` chosen episodes finished at or before ``x``
    (:func:`acvsdps.analysis.run_curves` with ``last``; at its end: its score of :func:`across_tasks`),
    NaN before its first and past its end; normalised with its task's start and threshold (``ac.tasks``).
    ``value``: the IQM over the runs of every task with a score there (``n`` of them; ``n_runs``: all
    the group's runs); ``lo, hi``: the ``options.confidence`` percentile CI of a stratified bootstrap
    (:func:`stratified_resample`: the runs with a score there resampled within each task,
    ``options.n_resamples`` times, generator seeded by ``options.boot_seed``; NaN with fewer than 2 runs).
    Grid points with the same set of runs are bootstrapped together."""
    cols = ["label", "env_steps", "n", "n_runs", "value", "lo", "hi"]
    if ac.scores.empty:
        return pd.DataFrame(columns=cols)
    kept = ac.scores[["group", "task", "label", "seed"]]
    runs = df.merge(kept[["label", "seed"]], on=["label", "seed"])
    grid = interaction_grid(runs, n_points=options.n_points, log=options.log_x, episodes=options.episodes)
    parts = []
    for t in ac.tasks.itertuples(index=False):
        on = runs[runs["env"] == t.task]
        if on.empty:
            continue
        c = run_curves(on, "episode_return" if t.judged_by == "return" else "length", options.episodes, grid=grid, last=last)
        parts.append(c.assign(value=_normalised(c["value"].to_numpy(float), t.judged_by, t.start, t.threshold)))
    curves = pd.concat(parts, ignore_index=True).merge(kept, on=["label", "seed"])
    rng = np.random.default_rng(options.boot_seed)
    a = (1.0 - options.confidence) / 2.0
    out = []
    for group in ac.groups["group"]:
        c = curves[curves["group"] == group]
        c = c.assign(task=c["task"].astype(str), label=c["label"].astype(str))  # plain values: only the runs there are, no product of categories
        wide = c.set_index(["task", "label", "seed", "env_steps"])["value"].unstack("env_steps").reindex(columns=grid)
        M = wide.to_numpy(dtype=float)
        tasks = wide.index.get_level_values("task").to_numpy()
        have = np.isfinite(M)
        n = have.sum(axis=0)
        value, lo, hi = (np.full(len(grid), np.nan) for _ in range(3))
        patterns: dict[bytes, list[int]] = {}
        for j in range(len(grid)):
            if n[j]:
                patterns.setdefault(have[:, j].tobytes(), []).append(j)
        for js in patterns.values():
            rows = np.flatnonzero(have[:, js[0]])
            block = M[np.ix_(rows, js)]
            value[js] = stats.trim_mean(block, 0.25, axis=0)
            if len(rows) < 2:
                continue
            idx = stratified_resample(tasks[rows], options.n_resamples, rng)
            step = max(1, 4_000_000 // (options.n_resamples * len(rows)))  # columns per chunk: a bounded [resamples, runs, columns] array
            for k in range(0, len(js), step):
                boots = stats.trim_mean(block[:, k:k + step][idx], 0.25, axis=1)  # [resamples, columns]
                lo[js[k:k + step]], hi[js[k:k + step]] = np.quantile(boots, [a, 1.0 - a], axis=0)
        out.append(pd.DataFrame({"label": group, "env_steps": grid, "n": n, "n_runs": M.shape[0], "value": value, "lo": lo, "hi": hi}))
    return pd.concat(out, ignore_index=True) if out else pd.DataFrame(columns=cols)


def curve_checkpoints(curves: pd.DataFrame) -> pd.DataFrame:
    """Rows of :func:`iqm_curves` to tabulate: at each group's last grid point where all its runs have a score
    (its runs' common end), and at 1/4 and 1/2 of the smallest of those (snapped down to the grid), for every
    group: ``env_steps, label, n, n_runs, value, lo, hi``."""
    if curves.empty:
        return curves
    full = curves[curves["n"] == curves["n_runs"]]
    ends = full.groupby("label", sort=False)["env_steps"].max()
    if ends.empty:
        return curves.iloc[:0]
    grid = np.sort(curves["env_steps"].unique())
    at = [grid[np.searchsorted(grid, f * ends.min(), side="right") - 1] for f in (0.25, 0.5)] + list(ends)
    return curves[curves["env_steps"].isin(at)].sort_values(["env_steps"], kind="stable").reset_index(drop=True)


def across_tasks(df: pd.DataFrame, options: Options, success: dict[str, Success], last: int = 10) -> AcrossTasks:
    """The cross-task summary of a labelled episodes table (see the module docstring)."""
    empty = AcrossTasks(pd.DataFrame(), pd.DataFrame(), pd.DataFrame(), pd.DataFrame(), pd.DataFrame())
    runs = run_scores(df, options.episodes, success, options.stay.threshold, last)
    if runs.empty or runs["task"].nunique() < 2:
        return empty
    runs["group"] = [_group(r) for r in runs.itertuples(index=False)]
    # one configuration hash per (group, task): the one with the most runs
    left_out = []
    counts = runs.groupby(["group", "task", "cfg"], sort=False).size().reset_index(name="n")
    keep = counts.sort_values(["n", "cfg"], ascending=[False, True]).drop_duplicates(["group", "task"])
    both = counts.merge(keep[["group", "task", "cfg"]].rename(columns={"cfg": "kept"}), on=["group", "task"])
    for r in both[both["cfg"] != both["kept"]].itertuples(index=False):
        left_out.append(f"{r.group} on {r.task}: configuration {r.cfg} ({r.n} runs) left out of the summary, which takes one "
                        f"configuration per task: {r.kept} (the most runs; a tie by id)")
    runs = runs.merge(keep[["group", "task", "cfg"]], on=["group", "task", "cfg"])
    tasks = []
    for task, g in runs.groupby("task", sort=False):
        start, thr, judged = float(np.median(g["first"])), g["threshold"].iloc[0], g["judged_by"].iloc[0]
        tasks.append({"task": task, "judged_by": judged, "start": start, "threshold": thr, "runs": len(g)})
    tasks = pd.DataFrame(tasks)
    norm = {}
    for t in tasks.itertuples(index=False):
        span = (t.threshold - t.start) if t.judged_by == "return" else (t.start - t.threshold)
        norm[t.task] = (t.judged_by, t.start, span if t.threshold is not None and span and np.isfinite(span) else np.nan)

    def normalize(r) -> float:
        judged, start, span = norm[r.task]
        return ((r.score - start) if judged == "return" else (start - r.score)) / span

    runs["normalized"] = [normalize(r) for r in runs.itertuples(index=False)]
    runs = runs[np.isfinite(runs["normalized"])]
    rng = np.random.default_rng(options.boot_seed)
    group_rows, prof_rows = [], []
    first_row = runs.drop_duplicates("group")
    order = sorted(first_row.itertuples(index=False), key=lambda r: config_order(r.algo, r.minibatches, r.size, r.protocol, "mountaincar", r.group))
    for group in [r.group for r in order]:  # algorithm configurations in table order
        g = runs[runs["group"] == group]
        by_task = [v["normalized"].to_numpy() for _, v in g.groupby("task", sort=False)]
        allv = np.concatenate(by_task)
        boots_iqm = np.empty(options.n_resamples)
        boots_prof = np.empty((options.n_resamples, len(TAUS)))
        for b in range(options.n_resamples):  # stratified: runs resampled within each task
            x = np.concatenate([v[rng.integers(0, len(v), len(v))] for v in by_task])
            boots_iqm[b] = _iqm(x)
            boots_prof[b] = (x[:, None] > TAUS[None, :]).mean(axis=0)
        a = (1.0 - options.confidence) / 2.0
        lo, hi = np.quantile(boots_iqm, [a, 1.0 - a])
        group_rows.append({"group": group, "tasks": len(by_task), "runs": len(allv), "iqm": _iqm(allv), "iqm_lo": float(lo), "iqm_hi": float(hi),
                           "median": float(np.median(allv)), "mean": float(np.mean(allv))})
        plo, phi = np.quantile(boots_prof, [a, 1.0 - a], axis=0)
        frac = (allv[:, None] > TAUS[None, :]).mean(axis=0)
        prof_rows.append(pd.DataFrame({"group": group, "tau": TAUS, "fraction": frac, "lo": plo, "hi": phi}))
    groups = pd.DataFrame(group_rows)
    poi_rows = []
    names = list(groups["group"])
    for i, ga in enumerate(names):
        for gb in names[i + 1:]:
            ps = []
            for task in tasks["task"]:
                xa = runs[(runs["group"] == ga) & (runs["task"] == task)]["normalized"].to_numpy()
                xb = runs[(runs["group"] == gb) & (runs["task"] == task)]["normalized"].to_numpy()
                if len(xa) and len(xb):
                    ps.append(probability_of_improvement(-xa, -xb))  # larger is better
            poi_rows.append({"a": ga, "b": gb, "tasks": len(ps), "poi": float(np.mean(ps)) if ps else float("nan")})
    out = AcrossTasks(tasks, runs[["group", "task", "label", "seed", "score", "normalized"]].reset_index(drop=True), groups,
                      pd.concat(prof_rows, ignore_index=True) if prof_rows else pd.DataFrame(), pd.DataFrame(poi_rows), left_out)
    out.curves = iqm_curves(df, out, options, last)
    return out
