"""Issue 21 part 4: the wall-clock axis (``plot --x time``) and the sample-efficiency curve across tasks.

Hand-made logs and five committed runs of docs/results/runs; nothing is trained, and no figure file is
written (the drawing is the same code as every other figure's; one figure is rendered in memory)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from acvsdps import analysis as A
from acvsdps.analysis.across import across_tasks, stratified_resample
from acvsdps.analysis.success import success_rules
from acvsdps.analysis.walltime import SEED_TIME, job_share, with_seed_time
from acvsdps.cli import main
from acvsdps.report import results as R

CMAES_5X5 = Path(__file__).parent.parent / "docs/results/runs/algo=cmaes/minibatches=0/size=5x5/protocol=paper/env=mountaincar/cfg=596d72d68e"


def _run(seed: int, lengths, wall, goal, cfg: str = "j", env: str = "mountaincar", returns=None) -> pd.DataFrame:
    """One DDPG run's training episodes, hand-made: their lengths, job-clock times and goals."""
    n = len(lengths)
    return pd.DataFrame({
        "algo": "ddpg", "minibatches": 1, "size": "5x5", "protocol": "paper", "env": env, "cfg": cfg, "seed": seed, "n_params": 51,
        "episode": np.arange(n), "phase": "train", "env_steps": np.cumsum(lengths), "length": np.asarray(lengths, np.int32),
        "episode_return": np.zeros(n) if returns is None else np.asarray(returns, float), "discounted_return": 0.0,
        "reached_goal": np.asarray(goal, bool), "generation": -1, "candidate": -1, "updates": 0, "wall_time_s": np.asarray(wall, float),
        "sigma_e": np.nan, "fitness": np.nan, "sigma": np.nan, "action_abs_mean": 0.5, "saturated_frac": 0.0,
    })


def test_a_jobs_clock_is_shared_among_its_running_seeds_and_the_km_figure_reads_it():
    # one job of three seeds on one clock, ending at 3, 6 and 9 s: over [0, 3) three seeds share the clock, over
    # [3, 6) two, over [6, 9) one; a fourth run without a _run.json is a job of its own
    df = pd.concat([_run(0, [999, 100, 100], [1.0, 2.0, 3.0], [False, True, True]),
                    _run(1, [999, 999, 100, 100], [1.5, 3.0, 4.5, 6.0], [False, False, True, True]),
                    _run(2, [999, 999, 999], [3.0, 6.0, 9.0], [False, False, False]),
                    _run(0, [999, 100], [2.0, 4.0], [False, True], cfg="solo")], ignore_index=True)
    metas = [{"config_id": "j", "seed": s, "started_at": "2026-12-23T00:00:00+00:00", "seeds_in_job": [0, 1, 2]} for s in range(3)]
    t = with_seed_time(A.with_labels(df), metas)
    share = {(c, s): g[SEED_TIME].to_numpy() for (c, s), g in t.groupby(["cfg", "seed"])}
    assert np.allclose(share[("j", 0)], [1 / 3, 2 / 3, 1.0])
    assert np.allclose(share[("j", 1)], [0.5, 1.0, 1.75, 2.5])  # 1 + 1.5 / 2 at 4.5 s
    assert np.allclose(share[("j", 2)], [1.0, 2.5, 5.5])  # 1 + 3/2 + 3/1
    assert np.isclose(share[("j", 0)][-1] + share[("j", 1)][-1] + share[("j", 2)][-1], 9.0)  # the shares add up to the job's time
    assert np.allclose(share[("solo", 0)], [2.0, 4.0])  # alone: its clock as is
    clock, s4 = job_share([3.0, 6.0, 9.0], 4)  # a fourth seed of the job not among the runs runs to the end
    assert np.allclose(np.interp([3.0, 6.0, 9.0], clock, s4), [0.75, 1.75, 3.25])

    # the Kaplan-Meier figure: first success at the shares 2/3 (seed 0) and 1.75 (seed 1), seed 2 censored at 5.5
    res = R.compute((df, metas), A.Options(x="time", n_resamples=10, study="none"), claims=False)
    (km,) = [f for f in res.figures if f.spec.kind == "km"]
    assert km.spec.name == "sample_complexity_time" and "wall-clock" in km.title
    by_n = {c.n: c for c in km.panels[0]}  # the job's three runs, the lone run
    j = by_n[3]
    assert np.allclose(j.km.t, [2 / 3, 1.75, 5.5]) and np.allclose(j.km.F, [1 / 3, 2 / 3, 2 / 3])
    assert np.allclose(j.censored, [5.5]) and j.n_reached == 2
    assert np.allclose(by_n[1].km.t, [4.0])
    # the tables and the default figures stay in interactions
    assert np.allclose(sorted(res.sc.loc[res.sc["cfg"] == "j", "first_success"]), [1099, 2098, 2997])
    plain = R.compute((df, metas), A.Options(n_resamples=10, study="none"), claims=False)
    (km0,) = [f for f in plain.figures if f.spec.kind == "km"]
    assert km0.spec.name == "sample_complexity" and max(c.km.t.max() for c in km0.panels[0]) == 2997


def test_the_bootstrap_resamples_runs_within_their_task():
    idx = stratified_resample(np.array(["a", "b", "b", "b"]), 200, np.random.default_rng(0))
    assert (idx[:, 0] == 0).all() and np.isin(idx[:, 1:], [1, 2, 3]).all() and len(np.unique(idx[:, 1:])) == 3
    # task A: one run, from 0 (its start) up to its threshold; task B: three runs that never leave their start (score 0).
    # Every stratified resample holds task A's run exactly once, so the IQM of [0, 0, 0, a] is 0 in each: a band of
    # width 0.  Resampling across tasks would draw A's run twice in about a quarter of the resamples (IQM a/2).
    parts = [_run(0, [50] * 12, np.arange(12.0), [False] * 12, cfg="a", env="gym:TaskA-v0", returns=[-100] + [0] * 11)]
    parts += [_run(s, [50] * 12, np.arange(12.0), [False] * 12, cfg="b", env="gym:TaskB-v0", returns=[-30] * 12) for s in range(3)]
    df = A.with_labels(pd.concat(parts, ignore_index=True))
    o = A.Options(n_resamples=400, n_points=13, task_thresholds=(("gym:TaskA-v0", 0.0), ("gym:TaskB-v0", 0.0)))
    ac = across_tasks(df, o, success_rules(df["env"].unique(), o))
    c = ac.curves
    four = c[c["n"] == 4]
    assert len(four) == 12 and (four["value"] == 0).all() and (four["lo"] == 0).all() and (four["hi"] == 0).all()
    assert np.isclose(ac.groups["iqm"].iloc[0], c["value"].iloc[-1])  # at the end: the summary's IQM
    # the same curve is not flat when task B's runs do move: the band opens
    parts[1] = _run(0, [50] * 12, np.arange(12.0), [False] * 12, cfg="b", env="gym:TaskB-v0", returns=[-30] + [-10] * 11)
    moved = across_tasks(A.with_labels(pd.concat(parts, ignore_index=True)), o, success_rules(df["env"].unique(), o)).curves
    assert (moved.loc[moved["n"] == 4, "hi"] > moved.loc[moved["n"] == 4, "lo"]).any()


@pytest.fixture()
def one_job(tmp_path) -> Path:
    """The five runs of one committed CMA-ES 5x5 job (seeds 0-4 of docs/results/runs)."""
    runs = tmp_path / "runs" / CMAES_5X5.relative_to(CMAES_5X5.parents[5])
    for s in range(5):
        shutil.copytree(CMAES_5X5 / f"seed={s}", runs / f"seed={s}")
    return tmp_path / "runs"


def test_plot_takes_x_through_the_options_and_refuses_a_bad_value(one_job, tmp_path, capsys, monkeypatch):
    from acvsdps.report import plots

    assert main(["plot", str(one_job), "--x", "foo", "--out", str(tmp_path / "f")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "acvsdps: error: unknown --x 'foo': choose one of interactions, time" and not (tmp_path / "f").exists()
    assert main(["report", str(one_job), "--x", "time", "--out", str(tmp_path / "r")]) == 2  # report stays in interactions
    assert "No such option: --x" in capsys.readouterr().err
    seen = []
    monkeypatch.setattr(plots, "make_figures", lambda res, out: seen.append(res) or [])
    assert main(["plot", str(one_job), "--x", "time", "--out", str(tmp_path / "f"), "--study", "none", "--resamples", "10"]) == 0
    (res,) = seen
    assert res.options.x == "time"
    assert {f.spec.name for f in res.figures} == {"curves_time", "sample_complexity_time", "outcomes"}
    # the committed job: its five seeds' shares at their ends add up to its clock, and the KM figure's times are shares
    t = res.episodes
    ends = t.groupby("seed").agg(clock=("wall_time_s", "max"), share=(SEED_TIME, "max"))
    assert np.isclose(ends["share"].sum(), ends["clock"].max()) and (ends["share"] < ends["clock"]).all()
    (km,) = [f for f in res.figures if f.spec.kind == "km"]
    (curve,) = km.panels[0]
    assert curve.km.t.max() <= ends["share"].max() + 1e-9 and curve.n == 5
    fig, _ = plots.render(km, res)
    assert all("wall-clock seconds per seed" in ax.get_xlabel() for ax in fig.axes)
