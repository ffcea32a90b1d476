"""SAC: the numba kernel against the torch engine's autograd update (Stable-Baselines3's ``SAC.train`` order,
:mod:`twins`), exploration as the policy's sample, the noise-free action as the controller preset,
the settings' ranges."""

from __future__ import annotations

import math

import numpy as np
import point_env  # noqa: F401  (registers gym:AcvsdpsPoint-v0: 3 observations, 2 actions)
import pytest
import torch
import torch.nn.functional as F
from twins import CUDA, assert_same_state, fill, spy, twins

from acvsdps.algos.sac.backend import SAC
from acvsdps.config import make_spec
from acvsdps.core import rng as rngs
from acvsdps.core.errors import ConfigError
from acvsdps.envs.tasks import GymTask
from acvsdps.numerics import engines
from acvsdps.numerics.nets import Controller

GPU = pytest.mark.skipif(not CUDA, reason="no CUDA device here: the torch engine's GPU path is tested where one is present")


def check_train_steps(kw: dict, batch_size: int, minibatches: int, calls: int, device: str = "cpu") -> None:
    """``calls`` environment steps' worth of updates (``SAC.train_step``: ``minibatches`` updates in ONE engine call) on
    a filled buffer, on the numba engine and on the torch engine, whose ``train()`` is Stable-Baselines3's
    ``SAC.train`` in autograd: update ``k`` of a call takes the ``k``-th block of ``batch_size`` indices from the
    seed's ``batch`` stream and the ``k``-th block of ``2 batch_size act_dim`` normals from its ``sac_update``
    stream, and after each call the two engines' states agree (the policy, its log-std head, both critics, their
    targets, the temperature and every Adam moment); Adam's step counts advance by one per update."""
    seeds = (0, 1, 2)
    fast, readable = agents = twins(SAC, "sac", device=device, seeds="0-2", budget=1000, batch_size=batch_size, minibatches=minibatches, **kw)
    N, da = batch_size, fast.n_act
    filled = 150
    fill(agents, filled, squash_actions=True)
    batch_streams = [rngs.generator(seed, "batch") for seed in seeds]
    eps_streams = [rngs.generator(seed, "sac_update") for seed in seeds]
    seen = spy(fast)
    for c in range(calls):
        for agent in agents:
            agent.train_step()
        assert len(seen) == c + 1  # all the step's updates in one engine call
        idx, n_updates, kwargs = seen[-1]
        eps = kwargs["eps"]
        assert n_updates == minibatches and idx.shape == (3, minibatches * N) and eps.shape == (3, minibatches * 2 * N * da)
        for b in range(len(seeds)):
            expect = np.minimum((batch_streams[b].random(minibatches * N) * filled).astype(np.int64), filled - 1)
            np.testing.assert_array_equal(idx[b], expect)
            np.testing.assert_array_equal(eps[b], eps_streams[b].standard_normal(minibatches * 2 * N * da))
        assert fast.updates == readable.updates == (c + 1) * minibatches
        e = readable.engine
        assert e.actor_opt.t == e.log_std_opt.t == e.critic_opt.t == e.log_alpha_opt.t == fast.updates
        assert_same_state(fast, readable)
    # the learners differ (each its own initialisation, minibatches and normals)
    assert not np.array_equal(fast.engine.actor_theta[0], fast.engine.actor_theta[1])


@pytest.mark.parametrize("device", ["cpu", pytest.param("cuda", marks=GPU)])
def test_one_update_per_call_equals_the_torch_engines_autograd_update(device):
    """The paper's car, 5x5, SAC's defaults (batch 256): three calls of one update."""
    check_train_steps({}, batch_size=256, minibatches=1, calls=3, device=device)


def test_four_updates_in_one_call_equal_four_updates():
    """``--minibatches 4``: one call of 4 updates on the matching index and normal blocks, twice (Adam's bias
    correction at steps 5-8 needs the count to have advanced by 4)."""
    check_train_steps({}, batch_size=64, minibatches=4, calls=2)


def test_the_fields_networks_three_layers_and_the_critics_on_concat_s_a():
    """The policy's trunk of three hidden layers (its log-std head on the last), critics of three with the action at
    their input (Stable-Baselines3's ``ContinuousCritic``, the paper's SAC critic), relu in every layer (SB3's)."""
    check_train_steps(dict(size="8x6x4", critic_hidden=(16, 8, 4), critic_action="input", later_activation="relu"), batch_size=32, minibatches=2,
                      calls=2)  # fmt: skip


def test_the_zoos_64x64_networks_whose_large_layers_run_on_blas():
    """SAC at the zoo's MountainCarContinuous sizes (64x64 policy trunk and critics on ``concat(s, a)``, relu): their
    64 x 64 layers run as GEMMs (``blocks.GEMM_MIN``), the others in the fixed-order loops."""
    check_train_steps(dict(size="64x64", critic_hidden=(64, 64), critic_action="input", later_activation="relu"), batch_size=64, minibatches=1,
                      calls=2)  # fmt: skip


def test_two_actions_batch_61_clipped_log_std_softplus_and_sparse_target_updates():
    """Three observations, two actions (tests/point_env.py), 20x10, a batch of 61 (not a multiple of the kernels'
    eight lanes), softplus, no terminal mask, a target update every other update, log-std bounds the initial
    head crosses (the clip's zero gradient), a number as target entropy, another alpha and larger rates."""
    kw = dict(env="gym:AcvsdpsPoint-v0", size="20x10", activation="softplus", terminal_mask=False, target_update_interval=2,
              log_std_bounds=(-0.3, 0.2), target_entropy="-1.5", init_alpha=0.5, actor_lr=2e-3, critic_lr=1e-3, alpha_lr=5e-3)  # fmt: skip
    agent = SAC(make_spec("sac", seeds="0", budget=1000, **kw))
    x = torch.randn(1, 500, 3, generator=torch.Generator().manual_seed(0))
    W1, b1, W2, b2 = [p for p in agent.actor_params[:4]]
    h = torch.tanh(F.softplus(x @ W1 + b1) @ W2 + b2)
    raw = h @ agent.log_std_params[0] + agent.log_std_params[1]
    assert (raw < -0.3).any() and (raw > 0.2).any() and ((raw > -0.3) & (raw < 0.2)).any()  # both clips and the inside are exercised
    check_train_steps(kw, batch_size=61, minibatches=3, calls=2)


def test_the_torch_engine_samples_as_the_numba_engine_and_acts_noise_free_at_eps_0():
    """Exploration on either engine: ``tanh(m(s) + exp(l(s)) eps)`` the same to float32 rounding, and with ``eps = 0``
    exactly the noise-free action of the same engine."""
    fast, readable = twins(SAC, "sac", seeds="0-3", budget=1000, size="20x10")
    data = np.random.default_rng(1)
    obs, eps = data.normal(size=(4, 2)), data.normal(size=(4, 1))
    np.testing.assert_allclose(fast.engine.sample(obs, eps), readable.engine.sample(obs, eps), rtol=1e-5, atol=1e-6)
    for agent in (fast, readable):
        np.testing.assert_array_equal(agent.engine.sample(obs, 0 * eps)[:, 0], agent.engine.act(obs))


def test_initialisation_order_from_the_init_stream():
    """Each seed's ``init`` stream, in order: the controller (trunk + mean head, the preset's init), the log-std head
    (nn.Linear's U(+-1/sqrt(h2))), critic 1, critic 2; a seed's draws do not depend on the seeds beside it."""
    from acvsdps.algos.sac.backend import log_std_head_init
    from acvsdps.numerics.nets import Critic, flatten

    agent = SAC(make_spec("sac", seeds="3-4", budget=1000, size="20x10"))
    for b, seed in enumerate((3, 4)):
        g = rngs.torch_generator(seed, "init")
        ctrl, critic = Controller((20, 10), "relu", "tanh", 2, 1), Critic((20, 10), "relu", 2, 1)
        np.testing.assert_array_equal(agent.engine.actor_theta[b], flatten(ctrl.init([g]))[0].numpy())
        head = log_std_head_init(g, 10, 1)
        np.testing.assert_array_equal(agent.engine.log_std_theta[b], head.numpy())
        assert np.abs(head.numpy()).max() <= 1 / math.sqrt(10) and np.abs(head.numpy()).max() > 0.1
        c1, c2 = flatten(critic.init([g]))[0].numpy(), flatten(critic.init([g]))[0].numpy()
        np.testing.assert_array_equal(agent.engine.critic_theta[b], np.concatenate([c1, c2]))
        np.testing.assert_array_equal(agent.engine.critic_target[b], agent.engine.critic_theta[b])
    assert agent.engine.log_alpha.tolist() == [[0.0], [0.0]] and agent.actor_vectors().shape == (2, 281)


# -- exploration: the policy's sample, through run() --------------------------------------------------------
class RecordingTask(GymTask):
    """A Gymnasium task's rows that keep every step they are asked for: (obs, action as received, term, trunc)."""

    def __init__(self, name, n):
        super().__init__(name, n)
        self.log = []

    def step(self, action):
        obs = self.observe()
        sent = np.array(action, dtype=np.float64, copy=True)
        out = super().step(action)
        self.log.append((obs, sent, out[2].copy(), out[3].copy()))
        return out


def _numpy_policy(vec, head, obs, hidden, n_in, n_out):
    """The controller (nn.Linear layout) and the log-std head on observations ``[T, n_in]``, in float64: mean, raw log-std."""
    h1, h2 = hidden
    k = 0
    parts = []
    for i, o in ((n_in, h1), (h1, h2), (h2, n_out)):
        parts.append((vec[k : k + o * i].reshape(o, i), vec[k + o * i : k + o * i + o]))
        k += o * i + o
    (W1, b1), (W2, b2), (W3, b3) = parts
    g2 = np.tanh(np.maximum(obs @ W1.T + b1, 0.0) @ W2.T + b2)
    Wl, bl = head[: h2 * n_out].reshape(n_out, h2), head[h2 * n_out :]
    return g2 @ W3.T + b3, g2 @ Wl.T + bl


def test_exploration_is_the_policys_sample_and_the_noise_free_action_the_preset():
    """Two actions: after ``random_steps`` uniform warm-up actions (the family's ``warmup`` stream, 2 per step), the action
    sent is tanh(mean(s) + exp(clip(log_std(s))) eps) with eps the seed's ``noise`` stream values 2t, 2t + 1 (dimension 0
    first; drawn during the warm-up too, nothing else drawn from it); stored as sent.  The noise-free action is tanh(mean):
    the controller preset (tanh output) run on ``actor_vectors()``, bit for bit, and the sample with eps = 0."""
    seeds, n_act, warm = [0, 1], 2, 5
    envs = []

    def factory(n):
        envs.append(RecordingTask("gym:AcvsdpsPoint-v0", n))
        return envs[-1]

    # log-std bounds the initial head crosses on both sides: the clip is part of the formula checked
    spec = make_spec("sac", env="gym:AcvsdpsPoint-v0", seeds="0-1", budget=120, learning_starts=10**6, random_steps=warm, log_std_bounds=(-0.4, 0.2))
    agent = SAC(spec, env_factory=factory)
    for _ in agent.run():
        pass
    assert agent.updates == 0  # the policy is the initial one throughout
    log = envs[0].log
    T = len(log)
    obs, sent = np.stack([x[0] for x in log], 1), np.stack([x[1] for x in log], 1)  # [L, T, 3], [L, T, 2]
    assert sent.shape == (2, T, n_act) and T >= 120
    vecs, heads = agent.actor_vectors(), agent.log_std_vectors()
    lo, hi = spec.settings.log_std_bounds
    buf = np.asarray(agent.buffer)
    next_eps = agent.noise_eps.take(1)[:, 0]
    below = above = 0
    for b, seed in enumerate(seeds):
        stream = rngs.generator(seed, "noise").standard_normal(n_act * T + 1)
        eps = stream[: n_act * T].reshape(T, n_act)
        mean, raw = _numpy_policy(vecs[b], heads[b], obs[b], (5, 5), 3, n_act)
        expect = np.tanh(mean + np.exp(np.clip(raw, lo, hi)) * eps)
        np.testing.assert_array_equal(sent[b, :warm], rngs.generator(seed, "warmup").random(n_act * warm).reshape(warm, n_act) * 2.0 - 1.0)
        np.testing.assert_allclose(sent[b, warm:], expect[warm:], rtol=0, atol=2e-6)  # float32 net and rational tanh
        assert np.abs(sent[b, warm:] - np.tanh(mean[warm:])).min(0).max() > 0  # each dimension explores
        assert not np.allclose(sent[b, warm:, 0] - np.tanh(mean[warm:, 0]), sent[b, warm:, 1] - np.tanh(mean[warm:, 1]))
        assert next_eps[b] == stream[n_act * T]  # exactly n_act draws per step, warm-up included
        np.testing.assert_array_equal(buf[b, :T, 3:5], sent[b].astype(np.float32))
        below, above = below + int((raw[warm:] < lo).sum()), above + int((raw[warm:] > hi).sum())
    assert below > 0 and above > 0
    # the noise-free action: tanh(mean), the controller preset on actor_vectors(), and the sample at eps = 0
    ctrl = Controller((5, 5), "relu", "tanh", 3, n_act)
    for t in range(0, T, 7):
        mu = agent.act(obs[:, t])
        np.testing.assert_array_equal(mu, engines.make_policy("numba", ctrl, vecs)(obs[:, t]))
        np.testing.assert_array_equal(mu, agent.engine.sample(obs[:, t], np.zeros((2, n_act))))
        for b in range(2):
            np.testing.assert_allclose(mu[b], np.tanh(_numpy_policy(vecs[b], heads[b], obs[b, t : t + 1], (5, 5), 3, n_act)[0][0]), atol=1e-6)
    with torch.no_grad():  # and torch's forward of the preset agrees (another implementation of the same network)
        y = ctrl(ctrl.from_vectors(vecs), torch.from_numpy(obs[:, :1]).float())[:, 0].double().numpy()
    np.testing.assert_allclose(agent.act(obs[:, 0]), y, atol=1e-6)


def test_a_run_records_the_log_std_head_and_alpha_and_the_preset_as_final_params():
    agent = SAC(make_spec("sac", env="gym:AcvsdpsPoint-v0", seeds="0-1", budget=150, learning_starts=60, random_steps=20, minibatches=2))
    events = list(agent.run())
    fin = {f.seed: f for ev in events for f in ev.finished}
    assert sorted(fin) == [0, 1]
    train = [r for ev in events for r in ev.records if r["phase"] == "train"]
    assert len(train) >= 6 and all(r["sigma_e"] == 1.0 for r in train)  # no per-episode sigma_e (SIGMA_SCHEDULE off)
    for b, seed in enumerate((0, 1)):
        res = fin[seed]
        assert res.extra["updates"] == 2 * (res.env_steps - 60) and agent.updates == res.extra["updates"]
        np.testing.assert_array_equal(res.final_params, agent.actor_vectors()[b])
        assert len(res.final_params) == make_spec("sac", env="gym:AcvsdpsPoint-v0").n_params == 3 * 5 + 5 + 25 + 5 + 10 + 2
        assert res.extra["log_std_head"] == agent.log_std_vectors()[b].tolist() and len(res.extra["log_std_head"]) == 5 * 2 + 2
        assert res.extra["alpha"] == pytest.approx(math.exp(float(agent.engine.log_alpha[b, 0]))) and res.extra["alpha"] < 1.0


# -- settings --------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "kw,lead",
    [
        (dict(init_alpha=0.0), "init_alpha must be a finite number > 0"),
        (dict(log_std_bounds=(2.0, -20.0)), "log_std_bounds must be two finite numbers lo,hi with lo < hi"),
        (dict(tau=0.0), "tau must be a number in (0, 1]"),
        (dict(target_entropy="lots"), "target_entropy must be auto (= -act_dim) or a finite number"),
        (dict(target_update_interval=0), "target_update_interval must be a positive integer"),
        (dict(random_steps=-1), "random_steps must be an integer >= 0"),
        (dict(alpha_lr=float("nan")), "alpha_lr must be a finite number > 0"),
        (dict(buffer_keep=10, buffer_size=10), "buffer_keep must be less than buffer_size"),
        (dict(minibatches=0), "--minibatches must be a positive integer"),
    ],
)
def test_bad_settings_are_refused_in_one_line(kw, lead):
    with pytest.raises(ConfigError) as e:
        make_spec("sac", **kw)
    assert str(e.value).startswith(lead) and "\n" not in str(e.value)


def test_settings_from_the_command_line_and_defaults():
    from acvsdps.core.registry import get

    entry = get("sac")
    assert entry.parse_setting("log_std_bounds", "2,-20") == (2.0, -20.0)
    with pytest.raises(ConfigError, match="log_std_bounds must be"):
        make_spec("sac", log_std_bounds=entry.parse_setting("log_std_bounds", "2,-20"))
    s = make_spec("sac", target_entropy=entry.parse_setting("target_entropy", "-2")).settings
    assert s.target_entropy == -2.0 and s.entropy_target(1) == -2.0
    d = make_spec("sac").settings
    assert d.entropy_target(1) == -1.0 and d.entropy_target(3) == -3.0
    assert (d.actor_lr, d.critic_lr, d.alpha_lr, d.batch_size, d.buffer_size, d.tau, d.gamma, d.minibatches) == (3e-4, 3e-4, 3e-4, 256, 10**6, 0.005, 0.99, 1)
    assert make_spec("sac", engine="torch").engine == "torch"  # both engines (the torch engine's update: its readable form)
