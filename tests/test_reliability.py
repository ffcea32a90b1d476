"""Issue 7: checkpoints that resume to the same result, divergence kept to one seed, one writer per run.

The kill trials come in two kinds:
- in-process crashes (here, many, fast): an exception that nothing catches (as ``kill -9`` leaves no
  chance to clean up) raised on the n-th call of a chosen function - inside an update or a rollout
  (mid-step), or inside ``os.replace`` (while a checkpoint or a log is being committed), n drawn among
  the calls the run has left (counted in an uninterrupted run), so every trial crashes - then the same
  job again, which must go on from a checkpoint, until it completes; the logs must equal an
  uninterrupted run's;
- real subprocesses killed with SIGKILL, SIGTERM or SIGINT at random moments (a few here; at least 20
  in ``tests/test_kill_trials.py``, marked slow).
"""

from __future__ import annotations

import json
import os
import random
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from acvsdps.algos.cmaes import state as cma_state
from acvsdps.algos.cmaes.backend import CMAES, make_es
from acvsdps.algos.ddpg import engines as ddpg_engines
from acvsdps.cli import main
from acvsdps.config import make_spec
from acvsdps.core import state as state_tree
from acvsdps.core.registry import get_backend
from acvsdps.run import checkpoint, logs
from acvsdps.run.locks import RunLock
from acvsdps.run.runner import RunStore, train
from acvsdps.testing import leftovers, logged_results, train_args

CONFIGS = {
    "ddpg": dict(algo="ddpg", size="5x5", seeds="0-2", budget=2500, eval_every=700),
    "ddpg-x4-gym": dict(algo="ddpg", size="5x5", seeds="3-4", budget=1500, minibatches=4, env="gymnasium"),
    "cmaes": dict(algo="cmaes", size="5x5", seeds="0-2", generations=12),
    "cmaes-diag-20x10": dict(algo="cmaes", size="20x10", seeds="1-2", generations=6, diagonal=True),
    "ddpg-torch": dict(algo="ddpg", size="5x5", seeds="0-1", budget=1200, engine="torch"),
}
#: what a crash is raised in: an update or a rollout (mid-step), or the commit of a file (mid-write)
TARGETS = {
    ("ddpg", "numba"): [(ddpg_engines.NumbaDDPG, "update"), (os, "replace")],
    ("ddpg", "torch"): [(ddpg_engines.TorchDDPG, "update"), (os, "replace")],
    ("cmaes", "numba"): [(CMAES, "_rollout"), (os, "replace")],
}


class Crash(BaseException):
    """Not an Exception: nothing in acvsdps catches it, as nothing can catch a kill -9."""


def spec_of_config(config: dict, **kw):
    c = dict(config)
    algo = c.pop("algo")
    return make_spec(algo, **c, **kw)


def spec_of(name: str, **kw):
    return spec_of_config(CONFIGS[name], **kw)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """Each configuration run once, uninterrupted."""
    root = tmp_path_factory.mktemp("reference")
    for name in CONFIGS:
        train(spec_of(name), out=root / name, quiet=True)
    return root


def assert_same_results(a: Path, b: Path) -> None:
    """The same logs bit for bit; on the torch engine, whose off-policy updates are batched matrix products (a resumed
    job's batch holds only its unfinished seeds), the same counts and rows, every float to float32 rounding
    (``docs/design.md``, "The torch engine")."""
    df_a, m_a = logged_results(a)
    df_b, m_b = logged_results(b)
    assert len(df_a) > 0 and sorted(m_a) == sorted(m_b)
    if not any(m.get("engine") == "torch" for m in m_a.values()):
        pd.testing.assert_frame_equal(df_a, df_b, check_exact=True)
        for run in m_a:
            assert m_a[run] == m_b[run], run
        return
    counts = [c for c in df_a.columns if not pd.api.types.is_float_dtype(df_a[c])]
    pd.testing.assert_frame_equal(df_a[counts], df_b[counts], check_exact=True)
    pd.testing.assert_frame_equal(df_a, df_b, check_exact=False, rtol=1e-4, atol=1e-6)
    for run in m_a:
        assert m_a[run].keys() == m_b[run].keys(), run
        np.testing.assert_allclose(m_a[run]["final_params"], m_b[run]["final_params"], rtol=1e-4, atol=1e-6, err_msg=run)
        assert {k: v for k, v in m_a[run].items() if k != "final_params"} == {k: v for k, v in m_b[run].items() if k != "final_params"}, run


def crash_on_call(monkeypatch, owner, name: str, n: int) -> dict:
    """Raise :class:`Crash` on the ``n``-th call of ``owner.name`` (counting from 1)."""
    orig = getattr(owner, name)
    calls = {"n": 0}

    if isinstance(owner, type):

        def wrapper(self, *a, **k):
            calls["n"] += 1
            if calls["n"] == n:
                raise Crash()
            return orig(self, *a, **k)

    else:

        def wrapper(*a, **k):
            calls["n"] += 1
            if calls["n"] == n:
                raise Crash()
            return orig(*a, **k)

    monkeypatch.setattr(owner, name, wrapper)
    return calls


@pytest.fixture(scope="module")
def opportunities(reference, tmp_path_factory):
    """Where each configuration's trials can crash.  Per configuration, a run that checkpoints after
    every event, as the trials do, recording every call of each crash target in order (``timeline``: the
    target's index in :data:`TARGETS`) and how many of those calls were made when its first checkpoint
    had been committed (``first``: a crash after it resumes from a checkpoint, not from scratch).  That run
    is uninterrupted, so its logs must be the reference's: a checkpoint taken changes nothing."""
    root = tmp_path_factory.mktemp("opportunities")
    found = {}
    for name in CONFIGS:
        spec = spec_of(name)
        timeline: list[int] = []
        first: list[int] = []
        with pytest.MonkeyPatch.context() as m:
            for i, (owner, fn) in enumerate(TARGETS[spec.algo, spec.engine]):
                m.setattr(owner, fn, _recording(getattr(owner, fn), lambda i=i, timeline=timeline: timeline.append(i), method=isinstance(owner, type)))
            noted = lambda first=first, timeline=timeline: first or first.append(len(timeline))  # once: after the first commit
            m.setattr(RunStore, "save_checkpoint", _recording(RunStore.save_checkpoint, lambda: None, method=True, then=noted))
            train(spec, out=root / name, quiet=True, checkpoint_every=1e-9)
        assert_same_results(reference / name, root / name)
        assert first, name
        found[name] = (timeline, first[0])
    return found


def _recording(orig, note, method: bool, then=lambda: None):
    """``orig`` calling ``note()`` before it runs and ``then()`` after it returned."""

    def call(*a, **k):
        note()
        out = orig(*a, **k)
        then()
        return out

    return (lambda self, *a, **k: call(self, *a, **k)) if method else call


def draw_crash(rnd: random.Random, timeline: list[int], targets: list, done: int, first: int, n_seeds: int) -> tuple[int, int, int] | None:
    """A crash point within what is left of a run: (which target, n: crash on its n-th call, how many of
    the uninterrupted run's calls ``timeline`` had been made by then at most), or None if none is left.
    ``done``: that bound for the previous crash (0: none yet; the run starts from scratch and the crash
    comes after its ``first`` calls, when it has a checkpoint).  A run resumed after a crash goes on from
    a checkpoint taken before the crash, so it has at least the calls left that the uninterrupted run had
    after ``done``, and its n-th call is at most that run's n-th after ``done`` - a file commit at most
    the (n * seeds)-th: seeds stopped at different events go on in separate batches, each committing only
    its own checkpoints."""
    made = [timeline[:done].count(i) for i in range(len(targets))]
    lo = [1 + (timeline[:first].count(i) if done == 0 else 0) for i in range(len(targets))]
    hi = [timeline.count(i) - made[i] for i in range(len(targets))]
    choices = [i for i in range(len(targets)) if lo[i] <= hi[i]]
    if not choices:
        return None
    i = rnd.choice(choices)
    n = rnd.randint(lo[i], hi[i])
    k = made[i] + (n * n_seeds if done and targets[i][1] == "replace" else n)  # at most the uninterrupted run's k-th call of it
    ends = [j + 1 for j, t in enumerate(timeline) if t == i]
    return i, n, ends[k - 1] if k <= len(ends) else len(timeline)


@pytest.mark.parametrize("trial", range(10))
def test_crash_at_a_random_moment_then_resume_gives_the_uninterrupted_logs(trial, reference, opportunities, tmp_path, monkeypatch):
    """One to three crashes, each drawn within what is left of the run (so each one happens; the first
    after the run's first checkpoint), each followed by a run that goes on from checkpoints; then a run to
    the end.  Each configuration of :data:`CONFIGS` (both engines, both CMA-ES kinds) is in two trials."""
    rnd = random.Random(1000 + trial)
    name = list(CONFIGS)[trial % len(CONFIGS)]
    spec = spec_of(name)
    targets = TARGETS[spec.algo, spec.engine]
    timeline, first = opportunities[name]
    out = tmp_path / "runs"
    backend = get_backend(spec.algo)
    restored: list[int] = []
    orig_restore = backend.restore
    monkeypatch.setattr(backend, "restore", lambda self, states: (restored.append(len(states)), orig_restore(self, states))[1])
    crashes, done = [], 0
    for _ in range(rnd.randint(1, 3)):
        drawn = draw_crash(rnd, timeline, targets, done, first, len(spec.seeds))
        if drawn is None:
            break
        i, n, done = drawn
        restored.clear()
        with monkeypatch.context() as m:
            calls = crash_on_call(m, *targets[i], n)
            try:
                train(spec, out=out, quiet=True, checkpoint_every=1e-9)  # a checkpoint after every event
            except Crash:
                pass
            else:
                pytest.fail(f"no crash: the run ended after {calls['n']} calls of {targets[i][1]}, the crash was drawn at {n}")
        assert "_checkpoint.npz" in " ".join(leftovers(out)), f"no checkpoint after a crash at call {n} of {targets[i][1]}"
        assert not crashes or sum(restored) > 0, "the run after a crash did not go on from a checkpoint"
        crashes.append((targets[i][1], n))
    restored.clear()
    train(spec, out=out, quiet=True, checkpoint_every=1e-9)
    assert crashes and sum(restored) > 0, (crashes, restored)  # the last run, too, went on from checkpoints
    assert_same_results(reference / name, out)
    assert any(m.get("resumed_at_env_steps") for m in logs.read_run_metas(out))
    assert leftovers(out) == []  # completed runs keep no checkpoint, no lock, no temporary file


def test_checkpoint_holds_every_piece_of_state_and_only_arrays_and_json(tmp_path, monkeypatch):
    spec = spec_of("ddpg")
    crash_on_call(monkeypatch, ddpg_engines.NumbaDDPG, "update", 1500)
    with pytest.raises(Crash):
        train(spec, out=tmp_path, quiet=True, checkpoint_every=1e-9)
    f = checkpoint.path_of(logs.run_dir(tmp_path, spec, 1))
    with np.load(f, allow_pickle=False) as z:  # nothing in it needs unpickling
        names = set(z.files)
        assert all(z[k].dtype != object for k in names)
    meta, arrays = checkpoint.read(f)
    assert meta["seed"] == 1 and meta["config_id"] == spec.config_id() and meta["engine"] == "numba"
    for k in ("actor_theta", "critic_theta", "actor_target", "critic_target", "m_a", "v_a", "m_c", "v_c", "buffer"):
        assert f"engine/{k}" in arrays
    assert {"env/p", "env/v", "env/t", "stats/ret", "unread/noise_eps", "unread/replay_u", "unread/batch_u", "unread/warmup_u"} <= set(arrays)
    state = state_tree.unpack(meta["state"], arrays)
    assert set(state["generators"]) == {"sigma_gens", "env_gens", "eval_gens"}
    assert set(state["streams"]) == {"noise_eps", "replay_u", "batch_u", "warmup_u"}
    assert arrays["engine/buffer"].shape == (state["count"], 7)  # the filled rows only
    assert 0 < meta["env_steps"] < 2500 and all(r["seed"] == 1 for r in meta["records"])


@pytest.mark.parametrize("diagonal", [False, True])
def test_pycma_state_restored_into_a_fresh_optimiser_goes_on_identically(diagonal):
    n = 281  # the 20x10 controller
    f = lambda X: [float(np.sum(np.square(x - 0.3)) + 0.1 * np.sin(5 * x[0])) for x in X]  # noqa: E731
    rng = np.random.default_rng(5)
    es = make_es(np.linspace(-1, 1, n), 0.5, 20, rng, diagonal)
    for _ in range(9):
        X = es.ask()
        es.tell(X, f(X))
    arrays: dict = {}
    enc = json.loads(json.dumps(cma_state.capture_object(es, arrays)))  # through JSON, as in a file
    rng2 = np.random.default_rng(99)
    es2 = make_es(np.linspace(-1, 1, n), 0.5, 20, rng2, diagonal)
    rng2.bit_generator.state = rng.bit_generator.state
    cma_state.restore_object(es2, enc, arrays)
    for _ in range(40):
        X, X2 = es.ask(), es2.ask()
        assert all(np.array_equal(a, b) for a, b in zip(X, X2))
        fx = f(X)
        es.tell(X, fx)
        es2.tell(X2, fx)
    assert np.array_equal(es.mean, es2.mean) and es.sigma == es2.sigma and np.array_equal(es.dC, es2.dC)
    if not diagonal:
        assert np.array_equal(es.sm.C, es2.sm.C)
        assert np.shares_memory(es.dC, es.sm.C) and np.shares_memory(es2.dC, es2.sm.C)  # a view stays a view


def test_pack_round_trips_types_exactly():
    tree = {"a": [1, 2.5, None, True, "x"], "b": (np.float64(0.1), np.int64(3), np.bool_(True)), "c": {(0, 5): np.arange(3.0)},
            "__d": float("nan"), "e": np.zeros((2, 3), dtype=np.float32)}  # fmt: skip
    arrays: dict = {}
    back = state_tree.unpack(json.loads(json.dumps(state_tree.pack(tree, arrays))), arrays)
    assert back["a"] == tree["a"] and type(back["b"][0]) is np.float64 and type(back["b"][1]) is np.int64 and type(back["b"][2]) is np.bool_
    assert np.array_equal(back["c"][(0, 5)], np.arange(3.0)) and np.isnan(back["__d"])
    assert back["e"].dtype == np.float32 and back["e"].shape == (2, 3)


# -- refusals -----------------------------------------------------------------------------------------
@pytest.fixture
def interrupted(tmp_path, monkeypatch):
    """A DDPG job crashed half-way: its runs have checkpoints."""
    spec = spec_of("ddpg")
    with monkeypatch.context() as m:
        crash_on_call(m, ddpg_engines.NumbaDDPG, "update", 1200)
        with pytest.raises(Crash):
            train(spec, out=tmp_path, quiet=True, checkpoint_every=1e-9)
    return spec, tmp_path


def snapshot(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def cli_train(args, out, capsys) -> tuple[int, str]:
    rc = main(["train", *args, "--out", str(out), "-q"])
    return rc, capsys.readouterr().err.strip()


DDPG_ARGS = ["--algo", "ddpg", "--seeds", "0-2", "--budget", "2500", "--eval-every", "700"]


def test_checkpoint_of_another_engine_is_refused_and_kept(interrupted, capsys):
    spec, out = interrupted
    before = snapshot(out)
    rc, err = cli_train([*DDPG_ARGS, "--engine", "torch"], out, capsys)
    assert rc == 2 and len(err.splitlines()) == 1
    assert "checkpoint" in err and "_checkpoint.npz" in err and "another engine (numba vs torch)" in err and "--restart" in err
    assert snapshot(out) == before


def test_checkpoint_of_other_code_or_libraries_is_refused(interrupted, capsys):
    spec, out = interrupted
    f = checkpoint.path_of(logs.run_dir(out, spec, 0))
    meta, arrays = checkpoint.read(f)
    meta["code_fingerprint"] = "0123456789abcdef"
    checkpoint.save(f.parent, meta, arrays)
    before = snapshot(out)
    rc, err = cli_train(DDPG_ARGS, out, capsys)
    assert rc == 2 and len(err.splitlines()) == 1 and "written by other code" in err and str(f) in err
    assert snapshot(out) == before
    meta["code_fingerprint"] = checkpoint.code_fingerprint()
    meta["versions"] = {**meta["versions"], "numpy": "1.0.0"}
    checkpoint.save(f.parent, meta, arrays)
    rc, err = cli_train(DDPG_ARGS, out, capsys)
    assert rc == 2 and len(err.splitlines()) == 1 and "other library versions (numpy 1.0.0 vs" in err


def test_checkpoint_of_another_configuration_is_refused(interrupted, capsys):
    spec, out = interrupted
    f = checkpoint.path_of(logs.run_dir(out, spec, 2))
    meta, arrays = checkpoint.read(f)
    meta["config"]["settings"]["actor_lr"] = 0.5  # as if copied in from another configuration's folder
    checkpoint.save(f.parent, meta, arrays)
    rc, err = cli_train(DDPG_ARGS, out, capsys)
    assert rc == 2 and len(err.splitlines()) == 1 and "another configuration (differs in settings)" in err


def test_damaged_checkpoint_is_one_line_naming_it(interrupted, capsys):
    spec, out = interrupted
    f = checkpoint.path_of(logs.run_dir(out, spec, 1))
    f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    rc, err = cli_train(DDPG_ARGS, out, capsys)
    assert rc == 2 and len(err.splitlines()) == 1 and "damaged checkpoint" in err and str(f) in err


def test_restart_discards_checkpoints_and_gives_the_same_result(interrupted, reference, capsys):
    spec, out = interrupted
    f = checkpoint.path_of(logs.run_dir(out, spec, 0))
    meta, arrays = checkpoint.read(f)
    meta["code_fingerprint"] = "0123456789abcdef"
    checkpoint.save(f.parent, meta, arrays)
    rc, err = cli_train([*DDPG_ARGS, "--restart"], out, capsys)
    assert rc == 0, err
    assert_same_results(reference / "ddpg", out)
    assert all("resumed_at_env_steps" not in m for m in logs.read_run_metas(out))


def test_resumed_run_says_where_it_was_resumed(interrupted):
    spec, out = interrupted
    train(spec, out=out, quiet=True)
    metas = logs.read_run_metas(out)
    assert len(metas) == 3 and all(m["status"] == "complete" for m in metas)
    assert all(len(m["resumed_at_env_steps"]) == 1 and 0 < m["resumed_at_env_steps"][0] < m["env_steps"] for m in metas)


def test_checkpoint_every_must_be_a_non_negative_number(tmp_path, capsys):
    rc, err = cli_train(["--algo", "cmaes", "--generations", "1", "--checkpoint-every", "-1"], tmp_path / "x", capsys)
    assert rc == 2 and "--checkpoint-every must be >= 0" in err and not (tmp_path / "x").exists()


# -- divergence -------------------------------------------------------------------------------------
def test_a_nan_in_one_ddpg_learner_stops_that_seed_only(reference, tmp_path, monkeypatch):
    """Seed 1's actor and seed 2's critic get a NaN: each stops where it is found, seed 0 goes on exactly as
    without them.  Updates start after 100 interactions, one per interaction, so update k ends interaction
    100 + k.  A NaN in an actor shows in the next action (checked at every interaction); one that a relu
    keeps out of the actions (a first-layer critic weight) is found by the check of every parameter,
    every 1000 interactions and at the end of a run."""
    spec = spec_of("ddpg")
    orig = ddpg_engines.NumbaDDPG.update

    def update(self, idx, n, buffer=None):
        orig(self, idx, n, buffer)
        if buffer is None and self.steps == 500:  # interaction 600
            self.actor_theta[1, -1] = np.nan  # the actor's output bias
        if buffer is None and self.steps == 850:  # interaction 950
            self.critic_theta[2, 3] = np.nan  # a first-layer weight

    monkeypatch.setattr(ddpg_engines.NumbaDDPG, "update", update)
    res = {r.seed: r for r in train(spec, out=tmp_path, quiet=True)}
    assert res[0].status == "complete" and res[1].status == res[2].status == "diverged"
    metas = {m["seed"]: m for m in logs.read_run_metas(tmp_path)}
    assert metas[1]["status"] == "diverged" and metas[1]["diverged_at_env_steps"] == metas[1]["env_steps"] == 601
    assert metas[2]["status"] == "diverged" and metas[2]["diverged_at_env_steps"] == metas[2]["env_steps"] == 1000
    df = logs.read_runs(tmp_path)
    for seed, at in ((1, 601), (2, 1000)):
        mine = df[df.seed == seed]
        assert len(mine) > 0 and mine["env_steps"].max() <= at and np.isfinite(mine["episode_return"]).all()
    # the other seed of the batch is exactly what it is without the NaNs
    df_ref, m_ref = logged_results(reference / "ddpg")
    df_new, m_new = logged_results(tmp_path)
    keep = lambda d: d[d.seed == 0].reset_index(drop=True)  # noqa: E731
    pd.testing.assert_frame_equal(keep(df_ref), keep(df_new), check_exact=True)
    run0 = next(r for r in m_ref if "seed=0" in r)
    assert m_ref[run0] == m_new[run0]
    # the report counts and lists them
    from acvsdps.report.render import write_report

    md, _ = write_report(tmp_path, tmp_path / "report", n_resamples=50)
    text = md.read_text()
    assert "seed 1: diverged (a NaN or inf in the learner) at interaction 601" in text
    assert "seed 2: diverged (a NaN or inf in the learner) at interaction 1,000" in text
    header = next(line for line in text.splitlines() if line.startswith("| configuration") and "diverged" in line)
    col = [c.strip() for c in header.split("|")].index("diverged")
    row = next(line for line in text.splitlines() if line.startswith("| DDPG"))
    assert [c.strip() for c in row.split("|")][col] == "2"


def test_a_nan_fitness_in_one_cmaes_seed_stops_that_seed_only(reference, tmp_path, monkeypatch):
    spec = spec_of("cmaes")
    orig = CMAES.fitness
    calls = {"n": 0}

    def fitness(self, ev):
        f = orig(self, ev)
        calls["n"] += 1
        if calls["n"] == 2 * 4 + 1 and len(f) == 3 * self.popsize:  # generation 4 (each has a mean evaluation too)
            f = f.copy()
            f[self.popsize + 2] = np.nan  # seed 1's third candidate
        return f

    monkeypatch.setattr(CMAES, "fitness", fitness)
    res = {r.seed: r for r in train(spec, out=tmp_path, quiet=True)}
    assert res[1].status == "diverged" and res[0].status == res[2].status == "complete"
    m = {m["seed"]: m for m in logs.read_run_metas(tmp_path)}[1]
    assert m["status"] == "diverged" and m["generations"] == 5 and m["diverged_at_env_steps"] == m["env_steps"]
    df_ref, _ = logged_results(reference / "cmaes")
    df_new, _ = logged_results(tmp_path)
    keep = lambda d: d[d.seed != 1].reset_index(drop=True)  # noqa: E731
    pd.testing.assert_frame_equal(keep(df_ref), keep(df_new), check_exact=True)
    assert len(df_new[df_new.seed == 1]) < len(df_ref[df_ref.seed == 1])


# -- many writers -----------------------------------------------------------------------------------
def test_a_run_lock_is_exclusive_and_names_its_holder(tmp_path):
    a, b = RunLock(tmp_path / "run"), RunLock(tmp_path / "run")
    assert a.acquire()
    assert not b.acquire()  # flock: exclusive between open files, even in one process
    assert f"pid {os.getpid()}" in b.holder()
    a.release()
    assert not (tmp_path / "run" / "_lock").exists()
    assert b.acquire()
    b.release()


@pytest.mark.parametrize("other_completes", [True, False])
def test_a_run_held_by_another_process_is_waited_for_then_skipped_or_run(other_completes, reference, tmp_path):
    """Two writers on one output folder.  The test holds seed 0's lock (as another process would); a
    ``train`` of seeds 0-2 runs seeds 1-2, says what it waits for, and then either skips seed 0 (the other
    process completed it: its files are left exactly as that process wrote them) or runs it itself (the
    other process went away without completing it).  No run is written twice."""
    spec = spec_of("cmaes")
    out = tmp_path / "runs"
    lock = RunLock(logs.run_dir(out, spec, 0))
    assert lock.acquire()
    proc = subprocess.Popen([sys.executable, "-m", "acvsdps", "train", *train_args(CONFIGS["cmaes"]), "--out", str(out)], stderr=subprocess.PIPE, text=True)
    said = ""
    while "waiting" not in said:
        line = proc.stderr.readline()
        assert line, "the second writer never said what it waits for"
        said += line
    assert f"seed(s) 0 of cmaes 5x5 (cfg={spec.config_id()}) are being run by pid {os.getpid()}" in " ".join(said.split())
    if other_completes:
        shutil.copytree(logs.run_dir(reference / "cmaes", spec, 0), logs.run_dir(out, spec, 0), dirs_exist_ok=True)
        written = {k: v for k, v in snapshot(logs.run_dir(out, spec, 0)).items() if k != "_lock"}
    lock.release()
    rest = proc.stderr.read()
    assert proc.wait() == 0, rest
    if other_completes:
        assert snapshot(logs.run_dir(out, spec, 0)) == written
        assert "skipped" in rest
    assert_same_results(reference / "cmaes", out)
    assert leftovers(out) == []


# -- real processes, real signals (more in tests/test_kill_trials.py, slow) ----------------------------
@pytest.mark.parametrize("sig,name", [(signal.SIGKILL, "ddpg"), (signal.SIGTERM, "cmaes")])
def test_a_killed_process_resumes_to_the_uninterrupted_logs(sig, name, reference, tmp_path):
    from acvsdps.testing import kill_trial

    res = kill_trial(CONFIGS[name], tmp_path / "runs", sig=sig, after_checkpoints=2, pause=0.0)
    assert res["killed"], res
    if sig != signal.SIGKILL:
        assert res["returncode"] == 128 + sig and "checkpointed" in res["stderr"]
    assert_same_results(reference / name, tmp_path / "runs")


# -- a full disk, for real: a file-size limit (RLIMIT_FSIZE) makes every write beyond it fail (EFBIG) ---
def _small_files():
    import resource

    resource.setrlimit(resource.RLIMIT_FSIZE, (30_000, 30_000))


@pytest.mark.parametrize("command", ["train", "sweep"])
def test_a_full_disk_mid_job_is_one_line_naming_the_file_and_keeps_what_was_written(command, reference, tmp_path):
    """The CMA-ES logs (over 30 KB) cannot be written; what was there before stays exactly as it was,
    and no temporary file is left (train: checkpoints are small enough to be written before)."""
    out = tmp_path / "runs"
    shutil.copytree(reference / "ddpg", out)
    before = snapshot(out)
    if command == "train":
        args = ["train", *train_args(CONFIGS["cmaes"]), "--checkpoint-every", "0.01"]
    else:
        args = ["sweep", "--algos", "ddpg,cmaes", "--sizes", "5x5", "--seeds", "0-2", "--budget-ddpg", "2500", "--generations", "60", "--workers", "2"]
        args += ["--eval-every", "700"]
    proc = subprocess.run([sys.executable, "-m", "acvsdps", *args, "--out", str(out), "-q"], capture_output=True, text=True, preexec_fn=_small_files)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    assert lines[0].startswith("acvsdps: error: cannot write '") and "algo=cmaes" in lines[0] and "[EFBIG]" in lines[0]
    after = snapshot(out)
    assert {k: v for k, v in after.items() if k in before} == before  # the DDPG runs as they were
    assert not [k for k in after if ".tmp" in k]
