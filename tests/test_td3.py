"""TD3: the numba kernel against the torch engine's autograd update, written after sfujim/TD3's ``TD3.py``
``train()`` (:mod:`twins`); exploration, warm-up, the start of learning, bad settings,
checkpoints and batching with the smoothing stream in use."""

from __future__ import annotations

import dataclasses

import numpy as np
import point_env  # noqa: F401  (registers gym:AcvsdpsPoint-v0: 3 observations, 2 actions)
import pytest
import torch
from twins import assert_same_state, fill, spy, twins

from acvsdps.algos.td3.backend import TD3
from acvsdps.config import make_spec
from acvsdps.core import rng as rngs
from acvsdps.core.errors import ConfigError
from acvsdps.envs.tasks import GymTask
from acvsdps.numerics.nets import views
from acvsdps.testing import FixedLengthEnv

ENGINES = ["numba", "torch"]


def check_train_steps(engine: str, kw: dict, batch_size: int, minibatches: int, calls: int) -> dict[str, int]:
    """``calls`` environment steps' worth of updates (``TD3.train_step``: ``minibatches`` updates in ONE engine call) on
    a filled buffer, on the numba engine and on the torch engine (``engine``: ``torch`` or ``torch-cuda``), whose
    ``train()`` is sfujim/TD3's ``TD3.train()`` in autograd: update ``k`` of a call takes the ``k``-th block of
    ``batch_size`` indices of the seed's ``batch`` stream and the ``k``-th block of ``batch_size * act_dim`` draws of
    its ``td3_target`` stream, and after each call the two engines' states agree; Adam's counts are the updates
    (critics) and the delayed updates (actor).  Returns how often the smoothing's clip and the target action's clip
    changed a value (on the torch engine's target actor)."""
    seeds = (0, 1, 2)
    kw = dict(kw)
    out_bias = kw.pop("out_bias", None)
    _, _, device = engine.partition("-")
    agents = twins(TD3, "td3", device=device or "cpu", seeds="0-2", budget=1000, batch_size=batch_size, minibatches=minibatches, **kw)
    fast, readable = agents
    cfg, N, da = fast.s, batch_size, fast.n_act
    if out_bias is not None:  # the actor's (and its target's) output bias b3, the last da entries: mu'(s') about out_bias
        for agent in agents:
            with torch.no_grad():
                agent.actor_theta[:, -da:] = out_bias
                agent.actor_target[:, -da:] = out_bias
    filled = 150
    fill(agents, filled)
    buf = torch.from_numpy(np.array(fast.buffer))
    batch_streams = [rngs.generator(seed, "batch") for seed in seeds]
    noise_streams = [rngs.generator(seed, "td3_target") for seed in seeds]
    seen = spy(fast)
    clips = {"smoothed": 0, "saturated": 0}
    for c in range(calls):
        target = views(readable.actor_target.detach().cpu().clone(), readable.actor.shapes)  # before this call's updates
        for agent in agents:
            agent.train_step()
        assert len(seen) == c + 1  # all the step's updates in one engine call
        idx, n_updates, kwargs = seen[-1]
        noise = kwargs["noise"]
        assert n_updates == minibatches and idx.shape == (len(seeds), minibatches * N) and noise.shape == (len(seeds), minibatches * N * da)
        for b in range(len(seeds)):
            expect = np.minimum((batch_streams[b].random(minibatches * N) * filled).astype(np.int64), filled - 1)
            np.testing.assert_array_equal(idx[b], expect)
            eps = noise_streams[b].standard_normal(minibatches * N * da)
            np.testing.assert_array_equal(noise[b], eps)  # the seed's own stream, in order, nothing skipped
            smooth = torch.from_numpy(eps.astype(np.float32)) * cfg.policy_noise
            clips["smoothed"] += int((smooth.abs() > cfg.noise_clip).sum())
            s2 = buf[b, torch.from_numpy(expect[:N]), fast.actor.n_in + da + 1 : 2 * fast.actor.n_in + da + 1][None]
            raw = readable.actor([p[b : b + 1] for p in target], s2) + smooth[: N * da].view(1, N, da).clamp(-cfg.noise_clip, cfg.noise_clip)
            clips["saturated"] += int((raw.abs() > 1.0).sum())
        assert fast.updates == readable.updates == (c + 1) * minibatches
        assert readable.engine.critic1_opt.t == readable.engine.critic2_opt.t == fast.updates
        assert readable.engine.actor_opt.t == fast.updates // cfg.policy_delay
        assert_same_state(fast, readable)
    return clips


#: the paper's car with the paper's settings; the point task (2 actions) with softplus, a linear output, no
#: terminal mask, a smoothing noise wide enough and a target actor's output (about 0.6) high enough that
#: both clips decide (the noise's at -0.6, where the action's does not act, and the action's at 1)
CONFIGS = [
    dict(),
    dict(env="gym:AcvsdpsPoint-v0", activation="softplus", actor_output="linear", terminal_mask=False, policy_noise=0.9, noise_clip=0.6, size="20x10",
         out_bias=0.6),
    dict(size="8x6x4", critic_hidden=(16, 8, 4), critic_action="input", later_activation="relu"),  # the field's networks: Q(concat(s, a)), relu throughout
    dict(size="64x64", critic_hidden=(64, 64), critic_action="input", later_activation="relu"),  # layers of 64x64 weights: BLAS's GEMM
]
IDS = ["paper", "point-2-actions", "3-layers-input", "64x64-gemm"]


GPU = pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device here: the torch engine's GPU path is tested where one is present")


@pytest.mark.parametrize("engine", ["torch", pytest.param("torch-cuda", marks=GPU)])
@pytest.mark.parametrize("kw", CONFIGS, ids=IDS)
def test_one_update_per_step_equals_the_torch_engines_autograd_update(engine, kw):
    """Three steps of one update each: update 1 moves the critics only (total_it 1 is not a multiple of
    policy_delay 2), update 2 the actor and the three targets too, update 3 the critics again."""
    clips = check_train_steps(engine, kw, batch_size=64, minibatches=1, calls=3)
    if kw.get("out_bias"):  # both clips of the smoothing were exercised on the point task
        assert clips["smoothed"] > 0 and clips["saturated"] > 0, clips


@pytest.mark.parametrize("kw", CONFIGS, ids=IDS)
def test_several_updates_in_one_call_count_total_it_across_calls(kw):
    """``--minibatches 4`` with ``policy_delay 3``: the actor and targets move on updates 3 and 6 of the learner
    (total_it), i.e. at different positions of the two calls; Adam's counts are 8 (critics) and 2 (actor)."""
    check_train_steps("torch", {**kw, "policy_delay": 3}, batch_size=64, minibatches=4, calls=2)


@pytest.mark.parametrize("kw", CONFIGS[:2], ids=IDS[:2])
def test_a_batch_size_not_a_multiple_of_8(kw):
    """61 samples: the numba kernels' sums run eight lanes and a leftover loop; every sample counts once."""
    check_train_steps("torch", kw, batch_size=61, minibatches=2, calls=2)


@pytest.mark.parametrize("engine", ENGINES)
def test_the_smoothing_noise_and_the_second_critic_shape_the_target(engine):
    """The same minibatch with other draws gives other critics (the noise reaches the target), and the
    two critics, initialised from the init stream one after the other, differ."""
    spec = make_spec("td3", seeds="0", budget=1000, engine=engine)
    a0, a1 = TD3(spec), TD3(spec)
    assert not torch.equal(a0.critic1_theta, a0.critic2_theta)
    batch = torch.randn(1, 100, 7)
    batch[..., 6] = 0.0
    eps = np.random.default_rng(0).standard_normal((1, 100))
    a0.update(batch.clone(), noise=eps)
    a1.update(batch.clone(), noise=eps)
    assert torch.equal(a0.critic1_theta, a1.critic1_theta) and torch.equal(a0.critic2_theta, a1.critic2_theta)
    a0.update(batch.clone(), noise=eps)
    a1.update(batch.clone(), noise=-eps)
    assert not torch.equal(a0.critic1_theta, a1.critic1_theta)


def test_the_initialisation_order_is_actor_critic1_critic2_from_the_init_stream():
    """Deviation 40: the actor is the seed's DDPG actor, critic 1 its DDPG critic, critic 2 the next draws."""
    from acvsdps.numerics.nets import Controller, Critic, flatten

    agent = TD3(make_spec("td3", seeds="3-4", budget=1000, size="20x10"))
    gens = [rngs.torch_generator(seed, "init") for seed in (3, 4)]
    actor, critic = Controller((20, 10)), Critic((20, 10))
    expected = [("actor_theta", flatten(actor.init(gens))), ("critic1_theta", flatten(critic.init(gens))), ("critic2_theta", flatten(critic.init(gens)))]
    for name, expect in expected:
        assert torch.equal(getattr(agent, name), expect), name
    for name in ("actor", "critic1", "critic2"):  # targets start as copies
        assert torch.equal(getattr(agent, f"{name}_target"), getattr(agent, name + "_theta"))


# -- behaviour through run(): what is sent to the environment, what is stored ---------------------------
class Recording(FixedLengthEnv):
    def __init__(self, n, length):
        super().__init__(n, length=length)
        self.log = []

    def step(self, action):
        obs = self.observe().copy()
        sent = np.array(action, dtype=np.float64, copy=True)
        out = super().step(action)
        self.log.append((obs, sent))
        return out


class RecordingTask(GymTask):
    def __init__(self, name, n):
        super().__init__(name, n)
        self.log = []

    def step(self, action):
        obs = self.observe()
        sent = np.array(action, dtype=np.float64, copy=True)  # before the task scales it to its bounds
        out = super().step(action)
        self.log.append((obs, sent))
        return out


def _recorded_run(env: str, **kw):
    envs = []

    def factory(n):
        envs.append(RecordingTask(env, n) if env.startswith("gym:") else Recording(n, 10))
        return envs[-1]

    spec = make_spec("td3", env="mountaincar" if env == "fixed" else env, seeds="0-1", **kw)
    agent = TD3(spec, env_factory=factory)
    recs = [r for ev in agent.run() for r in ev.records]
    obs = np.stack([x[0] for x in envs[0].log], 1)  # [L, T, obs]
    sent = np.stack([x[1] for x in envs[0].log], 1).reshape(2, len(envs[0].log), -1)  # [L, T, act]
    return agent, recs, obs, sent


@pytest.mark.parametrize("env", ["fixed", "gym:AcvsdpsPoint-v0"])
def test_exploration_is_gaussian_clipped_with_sigma_constant(env):
    """No update (learning_starts beyond the run), no warm-up: the action sent (and stored) is
    ``clip(mu(s) + noise_scale eps, -1, 1)``, eps the seed's ``noise`` stream, one draw per action dimension
    and step (dimension 0 first); no AR(1) memory across steps, no reset effect; sigma_e logged 1 throughout."""
    agent, recs, obs, sent = _recorded_run(env, budget=120, learning_starts=10**6, random_steps=0, noise_scale=0.7)
    assert agent.updates == 0
    L, T, da = sent.shape
    assert da == agent.n_act == (1 if env == "fixed" else 2) and T >= 120 and agent.count == T
    mu = np.stack([agent.act(obs[:, t]) for t in range(T)], 1).reshape(L, T, da)  # the unchanged actor
    buf = np.asarray(agent.buffer)
    ds = obs.shape[2]
    for b, seed in enumerate((0, 1)):
        eps = rngs.generator(seed, "noise").standard_normal(T * da).reshape(T, da)
        expect = np.clip(mu[b] + 0.7 * eps, -1.0, 1.0)
        np.testing.assert_allclose(sent[b], expect, rtol=0, atol=1e-12)
        assert (np.abs(sent[b]) == 1.0).any() and (np.abs(sent[b]) < 1.0).any()  # the clip acted, and not everywhere
        np.testing.assert_array_equal(buf[b, :T, ds : ds + da], sent[b].astype(np.float32))  # stored as sent
    assert {r["sigma_e"] for r in recs if r["phase"] == "train"} == {1.0}
    assert len([r for r in recs if r["phase"] == "train"]) >= 4  # several episodes: no per-episode sigma_e


@pytest.mark.parametrize("env", ["fixed", "gym:AcvsdpsPoint-v0"])
def test_random_steps_send_uniform_actions_counted_and_then_the_policy(env):
    """``random_steps = 30``: the first 30 interactions of each seed send ``2 u - 1`` from its ``warmup`` stream
    (one per action dimension), counted like any other; from the 31st the policy's clipped noisy action, whose
    noise is the 31st step's draw (the noise stream is drawn during the warm-up too: lockstep)."""
    agent, recs, obs, sent = _recorded_run(env, budget=60, learning_starts=10**6, random_steps=30)
    L, T, da = sent.shape
    tr = [r for r in recs if r["phase"] == "train" and r["seed"] == 0]
    assert tr[-1]["env_steps"] == T == agent.count and sum(r["length"] for r in tr) == T
    for b, seed in enumerate((0, 1)):
        u = rngs.generator(seed, "warmup").random(30 * da).reshape(30, da)
        np.testing.assert_array_equal(sent[b, :30], 2.0 * u - 1.0)
        eps = rngs.generator(seed, "noise").standard_normal(T * da).reshape(T, da)
        mu = np.stack([agent.act(obs[:, t]) for t in range(30, T)], 1).reshape(L, T - 30, da)[b]
        np.testing.assert_allclose(sent[b, 30:], np.clip(mu + 0.1 * eps[30:], -1, 1), rtol=0, atol=1e-12)
    assert not np.array_equal(sent[0, :30], sent[1, :30])


@pytest.mark.parametrize("minibatches", [1, 4])
def test_learning_starts_right_after_the_warm_up_as_the_reference_loop(minibatches):
    """main.py:136 ``if t >= start_timesteps: train``: the first update follows interaction start_timesteps + 1.
    With random_steps = learning_starts = 30 (the defaults are both 10,000), a 50-step run does 20 steps of
    updates; the actor has not moved while the buffer held 30 samples."""
    s = make_spec("td3").settings
    assert s.random_steps == s.learning_starts == 10_000
    spec = make_spec("td3", seeds="0", budget=50, random_steps=30, learning_starts=30, minibatches=minibatches)
    agent = TD3(spec, env_factory=lambda n: FixedLengthEnv(n, length=10))
    seen = []
    real = agent.train_step

    def spy():
        seen.append(agent.count)
        real()

    agent.train_step = spy
    for _ in agent.run():
        pass
    assert seen == list(range(31, 51)) and agent.updates == 20 * minibatches


# -- settings -----------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "kw,msg",
    [
        (dict(policy_delay=0), "policy_delay must be a positive integer"),
        (dict(noise_clip=-1.0), "noise_clip must be a finite number >= 0"),
        (dict(tau=2.0), "tau must be a number in (0, 1]"),
        (dict(policy_noise=float("nan")), "policy_noise must be a finite number >= 0"),
        (dict(random_steps=-1), "random_steps must be an integer >= 0"),
        (dict(critic_hidden=(0, 5)), "critic_hidden must be one or more positive integers"),
        (dict(actor_lr=0.0), "actor_lr must be a finite number > 0"),
        (dict(terminal_mask=1), "terminal-mask must be true or false"),
        (dict(buffer_keep=10, buffer_size=10), "buffer_keep must be less than buffer_size"),
        (dict(minibatches=0), "--minibatches must be a positive integer"),
    ],
)
def test_bad_settings_are_refused_in_one_line(kw, msg):
    with pytest.raises(ConfigError) as e:
        make_spec("td3", **kw)
    text = str(e.value)
    assert msg in text and "\n" not in text


def test_the_protocols_and_the_shared_options():
    from acvsdps.core import registry

    paper, original = make_spec("td3").settings, make_spec("td3", protocol="original").settings
    assert (paper.batch_size, paper.actor_lr, paper.critic_lr, paper.random_steps) == (100, 1e-3, 1e-3, 10_000)
    assert (original.batch_size, original.actor_lr, original.critic_lr, original.random_steps, original.learning_starts) == (256, 3e-4, 3e-4, 25_000, 25_000)
    shared = {f.option: [a.name for a in owners] for f, owners in registry.flags("train")}
    assert {"ddpg", "td3"} <= set(shared["--minibatches"]) and {"ddpg", "td3"} <= set(shared["--eval-every"])


# -- checkpoints and batching with learning (the contract tests' TD3 runs stay in the warm-up) -------------
def _spec(engine, seeds):
    return make_spec("td3", seeds=seeds, budget=115, engine=engine, eval_every=50, random_steps=40, learning_starts=40, minibatches=2, batch_size=13)


def _run(be, events=None):
    recs, fin, n = [], {}, 0
    for ev in be.run():
        n += 1
        recs += ev.records
        fin.update({f.seed: f for f in ev.finished})
        if events is not None and n == events:
            break
    return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in recs], fin, n


@pytest.mark.parametrize("engine", ENGINES)
def test_a_checkpoint_while_learning_resumes_to_the_uninterrupted_run(engine, tmp_path):
    from acvsdps.run import checkpoint

    make = lambda: TD3(_spec(engine, "0-1"), env_factory=lambda n: FixedLengthEnv(n, length=10))  # noqa: E731
    full, fin_full, n_events = _run(make())
    first = make()
    before, fin_before, _ = _run(first, events=n_events // 2 + 1)
    assert not fin_before and first.updates > 0  # learning, in the middle of the run
    states = first.checkpoint()
    read = []
    for seed in (0, 1):
        meta, arrays = states[seed]
        assert "target_eps" in meta["streams"] and len(arrays["unread/target_eps"]) > 0
        checkpoint.save(tmp_path / f"seed={seed}", meta, arrays)
        read.append(checkpoint.read(checkpoint.path_of(tmp_path / f"seed={seed}")))
    second = make()
    second.restore(read)
    after, fin_after, _ = _run(second)
    assert before + after == full
    for seed in (0, 1):
        np.testing.assert_array_equal(fin_after[seed].final_params, fin_full[seed].final_params)


@pytest.mark.parametrize("engine", ["numba"])  # the torch engine's GEMM updates: the same to rounding (tests/test_contract.py)
def test_a_learning_seed_is_bit_identical_alone_and_beside_others(engine):
    make = lambda seeds: TD3(_spec(engine, seeds), env_factory=lambda n: FixedLengthEnv(n, length=10))  # noqa: E731
    together, fin_t, _ = _run(make("0-2"))
    alone, fin_a, _ = _run(make("2"))
    assert [r for r in together if r["seed"] == 2] == alone
    np.testing.assert_array_equal(fin_t[2].final_params, fin_a[2].final_params)
    assert fin_a[2].extra["updates"] == 2 * (120 - 40)  # the run ends at the first episode boundary after 115
    init = TD3(_spec(engine, "2")).actor_vectors()
    assert not np.array_equal(init, fin_a[2].final_params)  # it learned


def test_cli_train_on_pendulum_with_four_minibatches_and_the_larger_actor(tmp_path, capsys):
    """``acvsdps train --algo td3 --seeds 0-1 --minibatches 4 --size 20x10 --env gym:Pendulum-v1``: logged under algo=td3."""
    from acvsdps.cli import main
    from acvsdps.run import logs

    rc = main(["train", "--algo", "td3", "--seeds", "0-1", "--minibatches", "4", "--size", "20x10", "--env", "gym:Pendulum-v1", "--budget", "400",
               "--set", "random_steps=200", "--set", "learning_starts=200", "--out", str(tmp_path), "--quiet"])  # fmt: skip
    assert rc == 0
    df = logs.read_runs(tmp_path)
    assert set(df.algo) == {"td3"} and set(df.minibatches) == {4} and set(df["size"]) == {"20x10"} and df.seed.nunique() == 2
    assert (df.groupby("seed").env_steps.max() == 400).all() and (df.updates.max() == 4 * 200)


def test_helpers_are_consistent():
    """The spec's memory estimate covers the engine's arrays (buffer, networks, moments)."""
    from acvsdps.algos.td3.settings import td3_memory

    spec = make_spec("td3", seeds="0", budget=200_000, size="20x10")  # the buffer is the most of it
    agent = TD3(spec)
    held = sum(np.asarray(v).nbytes for v in agent.engine.state_arrays().values()) + agent.engine.buffer.nbytes
    assert held <= td3_memory(spec) <= 2 * held + 2_000_000
    assert dataclasses.asdict(spec.settings)["policy_delay"] == 2
