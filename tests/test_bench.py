"""``acvsdps bench``: the JSON of a tiny real run, the peers' environment and controller, the missing
extra, bad input; the CMA-ES ``diagonal`` setting down to pycma.  No timed assertions."""

from __future__ import annotations

import dataclasses
import json
import sys

import numpy as np
import pytest
import torch

from acvsdps import bench
from acvsdps.algos.cmaes.backend import CMAES, make_es
from acvsdps.cli import main
from acvsdps.config import make_spec
from acvsdps.core.errors import ConfigError
from acvsdps.envs.mountaincar import MountainCar
from acvsdps.numerics.nets import Controller
from acvsdps.run.sweep import expand_grid

gymnasium = pytest.importorskip("gymnasium")


def one_line_error(capsys, rc: int) -> str:
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("acvsdps: error: "), err
    return lines[0]


# -- the comparison ----------------------------------------------------------------------------------


@pytest.mark.filterwarnings("ignore")
def test_tiny_bench_writes_json_with_exactly_the_keys(tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    out = tmp_path / "bench.json"
    rc = main(["bench", "--quick", "--budget-scale", "0.005", "--only", "ddpg-5x5-x1,cmaes-5x5", "--json", str(out)])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    rows = json.loads(out.read_text())
    assert [r["name"] for r in rows] == ["ddpg-5x5-x1", "cmaes-5x5"]
    for r in rows:
        assert list(r) == list(bench.JSON_KEYS) == ["name", "acvsdps_steps_per_s", "peer", "peer_steps_per_s", "ratio", "peak_rss_mib"]
        assert r["acvsdps_steps_per_s"] > 0 and r["peer_steps_per_s"] > 0
        assert r["ratio"] == pytest.approx(r["acvsdps_steps_per_s"] / r["peer_steps_per_s"], rel=0.01)
        assert 10 < r["peak_rss_mib"] < 20_000  # MiB of a Python process with torch imported
    assert rows[0]["peer"] == bench.SB3_PEER and rows[1]["peer"] == bench.PYCMA_PEER
    assert "ddpg-5x5-x1" in captured.out and "ratio" in captured.out  # the table, on stdout


def test_select_configs():
    assert [c.name for c in bench.select_configs(None)] == [c.name for c in bench.CONFIGS]
    assert [c.name for c in bench.select_configs("cmaes")] == ["cmaes-5x5", "cmaes-20x10"]  # not sepcmaes-5x5
    assert [c.name for c in bench.select_configs("ddpg-5x5")] == ["ddpg-5x5-x1", "ddpg-5x5-x4"]
    assert [c.name for c in bench.select_configs("cmaes-20x10,ddpg-5x5-x1")] == ["ddpg-5x5-x1", "cmaes-20x10"]
    assert [c.name for c in bench.select_configs("td3")] == ["td3-5x5-x1"]
    assert [c.name for c in bench.select_configs("sac,ars")] == ["sac-5x5-x1", "ars-5x5"]
    assert [c.name for c in bench.select_configs("openaies,sepcmaes-5x5,cem")] == ["sepcmaes-5x5", "cem-5x5", "openaies-5x5"]
    assert [c.name for c in bench.select_configs("td3,sac,ars,sepcmaes,cem,openaies")] == list(SUCCESSORS)
    with pytest.raises(ConfigError):
        bench.select_configs("ppo")


#: the successors' rows (issue 19 part 8) and their targets
SUCCESSORS = {"td3-5x5-x1": 40, "sac-5x5-x1": 30, "ars-5x5": 10, "sepcmaes-5x5": 10, "cem-5x5": 10, "openaies-5x5": 10}


def test_quick_and_full_cover_the_paper_grid_and_the_successors():
    assert {(c.algo, c.size, c.minibatches) for c in bench.CONFIGS if c.algo in ("ddpg", "cmaes")} == {
        ("ddpg", "5x5", 1), ("ddpg", "5x5", 4), ("ddpg", "20x10", 1), ("ddpg", "20x10", 4), ("cmaes", "5x5", 0), ("cmaes", "20x10", 0)
    }  # fmt: skip
    assert {c.name: c.target for c in bench.CONFIGS if c.algo not in ("ddpg", "cmaes")} == SUCCESSORS
    assert all(c.size == "5x5" for c in bench.CONFIGS if c.name in SUCCESSORS)
    assert bench.FULL.ddpg_seeds == bench.FULL.cmaes_seeds == 10 and bench.FULL.cmaes_generations == 200
    acv, peer = bench.tasks(bench.CONFIGS[1], bench.QUICK)
    assert acv["minibatches"] == peer["minibatches"] == 4 and peer["steps"] == bench.QUICK.sb3_steps[1]
    for b in (bench.QUICK, bench.FULL, bench.QUICK.scaled(0.005)):  # every row of --quick and full has a runnable budget
        for c in bench.CONFIGS:
            for task in bench.tasks(c, b):
                assert task["kind"] in bench.child._KINDS
                assert all(task[k] >= 1 for k in ("seeds", "budget", "generations", "steps") if k in task), (c.name, task)
    tiny = bench.QUICK.scaled(0.005)
    assert (tiny.ars_generations, tiny.ars_steps, tiny.pycma_generations) == (1, 50, 1) and bench.FULL.ars_generations == 1000
    lines = bench.QUICK.describe({"ars"})
    assert len(lines) == 2 and "sb3-contrib ARS" in lines[1] and "10,000" in lines[1] and "100 generation" in lines[0]
    assert len(bench.QUICK.describe()) == 6


def _registry_with(monkeypatch, algo: str, **paper):
    """The registry's ``algo`` entry with other defaults (its paper protocol's overrides): what tasks() reads."""
    from acvsdps.core import registry

    entry = registry.get(algo)
    monkeypatch.setitem(registry.ALGORITHMS, algo, dataclasses.replace(entry, protocols={**entry.protocols, "paper": paper}))


def test_tasks_give_the_successors_peers_acvsdps_settings(monkeypatch):
    """Each new row's peer receives the settings acvsdps's side runs with, read from the registry's settings
    dataclass (other defaults there reach both sides), with the bench's one change (TD3 updates from step 101)."""
    b = bench.QUICK
    cfg = {c.algo: c for c in bench.CONFIGS}
    for algo in ("td3", "sac", "ars", "sepcmaes", "cem", "openaies"):
        acv, peer = bench.tasks(cfg[algo], b)
        spec = bench.child.acvsdps_spec(acv)  # what the acvsdps child runs
        assert spec.algo == algo and spec.hidden == (5, 5) and len(spec.seeds) == 10
        got = dict(peer["settings"])
        want = json.loads(json.dumps(dataclasses.asdict(spec.settings)))
        want.pop("generations", None)  # the peer's budget is its own (Budgets)
        if algo == "sepcmaes":
            assert got.pop("diagonal") is True and got.pop("popsize") == 15 and want.pop("popsize") is None
        if algo == "openaies":
            assert got.pop("popsize") == 16 and want.pop("popsize") is None
        assert got == {k: want[k] for k in got}, algo
        assert algo == "sepcmaes" or set(got) == set(want)  # everything else: all of them
    acv, peer = bench.tasks(cfg["td3"], b)
    s = peer["settings"]
    assert s["learning_starts"] == s["random_steps"] == 100 and s["batch_size"] == 100 and s["policy_delay"] == 2 and s["minibatches"] == 1
    assert (s["policy_noise"], s["noise_clip"], s["critic_hidden"]) == (0.2, 0.5, [20, 10])
    assert acv["budget"] == b.ddpg_budget and peer["steps"] == b.sb3_steps[0] and peer["warmup"] == b.sb3_warmup
    acv, peer = bench.tasks(cfg["ars"], b)
    assert acv["generations"] == b.ars_generations and peer["steps"] == b.ars_steps and peer["settings"]["version"] == "v2t"
    for algo in ("sepcmaes", "cem", "openaies"):
        acv, peer = bench.tasks(cfg[algo], b)
        assert acv["generations"] == b.cmaes_generations and peer["generations"] == b.pycma_generations
    # read from the registry, not copied: other defaults there reach the peer
    _registry_with(monkeypatch, "td3", batch_size=77, policy_delay=3, policy_noise=0.3, minibatches=2)
    _registry_with(monkeypatch, "sac", batch_size=64, alpha_lr=1e-3, target_update_interval=2)
    _registry_with(monkeypatch, "ars", directions=4, top=2, noise=0.05, step_size=0.03)
    _registry_with(monkeypatch, "sepcmaes", sigma0=0.3, popsize=12)
    _registry_with(monkeypatch, "cem", popsize=6, damp=0.01)
    _registry_with(monkeypatch, "openaies", popsize=8, noise_stdev=0.05)
    s = {a: bench.tasks(cfg[a], b)[1]["settings"] for a in cfg if a not in ("ddpg", "cmaes")}
    assert (s["td3"]["batch_size"], s["td3"]["policy_delay"], s["td3"]["policy_noise"], s["td3"]["minibatches"]) == (77, 3, 0.3, 1)  # the row's x1
    assert (s["sac"]["batch_size"], s["sac"]["alpha_lr"], s["sac"]["target_update_interval"]) == (64, 1e-3, 2)
    assert (s["ars"]["directions"], s["ars"]["top"], s["ars"]["noise"], s["ars"]["step_size"]) == (4, 2, 0.05, 0.03)
    assert (s["sepcmaes"]["sigma0"], s["sepcmaes"]["popsize"], s["cem"]["popsize"], s["cem"]["damp"]) == (0.3, 12, 6, 0.01)
    assert (s["openaies"]["popsize"], s["openaies"]["noise_stdev"]) == (8, 0.05)


@pytest.mark.parametrize(
    "module, only",
    [("stable_baselines3", "ddpg"), ("gymnasium", "cmaes"), ("stable_baselines3", "td3"), ("stable_baselines3", "sac"), ("sb3_contrib", "ars"),
     ("gymnasium", "cem")],
)  # fmt: skip
def test_missing_extra_is_one_line_with_the_install_command(monkeypatch, capsys, module, only):
    monkeypatch.setitem(sys.modules, module, None)  # what `import module` sees when it is not installed
    line = one_line_error(capsys, main(["bench", "--quick", "--only", only]))
    assert "pip install 'acvsdps[bench]'" in line and module.replace("_", "-") in line


def test_only_the_ars_row_needs_sb3_contrib(monkeypatch):
    monkeypatch.setitem(sys.modules, "sb3_contrib", None)
    bench.check_extra(bench.select_configs("ddpg,td3,sac,cmaes,sepcmaes,cem,openaies"))  # no error
    with pytest.raises(ConfigError, match=r"\(sb3-contrib not installed\): pip install 'acvsdps\[bench\]'$"):
        bench.check_extra(bench.select_configs("td3,ars"))
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)
    with pytest.raises(ConfigError, match=r"\(stable-baselines3, sb3-contrib not installed\)"):
        bench.check_extra(bench.select_configs("ars"))
    bench.check_extra(bench.select_configs("cmaes,sepcmaes,cem,openaies"))  # the loop peers need gymnasium only


@pytest.mark.parametrize(
    "argv",
    [
        ["bench", "--repeat", "0"],
        ["bench", "--quick", "--repeat", "-2"],
        ["bench", "--only", "ppo"],
        ["bench", "--budget-scale", "0"],
        ["bench", "--json", "/nonexistent-folder/x.json"],
        ["bench", "--cma-scaling", "--quick"],
        ["bench", "--cma-scaling", "--time-limit", "0"],
        ["bench", "--cma-scaling", "--mem-limit-gib", "-1"],
        ["bench", "--cma-scaling", "--sizes", "5x"],
        ["bench", "--repeat", "many"],
        ["bench", "--engine", "jax"],
        ["bench", "--cma-scaling", "--engine", "torch"],
        ["bench", "--quick", "--engine", "torch", "--only", "ars"],
    ],
)
def test_bad_input_is_one_line_and_exit_2(capsys, argv):
    one_line_error(capsys, main(argv))


@pytest.mark.filterwarnings("ignore")
def test_the_torch_engine_is_what_the_acvsdps_side_runs_with_engine_torch(tmp_path, capsys, monkeypatch):
    """``--engine torch``: the acvsdps task carries the engine, and its child trains on the torch engine."""
    pytest.importorskip("stable_baselines3")
    from acvsdps.bench import child

    seen = []
    real = child.acvsdps_spec
    monkeypatch.setattr(child, "acvsdps_spec", lambda task: seen.append(real(task)) or seen[-1])
    r = child.measure_acvsdps({"kind": "acvsdps", "algo": "td3", "size": "5x5", "minibatches": 1, "seeds": 1, "budget": 150, "engine": "torch"})
    assert r["steps"] >= 150 and seen[-1].engine == "torch"
    tasks_seen = []
    not_run = bench.ChildResult(False, [], 1.0, 0.0, 0.0, 1, error="not run")
    monkeypatch.setattr(bench.child, "run_child", lambda task, timeout: tasks_seen.append(task) or not_run)
    main(["bench", "--quick", "--only", "sac", "--engine", "torch"])
    assert [t.get("engine") for t in tasks_seen if t["kind"] == "acvsdps"] == ["torch"]
    assert "torch engine" in capsys.readouterr().out


def test_child_failure_is_reported_not_raised():
    r = bench.run_child({"kind": "no-such-measurement"}, timeout=60)
    assert not r.ok and r.error and r.peak_rss_mib > 0
    r = bench.run_child({"kind": "acvsdps", "algo": "ddpg", "size": "5x5", "minibatches": 1, "seeds": 1, "budget": 10**9}, timeout=1.5)
    assert not r.ok and r.timed_out and "stopped after" in r.error


# -- the peers ---------------------------------------------------------------------------------------


def test_gym_env_is_acvsdps_mountain_car_step_for_step():
    from acvsdps.bench.peers import make_gym_env

    env = make_gym_env()
    ref = MountainCar(1)
    ref.reset()
    obs, _ = env.reset(seed=0)
    assert np.allclose(obs, ref.observe()[0])
    rng = np.random.default_rng(0)
    for t in range(999):  # noqa: B007  (t is read after the loop)
        a = np.array([rng.uniform(-1.5, 1.5)], dtype=np.float32)  # beyond the bounds: the dynamics clip, the reward does not
        obs, r, term, trunc, _ = env.step(a)
        o2, r2, te2, tr2 = ref.step(a.astype(np.float64))
        assert np.allclose(obs, o2[0].astype(np.float32)) and r == pytest.approx(r2[0]) and (term, trunc) == (te2[0], tr2[0])
        if term or trunc:
            break
    assert t == 998 and trunc and not term
    assert env.observation_space.contains(obs) and env.action_space.shape == (1,)


def test_numpy_policy_is_the_acvsdps_controller():
    from acvsdps.bench.peers import NumpyPolicy, init_vector

    c = Controller((20, 10))
    x = init_vector((20, 10), np.random.default_rng(0)) + np.random.default_rng(1).normal(0, 0.5, c.n_params)
    assert len(x) == c.n_params == 281
    obs = np.random.default_rng(2).normal(size=(7, 2))
    want = c(c.from_vectors(x[None].repeat(7, 0)), torch.tensor(obs, dtype=torch.float32)[:, None, :])[:, 0, 0].numpy()
    got = np.array([NumpyPolicy(x, (20, 10))(o)[0] for o in obs])
    assert np.allclose(got, want, atol=1e-5)


# -- the successors' peers: in-process, tiny budgets, episodes cut short --------------------------------


def _short_episodes(monkeypatch, lengths: list[int]) -> dict:
    """Every peer's environment (``peers.make_gym_env``) truncated after ``lengths[k % len]`` steps in its k-th
    episode, its ``step`` calls counted: the independent count the peers' counts are checked against."""
    from acvsdps.bench import peers

    real = peers.make_gym_env
    seen = {"steps": 0, "episodes": 0, "lengths": []}

    class Short(gymnasium.Wrapper):
        def reset(self, **kw):
            self.t, self.limit = 0, lengths[seen["episodes"] % len(lengths)]
            seen["episodes"] += 1
            seen["lengths"].append(0)
            return self.env.reset(**kw)

        def step(self, action):
            obs, r, term, trunc, info = self.env.step(action)
            self.t += 1
            seen["steps"] += 1
            seen["lengths"][-1] += 1
            return obs, r, term, trunc or self.t >= self.limit, info

    monkeypatch.setattr(peers, "make_gym_env", lambda: Short(real()))
    return seen


def _peer_settings(algo: str) -> dict:
    cfg = next(c for c in bench.CONFIGS if c.algo == algo)
    return bench.tasks(cfg, bench.QUICK)[1]["settings"]


@pytest.mark.filterwarnings("ignore")
@pytest.mark.parametrize("algo, generations", [("sepcmaes", 2), ("cem", 3), ("openaies", 2)])
def test_loop_peers_count_every_step_they_stepped(monkeypatch, algo, generations):
    from acvsdps.bench import peers

    lengths = [23, 41, 17, 30, 9]
    seen = _short_episodes(monkeypatch, lengths)
    s = _peer_settings(algo)
    if algo == "sepcmaes":
        r = peers.measure_pycma((5, 5), generations, **s)
        assert s["diagonal"] is True and peers.make_pycma((5, 5), diagonal=True).opts["CMA_diagonal"] is True
    else:
        r = getattr(peers, f"measure_{algo}")((5, 5), generations, s)
    popsize = {"sepcmaes": 15, "cem": 10, "openaies": 16}[algo]
    assert r["popsize"] == popsize and r["generations"] == generations
    want = sum(lengths[k % len(lengths)] for k in range(generations * popsize))  # one episode per candidate, one after another
    assert r["steps"] == seen["steps"] == want and seen["episodes"] == generations * popsize
    assert r["wall_s"] > 0 and r["cpu_s"] > 0


def test_numpy_cem_and_openaies_are_acvsdps_updates():
    """The peers' few lines of NumPy are acvsdps's CEM and OpenAI-ES: the same candidates from the same
    generator and, told the same fitness, the same distribution, generation after generation."""
    from acvsdps.algos.cem.backend import CEMStrategy
    from acvsdps.algos.openaies.backend import OpenAIESStrategy
    from acvsdps.bench.peers import NumpyCEM, NumpyOpenAIES, init_vector

    x0 = init_vector((5, 5), np.random.default_rng(0))
    c = make_spec("cem").settings
    o = make_spec("openaies").settings
    pairs = [
        (CEMStrategy(x0, np.random.default_rng(3), c), NumpyCEM(x0, np.random.default_rng(3), c.popsize, c.elite_frac, c.sigma_init, c.damp,
                                                                 c.damp_limit, c.damp_tau, c.antithetic), ("mu", "cov")),
        (OpenAIESStrategy(x0, np.random.default_rng(3), o, 16), NumpyOpenAIES(x0, np.random.default_rng(3), 16, o.noise_stdev, o.stepsize, o.l2coeff),
         ("theta", "m", "v")),
    ]  # fmt: skip
    fit = np.random.default_rng(4)
    for ours, peer, state in pairs:
        for _ in range(4):
            X, Y = ours.ask(), peer.ask()
            assert np.allclose(X, Y, rtol=1e-13, atol=1e-15)
            f = fit.normal(size=len(X))
            ours.tell(X, f)
            peer.tell(Y, list(f))
            for k in state:
                assert np.allclose(getattr(ours, k), getattr(peer, k), rtol=1e-10, atol=1e-15), (type(peer).__name__, k)
        assert not np.allclose(getattr(peer, state[0]), x0)  # it moved


@pytest.mark.filterwarnings("ignore")
@pytest.mark.parametrize("algo", ["td3", "sac"])
def test_sb3_td3_and_sac_peers_have_acvsdps_settings_and_count_every_step(monkeypatch, algo):
    pytest.importorskip("stable_baselines3")
    from acvsdps.bench import peers

    seen = _short_episodes(monkeypatch, [60, 35])
    s = _peer_settings(algo)
    model = getattr(peers, f"make_sb3_{algo}")((5, 5), s)  # acvsdps's defaults
    assert [m.out_features for m in model.actor.modules() if isinstance(m, torch.nn.Linear)][:2] == [5, 5]
    assert [m.out_features for m in model.critic.qf0 if isinstance(m, torch.nn.Linear)] == [20, 10, 1] and model.critic.n_critics == 2
    assert (model.batch_size, model.gradient_steps, model.learning_starts, model.tau, model.gamma) == (s["batch_size"], 1, 100, s["tau"], 0.99)
    if algo == "td3":
        assert (model.policy_delay, model.target_policy_noise, model.target_noise_clip, model.batch_size) == (2, 0.2, 0.5, 100)
        assert model.action_noise._sigma.tolist() == [0.1]
    else:
        assert (model.ent_coef, model.target_entropy, model.target_update_interval, model.batch_size) == ("auto", -1.0, 1, 256)
    # settings other than SB3's defaults reach it, two learning rates each their optimiser
    if algo == "td3":
        s.update(actor_lr=2e-3, critic_lr=1e-3, policy_delay=3, policy_noise=0.25, noise_clip=0.4, noise_scale=0.2, batch_size=50, tau=0.01)
    else:
        s.update(alpha_lr=1e-3, target_update_interval=2, init_alpha=0.5, target_entropy=-0.5, batch_size=64, tau=0.01)
    model = getattr(peers, f"make_sb3_{algo}")((5, 5), s)
    assert (model.batch_size, model.tau) == (s["batch_size"], 0.01)
    if algo == "td3":
        assert (model.policy_delay, model.target_policy_noise, model.target_noise_clip, model.action_noise._sigma.tolist()) == (3, 0.25, 0.4, [0.2])
    else:
        assert (model.target_update_interval, model.ent_coef, model.target_entropy) == (2, "auto_0.5", -0.5)
        assert float(model.log_ent_coef.exp()) == pytest.approx(0.5)
    r = peers._measure_sb3_model(model, steps=20, warmup=110)
    assert r["warmup_steps"] == 110 and r["steps"] == 20 and seen["steps"] == 130  # learning_starts' random steps, then updates
    lrs = [g["lr"] for opt in (model.actor.optimizer, model.critic.optimizer) for g in opt.param_groups]
    assert lrs == ([2e-3, 1e-3] if algo == "td3" else [3e-4, 3e-4]) and model._n_updates > 0
    if algo == "sac":
        assert model.ent_coef_optimizer.param_groups[0]["lr"] == 1e-3


@pytest.mark.filterwarnings("ignore")
def test_sb3_contrib_ars_peer_has_acvsdps_settings_and_counts_every_candidate_step(monkeypatch):
    pytest.importorskip("sb3_contrib")
    from stable_baselines3.common.vec_env import VecNormalize

    from acvsdps.bench import peers

    lengths = [12, 7, 20, 9, 15, 4]
    seen = _short_episodes(monkeypatch, lengths)
    s = _peer_settings("ars")
    model = peers.make_sb3_ars((5, 5), s)
    assert (model.n_delta, model.n_top, model.delta_std_schedule(1.0), model.learning_rate, model.n_eval_episodes) == (1, 1, 0.01, 0.02, 1)
    assert isinstance(model.env, VecNormalize) and model.env.norm_obs and not model.env.norm_reward  # v2t: states normalised
    net = list(model.policy.action_net)
    assert [m.out_features for m in net if isinstance(m, torch.nn.Linear)] == [5, 5, 1] and isinstance(net[-1], torch.nn.Tanh) and model.n_params == 51
    r = peers._measure_sb3_model(model, steps=1, warmup=1)  # one iteration each: 2 candidate episodes
    played = [n for n in seen["lengths"] if n]  # (SB3 resets the env before evaluate_policy resets it again: empty episodes)
    assert len(played) == 4 and r["warmup_steps"] == sum(played[:2]) and r["steps"] == sum(played[2:]) and seen["steps"] == sum(played)
    other = peers.make_sb3_ars((5, 5), {**s, "version": "v1t", "directions": 3, "top": 2, "noise": 0.05, "step_size": 0.03})
    assert not isinstance(other.env, VecNormalize) and (other.n_delta, other.n_top, other.delta_std_schedule(1.0), other.learning_rate) == (3, 2, 0.05, 0.03)


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore")
def test_tiny_bench_of_the_successors(tmp_path, capsys):
    """The new rows end to end: both children of each, the JSON and the table (about a minute: 12 children)."""
    pytest.importorskip("sb3_contrib")
    out = tmp_path / "bench.json"
    rc = main(["bench", "--quick", "--budget-scale", "0.005", "--only", "td3,sac,ars,sepcmaes,cem,openaies", "--json", str(out)])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    rows = json.loads(out.read_text())
    assert [r["name"] for r in rows] == list(SUCCESSORS)
    assert [r["peer"] for r in rows] == [bench.PEERS[a] for a in ("td3", "sac", "ars", "sepcmaes", "cem", "openaies")]
    for r in rows:
        assert r["acvsdps_steps_per_s"] > 0 and r["peer_steps_per_s"] > 0 and r["ratio"] > 0
    assert "sb3-contrib ARS" in captured.out and ">= 40x" in captured.out and ">= 10x" in captured.out


# -- CMA-ES scaling ----------------------------------------------------------------------------------


def test_cma_scaling_reports_out_of_memory_instead_of_failing(tmp_path, capsys):
    out = tmp_path / "scaling.json"
    rows = bench.run_cma_scaling(sizes=["70x70"], generations=1, time_limit=60, mem_limit_gib=0.05, json_path=out, log=lambda s: None, covariances=("full",))
    (full,) = rows
    assert full["n_params"] == 5251 and full["covariance"] == "full"
    assert full["asktell_status"] == "out of memory" and full["rollout_status"] == "not run"  # C alone is 210 MiB > 0.05 GiB
    assert json.loads(out.read_text()) == rows
    assert "out of memory" in capsys.readouterr().out


def test_cma_scaling_row_of_a_full_covariance():
    rows = bench.run_cma_scaling(sizes=["5x5"], generations=2, time_limit=60, log=lambda s: None, console=_null_console(), covariances=("full",))
    (full,) = rows
    assert full["asktell_status"] == "ok" == full["rollout_status"] and full["asktell_generations"] == full["rollout_generations"] == 2
    assert full["eigen_s"] is not None and full["eigen_every_gens"] >= 1
    assert full["asktell_amortised_ms_per_gen"] >= full["asktell_ms_per_gen"] * 0.99
    assert full["rollout_amortised_ms_per_gen"] > 0 and full["rollout_int_per_gen"] > 0


def _null_console():
    from rich.console import Console

    return Console(file=open("/dev/null", "w"))


# -- the diagonal setting ----------------------------------------------------------------------------


def test_diagonal_setting_and_its_validation(capsys):
    assert make_spec("cmaes").settings.diagonal is False
    assert make_spec("cmaes", diagonal=True).settings.diagonal is True
    for v in (True, False):
        with pytest.raises(ConfigError, match="CMA-ES only"):
            make_spec("ddpg", diagonal=v)
    # a configuration without the new setting keeps its hash (its runs' folders); the diagonal one is another configuration
    a, b, c = make_spec("cmaes"), make_spec("cmaes", diagonal=False), make_spec("cmaes", diagonal=True)
    assert a.config_id() == b.config_id() != c.config_id()
    d = a.config_dict()
    del d["settings"]["diagonal"]
    del d["settings"]["episodes_per_candidate"]  # added later too, with its neutral value (issue 9)
    del d["settings"]["eval_episodes"], d["settings"]["eval_every"]  # and these (issue 19), at their neutral 0
    del d["settings"]["controller"], d["settings"]["basis"], d["settings"]["dmp_steps"]  # and the controller's (issues 19-20): mlp, 10, 200
    del d["settings"]["critic_runs"], d["settings"]["ranker"]  # and the critic rungs' (issue 20): 0, critic
    del d["settings"]["later_activation"]  # and the later hidden layers' activation (issue 32): tanh
    import hashlib

    assert a.config_id() == hashlib.sha1(json.dumps(d, sort_keys=True).encode()).hexdigest()[:10]
    assert c.config_dict()["settings"]["diagonal"] is True
    one_line_error(capsys, main(["train", "--algo", "ddpg", "--cma-diagonal", "--out", "/nonexistent-never-written"]))


def test_cma_diagonal_reaches_pycma(tmp_path):
    rng = np.random.default_rng(0)
    assert make_es(np.zeros(51), 0.5, 15, rng).opts["CMA_diagonal"] is False
    assert make_es(np.zeros(51), 0.5, 15, rng, diagonal=True).opts["CMA_diagonal"] is True
    es = CMAES(make_spec("cmaes", seeds="0-1", diagonal=True)).es
    assert all(e.opts["CMA_diagonal"] is True and not hasattr(e.sm, "C") for e in es)  # no n x n matrix
    es = CMAES(make_spec("cmaes")).es
    assert es[0].opts["CMA_diagonal"] is False and es[0].sm.C.shape == (51, 51)
    specs = expand_grid(algos="ddpg,cmaes", sizes="5x5", seeds="0", diagonal=True)
    assert [(s.algo, getattr(s.settings, "diagonal", None)) for s in specs] == [("ddpg", None), ("cmaes", True)]
    assert main(["train", "--algo", "cmaes", "--cma-diagonal", "--generations", "1", "--out", str(tmp_path), "--quiet"]) == 0
    from acvsdps.run.logs import read_run_metas

    metas = read_run_metas(tmp_path)
    assert len(metas) == 1 and metas[0]["config"]["settings"]["diagonal"] is True


@pytest.mark.parametrize("script", ["compare_runs", "learning", "ddpg_scaling"])
def test_the_benchmark_scripts_import_what_the_package_has(script):
    """The scripts of acvsdps.bench run as ``python -m acvsdps.bench.NAME``, imported by nothing else: importing
    each (its main is guarded) fails on a module that moved or went away (the layered tree's move had left three
    of them, then in a top-level benchmarks/ folder, importing old paths)."""
    import importlib

    importlib.import_module(f"acvsdps.bench.{script}")
