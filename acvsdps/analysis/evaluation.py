"""The final evaluation: the test episodes of ``--eval-episodes K`` (noise-free, from the fixed starts
``reset(seed=0) .. reset(seed=K-1)``, not counted; logged as ``phase=test``), per run and per
configuration, beside published numbers (``acvsdps/data/published.toml``).

* An **evaluation point** is one test of one run: its K test episodes, logged at the same counted
  interaction; its score is their mean return (:func:`acvsdps.analysis.episodes.evaluation_points`,
  where the ``test`` view of the episodes is made).
* A run's **final score** is the score of its last evaluation point (the run's end); a configuration's
  is the statistic of its runs' final scores (the options' ``stat``) with a percentile-bootstrap CI over
  runs (:func:`final_table`).
* A **published reference** is a row of a published table for the same algorithm and task
  (:func:`published_rows`): today rl-baselines3-zoo's ``benchmark.md``, one trained agent per row.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from acvsdps.analysis.curves import bootstrap_ci, statistic
from acvsdps.analysis.episodes import RUN_KEYS, evaluation_points, ordered_labels, with_labels
from acvsdps.presets import data_file

PUBLISHED = "published.toml"


def final_scores(df: pd.DataFrame) -> pd.DataFrame:
    """Per run with test episodes: ``label``, the run keys, ``tests`` (K), ``env_steps`` of its last
    evaluation point, ``final_return`` (that point's mean return) and ``final_std`` (their std)."""
    df = with_labels(df)
    pts = evaluation_points(df)
    cols = ["label", *RUN_KEYS, "tests", "env_steps", "final_return", "final_std"]
    if pts.empty:
        return pd.DataFrame(columns=cols)
    last = pts.sort_values("env_steps", kind="stable").groupby(list(RUN_KEYS), sort=False, observed=True).tail(1)
    out = last.rename(columns={"episode_return": "final_return", "return_std": "final_std"})
    return out[cols].reset_index(drop=True)


def final_table(scores: pd.DataFrame, stat: str = "mean", confidence: float = 0.95, n_resamples: int = 1000, seed: int = 0) -> pd.DataFrame:
    """Per configuration of ``scores`` (:func:`final_scores`), in configuration order: ``label``, ``algo``,
    ``env``, ``runs``, ``tests`` (K; the smallest if runs differ), ``value`` (``stat`` of the runs' final
    returns) with ``lo``/``hi`` (percentile bootstrap over runs; NaN with one run), ``median``, ``min`` and ``max``."""
    cols = ["label", "algo", "env", "runs", "tests", "value", "lo", "hi", "median", "min", "max"]
    rows = []
    for lab in ordered_labels(scores) if len(scores) else []:
        g = scores[scores["label"] == lab]
        x = g["final_return"].to_numpy(dtype=float)
        lo, hi = bootstrap_ci(x, stat, confidence, n_resamples, seed)
        rows.append({"label": lab, "algo": str(g["algo"].iloc[0]), "env": str(g["env"].iloc[0]), "runs": len(x), "tests": int(g["tests"].min()),
                     "value": float(statistic(x, stat)), "lo": float(lo[0]), "hi": float(hi[0]), "median": float(np.median(x)),
                     "min": float(x.min()), "max": float(x.max())})  # fmt: skip
    return pd.DataFrame(rows, columns=cols)


def published_sources() -> dict[str, dict]:
    """The published tables, by key (``zoo``): title, repository, file, commit, date and caveat."""
    return {s["key"]: s for s in data_file(PUBLISHED)["source"]}


def published_rows(algo: str, env: str) -> list[dict]:
    """The published rows for ``algo`` on acvsdps's environment ``env`` (each with its ``source`` key)."""
    return [r for r in data_file(PUBLISHED)["row"] if r["algo"] == algo and env in r["envs"]]


def published_table(configs: pd.DataFrame, final: pd.DataFrame) -> pd.DataFrame:
    """For every configuration of ``configs`` (one row each: ``label``, ``algo``, ``env``) whose algorithm
    and task have a published row: ``label``, ``env``, ``task`` (the published one), ``source``, the
    published ``mean``, ``std``, ``n_timesteps``, ``eval_episodes``, and the runs' final evaluation from
    ``final`` (:func:`final_table`; NaN ``value`` and 0 ``runs`` when the runs have no test episodes)."""
    by_label = {r.label: r for r in final.itertuples(index=False)}
    rows = []
    for c in configs.itertuples(index=False):
        for p in published_rows(str(c.algo), str(c.env)):
            f = by_label.get(c.label)
            rows.append({"label": c.label, "env": str(c.env), "task": p["task"], "source": p["source"], "mean": float(p["mean"]),
                         "std": float(p["std"]), "n_timesteps": str(p["n_timesteps"]), "eval_episodes": int(p["eval_episodes"]),
                         "runs": 0 if f is None else int(f.runs), "tests": 0 if f is None else int(f.tests),
                         "value": np.nan if f is None else float(f.value), "lo": np.nan if f is None else float(f.lo),
                         "hi": np.nan if f is None else float(f.hi)})  # fmt: skip
    cols = ["label", "env", "task", "source", "mean", "std", "n_timesteps", "eval_episodes", "runs", "tests", "value", "lo", "hi"]
    return pd.DataFrame(rows, columns=cols)
