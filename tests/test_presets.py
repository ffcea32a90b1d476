"""Presets (issue 19, part 4): ``--preset zoo`` applies rl-baselines3-zoo's tuned hyperparameters, shipped as
data with their source (acvsdps/data/zoo.toml), translated by the algorithm; what it cannot apply is said;
a preset for an algorithm or a task the zoo does not cover is a one-line refusal.  And the family settings
the zoo's off-policy algorithms need, checked through the run: constant noise (``sigma_schedule`` off),
clipped actions (``clip_actions``) and uniform warm-up actions (``random_steps``)."""

from __future__ import annotations

import numpy as np
import pytest
from test_ddpg import run_recorded

from acvsdps import PACKAGE, presets
from acvsdps.cli import main
from acvsdps.config import make_spec
from acvsdps.core import rng
from acvsdps.core.errors import ConfigError
from acvsdps.run import logs


def test_the_zoo_data_names_its_source_and_every_entry_its_file_and_line():
    data = presets._data("zoo")
    assert data["source"]["repository"] == "https://github.com/DLR-RM/rl-baselines3-zoo" and len(data["source"]["commit"]) == 40
    for algo in ("ddpg", "td3", "sac", "ars"):
        assert set(data[algo]) == {"MountainCarContinuous-v0", "Pendulum-v1", "Swimmer-v4"}, algo
        for task, entry in data[algo].items():
            assert entry["file"] == f"hyperparams/{algo}.yml" and entry["line"] > 0 and "n_timesteps" in entry, (algo, task)


def test_ddpg_on_pendulum_is_the_zoos_entry_over_sb3s_defaults():
    p = presets.preset("zoo", "ddpg", "gym:Pendulum-v1")
    s = p.settings
    # the zoo's hyperparams/ddpg.yml Pendulum-v1: gamma 0.98, buffer 200000, learning_starts 10000, normal noise 0.1, lr 1e-3
    assert (s["gamma"], s["buffer_size"], s["learning_starts"], s["random_steps"]) == (0.98, 200_000, 10_000, 10_000)
    assert (s["noise_theta"], s["noise_scale"], s["actor_lr"], s["critic_lr"]) == (0.0, 0.1, 1e-3, 1e-3)
    # SB3's DDPG defaults where the zoo says nothing: batch 256, tau 0.005, one update per step
    assert (s["batch_size"], s["tau"], s["minibatches"], s["critic_l2"]) == (256, 0.005, 1, 0.0)
    assert s["sigma_schedule"] is False and s["clip_actions"] is True and s["terminal_mask"] is True
    assert p.budget == 20_000 and "hyperparams/ddpg.yml:22" in p.source and "22e3ff2" in p.source
    # the zoo's networks (issue 32): net_arch [400, 300] for the actor (the --size it gives) and the critic, relu in every
    # hidden layer, the critic on concat(s, a) (SB3's ContinuousCritic); what stays the tool's is said
    assert p.size == "400x300" and (s["critic_hidden"], s["critic_action"], s["activation"], s["later_activation"]) == ((400, 300), "input", "relu", "relu")
    assert any(n.startswith("initialisation: the tool's") for n in p.notes) and not any("net_arch" in n for n in p.notes)
    spec = make_spec("ddpg", env="gym:Pendulum-v1", size=p.size, budget=p.budget, **s)  # every value within DDPG's ranges
    assert spec.hidden == (400, 300) and spec.n_params == 3 * 400 + 400 + 401 * 300 + 301 and p.changed(spec) == []


def test_ornstein_uhlenbeck_noise_is_the_ar1_process_sb3_steps():
    s = presets.preset("zoo", "ddpg", "gym:MountainCarContinuous-v0").settings
    # SB3: n <- n + 0.15 (0 - n) 0.01 + 0.5 sqrt(0.01) eps
    assert s["noise_theta"] == pytest.approx(1 - 0.15 * 0.01, abs=0) and s["noise_scale"] == pytest.approx(0.5 * 0.1, abs=1e-15)
    assert presets.preset("zoo", "ddpg", "gymnasium").settings == s  # acvsdps's re-implementation of that task


def test_td3_sac_and_ars_translate_the_zoo_as_sb3_runs_it():
    td3 = presets.preset("zoo", "td3", "gym:MountainCarContinuous-v0").settings  # hyperparams/td3.yml:11, over SB3's TD3
    assert (td3["policy_delay"], td3["policy_noise"], td3["noise_clip"], td3["actor_lr"], td3["critic_lr"], td3["batch_size"]) == (2, 0.2, 0.5, 1e-3, 1e-3, 256)
    assert td3["noise_theta"] == pytest.approx(0.9985) and td3["random_steps"] == td3["learning_starts"] == 100 and "clip_actions" not in td3
    sac = presets.preset("zoo", "sac", "gym:MountainCarContinuous-v0")  # hyperparams/sac.yml:8: ent_coef 0.1, 32 updates every 32 steps, gSDE
    s = sac.settings
    assert (s["init_alpha"], s["minibatches"], s["batch_size"], s["buffer_size"], s["tau"], s["gamma"]) == (0.1, 1, 512, 50_000, 0.01, 0.9999)
    assert s["actor_lr"] == s["critic_lr"] == s["alpha_lr"] == 3e-4 and s["random_steps"] == s["learning_starts"] == 0
    said = " ".join(sac.notes)
    assert "ent_coef 0.1 is fixed there" in said and "use_sde" in said and "log_std_init" in said and "32 updates every 32 steps applied as 1 per step" in said
    assert presets.preset("zoo", "sac", "gym:Pendulum-v1").settings["init_alpha"] == 1.0  # "auto": SB3's 1.0
    ars = presets.preset("zoo", "ars", "gym:Swimmer-v5")  # hyperparams/ars.yml:119 (the zoo's Swimmer-v4): linear policy, no normalisation
    a = ars.settings
    # sb3-contrib's step divides by the ddof-1 std of the 2 n_top kept returns, this tool's by the ddof-0 one: the same
    # step is learning_rate * sqrt((2b - 1) / 2b), 0.02 / sqrt(2) at n_top = 1
    assert (a["version"], a["directions"], a["top"], a["noise"], a["shift"]) == ("v1t", 1, 1, 0.01, 0.0)
    assert a["step_size"] == pytest.approx(0.02 / np.sqrt(2), rel=1e-15)
    assert ars.budget == 2_000_000 and a["generations"] >= ars.budget // 2  # the budget ends the run
    assert a["controller"] == "linear" and a["actor_output"] == "linear" and ars.size is None  # its LinearPolicy: --controller linear, clipped
    assert "LinearPolicy" in " ".join(ars.notes) and "zero_policy" in " ".join(ars.notes)
    pend = presets.preset("zoo", "ars", "gym:Pendulum-v1").settings  # norm_obs: V2-t; n_delta 4, n_top 1
    assert (pend["version"], pend["directions"], pend["top"], pend["noise"]) == ("v2t", 4, 1, 0.1) and pend["step_size"] == pytest.approx(0.018 / np.sqrt(2))
    mlp = presets.preset("zoo", "ars", "gym:Pendulum-v1")  # an MlpPolicy of net_arch [16]: one hidden layer of 16, relu, tanh out
    assert "controller" not in pend and mlp.size == "16" and (pend["activation"], pend["actor_output"]) == ("relu", "tanh")


@pytest.mark.parametrize("algo", ["ddpg", "td3", "sac", "ars"])
@pytest.mark.parametrize("env", ["gym:MountainCarContinuous-v0", "gym:Pendulum-v1", "gym:Swimmer-v5"])
def test_every_zoo_preset_is_within_the_algorithms_ranges(algo, env):
    from acvsdps.core import registry

    p = presets.preset("zoo", algo, env)
    settings = registry.get(algo).make_settings("paper", p.settings)  # every value within its range (no task needed: Swimmer's is MuJoCo)
    assert all(getattr(settings, k) == v for k, v in p.settings.items()) and p.budget > 0
    if env != "gym:Swimmer-v5":
        assert make_spec(algo, env=env, budget=p.budget, **p.settings).settings == settings


@pytest.mark.parametrize(
    "algo,env,phrase",
    [
        ("ddpg", "mountaincar", "rl-baselines3-zoo has no DDPG hyperparameters for mountaincar (it has them for gym:MountainCarContinuous-v0"),
        ("cmaes", "gym:Pendulum-v1", "rl-baselines3-zoo's hyperparameters are not there for CMA-ES (they are for DDPG, TD3, SAC, ARS)"),
        ("ddpg", "gym:Hopper-v5", "no DDPG hyperparameters for gym:Hopper-v5"),
    ],
)
def test_a_preset_it_does_not_cover_is_refused(algo, env, phrase):
    with pytest.raises(ConfigError, match=phrase.replace("(", r"\(").replace(")", r"\)")):
        presets.preset("zoo", algo, env)
    with pytest.raises(ConfigError, match="unknown preset 'tuned': choose one of zoo"):
        presets.preset("tuned", "ddpg", "gym:Pendulum-v1")


def test_train_with_the_preset_says_what_it_does_not_apply_and_the_command_line_wins(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text("gamma = 0.97\nbatch_size = 64\n")
    out = tmp_path / "runs"
    argv = ["train", "--algo", "ddpg", "--env", "gym:Pendulum-v1", "--preset", "zoo", "--config", str(cfg), "--set", "batch_size=32"]
    assert main([*argv, "--budget", "400", "--out", str(out), "-q"]) == 0
    err = capsys.readouterr().err
    assert err.startswith("acvsdps: note: --preset zoo for ddpg on gym:Pendulum-v1 (rl-baselines3-zoo 22e3ff2 hyperparams/ddpg.yml:22)")
    # exactly what the command line changed, after what the preset cannot apply
    assert err.count("acvsdps: note:") == 1 and err.rstrip().endswith(
        "changed here: gamma 0.97 (the zoo: 0.98), batch_size 32 (the zoo: 256), budget 400 (the zoo: 20,000)"), err
    (meta,) = logs.read_run_metas(out)
    c = meta["config"]
    assert c["budget"] == 400 and c["hidden"] == [400, 300]  # --budget over the zoo's n_timesteps; the zoo's actor
    assert c["settings"]["critic_hidden"] == [400, 300] and c["settings"]["critic_action"] == "input" and c["settings"]["later_activation"] == "relu"
    assert c["settings"]["gamma"] == 0.97 and c["settings"]["batch_size"] == 32  # the file over the preset, --set over both
    assert c["settings"]["buffer_size"] == 200_000 and c["settings"]["noise_theta"] == 0.0  # the preset's


def test_the_preset_says_nothing_changed_when_nothing_did_and_size_overrides_its_networks(capsys):
    """Without options over it the note lists only what the preset cannot apply; ``--size`` and ``--set critic_hidden``
    win over the zoo's networks and are said (the zoo's critic is no longer "20x10 by default")."""
    from acvsdps.cli.common import _preset, _say_presets

    p = presets.preset("zoo", "td3", "gym:Pendulum-v1")
    same = make_spec("td3", env="gym:Pendulum-v1", size=p.size, budget=p.budget, **p.settings)
    _say_presets([p], [same, same])  # one line per distinct note
    err = capsys.readouterr().err
    assert "changed here" not in err and "initialisation: the tool's" in err and err.count("\n") == 1, err
    other = make_spec("td3", env="gym:Pendulum-v1", size="64x64", budget=p.budget, **{**p.settings, "critic_hidden": (256, 256)})
    assert p.changed(other) == ["size 64x64 (the zoo: 400x300)", "critic_hidden 256,256 (the zoo: 400,300)"]
    assert [q.size for q in _preset("zoo", ["td3", "sac"], ["gym:Pendulum-v1"])] == ["400x300", "256x256"]
    assert presets.preset("zoo", "sac", "gym:MountainCarContinuous-v0").size == "64x64"  # its policy_kwargs' net_arch


def test_sweep_with_the_preset_gives_each_algorithm_its_budget(tmp_path, monkeypatch, capsys):
    from acvsdps.run import sweep as sweep_mod

    seen = []
    monkeypatch.setattr(sweep_mod, "run_sweep", lambda jobs, out, **kw: seen.extend(jobs) or [])
    argv = ["sweep", "--algos", "ddpg", "--envs", "gym:Pendulum-v1,gym:MountainCarContinuous-v0", "--preset", "zoo", "--seeds", "0"]
    assert main([*argv, "--out", str(tmp_path / "o"), "-q"]) == 0
    assert sorted((s.env, s.budget, s.settings.noise_theta) for s in seen) == [
        ("gym:MountainCarContinuous-v0", 300_000, pytest.approx(0.9985)), ("gym:Pendulum-v1", 20_000, 0.0)]  # fmt: skip
    assert capsys.readouterr().err.count("acvsdps: note: --preset zoo") == 2
    assert {s.hidden for s in seen} == {(400, 300)}  # no --sizes: the zoo's actor
    assert main([*argv[:-2], "--budget", "ddpg=5000", "--seeds", "0", "--sizes", "5x5", "--out", str(tmp_path / "o"), "-q"]) == 0
    assert {s.budget for s in seen[2:]} == {5000} and {s.hidden for s in seen[2:]} == {(5, 5)}
    assert "changed here: size 5x5 (the zoo: 400x300), budget 5,000 (the zoo: 20,000)" in capsys.readouterr().err


def test_the_zoos_exploration_constant_clipped_and_uniform_at_first():
    """sigma_schedule off: sigma_e stays 1 (no U(0, 1) per episode); clip_actions: mu + n clipped into [-1, 1]
    before it is sent and stored; random_steps: the first K actions are 2u - 1, u from the seed's "warmup"
    stream, then the learner's own."""
    length, n_eps, K = 20, 3, 25
    T = length * n_eps
    spec = make_spec("ddpg", seeds="0-1", budget=T, noise_theta=0.0, noise_scale=3.0, sigma_schedule=False, clip_actions=True, random_steps=K)
    agent, init, recs, log = run_recorded(spec, length)
    buf = np.asarray(agent.buffer)
    for b, seed in enumerate((0, 1)):
        a = log["a"][b]
        u = rng.generator(seed, "warmup").random(K)
        np.testing.assert_array_equal(a[:K], 2.0 * u - 1.0)
        assert np.abs(a).max() <= 1.0 and (np.abs(a[K:]) == 1.0).sum() >= 5  # noise of scale 3: clipped often
        np.testing.assert_array_equal(buf[b, :T, 2], a.astype(np.float32))  # stored as sent
        assert {r["sigma_e"] for r in recs if r["seed"] == seed and r["phase"] == "train"} == {1.0}
    # the defaults change nothing: the paper's sigma_e schedule, unclipped, no warm-up
    paper = make_spec("ddpg", seeds="0", budget=T, noise_scale=3.0)
    _, _, recs_p, log_p = run_recorded(paper, length)
    assert np.abs(log_p["a"][0]).max() > 1.0 and len({r["sigma_e"] for r in recs_p}) == n_eps
    assert paper.config_id() == make_spec("ddpg", seeds="0", budget=T, noise_scale=3.0, sigma_schedule=True, clip_actions=False, random_steps=0).config_id()
    # added later: out of the hash at their neutral values, so the committed runs keep their folder
    (committed,) = (PACKAGE.parent / "docs/results/runs/algo=ddpg/minibatches=1/size=5x5/protocol=paper/env=mountaincar").iterdir()
    assert committed.name == f"cfg={make_spec('ddpg', seeds='0-9').config_id()}"
    assert make_spec("ddpg", random_steps=1).config_id() != make_spec("ddpg").config_id() != make_spec("ddpg", clip_actions=True).config_id()
