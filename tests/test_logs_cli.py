"""Parquet logs (schema, layout, metadata, atomicity, resume) and the train CLI (help, bad input)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
import torch

from acvsdps.cli import main
from acvsdps.config import make_spec
from acvsdps.run import logs
from acvsdps.run.runner import train

REQUIRED = [
    "algo", "minibatches", "size", "n_params", "protocol", "env", "seed", "episode", "phase", "env_steps", "length",
    "episode_return", "discounted_return", "reached_goal", "generation", "candidate", "updates", "wall_time_s",
]  # fmt: skip


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    train(make_spec("ddpg", seeds="0-1", budget=1500, eval_every=500), out=out, quiet=True)
    train(make_spec("cmaes", seeds="0", generations=2, size="20x10"), out=out, quiet=True)
    return out


def test_read_parquet_of_the_folder_returns_every_run(runs):
    df = pd.read_parquet(runs)  # plain pandas, Hive partitions
    assert set(REQUIRED) <= set(df.columns)
    assert df.groupby(["algo", "seed"], observed=True).ngroups == 3
    mine = logs.read_runs(runs)
    assert len(mine) == len(df)
    assert mine["seed"].dtype.kind == "i" and mine["minibatches"].dtype.kind == "i"
    assert set(mine["algo"]) == {"ddpg", "cmaes"}
    assert set(mine.loc[mine.algo == "cmaes", "n_params"]) == {281}
    assert set(mine.loc[mine.algo == "ddpg", "n_params"]) == {51}
    assert set(mine["phase"]) == {"train", "eval"}
    ddpg = mine[(mine.algo == "ddpg") & (mine.seed == 0)]
    tr = ddpg[ddpg.phase == "train"]
    assert tr["env_steps"].is_monotonic_increasing and tr["length"].sum() == tr["env_steps"].iloc[-1]
    assert (tr["env_steps"].iloc[-1]) >= 1500
    assert list(ddpg.loc[ddpg.phase == "eval", "env_steps"]) == [500, 1000, 1500]


def test_a_folder_below_the_root_is_read_with_the_levels_its_path_lacks(runs, tmp_path, capsys):
    """``report runs/algo=ddpg`` (or one run's folder, or a run folder copied alone): the partition levels above
    the folder come from each log's footer, so the rows are those of the whole folder's read, typed alike."""
    whole = logs.read_runs(runs)
    key = ["algo", "minibatches", "size", "protocol", "env", "cfg", "seed", "phase", "episode"]
    ddpg = whole[whole.algo == "ddpg"].sort_values(key).reset_index(drop=True)
    below = logs.read_runs(runs / "algo=ddpg")
    assert set(below["algo"]) == {"ddpg"} and below["minibatches"].dtype.kind == below["seed"].dtype.kind == "i"
    pd.testing.assert_frame_equal(below[ddpg.columns].sort_values(key).reset_index(drop=True), ddpg, check_exact=True, check_categorical=False)
    spec = make_spec("ddpg", seeds="0-1", budget=1500, eval_every=500)
    alone = tmp_path / "copied"
    shutil.copytree(logs.run_dir(runs, spec, 1), alone / "seed=1")
    one = logs.read_runs(alone)
    assert len(one) == (ddpg.seed == 1).sum() and set(zip(one.algo, one.cfg, one.seed)) == {("ddpg", spec.config_id(), 1)}
    from acvsdps import cli
    from acvsdps.cli.analysis import register

    if not any(c.name == "report" for c in cli.app.registered_commands):
        register(cli.app)
    assert cli.main(["report", str(runs / "algo=ddpg"), "--out", str(tmp_path / "r"), "--resamples", "20"]) == 0, capsys.readouterr().err
    md = (tmp_path / "r" / "report.md").read_text()
    assert "2 complete runs in 1 configurations" in md and "CMA-ES 20x10: missing" in md and "nan" not in md.lower()


def test_metadata_in_file_and_sidecar(runs):
    spec = make_spec("ddpg", seeds="0-1", budget=1500, eval_every=500)
    path = logs.run_dir(runs, spec, 1)
    assert path.parts[-7:] == ("algo=ddpg", "minibatches=1", "size=5x5", "protocol=paper", "env=mountaincar", f"cfg={spec.config_id()}", "seed=1")
    side = json.loads((path / "_run.json").read_text())
    embedded = json.loads(pq.read_schema(path / "episodes.parquet").metadata[b"acvsdps"])
    assert side == embedded
    assert side["status"] == "complete" and side["seed"] == 1
    assert side["config"]["settings"]["critic_lr"] == 0.005 and side["config"]["budget"] == 1500
    assert {"torch", "numpy", "cma", "python"} <= set(side["versions"])
    assert side["code_revision"] and side["started_at"] <= side["ended_at"]
    assert len(side["final_params"]) == 51
    df = logs.read_runs(runs)
    assert side["env_steps"] == df[(df.algo == "ddpg") & (df.seed == 1) & (df.phase == "train")]["env_steps"].max()
    cm = logs.read_run_metas(runs)
    cmaes = [m for m in cm if m["config"]["algo"] == "cmaes"][0]
    assert len(cmaes["final_params"]) == 281 and len(cmaes["best_params"]) == 281 and cmaes["popsize"] == 20


def test_final_params_are_the_trained_controller(runs, tmp_path):
    """The saved DDPG actor reproduces the logged noise-free evaluation at the end of the run.

    FixedLengthEnv (10-step truncated episodes) with budget 300 and eval_every 100: the run ends at exactly
    300 interactions, where the last evaluation is logged, after the same 200 updates as the saved actor.
    Return -0.1 sum mu^2 (no goal bonus to hide it) tells that actor from the initial or the target one.
    """
    from acvsdps.numerics.engines import make_policy
    from acvsdps.numerics.nets import Controller
    from acvsdps.numerics.rollout import rollout
    from acvsdps.testing import FixedLengthEnv

    factory = lambda n: FixedLengthEnv(n, length=10, goal=False)  # noqa: E731
    spec = make_spec("ddpg", seeds="0-1", budget=300, eval_every=100)
    train(spec, out=tmp_path, quiet=True, env_factory=factory)
    df = logs.read_runs(tmp_path)
    ctrl = Controller((5, 5))
    finals = []
    for seed in (0, 1):
        meta = logs.read_meta(logs.run_dir(tmp_path, spec, seed))
        ev = df[(df.seed == seed) & (df.phase == "eval")].iloc[-1]
        assert meta["env_steps"] == ev["env_steps"] == 300 and meta["updates"] == ev["updates"] == 200
        final = np.array(meta["final_params"])
        assert final.shape == (51,) and np.isfinite(final).all()
        env = factory(1)
        res = rollout(make_policy("numba", ctrl, final[None]), env, env.start_positions(None, 1), 0.99)
        assert res["length"][0] == ev["length"] == 10 and not res["reached_goal"][0] and not ev["reached_goal"]
        # float32 nets: another engine may round the forward differently; 1e-6 is far below what 200 updates move
        for k in ("episode_return", "discounted_return", "action_abs_mean"):
            assert res[k][0] == pytest.approx(ev[k], rel=1e-6, abs=0), k
        finals.append(final)
    assert not np.array_equal(finals[0], finals[1])
    # the module fixture's saved actors (real mountain car) are well formed too
    for seed in (0, 1):
        meta = logs.read_meta(logs.run_dir(runs, make_spec("ddpg", seeds="0-1", budget=1500, eval_every=500), seed))
        assert len(meta["final_params"]) == 51 and np.isfinite(meta["final_params"]).all()


def test_complete_runs_are_skipped_and_resumed(tmp_path):
    spec = make_spec("cmaes", seeds="0", generations=1)
    train(spec, out=tmp_path, quiet=True)
    f = logs.run_dir(tmp_path, spec, 0) / "episodes.parquet"
    before = f.stat().st_mtime_ns
    res = train(make_spec("cmaes", seeds="0-1", generations=1), out=tmp_path, quiet=True)
    assert [r.status for r in res] == ["skipped", "complete"]
    assert f.stat().st_mtime_ns == before  # untouched
    assert len(logs.read_run_metas(tmp_path)) == 2


def test_interrupted_run_leaves_no_episodes_file(tmp_path, monkeypatch):
    from acvsdps.algos.cmaes import backend as cm

    calls = {"n": 0}
    orig = cm.CMAES._rollout

    def boom(self, *a, **k):
        calls["n"] += 1
        if calls["n"] > 3:
            raise KeyboardInterrupt
        return orig(self, *a, **k)

    monkeypatch.setattr(cm.CMAES, "_rollout", boom)
    spec = make_spec("cmaes", seeds="0-1", generations=5)
    with pytest.raises(KeyboardInterrupt):
        train(spec, out=tmp_path, quiet=True)
    for seed in (0, 1):
        d = logs.run_dir(tmp_path, spec, seed)
        assert not (d / "episodes.parquet").exists()
        assert json.loads((d / "_run.json").read_text())["status"] == "interrupted"
    assert len(logs.read_runs(tmp_path)) == 0
    assert not list(Path(tmp_path).rglob("*.tmp*"))
    monkeypatch.setattr(cm.CMAES, "_rollout", orig)
    res = train(spec, out=tmp_path, quiet=True)  # resume: the interrupted runs are re-run
    assert [r.status for r in res] == ["complete", "complete"]
    assert logs.read_runs(tmp_path).seed.nunique() == 2


def test_cli_train_end_to_end(tmp_path, capsys):
    rc = main(["train", "--algo", "cmaes", "--seeds", "0-1", "--generations", "2", "--out", str(tmp_path)])
    assert rc == 0
    err = capsys.readouterr().err
    assert "cmaes 5x5 (51 params)" in err and "complete" in err
    assert logs.read_runs(tmp_path).seed.nunique() == 2
    rc = main(["train", "--algo", "ddpg", "--minibatches", "4", "--budget", "300", "--out", str(tmp_path), "--quiet"])
    assert rc == 0 and capsys.readouterr().err == ""


def test_the_logged_versions_are_the_modules_and_a_ddpg_run_imports_no_pycma():
    """The versions written into every run and checkpoint are the libraries' own ``__version__``; pycma's
    is read from its metadata, so that a DDPG process does not import pycma (with SciPy's stats and
    Matplotlib: 2.3 s of its start) only to name it."""
    code = (
        "import sys, json; from acvsdps.run import logs, checkpoint; v = logs.versions(); n = checkpoint.numeric_versions()\n"
        "assert not {'cma', 'scipy.stats', 'matplotlib'} & set(sys.modules), sorted({'cma', 'scipy.stats', 'matplotlib'} & set(sys.modules))\n"
        "import cma, numba, numpy, pandas, pyarrow, torch\n"
        "mods = dict(cma=cma, numba=numba, numpy=numpy, pandas=pandas, pyarrow=pyarrow, torch=torch)\n"
        "assert all(v[k] == m.__version__ for k, m in mods.items()), v\n"
        "assert n == {k: v[k] for k in n} and n['cma'] == cma.__version__ == checkpoint.library_version('cma')\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


def test_cli_help_explains_every_option():
    proc = subprocess.run([sys.executable, "-m", "acvsdps", "train", "--help"], capture_output=True, text=True)
    assert proc.returncode == 0
    for opt in ("--algo", "--size", "--minibatches", "--seeds", "--budget", "--protocol", "--env", "--eval-every", "--engine", "--device", "--out",
                "--quiet", "Examples"):
        assert opt in proc.stdout


@pytest.mark.parametrize(
    "args,msg",
    [
        (["--algo", "ppo"], "unknown algorithm"),
        (["--size", "5by5"], "malformed size"),
        (["--algo", "cmaes", "--minibatches", "4"], "minibatches applies to DDPG, TD3 and SAC only"),
        (["--budget", "0"], "budget must be a positive"),
        (["--budget", "-3"], "budget must be a positive"),
        (["--seeds", "3-1"], "malformed seeds"),
        (["--seeds", "a-b"], "malformed seeds"),
        (["--budget", "ten"], "budget"),
        (["--protocol", "tf"], "unknown protocol"),
        (["--env", "cartpole"], "unknown environment"),
        (["--engine", "jax"], "unknown engine"),
        (["--device", "tpu"], "unknown device"),
        (["--device", "cuda"], "needs --engine torch"),
        (["--seeds", "0-1000000", "--budget", "100"], "would need about"),  # estimated, refused before allocating
        (["--size", "100000x100000"], "would need about"),
        (["--algo", "cmaes", "--size", "300x300"], "would need about"),  # pycma's n x n matrices
    ]
    + ([] if torch.cuda.is_available() else [(["--engine", "torch", "--device", "cuda"], "no CUDA device")]),
)
def test_cli_bad_input_is_one_line_nonzero_and_writes_nothing(args, msg, tmp_path):
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "acvsdps", "train", *args, "--out", str(out)], capture_output=True, text=True)
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and msg in lines[0] and lines[0].startswith("acvsdps: error:")
    assert not out.exists()


def test_cli_unwritable_output(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("keep me")
    proc = subprocess.run(
        [sys.executable, "-m", "acvsdps", "train", "--algo", "cmaes", "--generations", "1", "--out", str(blocker / "runs")],
        capture_output=True,
        text=True,
    )
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "not a directory" in lines[0]
    assert blocker.read_text() == "keep me"


def test_code_revision_is_dirty_only_when_the_code_changed(tmp_path):
    """``+dirty`` says the code that ran is not the commit's: a change to the package or pyproject.toml
    sets it; results, docs and tests regenerated in the checkout do not (docs/results' own runs were
    marked dirty by the runs folder being rewritten)."""
    import subprocess

    def git(*args):
        subprocess.run(["git", "-c", "user.name=t", "-c", "user.email=t@t", *args], cwd=tmp_path, check=True, capture_output=True)

    for f in ("acvsdps/engine.py", "pyproject.toml", "docs/results/runs/x.json", "tests/test_x.py"):
        (tmp_path / f).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / f).write_text("a\n")
    git("init", "-q")
    git("add", "-A")
    git("commit", "-q", "-m", "c")
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=tmp_path, capture_output=True, text=True).stdout.strip()
    assert logs.code_revision(tmp_path) == head
    (tmp_path / "docs/results/runs/x.json").unlink()
    (tmp_path / "tests/test_x.py").write_text("b\n")
    assert logs.code_revision(tmp_path) == head
    for f in ("acvsdps/engine.py", "pyproject.toml"):
        (tmp_path / f).write_text("b\n")
        assert logs.code_revision(tmp_path) == head + "+dirty"
        git("checkout", "--", f)
    assert logs.code_revision(tmp_path / "nowhere") == "unknown" and logs.code_revision(tmp_path.parent) == "unknown"


def test_the_checkout_asked_for_the_revision_is_the_one_holding_the_package():
    """code_revision() asks git in the folder that holds the package (its CODE_PATHS are relative to it): from
    a module one folder down (acvsdps/run/), that is two folders up, not the package folder itself."""
    import acvsdps

    assert logs.CHECKOUT == Path(acvsdps.__file__).resolve().parents[1]
    assert all((logs.CHECKOUT / p).exists() for p in logs.CODE_PATHS)


def test_code_revision_is_read_when_the_job_starts(tmp_path, monkeypatch):
    """The revision recorded is that of the code that ran, even if the checkout changes meanwhile."""
    calls = iter(["rev-at-start", "rev-later", "rev-later", "rev-later"])
    monkeypatch.setattr(logs, "code_revision", lambda: next(calls))
    train(make_spec("cmaes", seeds="0-1", generations=1), out=tmp_path, quiet=True)
    assert {m["code_revision"] for m in logs.read_run_metas(tmp_path)} == {"rev-at-start"}


def test_memory_estimate_scales_and_refuses_before_allocating():
    from acvsdps.config import check_memory, memory_estimate
    from acvsdps.core.errors import ConfigError

    one, ten = make_spec("ddpg", seeds="0", budget=200_000), make_spec("ddpg", seeds="0-9", budget=200_000)
    assert memory_estimate(ten) == 10 * memory_estimate(one)
    assert 2.5e6 < memory_estimate(one) < 5e6  # a 100k-row buffer of 7 float32 dominates: 2.8 MB
    small = make_spec("ddpg", seeds="0", budget=1000)
    assert memory_estimate(small) < memory_estimate(one)  # the buffer is sized to the budget
    cm = make_spec("cmaes", size="20x10", seeds="0")
    assert memory_estimate(cm) >= 4 * 281 * 281 * 8
    assert memory_estimate(make_spec("cmaes", size="20x10", seeds="0", diagonal=True)) < memory_estimate(cm) / 10  # no n x n matrix
    check_memory(ten, available=2**30)  # fits
    with pytest.raises(ConfigError, match="would need about"):
        check_memory(ten, available=10 * 2**20)


def test_a_damaged_log_is_one_line_naming_the_file_and_is_left_as_it_was(runs, tmp_path):
    import shutil

    bad = tmp_path / "runs"
    shutil.copytree(runs, bad)
    victim = next(bad.rglob("episodes.parquet"))
    data = victim.read_bytes()
    victim.write_bytes(data[: len(data) // 2])  # truncated, as by a full disk or a copy cut short
    for cmd in (["report", str(bad), "--out", str(tmp_path / "rep")], ["plot", str(bad), "--out", str(tmp_path / "fig")]):
        proc = subprocess.run([sys.executable, "-m", "acvsdps", *cmd], capture_output=True, text=True)
        assert proc.returncode == 2, proc.stderr
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("acvsdps: error: damaged log") and str(victim) in lines[0]
        assert not (tmp_path / "rep").exists() and not (tmp_path / "fig").exists()
    assert victim.read_bytes() == data[: len(data) // 2]


def test_skip_bad_leaves_damaged_runs_out_and_lists_them(runs, tmp_path, capsys):
    import shutil

    bad = tmp_path / "runs"
    shutil.copytree(runs, bad)
    victim = next(bad.rglob("episodes.parquet"))
    victim.write_bytes(b"not parquet at all")
    n_runs = len(list(bad.rglob("episodes.parquet")))
    rc = main(["report", str(bad), "--out", str(tmp_path / "rep"), "--skip-bad", "--resamples", "50"])  # in-process (the CLI's exit codes: the tests above)
    err = capsys.readouterr().err
    assert rc == 0, err
    assert f"skipped damaged log {victim}" in err
    md = (tmp_path / "rep" / "report.md").read_text()
    assert f"left out (--skip-bad): damaged log {victim}" in md
    assert f"{n_runs - 1} complete runs" in md  # the damaged run is not counted
    assert victim.read_bytes() == b"not parquet at all"  # and not touched
