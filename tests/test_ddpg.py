"""DDPG: the numba kernel against the torch engine's autograd update (:mod:`twins`), on the paper's networks and the
field's; the replay buffer, the exploration noise, the ladder's settings."""

from __future__ import annotations

import numpy as np
import point_env  # noqa: F401,E402  (registers gym:AcvsdpsPoint-v0: 3 observations, 2 actions)
import pytest
import torch
from twins import CUDA, assert_same_state, fill, spy, twins

from acvsdps.algos.ddpg.backend import DDPG
from acvsdps.config import make_spec
from acvsdps.envs.tasks import GymTask
from acvsdps.testing import FixedLengthEnv

GPU = pytest.mark.skipif(not CUDA, reason="no CUDA device here: the torch engine's GPU path is tested where one is present")
DEVICES = ["cpu", pytest.param("cuda", marks=GPU)]

#: the paper's and the original code's settings, 3 observations and 2 actions, and the networks the field uses: three
#: hidden layers, one, and the critic with the action at its input (``Q(concat(s, a))``)
CONFIGS = [
    dict(protocol="paper"),
    dict(protocol="paper", size="20x10", terminal_mask=True),
    dict(protocol="original"),  # softplus, linear output, inverting gradients, swapped learning rates
    dict(protocol="paper", env="gym:AcvsdpsPoint-v0"),  # 3 observations, 2 actions (tests/point_env.py)
    dict(protocol="original", env="gym:AcvsdpsPoint-v0", terminal_mask=True),
    dict(protocol="paper", size="8x6x4", critic_hidden=(16, 8, 4)),
    dict(protocol="original", size="16", critic_hidden=(12,), critic_action="input"),
    dict(protocol="paper", env="gym:AcvsdpsPoint-v0", size="8x6", critic_hidden=(16, 8, 4), critic_action="input", terminal_mask=True),
    dict(protocol="paper", size="8x6", critic_hidden=(16, 8), critic_action="input", later_activation="relu"),  # SB3's: relu in every layer
]
IDS = ["paper", "paper-20x10-mask", "original", "paper-point", "original-point-mask", "3-layers", "1-layer-input", "point-input-mask", "sb3-relu"]


@pytest.mark.parametrize("optimizer", ["adam", "sgd"])
@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("kw", CONFIGS, ids=IDS)
def test_the_numba_update_equals_the_torch_engines_autograd_update(kw, device, optimizer):
    """The kernel (hand-derived backward passes) == the torch engine's ``train()`` (autograd), every learner's networks,
    targets and optimiser moments after each of 5 updates, with either optimiser (``optimizer=sgd``: plain SGD, the
    factor ladder's rung; its moments stay zeros), on the paper's networks and the field's."""
    torch.manual_seed(0)
    fast, readable = twins(DDPG, "ddpg", device=device, seeds="0-2", budget=1000, optimizer=optimizer, **kw)
    assert fast.s.optimizer == optimizer and readable.engine.name == "torch" and fast.engine.name == "numba"
    width = 2 * fast.actor.n_in + fast.actor.n_out + 2
    for _step in range(5):
        batch = torch.randn(3, 64, width)
        batch[..., width - 1] = (torch.rand(3, 64) < 0.2).float()  # some goal transitions
        fast.update(batch)
        readable.update(batch)
        assert_same_state(fast, readable)
    assert fast.updates == readable.updates == 5
    if optimizer == "sgd":
        assert all(not np.asarray(v).any() for k, v in fast.engine.state_arrays().items() if k[:2] in ("m_", "v_"))
    assert not np.array_equal(fast.engine.actor_theta[0], fast.engine.actor_theta[1])  # each learner its own


def test_layers_of_64x64_weights_run_on_blas_and_equal_the_autograd_update():
    """The zoo's 64x64 networks: their 64 x 64 layers run as GEMMs on BLAS (``blocks.GEMM_MIN``), the others in the
    fixed-order loops; the gradients equal the torch engine's autograd ones to float32 rounding, compared through plain
    SGD steps (linear in the gradient; Adam's ``m / sqrt(v)`` turns a rounding difference of a gradient that is about
    zero into a step of either sign, which the other configurations' Adam comparisons leave to the fixed-order sums).
    And a learner's GEMMs are its own: a seed does the same alone as beside others, bit for bit."""
    from acvsdps.numerics import blocks

    kw = dict(size="64x64", critic_hidden=(64, 64), critic_action="input", later_activation="relu", budget=1000, optimizer="sgd")
    assert 64 * 64 >= blocks.GEMM_MIN > 20 * 10  # the paper's largest layer stays in the loops
    torch.manual_seed(0)
    fast, readable = twins(DDPG, "ddpg", seeds="0-2", **kw)
    alone = DDPG(make_spec("ddpg", engine="numba", seeds="2", **kw))
    width = 2 * fast.actor.n_in + fast.actor.n_out + 2
    for _step in range(5):
        batch = torch.randn(3, 64, width)
        fast.update(batch)
        readable.update(batch)
        alone.update(batch[2:])
        assert_same_state(fast, readable)
    for k, v in alone.engine.state_arrays().items():
        np.testing.assert_array_equal(np.asarray(v)[0], np.asarray(fast.engine.state_arrays()[k])[2], err_msg=k)


# -- several updates per call, and minibatch sizes that are not multiples of the kernels' eight lanes --
def check_train_steps(kw: dict, batch_size: int, minibatches: int, calls: int = 2, optimizer: str = "adam") -> None:
    """``calls`` environment steps' worth of updates (``DDPG.train_step``: ``minibatches`` full updates in ONE
    engine call) on a filled buffer, on both engines: minibatch ``k`` of a call is the ``k``-th block of
    ``batch_size`` indices drawn from the seed's ``batch`` stream, and after each call both engines' states agree
    (so each update moved the targets, and the step count, which Adam's bias correction reads, advanced by one per
    update in both)."""
    from acvsdps.core import rng as rngs

    seeds = (0, 1, 2)
    agents = twins(DDPG, "ddpg", seeds="0-2", budget=1000, batch_size=batch_size, minibatches=minibatches, optimizer=optimizer, **kw)
    N, filled = batch_size, 150
    fill(agents, filled)
    seen = spy(agents[0])
    streams = [rngs.generator(seed, "batch") for seed in seeds]
    for c in range(calls):
        for agent in agents:
            agent.train_step()
        assert len(seen) == c + 1  # all the step's updates in one engine call
        idx, n_updates, _ = seen[-1]
        assert n_updates == minibatches and idx.shape == (len(seeds), minibatches * N)
        for b, stream in enumerate(streams):
            expect = np.minimum((stream.random(minibatches * N) * filled).astype(np.int64), filled - 1)
            np.testing.assert_array_equal(idx[b], expect)
        assert agents[0].updates == agents[1].updates == agents[0].engine.steps == (c + 1) * minibatches
        assert_same_state(*agents)


@pytest.mark.parametrize("optimizer", ["adam", "sgd"])
@pytest.mark.parametrize("kw", [CONFIGS[0], CONFIGS[4], CONFIGS[7]], ids=["paper", "original-point", "point-input"])
def test_four_updates_in_one_call_equal_four_sequential_updates(kw, optimizer):
    """``--minibatches 4``: one engine call of 4 updates on the matching index blocks, twice (so Adam's bias
    correction at steps 5-8 depends on the count having advanced by 4, not 1); with ``optimizer=sgd``, SGD steps."""
    check_train_steps(kw, batch_size=64, minibatches=4, calls=2, optimizer=optimizer)


@pytest.mark.parametrize("kw", [CONFIGS[0], CONFIGS[4]], ids=["paper", "original-point"])
@pytest.mark.parametrize("batch_size", [1, 7, 61])
def test_an_update_for_batch_sizes_not_a_multiple_of_8(kw, batch_size):
    """``--set batch_size=N`` with N % 8 != 0: the numba kernels' sums over the minibatch run eight lanes and
    a leftover loop (all of it for N < 8); every sample must count once."""
    check_train_steps(kw, batch_size=batch_size, minibatches=1, calls=3)


@pytest.mark.parametrize("engine", ["numba", "torch"])
def test_terminal_mask_changes_the_target_only_at_goals(engine):
    torch.manual_seed(1)
    a0 = DDPG(make_spec("ddpg", seeds="0", budget=1000, engine=engine))
    a1 = DDPG(make_spec("ddpg", seeds="0", budget=1000, terminal_mask=True, engine=engine))
    batch = torch.randn(1, 64, 7)
    batch[..., 6] = 0.0
    a0.update(batch.clone())
    a1.update(batch.clone())
    assert torch.equal(a0.critic_theta, a1.critic_theta)  # no goal in the batch: identical
    batch[..., 6] = 1.0
    a0.update(batch.clone())
    a1.update(batch.clone())
    assert not torch.equal(a0.critic_theta, a1.critic_theta)


@pytest.mark.parametrize("engine", ["numba", "torch"])
def test_replay_buffer_keeps_first_F_and_overwrites_the_rest_uniformly(engine):
    import dataclasses

    spec = make_spec("ddpg", seeds="0-1", budget=10_000, engine=engine)
    # a small buffer with the same rule: M = 50, F = 20
    spec = dataclasses.replace(spec, settings=dataclasses.replace(spec.settings, buffer_size=50, buffer_keep=20))
    agent = DDPG(spec)
    assert tuple(agent.buffer.shape) == (2, 50, 7)
    for i in range(400):
        agent.store(np.full((2, 7), float(i + 1)))
    ids = torch.as_tensor(np.asarray(agent.buffer.cpu() if isinstance(agent.buffer, torch.Tensor) else agent.buffer))[..., 0]
    assert torch.equal(ids[:, :20], torch.arange(1, 21).float().expand(2, 20))  # first F never replaced
    assert (ids[:, 20:] > 50).all()  # the rest was overwritten by later samples
    assert agent.count == 400
    # slots overwritten are uniform over the last M - F: each seed's choice comes from its own stream
    assert not torch.equal(ids[0, 20:], ids[1, 20:])


def test_minibatch_is_uniform_with_replacement_over_filled_part():
    agent = DDPG(make_spec("ddpg", seeds="0", budget=10_000))
    for i in range(150):
        agent.store(np.full((1, 7), float(i)))
    buf = torch.as_tensor(np.asarray(agent.buffer))
    draws = torch.cat([buf[0, torch.from_numpy(agent.sample_indices()[0]), 0] for _ in range(200)])
    assert draws.min() >= 0 and draws.max() <= 149
    counts = np.bincount(draws.long().numpy(), minlength=150)
    assert (counts > 0).all()  # every stored sample can be drawn, nothing beyond
    assert len(draws.unique()) < len(draws)  # with replacement


def test_exploration_noise_and_sigma_schedule():
    """AR(1) noise n <- 0.4 n + 0.4 sigma_e eps, reset each episode; sigma_e = 1 first, then U(0,1)."""
    from acvsdps.testing import FixedLengthEnv

    spec = make_spec("ddpg", seeds="0", budget=30)
    agent = DDPG(spec, env_factory=lambda n: FixedLengthEnv(n, length=10))
    recs = [r for ev in agent.run() for r in ev.records]
    sig = [r["sigma_e"] for r in recs]
    assert sig[0] == 1.0
    assert all(0.0 <= x < 1.0 for x in sig[1:]) and len(set(sig[1:])) == len(sig[1:])
    gen = np.random.Generator(np.random.PCG64(np.random.SeedSequence([0, 3])))
    assert sig[1:] == pytest.approx(list(gen.random(len(sig) - 1)))


# -- behaviour through run() only: what is sent to the env, what is stored ----------------------------
class RecordingEnv(FixedLengthEnv):
    """A FixedLengthEnv that keeps every transition it is asked for: (obs, action as received, r, obs', term, trunc)."""

    def __init__(self, n, length, goal=True):
        super().__init__(n, length=length, goal=goal)
        self.log = []

    def step(self, action):
        obs = self.observe().copy()
        sent = np.array(action, dtype=np.float64, copy=True)  # exactly what the learner sent
        obs2, r, term, trunc = super().step(action)
        self.log.append((obs, sent, r.copy(), obs2.copy(), term.copy(), trunc.copy()))
        return obs2, r, term, trunc


def run_recorded(spec, length, goal=True):
    envs = []

    def factory(n):
        envs.append(RecordingEnv(n, length, goal))
        return envs[-1]

    agent = DDPG(spec, env_factory=factory)
    init = agent.actor_vectors().copy()
    recs = [r for ev in agent.run() for r in ev.records]
    train_env = envs[0]  # the first env a run makes is its training env (no evaluations here)
    log = {k: np.stack([x[i] for x in train_env.log], axis=1) for i, k in enumerate(("obs", "a", "r", "obs2", "term", "trunc"))}
    return agent, init, recs, log  # log[k]: [L, T, ...]


def test_exploration_noise_is_ar1_reset_each_episode_and_sent_unclipped():
    """Spec §3 / deviations 1, 9, 10: a = mu(s) + n, n <- 0.4 n + 0.4 sigma_e eps (eps one per step from the
    seed's noise stream), n = 0 at each episode start, sigma_e = 1 then U(0,1) from the sigma stream; the
    action goes to the env and into the buffer unclipped.  Budget < learning_starts: the actor never moves."""
    from acvsdps.core import rng
    from acvsdps.numerics.nets import Controller

    length, n_eps, seeds = 30, 3, [0, 1]
    T = length * n_eps
    spec = make_spec("ddpg", seeds="0-1", budget=T)
    assert T <= spec.settings.learning_starts
    agent, init, recs, log = run_recorded(spec, length)
    assert agent.updates == 0 and agent.count == T
    np.testing.assert_array_equal(agent.actor_vectors(), init)
    assert log["a"].shape == (2, T)
    done = log["term"] | log["trunc"]
    assert (np.flatnonzero(done[0]) + 1).tolist() == [length * (k + 1) for k in range(n_eps)]
    ctrl = Controller((5, 5))
    buf = np.asarray(agent.buffer)
    outside = 0
    for b, seed in enumerate(seeds):
        # mu: the seed's initial actor on the observations the env gave (float32 net, widened to float64);
        # all T observations in one forward pass, so rounded differently from one-at-a-time acting
        with torch.no_grad():
            x = torch.from_numpy(log["obs"][b]).to(torch.float32)[None]
            mu = ctrl(ctrl.from_vectors(init[b][None]), x)[0, :, 0].to(torch.float64).numpy()
        eps = rng.generator(seed, "noise").standard_normal(T)
        sig_gen = rng.generator(seed, "sigma")
        noise = np.empty(T)
        n, sigma = 0.0, 1.0
        for t in range(T):
            if t > 0 and done[b, t - 1]:  # new episode: n reset to 0, a fresh sigma_e
                n, sigma = 0.0, sig_gen.random()
            n = 0.4 * n + 0.4 * sigma * eps[t]
            noise[t] = n
        # the forward may round differently in another engine: allow 1e-6 of the output layer's scale
        # (|W3| + |b3|, the vector's last 5 + 1 entries, bounds the pre-tanh output), ~1e-9 here; the noise
        # itself must be exact to that (adding it in float32, say, is off by ~1e-8)
        out_scale = np.abs(init[b][-6:]).sum()
        assert 0 < out_scale < 2e-3
        np.testing.assert_allclose(log["a"][b], mu + noise, rtol=0, atol=1e-6 * out_scale)
        # stored as sent: s | a (unclipped) | r | s' | goal, float32
        rows = buf[b, :T]
        np.testing.assert_array_equal(rows[:, 0:2], log["obs"][b].astype(np.float32))
        np.testing.assert_array_equal(rows[:, 2], log["a"][b].astype(np.float32))
        np.testing.assert_array_equal(rows[:, 3], log["r"][b].astype(np.float32))
        np.testing.assert_array_equal(rows[:, 4:6], log["obs2"][b].astype(np.float32))
        np.testing.assert_array_equal(rows[:, 6], log["term"][b].astype(np.float32))
        # the reward is that of the raw action (FixedLengthEnv: -0.1 a^2, +100 at its goal)
        np.testing.assert_array_equal(log["r"][b], 100.0 * log["term"][b] - 0.1 * (log["a"][b] * log["a"][b]))
        big = np.abs(log["a"][b][:length]) > 1.0  # first episode, sigma_e = 1
        outside += int(big.sum())
        assert (np.abs(rows[:length, 2][big]) > 1.0).all()
        # logged action statistics describe the policy output mu, not the noisy action (deviation 10)
        tr = [r for r in recs if r["seed"] == seed and r["phase"] == "train"]
        assert len(tr) == n_eps
        for k, r in enumerate(tr):
            np.testing.assert_allclose(r["action_abs_mean"], np.abs(mu[k * length : (k + 1) * length]).mean(), rtol=1e-5)
    assert outside >= 1, "no action outside [-1, 1] in a first episode: the unclipped path is not exercised"


class RecordingTask(GymTask):
    """A Gymnasium task's rows that keep every step they are asked for: (obs, action as received, term, trunc)."""

    def __init__(self, name, n):
        super().__init__(name, n)
        self.log = []

    def step(self, action):
        obs = self.observe()
        sent = np.array(action, dtype=np.float64, copy=True)  # exactly what the learner sent, before scaling
        out = super().step(action)
        self.log.append((obs, sent, out[2].copy(), out[3].copy()))
        return out


@pytest.mark.parametrize("engine", ["numba", "torch"])
def test_exploration_noise_is_one_ar1_process_per_action_dimension(engine):
    """Two actions (gym:AcvsdpsPoint-v0): each dimension j has its own AR(1) process
    n_j <- 0.4 n_j + 0.4 sigma_e eps_j with its own N(0, 1) draw every step - step t's draws are the seed's
    ``noise`` stream values 2t and 2t + 1 (dimension 0 first), nothing else is drawn from it - sigma_e is
    the episode's (one per episode, as with one action), and both processes restart at 0 each episode."""
    from acvsdps.core import rng

    seeds, n_act = [0, 1], 2
    envs = []

    def factory(n):
        envs.append(RecordingTask("gym:AcvsdpsPoint-v0", n))
        return envs[-1]

    # no update ever (learning_starts beyond the run): the actor is the initial one throughout
    spec = make_spec("ddpg", env="gym:AcvsdpsPoint-v0", seeds="0-1", budget=120, learning_starts=10**6, engine=engine)
    agent = DDPG(spec, env_factory=factory)
    assert agent.n_act == n_act
    for _ in agent.run():
        pass
    assert agent.updates == 0
    log = envs[0].log  # the training env (the first made; no evaluations here)
    T = len(log)
    assert T >= 120 and agent.count == T
    obs, sent = np.stack([x[0] for x in log], 1), np.stack([x[1] for x in log], 1)  # [L, T, 3], [L, T, 2]
    done = np.stack([x[2] | x[3] for x in log], 1)  # [L, T]
    assert sent.shape == (len(seeds), T, n_act) and done.sum(1).min() >= 2  # several episodes
    mu = np.stack([agent.act(obs[:, t]) for t in range(T)], 1)  # the (unchanged) actor's outputs, as in the run
    buf = np.asarray(agent.buffer.cpu() if isinstance(agent.buffer, torch.Tensor) else agent.buffer)
    next_eps = agent.noise_eps.take(1)[:, 0]  # each seed's next unread value of its noise stream
    for b, seed in enumerate(seeds):
        stream = rng.generator(seed, "noise").standard_normal(n_act * T + 1)
        eps = stream[: n_act * T].reshape(T, n_act)
        sig_gen = rng.generator(seed, "sigma")
        expect = np.empty((T, n_act))
        n, sigma = np.zeros(n_act), 1.0
        for t in range(T):
            if t > 0 and done[b, t - 1]:  # a new episode: both processes reset, one fresh sigma_e
                n, sigma = np.zeros(n_act), sig_gen.random()
            n = 0.4 * n + 0.4 * sigma * eps[t]
            expect[t] = n
        noise = sent[b] - mu[b]
        np.testing.assert_allclose(noise, expect, rtol=0, atol=1e-12)
        assert (noise[:, 0] != noise[:, 1]).all()  # never one draw shared by the dimensions
        # exactly n_act draws per step: the stream's next value is the run's next one
        assert next_eps[b] == stream[n_act * T]
        # stored as sent, unclipped: s (3) | a (2) | r | s' (3) | goal
        np.testing.assert_array_equal(buf[b, :T, 3:5], sent[b].astype(np.float32))
    # the processes are the seeds' own: different seeds, different noise
    assert not np.allclose(sent[0] - mu[0], sent[1] - mu[1])


def test_replay_buffer_fills_and_overwrites_during_a_run():
    """Spec §3 / deviation 11, through run(): u from the replay stream at EVERY store (also before the
    buffer is full); once full, slot = F + min(floor(u (M - F)), M - F - 1); the first F never replaced."""
    import dataclasses

    from acvsdps.core import rng

    M, F, T, seeds = 150, 120, 400, [0, 1]
    spec = make_spec("ddpg", seeds="0-1", budget=T)
    spec = dataclasses.replace(spec, settings=dataclasses.replace(spec.settings, buffer_size=M, buffer_keep=F))
    agent, _, _, log = run_recorded(spec, length=10)
    assert agent.count == T and agent.updates == T - spec.settings.learning_starts
    buf = np.asarray(agent.buffer)
    assert buf.shape[:2] == (2, M)
    for b, seed in enumerate(seeds):
        rows = np.concatenate(
            [log["obs"][b], log["a"][b][:, None], log["r"][b][:, None], log["obs2"][b], log["term"][b][:, None]], axis=1
        ).astype(np.float32)
        u = rng.generator(seed, "replay").random(T)
        expect = np.zeros((M, 7), dtype=np.float32)
        for k in range(T):
            slot = k if k < M else F + min(int(u[k] * (M - F)), M - F - 1)
            expect[slot] = rows[k]
        np.testing.assert_array_equal(buf[b], expect)
        np.testing.assert_array_equal(buf[b, :F], rows[:F])  # the first F samples are kept
    assert not np.array_equal(buf[0, F:], buf[1, F:])  # each seed overwrites from its own stream


# -- the factor ladder's family settings (issue 20): train_freq, replay=fifo --------------------------------------
@pytest.mark.parametrize("algo,engine", [("ddpg", "numba"), ("ddpg", "torch"), ("td3", "numba"), ("sac", "numba")])
def test_train_freq_updates_only_at_every_kth_counted_interaction(algo, engine):
    """``train_freq=7, minibatches=2``: the step's 2 updates (one engine call) happen at the counted interactions
    7k once the buffer holds more than ``learning_starts`` samples, at no other; the interactions, episodes and
    their counts are those of ``train_freq=1``; each record's ``updates`` is 2 per multiple of 7 passed."""
    from acvsdps.core.registry import get_backend

    f, mb, starts, T, length = 7, 2, 30, 200, 10
    warm = {"random_steps": 0} if algo != "ddpg" else {}

    def run(train_freq):
        spec = make_spec(algo, seeds="0-1", budget=T, engine=engine, learning_starts=starts, minibatches=mb, train_freq=train_freq, **warm)
        agent = get_backend(algo)(spec, lambda n: FixedLengthEnv(n, length=length))
        at, real = [], agent.engine.update

        def spy(idx, n_updates, *args, **kwargs):
            at.append((agent.count, n_updates, np.asarray(idx).shape))
            return real(idx, n_updates, *args, **kwargs)

        agent.engine.update = spy
        recs = [r for ev in agent.run() for r in ev.records]
        return agent, at, recs

    agent, at, recs = run(f)
    N = agent.s.batch_size
    expect = [k * f for k in range(1, T // f + 1) if k * f > starts]
    assert [c for c, _, _ in at] == expect  # exactly the steps k * train_freq, the first after learning_starts
    assert all(n == mb and shape == (2, mb * N) for _, n, shape in at)
    assert agent.updates == mb * len(expect) and agent.count == T
    _, at1, recs1 = run(1)
    assert [c for c, _, _ in at1] == list(range(starts + 1, T + 1))
    strip = ("updates", "wall_time_s", "episode_return", "discounted_return", "action_abs_mean", "saturated_frac", "sigma_e")
    assert [{k: v for k, v in r.items() if k not in strip} for r in recs] == [{k: v for k, v in r.items() if k not in strip} for r in recs1]
    assert [r["env_steps"] for r in recs if r["seed"] == 0] == list(range(length, T + 1, length))  # interaction counts unchanged
    for r in recs:
        assert r["updates"] == mb * sum(1 for c in expect if c <= r["env_steps"])


@pytest.mark.parametrize("engine", ["numba", "torch"])
@pytest.mark.parametrize("F", [0, 20])
def test_fifo_replay_overwrites_the_oldest_of_the_last_m_minus_f(engine, F):
    """``replay=fifo``: after M + k stores the buffer holds the first F samples and the last M - F, in ring order
    (slot F + (i - M) mod (M - F) for sample i >= M); with F = 0 exactly the last M, slot i mod M.  The replay
    stream is still drawn once per store (lockstep with the random rule)."""
    from acvsdps.core import rng

    M, k = 50, 37
    agent = DDPG(make_spec("ddpg", seeds="0-1", budget=10_000, engine=engine, buffer_size=M, buffer_keep=F, replay="fifo"))
    n = M + k
    for i in range(n):
        agent.store(np.full((2, 7), float(i + 1)))
    buf = agent.buffer
    ids = (buf.cpu().numpy() if isinstance(buf, torch.Tensor) else np.asarray(buf))[..., 0]
    assert agent.count == n
    expect = np.zeros(M, dtype=np.float32)
    for i in range(n):  # the rule as written in plain Python
        expect[i if i < M else F + (i - M) % (M - F)] = i + 1
    np.testing.assert_array_equal(ids, np.stack([expect, expect]))
    np.testing.assert_array_equal(ids[:, :F], np.tile(np.arange(1, F + 1), (2, 1)))  # the first F kept
    ring = np.roll(ids[:, F:], -((n - M) % (M - F)), axis=1)  # from the oldest of the rest to the newest
    np.testing.assert_array_equal(ring, np.tile(np.arange(n - (M - F) + 1, n + 1), (2, 1)))  # the last M - F, oldest first
    if F == 0:
        assert sorted(ids[0]) == list(range(n - M + 1, n + 1))  # exactly the last M
    nxt = agent.replay_u.take(1)[:, 0]  # one replay draw per store, as the random rule draws: the next is draw n
    for b, seed in enumerate((0, 1)):
        assert nxt[b] == rng.generator(seed, "replay").random(n + 1)[n]
    # and the random rule, same stores, overwrites elsewhere (the setting is read)
    other = DDPG(make_spec("ddpg", seeds="0-1", budget=10_000, engine=engine, buffer_size=M, buffer_keep=F))
    for i in range(n):
        other.store(np.full((2, 7), float(i + 1)))
    assert not np.array_equal(np.asarray(other.buffer.cpu() if isinstance(other.buffer, torch.Tensor) else other.buffer)[..., 0], ids)


def test_the_ladders_settings_are_settings_and_neutral_at_their_defaults():
    """``optimizer``, ``train_freq`` and ``replay`` (issue 20): --set and sweep axes; at their defaults the
    configuration is the one before they existed (its hash); another value is another configuration."""
    import hashlib
    import json

    from acvsdps.cli import parse_set
    from acvsdps.run.sweep import expand_grid

    base = make_spec("ddpg", budget=300)
    assert (base.settings.optimizer, base.settings.train_freq, base.settings.replay) == ("adam", 1, "random")
    assert make_spec("ddpg", budget=300, optimizer="adam", train_freq=1, replay="random").config_id() == base.config_id()
    d = base.config_dict()  # the hash without the settings added after runs were published (at their neutral values)
    for k in ("random_steps", "sigma_schedule", "clip_actions", "eval_episodes", "optimizer", "train_freq", "replay", "actor_update", "actor_popsize",
              "batch_norm", "critic_action", "later_activation"):
        del d["settings"][k]
    assert base.config_id() == hashlib.sha1(json.dumps(d, sort_keys=True).encode()).hexdigest()[:10]
    others = [make_spec("ddpg", budget=300, **kw).config_id() for kw in (dict(optimizer="sgd"), dict(train_freq=64), dict(replay="fifo"))]
    assert len({base.config_id(), *others}) == 4
    for algo in ("td3", "sac"):  # the family's two: every off-policy algorithm has them
        s = make_spec(algo, budget=300, train_freq=4, replay="fifo").settings
        assert (s.train_freq, s.replay) == (4, "fifo")
        assert make_spec(algo, budget=300, train_freq=1, replay="random").config_id() == make_spec(algo, budget=300).config_id()
    # the sample-reuse rung: the 64 most recent transitions, one minibatch of 64 every 64 steps
    s = make_spec("ddpg", buffer_size=64, buffer_keep=0, replay="fifo", train_freq=64).settings
    assert (s.buffer_size, s.buffer_keep, s.replay, s.train_freq) == (64, 0, "fifo", 64)
    assert parse_set(["optimizer=sgd", "train_freq=64", "replay=fifo"], ["ddpg"]) == {"optimizer": "sgd", "train_freq": 64, "replay": "fifo"}
    axes = parse_set(["optimizer=adam,sgd", "train_freq=1,64", "replay=random,fifo"], ["ddpg"], several=True)
    specs = expand_grid("ddpg", sizes="5x5", seeds="0", budget_ddpg=300, settings=axes)
    got = {(x.settings.optimizer, x.settings.train_freq, x.settings.replay) for x in specs}
    assert got == {(o, t, r) for o in ("adam", "sgd") for t in (1, 64) for r in ("random", "fifo")}
    assert len({x.config_id() for x in specs}) == 8


def test_flush_denormals_flushes_inside_and_restores_after():
    from acvsdps.numerics.engines import flush_denormals

    x = np.array([1e-38], dtype=np.float32)
    assert (x * np.float32(0.5))[0] != 0  # a float32 subnormal, normally
    with flush_denormals():
        assert (x * np.float32(0.5))[0] == 0  # flushed to zero (FTZ)
    assert (x * np.float32(0.5))[0] != 0  # restored


def test_no_subnormals_linger_in_the_learners_state():
    """Weights a dead relu unit leaves to the L2 penalty decay geometrically; without FTZ/DAZ they (and
    their Adam moments) sank into float32's subnormal range (5-8 % of the state after 30k steps,
    every operation on them ~100x slower).  Seeds 0-1, 5x5, 1 minibatch showed it by 20,000 steps."""
    agent = DDPG(make_spec("ddpg", seeds="0-1", budget=20_000))
    for _ in agent.run():
        pass
    e = agent.engine
    tiny = np.finfo(np.float32).tiny
    for name in ("m_a", "v_a", "m_c", "v_c", "actor_theta", "critic_theta", "actor_target", "critic_target"):
        x = getattr(e, name)
        assert not ((np.abs(x) < tiny) & (x != 0)).any(), name


def test_rational_tanh_is_within_its_documented_error():
    """deviation 27: the numba engine's float32 tanh is within 3.4e-7 of the exact value, odd, and never beyond +-1."""
    from acvsdps.numerics.kernels import tanh32_array

    x = np.linspace(-12, 12, 400_001).astype(np.float32)
    y = tanh32_array(x).astype(np.float64)
    assert np.abs(y - np.tanh(x.astype(np.float64))).max() <= 3.5e-7
    assert np.abs(y).max() <= 1.0 and np.array_equal(y, -tanh32_array(-x).astype(np.float64))
