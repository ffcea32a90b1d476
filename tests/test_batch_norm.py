"""DDPG with batch normalization (``--set batch_norm=true``, issue 20; Lillicrap et al. 2016 section 7, as rllab's
DDPG places it): the numba engine's update against torch.nn (``nn.BatchNorm1d``) + autograd + torch.optim, written
here on the plain modules of ``tests/plain_ddpg.py``; acting with the running statistics; the saved controller (the
normalisation folded into the actor's layers); the refusals."""

from __future__ import annotations

import copy

import numpy as np
import point_env  # noqa: F401  (registers gym:AcvsdpsPoint-v0: 3 observations, 2 actions)
import pytest
import torch
import torch.nn as nn
from plain_ddpg import RefActor, RefCritic, flat_ref, load_reference, reference_optimizers, reference_update

from acvsdps.algos.ddpg.backend import DDPG
from acvsdps.config import make_spec
from acvsdps.core import controller as C
from acvsdps.core.errors import ConfigError


class RefBNActor(RefActor):
    """:class:`RefActor` with ``nn.BatchNorm1d`` on the state input and after each hidden layer's affine map, before
    its nonlinearity; the output layer plain.  The normalised layers' biases are zeros and frozen (beta replaces them),
    and so is the input normalisation's beta (layer 1's normalisation cancels it:
    :func:`test_the_frozen_parameters_have_no_gradient`)."""

    def __init__(self, h1, h2, act, out, n_in=2, n_out=1):
        super().__init__(h1, h2, act, out, n_in, n_out)
        self.bn0, self.bn1, self.bn2 = nn.BatchNorm1d(n_in), nn.BatchNorm1d(h1), nn.BatchNorm1d(h2)
        for p in (self.l1.bias, self.l2.bias, self.bn0.bias):
            p.requires_grad_(False)

    def norms(self):
        return self.bn0, self.bn1, self.bn2

    def forward(self, s):
        return self.out(self.l3(torch.tanh(self.bn2(self.l2(self.act(self.bn1(self.l1(self.bn0(s)))))))))


class RefBNCritic(RefCritic):
    """:class:`RefCritic` with ``nn.BatchNorm1d`` on the state input and on the first hidden layer before its
    nonlinearity (every layer before the action joins); ``l1``'s bias and the input normalisation's beta zeros and frozen."""

    def __init__(self, act, n_state=2, n_action=1):
        super().__init__(act, n_state, n_action)
        self.bn0, self.bn1 = nn.BatchNorm1d(n_state), nn.BatchNorm1d(self.l1.out_features)
        for p in (self.l1.bias, self.bn0.bias):
            p.requires_grad_(False)

    def norms(self):
        return self.bn0, self.bn1

    def forward(self, s, a):
        return self.l3(torch.tanh(self.l2(self.act(self.bn1(self.l1(self.bn0(s))))) + self.la(a)))


def _set_norms(net, gb: np.ndarray, st: np.ndarray) -> None:
    """Load ``[gamma | beta]`` and ``[mean | var]`` (the engine's layout, units in order) into ``net``'s BatchNorm1d layers."""
    U, k = gb.size // 2, 0
    with torch.no_grad():
        for m in net.norms():
            n = m.num_features
            m.weight.copy_(torch.from_numpy(gb[k : k + n]))
            m.bias.copy_(torch.from_numpy(gb[U + k : U + k + n]))
            m.running_mean.copy_(torch.from_numpy(st[k : k + n]))
            m.running_var.copy_(torch.from_numpy(st[U + k : U + k + n]))
            k += n


def load_bn_reference(agent: DDPG, b: int):
    """Learner ``b``'s twin before its first update: the modules (the engine's weights through
    :func:`plain_ddpg.load_reference`, its normalisation's state), their targets, their optimisers."""
    plain_actor, plain_critic = load_reference(agent, b)
    actor = RefBNActor(plain_actor.l1.out_features, plain_actor.l2.out_features, plain_actor.act, plain_actor.out,
                       plain_actor.l1.in_features, plain_actor.l3.out_features)  # fmt: skip
    critic = RefBNCritic(plain_critic.act, plain_critic.l1.in_features, plain_critic.la.in_features)
    x = agent.engine.extra_state
    for plain, net, tag in ((plain_actor, actor, "a"), (plain_critic, critic, "c")):
        net.load_state_dict(plain.state_dict(), strict=False)
        _set_norms(net, x[f"bn_{tag}"][b], x[f"st_{tag}"][b])
    actor_t, critic_t = copy.deepcopy(actor), copy.deepcopy(critic)
    return actor, critic, actor_t, critic_t, *reference_optimizers(actor, critic, agent.s)


def _norm_flat(net) -> tuple[torch.Tensor, torch.Tensor]:
    """``net``'s ``[gamma | beta]`` and ``[mean | var]`` in the engine's layout."""
    ms = net.norms()
    gb = torch.cat([m.weight for m in ms] + [m.bias for m in ms]).detach()
    st = torch.cat([m.running_mean for m in ms] + [m.running_var for m in ms])
    return gb, st


def assert_learner_equals_reference(agent: DDPG, b: int, ref) -> None:
    """Learner ``b``'s networks, targets, gammas and betas and running statistics (and its targets') == ``ref``'s,
    to float32 rounding (the tolerance of the engines' tests)."""
    actor, critic, actor_t, critic_t = ref[:4]
    e, x = agent.engine, agent.engine.extra_state
    close = dict(rtol=1e-5, atol=1e-6)
    for got, want in zip((e.actor_theta, e.critic_theta, e.actor_target, e.critic_target), (*flat_ref(actor, critic), *flat_ref(actor_t, critic_t))):
        torch.testing.assert_close(torch.from_numpy(got[b]), want, **close)
    for tag, net, tgt in (("a", actor, actor_t), ("c", critic, critic_t)):
        for suffix, module in (("", net), ("_t", tgt)):
            gb, st = _norm_flat(module)
            torch.testing.assert_close(torch.from_numpy(x[f"bn_{tag}{suffix}"][b]), gb, **close)
            torch.testing.assert_close(torch.from_numpy(x[f"st_{tag}{suffix}"][b]), st, **close)


def _batch(L: int, N: int, width: int) -> torch.Tensor:
    batch = torch.randn(L, N, width)
    batch[..., width - 1] = (torch.rand(L, N) < 0.2).float()  # some goal transitions
    return batch


CONFIGS = [
    dict(protocol="paper"),
    dict(protocol="paper", size="20x10", terminal_mask=True),
    dict(protocol="original"),  # softplus, a linear output, inverting gradients, swapped rates
    dict(protocol="original", env="gym:AcvsdpsPoint-v0", terminal_mask=True),  # 3 observations, 2 actions
]
IDS = ["paper", "paper-20x10-mask", "original", "original-point"]


@pytest.mark.parametrize("optimizer", ["adam", "sgd"])
@pytest.mark.parametrize("kw", CONFIGS, ids=IDS)
def test_an_update_equals_torch_batchnorm1d_autograd_and_torch_optim(kw, optimizer):
    """Five updates, one per call, of every learner == the textbook update on torch.nn modules with
    ``nn.BatchNorm1d`` (training mode in the update's forward passes, inference mode in the targets' and in the
    critic inside the actor step), autograd and torch.optim: the weights, the gammas and betas, the running
    statistics, and the targets of all of them (soft-updated)."""
    torch.manual_seed(0)
    agent = DDPG(make_spec("ddpg", seeds="0-2", budget=1000, batch_norm=True, optimizer=optimizer, **kw))
    refs = [load_bn_reference(agent, b) for b in range(3)]
    width = 2 * agent.actor.n_in + agent.actor.n_out + 2
    for _ in range(5):
        batch = _batch(3, 64, width)
        agent.update(batch)
        for b, ref in enumerate(refs):
            reference_update(*ref, batch[b], agent.s)
            assert_learner_equals_reference(agent, b, ref)
    assert agent.updates == 5
    # the normalised layers' biases stayed zero (actor b1, b2; critic b1), in the networks and their targets
    h1, h2 = agent.actor.hidden
    ds = agent.actor.n_in
    for theta in (agent.engine.actor_theta, agent.engine.actor_target):
        assert not theta[:, ds * h1 : (ds + 1) * h1].any() and not theta[:, (ds + 1) * h1 + h1 * h2 : (ds + 1) * h1 + h1 * h2 + h2].any()
    for theta in (agent.engine.critic_theta, agent.engine.critic_target):
        assert not theta[:, ds * 20 : (ds + 1) * 20].any()
    # and the running statistics moved away from their start (0, 1)
    assert not np.allclose(agent.engine.extra_state["st_a"][:, : ds + h1 + h2], 0.0)


@pytest.mark.parametrize("batch_size", [64, 7, 3])
@pytest.mark.parametrize("kw", [CONFIGS[0], CONFIGS[3]], ids=[IDS[0], IDS[3]])
def test_several_updates_in_one_call_equal_as_many_reference_updates(kw, batch_size):
    """``--minibatches 4``: one engine call of 4 updates (minibatch k the k-th block of indices), twice, == 8
    sequential reference updates (Adam's step count advancing by 4 per call); minibatch sizes that are not a
    multiple of the kernels' eight lanes, down to 3 (with 2, allowed, every normalised value is +-1 whatever the
    input: the gradient through a normalisation is then rounding alone, which Adam scales up differently in each
    implementation)."""
    torch.manual_seed(1)
    agent = DDPG(make_spec("ddpg", seeds="0-2", budget=1000, batch_norm=True, minibatches=4, batch_size=batch_size, **kw))
    refs = [load_bn_reference(agent, b) for b in range(3)]
    width = 2 * agent.actor.n_in + agent.actor.n_out + 2
    N = batch_size
    for _call in range(2):
        batch = _batch(3, 4 * N, width)
        idx = np.tile(np.arange(4 * N), (3, 1))
        agent.engine.update(idx, 4, buffer=np.ascontiguousarray(batch.numpy()))
        for b, ref in enumerate(refs):
            for k in range(4):
                reference_update(*ref, batch[b, k * N : (k + 1) * N], agent.s)
            assert_learner_equals_reference(agent, b, ref)
    assert agent.updates == 8


def _trained(kw: dict, updates: int = 20):
    """A three-learner BN agent after ``updates`` updates (running statistics far from their start), and its
    reference twins (the modules in inference mode)."""
    torch.manual_seed(2)
    agent = DDPG(make_spec("ddpg", seeds="0-2", budget=1000, batch_norm=True, **kw))
    refs = [load_bn_reference(agent, b) for b in range(3)]
    width = 2 * agent.actor.n_in + agent.actor.n_out + 2
    for _ in range(updates):
        batch = _batch(3, 64, width) * 2.0 + 0.5  # states off zero mean and unit variance: the statistics matter
        agent.update(batch)
        for b, ref in enumerate(refs):
            reference_update(*ref, batch[b], agent.s)
    for ref in refs:
        ref[0].eval()
    return agent, refs


@pytest.mark.parametrize("kw", [CONFIGS[0], CONFIGS[2], CONFIGS[3]], ids=[IDS[0], IDS[2], IDS[3]])
def test_the_noise_free_action_is_the_actor_in_inference_mode(kw):
    """The engine's noise-free actions (acting, evaluations) == the reference actor in eval mode (its running
    statistics), to float32 rounding; and they follow the state: after one more update they change."""
    agent, refs = _trained(kw)
    obs = np.random.default_rng(0).normal(size=(3, agent.actor.n_in)) * 2.0
    got = agent.act(obs).reshape(3, -1)
    with torch.no_grad():
        want = np.stack([refs[b][0](torch.as_tensor(obs[b : b + 1], dtype=torch.float32))[0].double().numpy() for b in range(3)])
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-6)
    assert np.array_equal(agent.engine.policy(obs), agent.act(obs))  # evaluations act with the same policy
    agent.update(_batch(3, 64, 2 * agent.actor.n_in + agent.actor.n_out + 2))
    assert not np.array_equal(agent.act(obs).reshape(3, -1), got)


@pytest.mark.parametrize("kw", [CONFIGS[0], CONFIGS[2], CONFIGS[3]], ids=[IDS[0], IDS[2], IDS[3]])
def test_final_params_is_the_folded_controller_that_acts_as_the_bn_actor(kw):
    """``final_params`` (``actor_vectors``) is a plain controller of the same size, the actor's inference-mode
    normalisation folded into its layers: acting through acvsdps.core.controller.forward (float64, what the
    analysis draws) it equals the reference actor in eval mode to float32 rounding, on states near and far from
    the running mean."""
    agent, refs = _trained(kw)
    vecs = agent.actor_vectors()
    assert vecs.shape == (3, agent.spec.n_params) and vecs.dtype == np.float64
    s = agent.s
    obs = np.random.default_rng(1).normal(size=(3, 200, agent.actor.n_in)) * 3.0
    got = C.forward(vecs, agent.actor.hidden, obs, s.activation, s.actor_output, agent.actor.n_in, agent.actor.n_out)
    with torch.no_grad():
        want = np.stack([refs[b][0](torch.as_tensor(obs[b], dtype=torch.float32)).double().numpy() for b in range(3)])
    np.testing.assert_allclose(got.reshape(want.shape), want, rtol=1e-5, atol=2e-6)
    # and it is the controller the engine acts with, to the float32 rounding of the engines' forward pass
    np.testing.assert_allclose(agent.act(obs[:, 0]).reshape(3, -1), got[:, 0].reshape(3, -1), rtol=1e-5, atol=1e-6)


def test_the_frozen_parameters_have_no_gradient():
    """What the engine holds at zero, autograd finds no gradient for (but for rounding): the biases of the layers a
    normalisation follows, and the state input normalisation's betas (the next layer's normalisation removes any
    shift), in the critic's loss and in the actor's objective, both in training mode."""
    torch.manual_seed(3)
    agent = DDPG(make_spec("ddpg", seeds="0", budget=1000, batch_norm=True))
    actor, critic = load_bn_reference(agent, 0)[:2]
    frozen = [actor.l1.bias, actor.l2.bias, actor.bn0.bias, critic.l1.bias, critic.bn0.bias]
    for p in frozen:
        p.requires_grad_(True)
    s, a = torch.randn(64, 2) * 2 + 1, torch.rand(64, 1) * 2 - 1
    for loss, net in ((critic(s, a).pow(2).mean(), critic), (-critic(s, actor(s)).mean(), actor)):
        grads = dict(zip([id(p) for p in net.parameters()], torch.autograd.grad(loss, list(net.parameters()), allow_unused=True)))
        scale = max(float(g.abs().max()) for g in grads.values() if g is not None)
        for p in frozen:
            g = grads.get(id(p))
            assert g is None or float(g.abs().max()) < 1e-5 * scale


def test_batch_norm_is_off_by_default_and_leaves_the_configurations_alone():
    spec = make_spec("ddpg")
    assert spec.settings.batch_norm is False
    assert spec.config_id() == make_spec("ddpg", batch_norm=False).config_id() == "f56c9df685"  # the committed DDPG x1 5x5 folder
    assert make_spec("ddpg", batch_norm=True).config_id() != spec.config_id()
    agent = DDPG(make_spec("ddpg", seeds="0-1", budget=1000))
    assert agent.engine.extra_state == {} and agent.engine.controller_theta() is agent.engine.actor_theta


def test_refusals_are_one_line():
    with pytest.raises(ConfigError, match="^batch_norm=true runs on the numba engine") as e:
        DDPG(make_spec("ddpg", engine="torch", batch_norm=True))
    with pytest.raises(ConfigError, match=r"^batch_norm must be false with actor_update=cem .*, got True$") as e:
        make_spec("ddpg", batch_norm=True, actor_update="cem")
    assert "\n" not in str(e.value)
    with pytest.raises(ConfigError, match=r"^batch_size must be at least 2 with batch_norm=true .*, got 1$") as e:
        make_spec("ddpg", batch_norm=True, batch_size=1)
    assert "\n" not in str(e.value)
