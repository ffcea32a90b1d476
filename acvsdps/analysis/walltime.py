"""Layer 1 - the wall-clock axis (issue 21 part 4): the seconds each seed cost, from its job's clock.

Every episode's ``wall_time_s`` is its **job's** clock (``docs/schema.md``): seconds since the job started,
shared by all the seeds that ran together in it (a ``train`` command, or one job of a sweep; a resumed run's
clock goes on from its checkpoint's).  A batched job steps its seeds together, so the clock says how long the
*batch* took, not a seed.  A seed's wall time here is its **share** of that clock (``docs/deviations.md`` 88):
every stretch of the job's time is divided equally among the seeds of the job still running then - the job's
``seeds_in_job`` (``_run.json``), less those whose last record came earlier.  For a job of ``n`` seeds that
all run to the end it is the job's clock divided by ``n``; a seed running alone keeps the clock as is; the
shares of a job's seeds at their ends add up to the job's time.

A job is the runs whose ``_run.json`` share ``config_id``, ``started_at`` and ``seeds_in_job``.  A seed of the
job that is not among the runs (not in the folder, left out) counts as running to the job's last record; a
run without a ``_run.json`` (a hand-made table) is a job of its own (its clock as is).

:data:`SEED_TIME` is the column :func:`with_seed_time` adds; the curves and the sample complexity read it
through their ``x`` parameter (:data:`X_COLUMNS`), as they read ``env_steps``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from acvsdps.analysis.episodes import RUN_KEYS

#: The column of each row's share of its job's clock, in seconds.
SEED_TIME = "seed_time_s"

#: The column each x axis of :data:`acvsdps.analysis.options.X_AXES` reads.
X_COLUMNS = {"interactions": "env_steps", "time": SEED_TIME}

#: The axis labels (figures) and the words for each x axis.
X_LABELS = {"interactions": "interactions with the environment (counted env steps)",
            "time": "wall-clock seconds per seed (the job's clock / its running seeds)"}


def job_share(ends: Sequence[float], n_seeds: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The share of a job's clock as a piecewise-linear function ``(clock, share)`` (for ``np.interp``):
    the job's seeds end at ``ends`` (seconds of its clock) and ``n_seeds`` (>= ``len(ends)``; default
    ``len(ends)``) ran in it, those not in ``ends`` to the last of them.  Between two ends, the clock's
    seconds are divided by the seeds still running."""
    e = np.sort(np.asarray(ends, dtype=float))
    n = len(e) if n_seeds is None else max(int(n_seeds), len(e))
    if len(e) == 0:
        return np.zeros(1), np.zeros(1)
    clock = np.concatenate([[0.0], e])
    running = n - np.arange(len(e))  # in [e_(k-1), e_(k)): every seed but the k-1 that ended
    share = np.concatenate([[0.0], np.cumsum(np.diff(clock) / running)])
    return clock, share


def jobs_of(metas: Sequence[dict[str, Any]]) -> dict[tuple[str, int], tuple[tuple, int]]:
    """``{(config_id, seed): (job key, seeds in the job)}`` from the runs' ``_run.json``."""
    out = {}
    for m in metas:
        if m.get("config_id") is None or m.get("seed") is None:
            continue
        seeds = tuple(int(s) for s in (m.get("seeds_in_job") or [m["seed"]]))
        out[(str(m["config_id"]), int(m["seed"]))] = ((str(m["config_id"]), str(m.get("started_at")), seeds), len(seeds))
    return out


def with_seed_time(df: pd.DataFrame, metas: Sequence[dict[str, Any]] = ()) -> pd.DataFrame:
    """``df`` with :data:`SEED_TIME`: each row's ``wall_time_s`` mapped to its seed's share of its job's
    clock (see the module docstring).  A run's end on that clock is its largest ``wall_time_s``."""
    out = df.copy()
    if df.empty:
        out[SEED_TIME] = pd.Series(dtype=float)
        return out
    job = jobs_of(metas)
    ends = df.groupby(list(RUN_KEYS), sort=False, observed=True, dropna=False)["wall_time_s"].max()
    groups: dict[tuple, list[tuple]] = {}
    sharers: dict[tuple, int] = {}
    for key, end in ends.items():
        found = job.get((str(key[RUN_KEYS.index("cfg")]), int(key[RUN_KEYS.index("seed")])))
        jkey, n = found if found is not None else (("run",) + tuple(key), 1)
        groups.setdefault(jkey, []).append((key, float(end)))
        sharers[jkey] = n
    share_of_run = {}
    for jkey, members in groups.items():
        clock, share = job_share([e for _, e in members], sharers[jkey])
        for key, _ in members:
            share_of_run[key] = (clock, share)
    t = out["wall_time_s"].to_numpy(dtype=float)
    seed_time = np.full(len(out), np.nan)
    for key, idx in out.groupby(list(RUN_KEYS), sort=False, observed=True, dropna=False).indices.items():
        clock, share = share_of_run[key]
        seed_time[idx] = np.interp(t[idx], clock, share)
    out[SEED_TIME] = seed_time
    return out
