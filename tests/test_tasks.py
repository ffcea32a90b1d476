"""Gymnasium tasks by id (acvsdps.envs.tasks, issue 9 part 1): the adapter against a plain gymnasium loop, the
controller of any size, CMA-ES through `train` on gym:Pendulum-v1, and the one-line refusals."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

gym = pytest.importorskip("gymnasium")

import point_env  # noqa: F401,E402  (registers gym:AcvsdpsPoint-v0: 3 observations, 2 actions in an asymmetric box)

from acvsdps.algos.ddpg import engines as ddpg_engines  # noqa: E402
from acvsdps.cli import main  # noqa: E402
from acvsdps.config import make_spec  # noqa: E402
from acvsdps.core import controller as C  # noqa: E402
from acvsdps.core.errors import ConfigError  # noqa: E402
from acvsdps.envs import env_dims  # noqa: E402
from acvsdps.envs.tasks import GymTask, task_info  # noqa: E402
from acvsdps.report import results as R  # noqa: E402
from acvsdps.run import logs  # noqa: E402
from acvsdps.run.runner import train  # noqa: E402


def crash_then_resume(spec, owner, name: str, crash_at: int, tmp_path, monkeypatch) -> None:
    """Run ``spec`` once uninterrupted; again, crashing at the ``crash_at``-th call of ``owner.name`` with a
    checkpoint after every event; then resume: the resumed logs are the uninterrupted ones, and nothing
    is left behind."""
    from test_reliability import Crash, assert_same_results, crash_on_call

    from acvsdps.testing import leftovers

    train(spec, out=tmp_path / "ref", quiet=True)
    with monkeypatch.context() as m:
        crash_on_call(m, owner, name, crash_at)
        with pytest.raises(Crash):
            train(spec, out=tmp_path / "runs", quiet=True, checkpoint_every=1e-9)
    assert list((tmp_path / "runs").rglob("_checkpoint.npz"))
    train(spec, out=tmp_path / "runs", quiet=True, checkpoint_every=1e-9)
    assert_same_results(tmp_path / "ref", tmp_path / "runs")
    assert leftovers(tmp_path / "runs") == []


def _policy(obs: np.ndarray, act_dim: int) -> np.ndarray:
    """A fixed deterministic policy in [-1, 1] of the observation (the same in both loops)."""
    w = np.linspace(-1.3, 1.1, obs.shape[1] * act_dim).reshape(obs.shape[1], act_dim)
    return np.tanh(obs @ w + 0.3)


@pytest.mark.parametrize("env_id", ["Pendulum-v1", "MountainCarContinuous-v0", "AcvsdpsPoint-v0"])
def test_the_adapter_is_a_plain_gymnasium_loop(env_id):
    """Rows reset at different times; every transition equals the package's own step, bit for bit, and
    a row that ended is not stepped (no autoreset: the counts are the real steps)."""
    info = task_info(f"gym:{env_id}")
    n, steps = 3, 260
    task = GymTask(f"gym:{env_id}", n)
    seeds = [[11, 12, 13, 14], [21, 22, 23], [31, 32, 33]]
    episode = [0] * n
    got: dict[tuple[int, int], list] = {}  # (row, episode) -> the real steps: (action sent, obs, reward, terminated, truncated)
    task.reset(None, [s[0] for s in seeds])
    for step in range(steps):
        a = _policy(task.observe(), info.act_dim)
        before = task.t.copy()
        obs, r, te, tr = task.step(a)
        stepped = task.t == before + 1
        assert ((r != 0) <= stepped).all() and not ((te | tr) & ~stepped).any()
        for i in np.flatnonzero(stepped):
            got.setdefault((i, episode[i]), []).append((a[i].copy(), obs[i].copy(), r[i], te[i], tr[i]))
        done = te | tr
        if step == 50:
            done[1] = True  # row 1 restarts early: a staggered reset
        for i in np.flatnonzero(done):
            episode[i] += 1
            if episode[i] < len(seeds[i]):
                task.reset(np.array([i]), seeds[i][episode[i]])
    assert sum(len(v) for v in got.values()) > steps
    low, high = np.asarray(info.low), np.asarray(info.high)
    for (i, k), transitions in got.items():  # the same episodes with the package alone
        env = gym.make(env_id)
        env.reset(seed=seeds[i][k])
        for a, obs, r, te, tr in transitions:
            o, rr, tte, ttr, _ = env.step((low + (np.clip(a, -1, 1) + 1.0) * (high - low) / 2.0).astype(np.float32))
            np.testing.assert_array_equal(obs, np.asarray(o, dtype=np.float64))
            assert (r, te, tr) == (float(rr), bool(tte), bool(ttr) and not bool(tte))
        env.close()


def test_a_finished_row_is_not_stepped_and_truncation_is_the_time_limit():
    task = GymTask("gym:Pendulum-v1", 2)
    task.reset(None, [5, 6])
    for _ in range(200):
        _, _, te, tr = task.step(np.zeros((2, 1)))
    assert tr.all() and not te.any() and (task.t == 200).all()  # Pendulum's TimeLimit: 200 steps, never terminates
    obs, r, te, tr = task.step(np.zeros((2, 1)))
    assert (task.t == 200).all() and (r == 0).all() and not (te | tr).any()  # not stepped again, not counted


def test_task_info_and_dims():
    info = task_info("gym:Pendulum-v1")
    assert (info.obs_dim, info.act_dim, info.low, info.high, info.max_steps) == (3, 1, (-2.0,), (2.0,), 200)
    assert task_info("gym:MountainCarContinuous-v0").reward_threshold == 90.0
    assert env_dims("gym:Pendulum-v1") == (3, 1) and env_dims("mountaincar") == (2, 1)
    # the size presets are the hidden sizes: parameters follow the task (3 -> 5 -> 5 -> 1)
    assert make_spec("cmaes", env="gym:Pendulum-v1").n_params == (3 + 1) * 5 + (5 + 1) * 5 + (5 + 1) * 1 == 56


def test_the_controller_of_any_size_matches_torch():
    import torch

    from acvsdps.numerics.nets import Controller

    net = Controller((5, 4), n_in=3, n_out=2)
    assert net.n_params == C.n_params((5, 4), 3, 2) == 4 * 5 + 6 * 4 + 5 * 2
    vecs = net.init_vector(torch.Generator().manual_seed(0)).double().numpy()[None].repeat(2, 0)
    vecs[1] += 0.1
    obs = np.random.default_rng(0).normal(size=(2, 7, 3))
    want = net(net.from_vectors(vecs), torch.as_tensor(obs, dtype=torch.float32)).numpy()
    got = C.forward(vecs, (5, 4), obs, n_in=3, n_out=2)
    assert got.shape == (2, 7, 2)
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6)
    assert C.forward(vecs[0], (5, 4), obs[0], n_in=3, n_out=2).shape == (7, 2)


@pytest.mark.parametrize("bad, msg", [
    ("gym:Nope-v0", "unknown Gymnasium task gym:Nope-v0"),
    ("gym:CartPole-v1", "gym:CartPole-v1 has a Discrete action space"),
    ("gym:", "gym: needs a task id"),
    ("gym:ALE/Pong-v5", "a task id with '/' or '=' (a namespace) is not supported yet"),
    ("pendulum", "unknown environment 'pendulum'"),
])
def test_bad_tasks_are_one_line(bad, msg, tmp_path, capsys):
    assert main(["train", "--algo", "cmaes", "--env", bad, "--seeds", "0", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and msg in err and err.startswith("acvsdps: error:"), err
    assert not (tmp_path / "o").exists()


def test_a_missing_extra_names_it(tmp_path, capsys):
    for env_id, extra, module in (("LunarLanderContinuous-v3", "box2d", "Box2D"), ("Swimmer-v5", "mujoco", "mujoco")):
        try:
            __import__(module)
            continue  # installed here: nothing to refuse
        except ImportError:
            pass
        assert main(["train", "--algo", "cmaes", "--env", f"gym:{env_id}", "--seeds", "0", "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and f"pip install 'acvsdps[{extra}]'" in err, err


@pytest.mark.parametrize("engine", ["numba", "torch"])
@pytest.mark.parametrize("env", ["gym:Pendulum-v1", "gym:AcvsdpsPoint-v0"])
def test_ddpg_on_a_gymnasium_task_counts_exactly_and_batching_changes_nothing(env, engine, tmp_path):
    kw = dict(env=env, engine=engine, budget=700, eval_every=300)
    train(make_spec("ddpg", seeds="0-2", **kw), out=tmp_path / "all", quiet=True)
    train(make_spec("ddpg", seeds="2", **kw), out=tmp_path / "alone", quiet=True)
    df = logs.read_runs(tmp_path / "all")
    ds, da = env_dims(env)
    assert (df["n_params"] == C.n_params((5, 5), ds, da)).all()
    for _seed, g in df.groupby("seed"):
        tr = g[g["phase"] == "train"].sort_values("env_steps")
        assert tr["env_steps"].tolist() == list(np.cumsum(tr["length"]))  # every counted interaction is one real step
        assert int(tr["env_steps"].iloc[-1]) >= 700 and len(g[g["phase"] == "eval"]) == 2
    cols = ["episode", "phase", "env_steps", "length", "episode_return", "discounted_return", "reached_goal", "sigma_e", "action_abs_mean", "saturated_frac"]
    # the numba engine: bit for bit; the torch engine's GEMM updates: to float32 rounding (docs/design.md, "The torch engine")
    exact = dict(check_exact=True) if engine == "numba" else dict(check_exact=False, rtol=1e-4, atol=1e-5)
    pd.testing.assert_frame_equal(df[df["seed"] == 2][cols].reset_index(drop=True), logs.read_runs(tmp_path / "alone")[cols].reset_index(drop=True),
                                  **exact)


@pytest.mark.parametrize("algo", ["ddpg", "td3", "sac"])
def test_episodes_longer_than_a_thousand_steps_fit_the_replay_buffer(algo, tmp_path):
    """Issue 32 part 4: a run ends at the first episode end after its budget, so a task whose episodes last
    1,600 steps (BipedalWalker-v3's limit) stores up to budget + 1,599 transitions.  The buffer had budget +
    1,000 rows (an IndexError at the 1,301st step here); its rows, and the memory estimate, follow the task's
    time limit now, and a task of shorter episodes keeps the 1,000."""
    from acvsdps.algos.settings import replay_capacity
    from acvsdps.core import registry

    long, short = (make_spec(algo, env=f"gym:{e}", seeds="0-1", budget=300) for e in (point_env.ID_LONG, point_env.ID))
    assert replay_capacity(long) == 300 + 1600 and replay_capacity(short) == 300 + 1000
    ds, da = env_dims(long.env)
    assert registry.get(algo).memory(long) - registry.get(algo).memory(short) == 600 * (2 * ds + da + 2) * 4  # float32 rows
    (r0, r1) = train(long, out=tmp_path, quiet=True)
    assert r0.env_steps == r1.env_steps == 1600  # one whole episode each, every step stored
    tr = logs.read_runs(tmp_path).query("phase == 'train'")
    assert tr["length"].tolist() == [1600, 1600]


def test_ddpg_makes_a_gymnasium_tasks_evaluation_environments_once_and_evaluates_as_on_fresh_ones():
    """Issue 18 (left alone before): DDPG built new Gymnasium environments at every evaluation.  They are made
    once now; each evaluation resets every row from its evaluation stream, so the records are those of fresh
    environments at every evaluation (the code before), checked by forcing that."""
    from acvsdps.algos.ddpg.backend import DDPG
    from acvsdps.envs import default_env_factory

    spec = make_spec("ddpg", env="gym:Pendulum-v1", seeds="0-1", budget=500, eval_every=100)
    made = []

    def factory(n):
        made.append(n)
        return default_env_factory(spec.env)(n)

    def records(fresh_each_time: bool):
        be = DDPG(spec, factory)
        out = []
        for ev in be.run():
            out += [{k: v for k, v in r.items() if k != "wall_time_s"} for r in ev.records]
            if fresh_each_time:
                be._eval_envs.clear()
        return out

    cached = records(False)
    assert made == [2, 2]  # the training environments and the evaluation ones, once each
    assert sum(r["phase"] == "eval" for r in cached) == 2 * 6  # every 100 interactions of 600 (episodes of 200 steps)
    made.clear()
    assert records(True) == cached
    assert len(made) > 2


@pytest.mark.parametrize("crash_at", [150, 420])
def test_ddpg_on_a_gymnasium_task_resumes_mid_episode_by_replay(crash_at, tmp_path, monkeypatch):
    """A checkpoint mid-episode holds each row's reset seed and the actions it sent; the resume replays
    them: the logs of an uninterrupted run."""
    crash_then_resume(make_spec("ddpg", env="gym:AcvsdpsPoint-v0", seeds="0-1", budget=600), ddpg_engines.NumbaDDPG, "update", crash_at,
                      tmp_path, monkeypatch)


def test_a_gymnasium_row_replays_to_its_saved_state():
    task = GymTask("gym:Pendulum-v1", 2)
    task.reset(None, [3, 4])
    for k in range(37):
        task.step(np.full((2, 1), np.sin(k)))
    states = [task.row_state(b) for b in range(2)]
    fresh = GymTask("gym:Pendulum-v1", 2)
    fresh.load_rows(states)
    np.testing.assert_array_equal(fresh.observe(), task.observe())
    a = np.array([[0.3], [-0.7]])
    np.testing.assert_array_equal(fresh.step(a)[0], task.step(a)[0])
    states[1]["obs"] = states[1]["obs"] + 1.0  # a state the replay cannot reach
    with pytest.raises(ValueError, match="did not replay"):
        GymTask("gym:Pendulum-v1", 2).load_rows(states)


def test_cmaes_trains_on_pendulum_counts_exactly_and_batching_changes_nothing(tmp_path):
    spec = make_spec("cmaes", env="gym:Pendulum-v1", seeds="0-1", generations=3)
    train(spec, out=tmp_path / "both", quiet=True)
    train(make_spec("cmaes", env="gym:Pendulum-v1", seeds="1", generations=3), out=tmp_path / "alone", quiet=True)
    df = logs.read_runs(tmp_path / "both")
    lam = 16  # pycma's default population for 56 parameters: 4 + floor(3 ln 56)
    for seed, g in df.groupby("seed"):
        tr = g[g["phase"] == "train"].sort_values("env_steps")
        assert len(tr) == 3 * lam and (tr["length"] == 200).all()  # every episode runs to Pendulum's 200-step limit
        assert tr["env_steps"].tolist() == list(np.cumsum(tr["length"]))  # counted one after another, exactly
        assert (g["n_params"] == 56).all() and (g["env"] == "gym:Pendulum-v1").all()
        assert (tr["episode_return"] < 0).all()  # Pendulum's reward is a cost
        meta = json.loads((logs.run_dir(tmp_path / "both", spec, int(seed)) / "_run.json").read_text())
        assert meta["env_steps"] == 3 * lam * 200 and len(meta["final_params"]) == 56
    alone = logs.read_runs(tmp_path / "alone")
    cols = ["episode", "phase", "env_steps", "length", "episode_return", "discounted_return", "fitness", "sigma", "action_abs_mean"]
    pd.testing.assert_frame_equal(df[df["seed"] == 1][cols].reset_index(drop=True), alone[cols].reset_index(drop=True), check_exact=True)
    with pytest.raises(ConfigError):
        task_info("mountaincar")


@pytest.mark.parametrize("crash_at", [3, 6])  # rollouts: 2 per generation (candidates, mean); a checkpoint follows generation 0
def test_cmaes_on_a_gymnasium_task_resumes_to_the_uninterrupted_logs(crash_at, tmp_path, monkeypatch):
    """A crash mid-generation (in a rollout), then the same command: the logs of an uninterrupted run.
    The checkpoint falls between generations, where every next episode starts from a reset seed of
    the run's checkpointed stream."""
    from acvsdps.algos.cmaes.backend import CMAES
    crash_then_resume(make_spec("cmaes", env="gym:Pendulum-v1", seeds="0-1", generations=4), CMAES, "_rollout", crash_at, tmp_path, monkeypatch)


def test_an_algorithm_can_name_the_environments_it_runs_on():
    import dataclasses

    from acvsdps.core import registry as algorithms

    toy = dataclasses.replace(algorithms.get("cmaes"), name="cmaes_mc_only", envs=("mountaincar",), envs_note="its kernels know one car")
    algorithms.register(toy)
    try:
        make_spec("cmaes_mc_only", env="mountaincar")
        with pytest.raises(ConfigError, match="CMA-ES does not run on gym:Pendulum-v1 yet: its kernels know one car"):
            make_spec("cmaes_mc_only", env="gym:Pendulum-v1")
    finally:
        algorithms.unregister("cmaes_mc_only")


# -- issue 9 part 2: success per task ---------------------------------------------------------------


def _episodes(env, returns, lengths=None, goal=None, seed=0):
    n = len(returns)
    lengths = np.full(n, 200) if lengths is None else np.asarray(lengths)
    return pd.DataFrame({
        "algo": "cmaes", "minibatches": 0, "size": "5x5", "protocol": "paper", "env": env, "cfg": "c", "seed": seed, "n_params": 56,
        "episode": np.arange(n), "phase": "eval", "env_steps": np.cumsum(lengths), "length": lengths, "episode_return": np.asarray(returns, float),
        "discounted_return": 0.0, "reached_goal": np.zeros(n, bool) if goal is None else np.asarray(goal, bool), "generation": np.arange(n),
        "candidate": -1, "updates": 0, "wall_time_s": 0.0, "sigma_e": np.nan, "fitness": np.nan, "sigma": np.nan,
        "action_abs_mean": 0.5, "saturated_frac": 0.0,
    })


def test_success_definitions_per_task():
    from acvsdps.analysis import Options
    from acvsdps.analysis.success import success_of

    assert success_of("mountaincar").kind == "goal" and success_of("gymnasium").kind == "goal"
    mcc = success_of("gym:MountainCarContinuous-v0")
    assert (mcc.kind, mcc.threshold) == ("return", 90.0) and "reward_threshold" in mcc.source
    pend = success_of("gym:Pendulum-v1")
    assert (pend.kind, pend.threshold) == ("return", -200.0) and "deviations.md #31" in pend.source
    given = success_of("gym:Pendulum-v1", Options(task_thresholds=(("gym:Pendulum-v1", -150),)))
    assert (given.threshold, given.source) == (-150.0, "--task-threshold")
    assert success_of("gym:AcvsdpsPointNoThreshold-v0").threshold is None


def test_sample_complexity_and_outcomes_by_return_on_a_gymnasium_task():
    """On a Gymnasium task an episode succeeds, and is ok for "stays", when its return reaches the
    threshold; its length and terminated flag do not decide it."""
    from acvsdps import analysis as A
    from acvsdps.analysis.success import success_rules

    rule = A.StayRule().strict()  # a final stretch of >= 5 episodes, every one ok
    returns = [-900, -400, -150, -300, -180, -190, -170, -160, -120]  # >= -200 from index 4 on; the first at index 2
    df = A.with_labels(_episodes("gym:Pendulum-v1", returns, goal=[True] * 9))  # "terminated" everywhere: ignored
    success = success_rules(["gym:Pendulum-v1"])
    sc = A.sample_complexity(df, "paper", rule, success).iloc[0]
    assert sc["first_success"] == 600 and sc["first_success_observed"]  # episode 2 ends at 3 * 200
    assert sc["stay"] == 1000 and sc["stay_observed"]  # episode 4 ends at 5 * 200
    assert A.outcome_labels(df, "paper", rule, success=success).iloc[0]["outcome"] == A.STAYED
    # the same episodes judged as the paper's car would be: every one lasts 200 <= 200 steps and "reached the goal"
    assert A.sample_complexity(df, "paper", rule).iloc[0]["stay"] == 200
    # a stricter given threshold: never stays, first success at the last episode
    tight = success_rules(["gym:Pendulum-v1"], A.Options(task_thresholds=["gym:Pendulum-v1=-125"]))
    sc = A.sample_complexity(df, "paper", rule, tight).iloc[0]
    assert (sc["first_success"], sc["stay_observed"]) == (1800, False)
    assert A.outcome_labels(df, "paper", rule, success=tight).iloc[0]["outcome"] == A.REACHED


def test_task_threshold_option_is_validated():
    from acvsdps.analysis import AnalysisError, Options

    assert Options.make(task_thresholds=["gym:Pendulum-v1=-150", "gym:Swimmer-v5=300"]).task_thresholds == (
        ("gym:Pendulum-v1", -150.0), ("gym:Swimmer-v5", 300.0))
    for bad, msg in (("Pendulum-v1", "write TASK=RETURN"), ("mountaincar=200", "only Gymnasium tasks"), ("gym:Pendulum-v1=x", "must be a number"),
                     ("gym:Pendulum-v1=inf", "finite")):
        with pytest.raises(AnalysisError, match=msg):
            Options.make(task_thresholds=[bad])


def test_a_malformed_task_threshold_is_one_line(tmp_path, capsys):
    """(The sweep over two tasks through report is the CI smoke test, tests/test_smoke.py.)"""
    assert main(["report", str(tmp_path), "--out", str(tmp_path / "bad"), "--task-threshold", "gym:Pendulum-v1"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "malformed --task-threshold" in err and not (tmp_path / "bad").exists()


def test_a_task_without_a_threshold_is_reported_and_never_succeeds(tmp_path):
    from acvsdps import analysis as A
    from acvsdps.report import render as report

    df = _episodes("gym:AcvsdpsPointNoThreshold-v0", [-1.0] * 30, lengths=[50] * 30)
    res = R.compute((df, []), A.Options(n_resamples=20))
    assert not res.sc["first_success_observed"].any() and not res.sc["stay_observed"].any()
    md, _ = report.write_report(tmp_path / "runs", tmp_path / "rep", loaded=(df, []), options=res.options)
    assert "gym:AcvsdpsPointNoThreshold-v0: no return threshold" in md.read_text()


def test_cmaes_episodes_per_candidate_are_all_counted_and_averaged(tmp_path):
    """On a task with random starts one episode is a noisy fitness: ``--set episodes_per_candidate=3``
    runs three, each counted and logged, and tells pycma their mean."""
    spec = make_spec("cmaes", env="gym:Pendulum-v1", seeds="0", generations=2, episodes_per_candidate=3)
    assert spec.config_id() != make_spec("cmaes", env="gym:Pendulum-v1", seeds="0", generations=2).config_id()
    assert make_spec("cmaes").config_id() == make_spec("cmaes", episodes_per_candidate=1).config_id()  # published ids kept
    train(spec, out=tmp_path, quiet=True)
    df = logs.read_runs(tmp_path)
    tr = df[df["phase"] == "train"].sort_values("env_steps")
    lam = 16
    assert len(tr) == 2 * lam * 3 and tr["env_steps"].tolist() == list(np.cumsum(tr["length"]))
    for (_gen, _cand), g in tr.groupby(["generation", "candidate"]):
        assert len(g) == 3 and len(set(g["episode_return"])) == 3  # three different starts
        np.testing.assert_allclose(g["fitness"], np.mean(100.0 - g["episode_return"]), rtol=0, atol=1e-9)  # the task's return (deviation 36)
    with pytest.raises(ConfigError, match="episodes_per_candidate must be at least 1"):
        make_spec("cmaes", episodes_per_candidate=0)


def test_a_search_ranks_by_the_tasks_return_on_a_gymnasium_task_and_by_the_papers_fitness_on_its_cars(tmp_path):
    """Deviation 36 (issue 19 part 3): CMA-ES and sep-CMA-ES default to the undiscounted return on gym:<ID>
    (the field's ranking, the task's success), to the paper's discounted fitness on mountaincar and
    gymnasium; --set fitness and the protocol still decide; the paper grid's configuration keeps its id."""
    from acvsdps import PACKAGE

    for algo in ("cmaes", "sepcmaes"):
        assert make_spec(algo, env="gym:Pendulum-v1").settings.fitness == "undiscounted"
        assert make_spec(algo, env="mountaincar").settings.fitness == make_spec(algo, env="gymnasium").settings.fitness == "discounted"
        assert make_spec(algo, env="gym:Pendulum-v1", fitness="discounted").settings.fitness == "discounted"
        assert make_spec(algo, env="mountaincar", protocol="original").settings.fitness == "undiscounted"
    (committed,) = (PACKAGE.parent / "docs/results/runs/algo=cmaes/minibatches=0/size=5x5/protocol=paper/env=mountaincar").iterdir()
    assert committed.name == f"cfg={make_spec('cmaes', seeds='0-9').config_id()}"
    spec = make_spec("cmaes", env="gym:Pendulum-v1", seeds="0", generations=1)
    train(spec, out=tmp_path, quiet=True)
    tr = logs.read_runs(tmp_path).query("phase == 'train'")
    np.testing.assert_allclose(tr["fitness"], 100.0 - tr["episode_return"], rtol=0, atol=1e-9)


# -- issue 9 part 3: across tasks -------------------------------------------------------------------


def test_across_tasks_normalises_by_start_and_threshold_and_aggregates_as_rliable():
    """Two tasks by hand: mountaincar (judged by length, threshold 200) and Pendulum (return, -200)."""
    from acvsdps import analysis as A
    from acvsdps.analysis.across import TAUS, across_tasks
    from acvsdps.analysis.success import success_rules

    def car(algo, seed, first, final):  # 11 episodes: the first, then ten of length `final`
        d = _episodes("mountaincar", [0.0] * 11, lengths=[first] + [final] * 10, seed=seed)
        return d.assign(algo=algo, minibatches=1 if algo == "ddpg" else 0, phase="train" if algo == "ddpg" else "eval", cfg=f"{algo}-car")

    def pend(algo, seed, first, final):
        d = _episodes("gym:Pendulum-v1", [first] + [final] * 10, seed=seed)
        return d.assign(algo=algo, minibatches=1 if algo == "ddpg" else 0, phase="train" if algo == "ddpg" else "eval", cfg=f"{algo}-pend")

    # car: runs start at 999 steps (score 0) and 200 steps is score 1; Pendulum: -1200 is 0 and -200 is 1
    parts = [car("ddpg", s, 999, 200) for s in range(4)] + [car("cmaes", s, 999, 599.5) for s in range(4)]
    parts += [pend("ddpg", s, -1200, -700) for s in range(4)] + [pend("cmaes", s, -1200, -200) for s in range(4)]
    df = A.with_labels(pd.concat(parts, ignore_index=True))
    o = A.Options(n_resamples=50)
    ac = across_tasks(df, o, success_rules(df["env"].unique(), o))
    t = ac.tasks.set_index("task")
    assert (t.loc["mountaincar", "judged_by"], t.loc["mountaincar", "start"], t.loc["mountaincar", "threshold"]) == ("length", 999.0, 200.0)
    assert (t.loc["gym:Pendulum-v1", "start"], t.loc["gym:Pendulum-v1", "threshold"]) == (-1200.0, -200.0)
    sc = ac.scores.set_index(["group", "task"])["normalized"]
    assert np.allclose(sc.loc[("DDPG x1 5x5", "mountaincar")], 1.0) and np.allclose(sc.loc[("CMA-ES 5x5", "mountaincar")], 0.5)
    assert np.allclose(sc.loc[("DDPG x1 5x5", "gym:Pendulum-v1")], 0.5) and np.allclose(sc.loc[("CMA-ES 5x5", "gym:Pendulum-v1")], 1.0)
    g = ac.groups.set_index("group")
    # each algorithm has four runs at 1.0 and four at 0.5: IQM = trimmed mean of [.5,.5,.5,.5,1,1,1,1] = 0.75
    assert np.isclose(g.loc["DDPG x1 5x5", "iqm"], 0.75) and np.isclose(g.loc["CMA-ES 5x5", "iqm"], 0.75)
    assert g.loc["DDPG x1 5x5", "iqm_lo"] <= 0.75 <= g.loc["DDPG x1 5x5", "iqm_hi"]
    prof = ac.profiles[ac.profiles["group"] == "DDPG x1 5x5"].set_index("tau")["fraction"]
    assert prof.iloc[0] == 1.0 and np.isclose(prof[TAUS[TAUS > 0.5][0]], 0.5) and prof.iloc[-1] == 0.0
    # PoI averaged over tasks: DDPG wins every pair on the car (1.0), loses every pair on Pendulum (0.0)
    assert ac.poi.iloc[0]["tasks"] == 2 and np.isclose(ac.poi.iloc[0]["poi"], 0.5)
    # one task alone: no cross-task summary
    assert across_tasks(df[df["env"] == "mountaincar"], o, success_rules(["mountaincar"], o)).groups.empty


def test_a_report_across_two_tasks_has_the_summary_and_the_profiles(tmp_path):
    from acvsdps import analysis as A
    from acvsdps.report import render as report

    parts = []
    for env, first, final in (("gym:Pendulum-v1", -1200, -400), ("gym:AcvsdpsPoint-v0", -30.0, -2.0)):
        for algo in ("ddpg", "cmaes"):
            for s in range(3):
                d = _episodes(env, [first] + [final + s] * 10, lengths=[50] * 11, seed=s)
                parts.append(d.assign(algo=algo, minibatches=1 if algo == "ddpg" else 0, phase="train" if algo == "ddpg" else "eval",
                                      cfg=f"{algo}{env}"))
    df = pd.concat(parts, ignore_index=True)
    md, _ = report.write_report(tmp_path / "runs", tmp_path / "rep", loaded=(df, []), options=A.Options(n_resamples=20))
    text = md.read_text()
    assert "## Across tasks" in text and "| DDPG x1 5x5 | 2 | 6 |" in text and "| DDPG x1 5x5 | CMA-ES 5x5 | 2 |" in text
    # the analysis options say what success is on a Gymnasium task (they used to speak of the goal and 200 steps only)
    assert "first success = first chosen episode that succeeds (on the paper's cars: reaches the goal; on a Gymnasium task" in text
    assert "on a Gymnasium task: its return at or above the task's threshold), over >= 20 episodes" in text
    assert "episode reaching the goal; stay" not in text
    figs = sorted(p.name for p in (tmp_path / "rep" / "figures").glob("*.png"))
    assert "profiles.png" in figs and "curves_gym_Pendulum_v1.png" in figs and "curves_gym_AcvsdpsPoint_v0.png" in figs
    # the profiles' legend sits above the axes (it covered the success-threshold label at the top)
    from acvsdps.report import plots

    res = R.compute((df, []), A.Options(n_resamples=20))
    (profiles,) = [f for f in res.figures if f.spec.kind == "profiles"]
    fig, _ = plots.render(profiles, res)
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    (ax,) = fig.axes
    leg = ax.get_legend().get_window_extent(r)
    assert leg.y0 >= ax.get_window_extent(r).y1 - 0.5 and fig.bbox.x0 <= leg.x0 and leg.x1 <= fig.bbox.x1


def test_a_fixed_horizon_task_has_no_flat_time_panel():
    """On a task whose episodes all last the same (Pendulum: 200 steps) the time-per-episode panel would be a
    flat line (issue 19, part 10): the figure draws the return alone (and the test return, with test
    episodes: tests/test_evaluation.py); one shorter episode brings the time panel back."""
    from acvsdps import analysis as A
    from acvsdps.report import plots

    def panels(lengths):
        df = pd.concat([_episodes("gym:Pendulum-v1", [-1200 + 50 * k for k in range(11)], lengths=lengths, seed=s) for s in range(3)],
                       ignore_index=True)
        res = R.compute((df, []), A.Options(n_resamples=20))
        (curves,) = [f for f in res.figures if f.spec.kind == "curves"]
        fig, _ = plots.render(curves, res)
        assert len(fig.axes) == len(curves.panels)
        return [(p.metric, p.title) for p in curves.panels], curves.title

    assert panels(None) == ([("episode_return", "(a) reward per episode")], "Reward per episode (a) (mean)")
    shown, title = panels([200] * 10 + [199])  # one shorter episode: a real curve
    assert [m for m, _ in shown] == ["length", "episode_return"] and title.startswith("Time (a) and reward (b) per episode")


def test_long_labels_keep_the_outcome_figure_whole():
    """Two CMA-ES configurations on Pendulum that differ in two settings get long labels; the outcome
    figure wraps them, and its legend stays inside the figure (it used to run off the right edge, and
    constrained layout gave up)."""
    import warnings

    from acvsdps import analysis as A
    from acvsdps.report import plots

    parts, metas = [], []
    for cfg, gens, reps in (("c1", 100, 1), ("c3", 34, 3)):
        for s in range(3):
            parts.append(_episodes("gym:Pendulum-v1", [-1200 + 100 * k for k in range(11)], seed=s).assign(cfg=cfg))
            metas.append({"config_id": cfg, "seed": s, "config": {"algo": "cmaes", "minibatches": 0, "size": "5x5", "protocol": "paper",
                          "env": "gym:Pendulum-v1", "budget": None, "settings": {"generations": gens, "episodes_per_candidate": reps}}})
    res = R.compute((pd.concat(parts, ignore_index=True), metas), A.Options(n_resamples=20))
    assert set(res.configs["label"]) == {"CMA-ES 5x5 (gym:Pendulum-v1) [episodes_per_candidate=1, generations=100]",
                                         "CMA-ES 5x5 (gym:Pendulum-v1) [episodes_per_candidate=3, generations=34]"}
    (outcomes,) = [f for f in res.figures if f.spec.kind == "outcomes"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # "constrained_layout not applied because axes sizes collapsed to zero"
        fig, _ = plots.render(outcomes, res)
        fig.canvas.draw()
    r = fig.canvas.get_renderer()
    (ax,) = fig.axes
    leg, page = ax.get_legend().get_window_extent(r), fig.bbox
    assert page.x0 <= leg.x0 and leg.x1 <= page.x1 and leg.y1 <= ax.get_window_extent(r).y0
    assert all(t.get_window_extent(r).x0 >= page.x0 for t in ax.get_yticklabels())


def test_trains_summary_counts_success_by_the_tasks_return(tmp_path):
    """``train``'s summary and live counters judge a Gymnasium task's episodes by its return threshold
    (Pendulum: -200), not by ``terminated`` (which Pendulum never sets)."""
    from acvsdps.run.runner import success_test

    assert success_test("gym:Pendulum-v1")({"episode_return": -150.0, "reached_goal": False})
    assert not success_test("gym:Pendulum-v1")({"episode_return": -250.0, "reached_goal": True})
    assert success_test("mountaincar")({"episode_return": -1e9, "reached_goal": True})
    assert not success_test("gym:AcvsdpsPointNoThreshold-v0")({"episode_return": 1e9, "reached_goal": True})
    (s,) = [r for r in train(make_spec("ddpg", env="gym:Pendulum-v1", seeds="0", budget=4000), out=tmp_path, quiet=True)]
    tr = logs.read_runs(tmp_path).query("phase == 'train'").sort_values("env_steps")
    ok = tr[tr["episode_return"] >= -200.0]
    assert s.first_goal_env_steps == (int(ok["env_steps"].iloc[0]) if len(ok) else None)
    assert s.recent_success == pytest.approx(float((tr["episode_return"].tail(20) >= -200.0).mean()))
    assert s.last_length == pytest.approx(float(tr["episode_return"].iloc[-1]))  # the last return, shown as such


def test_a_curve_figure_of_budgets_far_apart_has_a_log_x_axis():
    """Issue 32 part 7: with the zoo's Pendulum budgets (20,000 for the off-policy runs, 2,000,000 for ARS) a linear x axis
    squeezed the short runs against 0; runs ending more than 30 times apart get a log axis, runs of one budget keep the
    linear one (and --log-x still gives it always)."""
    from acvsdps import analysis as A
    from acvsdps.report import plots

    def xscale(lengths_b, log_x=False):
        a = [_episodes("gym:Pendulum-v1", [-1200 + 50 * k for k in range(11)], seed=s) for s in range(3)]
        b = [_episodes("gym:Pendulum-v1", [-1200 + 40 * k for k in range(11)], lengths=lengths_b, seed=s).assign(cfg="d", algo="ars")
             for s in range(3)]  # fmt: skip
        res = R.compute((pd.concat(a + b, ignore_index=True), []), A.Options(n_resamples=20, log_x=log_x))
        (curves,) = [f for f in res.figures if f.spec.kind == "curves"]
        fig, _ = plots.render(curves, res)
        return {ax.get_xscale() for ax in fig.axes if ax.get_xlabel()}

    assert xscale([200] * 11) == {"linear"}  # both end at 2,200
    assert xscale([20_000] * 11) == {"log"}  # 2,200 and 220,000: 100 times apart
    assert xscale([200] * 11, log_x=True) == {"log"}


@pytest.mark.parametrize("n_configs", [3, 7])
def test_a_kaplan_meier_figure_of_many_configurations_has_one_legend_for_both_panels(n_configs):
    """Issue 32 part 7: with the factor ladder's 14 rungs each panel's legend took two thirds of it.  Beyond 6
    configurations one legend above both panels names each configuration once with its counts in (a) and (b);
    up to 6, each panel keeps its own."""
    from acvsdps import analysis as A
    from acvsdps.report import plots

    df = pd.concat([_episodes("gym:Pendulum-v1", [-1200 + (40 + 5 * c) * k for k in range(21)], seed=s).assign(cfg=f"c{c}", algo="ars")
                    .assign(**({"size": f"{c + 1}x5"})) for c in range(n_configs) for s in range(3)], ignore_index=True)  # fmt: skip
    res = R.compute((df, []), A.Options(n_resamples=20))
    (km,) = [f for f in res.figures if f.spec.kind == "km"]
    fig, lines = plots.render(km, res)
    panel_legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    if n_configs == 3:
        assert len(panel_legends) == 2 and not fig.legends
    else:
        (leg,) = fig.legends
        texts = [t.get_text() for t in leg.get_texts()]
        assert not panel_legends and len(texts) == n_configs and all(", b: " in t and t.endswith(" reached)") for t in texts)
        assert leg.get_title().get_text() == km.title and any(l.startswith("legend: each configuration's runs") for l in lines)
