"""DDPG with batch normalization (``--set batch_norm=true``, issue 20; Lillicrap et al. 2016 section 7, as rllab's
DDPG places it): the numba kernel against the torch engine's autograd update (the readable form, :mod:`twins`), the
torch engine's normalization against ``torch.nn.BatchNorm1d``; acting with the running statistics; the saved
controller (the normalisation folded into the actor's layers); what is held at zero; the refusals."""

from __future__ import annotations

import numpy as np
import point_env  # noqa: F401  (registers gym:AcvsdpsPoint-v0: 3 observations, 2 actions)
import pytest
import torch
import torch.nn as nn
from twins import assert_close_array, twins

from acvsdps.algos.ddpg.backend import DDPG
from acvsdps.algos.ddpg.engines import BN_EPS, BN_MOMENTUM, held_at_zero
from acvsdps.config import make_spec
from acvsdps.core import controller as C
from acvsdps.core.errors import ConfigError
from acvsdps.numerics.engines import load_rows, row_state
from acvsdps.numerics.nets import Norm, views

CONFIGS = [
    dict(protocol="paper"),
    dict(protocol="paper", size="20x10", terminal_mask=True),
    dict(protocol="original"),  # softplus, a linear output, inverting gradients, swapped rates
    dict(protocol="original", env="gym:AcvsdpsPoint-v0", terminal_mask=True),  # 3 observations, 2 actions
    dict(protocol="paper", size="8x8x8", critic_hidden=(16, 8, 8)),  # three hidden layers each
]
IDS = ["paper", "paper-20x10-mask", "original", "original-point", "paper-8x8x8"]


def _batch(L: int, N: int, width: int, scale: float = 1.0) -> torch.Tensor:
    batch = torch.randn(L, N, width) * scale + (0.5 if scale != 1.0 else 0.0)  # scale != 1: states off zero mean and unit variance
    batch[..., width - 1] = (torch.rand(L, N) < 0.2).float()  # some goal transitions
    return batch


def _width(agent) -> int:
    return 2 * agent.actor.n_in + agent.actor.n_out + 2


def assert_same_bn_state(fast, readable, atol: float = 1e-6) -> None:
    """Every array of the two engines' states alike (:func:`twins.assert_same_state`'s tolerances, the networks to
    ``atol``), but the gammas and betas (``bn_*``) to 1e-5 at least: a beta's gradient is a sum that cancels (about 1e-6
    against terms of 1e-2: the output layer starts at +-3e-4), and Adam divides it by its own size, so the two engines'
    float32 rounding of it (1e-4 relative there) moves a beta by about 1e-4 of a step (the rate 0.01: 1e-6) per update."""
    a, b = fast.engine.state_arrays(), readable.engine.state_arrays()
    assert a.keys() == b.keys() and fast.engine.steps == readable.engine.steps
    for name in a:
        x, y = torch.from_numpy(np.asarray(a[name])), b[name].detach().cpu()
        assert_close_array(x, y, name, atol=max(atol, 1e-5) if name.startswith("bn_") else atol)


def assert_held_at_zero(agent) -> None:
    """The normalised layers' biases are zero in the networks and their targets, and the inputs' betas in the
    normalizations and theirs; the running statistics moved away from their start (0, 1)."""
    e = agent.engine
    state = {k: np.asarray(v.cpu() if isinstance(v, torch.Tensor) else v) for k, v in e.state_arrays().items()}
    for net, tag, ctl in (("actor", "a", agent.actor), ("critic", "c", agent.critic)):
        flat, bn = held_at_zero(ctl.table(True), ctl.n_params)
        assert flat.any() and bn.any()
        for suffix in ("theta", "target"):
            assert not state[f"{net}_{suffix}"][:, flat].any(), (net, suffix)
        for suffix in ("", "_t"):
            assert not state[f"bn_{tag}{suffix}"][:, bn].any(), (tag, suffix)
    assert not np.allclose(state["st_a"], np.concatenate([np.zeros_like(state["st_a"][:, ::2]), np.ones_like(state["st_a"][:, ::2])], 1))


@pytest.mark.parametrize("optimizer", ["adam", "sgd"])
@pytest.mark.parametrize("kw", CONFIGS, ids=IDS)
def test_the_numba_kernel_equals_the_torch_engines_autograd_update(kw, optimizer):
    """Five updates, one per call, of every learner on both engines, the same minibatches: the weights, the gammas and
    betas, the running statistics, the targets of all of them (soft-updated) and the moments agree to float32 rounding
    (the torch engine: nn.BatchNorm1d's arithmetic in training mode in the update's forward passes, inference mode in
    the targets' and in the critic inside the actor step, autograd, Adam or SGD)."""
    torch.manual_seed(0)
    fast, readable = agents = twins(DDPG, "ddpg", seeds="0-2", budget=1000, batch_norm=True, optimizer=optimizer, **kw)
    for _ in range(5):
        batch = _batch(3, 64, _width(fast))
        for agent in agents:
            agent.update(batch)
        assert_same_bn_state(fast, readable)
    assert fast.updates == readable.updates == 5
    for agent in agents:
        assert_held_at_zero(agent)


#: The networks' tolerance after 8 updates by minibatch size: the fewer the samples, the more a gradient through a
#: normalisation cancels (with 2, allowed, every normalised value is +-1 whatever the input, and that gradient is
#: rounding alone), and Adam scales the engines' different roundings of it up.  Measured: 3 samples up to 1.7e-5, 7 up
#: to 2.2e-6, 64 below 1e-6; one Adam step here is about 1e-2, what a mistake in either form would show.
BATCH_ATOL = {64: 1e-6, 7: 1e-5, 3: 1e-4}


@pytest.mark.parametrize("batch_size", sorted(BATCH_ATOL, reverse=True))
@pytest.mark.parametrize("kw", [CONFIGS[0], CONFIGS[3]], ids=[IDS[0], IDS[3]])
def test_several_updates_in_one_call_on_both_engines(kw, batch_size):
    """``--minibatches 4``: one engine call of 4 updates (minibatch k the k-th block of indices), twice, alike on both
    engines (Adam's step count advancing by 4 per call); minibatch sizes that are not a multiple of the kernels' eight
    lanes, down to 3 (:data:`BATCH_ATOL`)."""
    torch.manual_seed(1)
    fast, readable = twins(DDPG, "ddpg", seeds="0-2", budget=1000, batch_norm=True, minibatches=4, batch_size=batch_size, **kw)
    N = batch_size
    for _call in range(2):
        batch = _batch(3, 4 * N, _width(fast))
        idx = np.tile(np.arange(4 * N), (3, 1))
        fast.engine.update(idx, 4, buffer=np.ascontiguousarray(batch.numpy()))
        readable.engine.update(idx, 4, buffer=batch)
        assert_same_bn_state(fast, readable, BATCH_ATOL[batch_size])
    assert fast.updates == readable.updates == 8


def test_the_torch_engines_normalization_is_batchnorm1d():
    """:class:`acvsdps.numerics.nets.Norm` on 3 learners == one ``torch.nn.BatchNorm1d`` per learner holding its gammas,
    betas and running statistics: training mode (the output, and the running statistics moved by one minibatch) and
    inference mode, to float32 rounding."""
    torch.manual_seed(4)
    L, N, U = 3, 61, 5
    bn = torch.cat([torch.rand(L, U) + 0.5, torch.randn(L, U)], 1)
    st = torch.cat([torch.randn(L, U), torch.rand(L, U) + 0.5], 1)
    x = torch.randn(L, N, U) * 3.0 + 1.0
    mods = []
    for l in range(L):
        m = nn.BatchNorm1d(U, eps=BN_EPS, momentum=BN_MOMENTUM)
        with torch.no_grad():
            m.weight.copy_(bn[l, :U]), m.bias.copy_(bn[l, U:]), m.running_mean.copy_(st[l, :U]), m.running_var.copy_(st[l, U:])
        mods.append(m)
    for train in (True, False):
        for m in mods:
            m.train(train)
        got = Norm(bn, st, 1, train, BN_EPS, BN_MOMENTUM)(x, 0)
        with torch.no_grad():
            want = torch.stack([mods[l](x[l]) for l in range(L)])
        torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-6)
        torch.testing.assert_close(st, torch.stack([torch.cat([m.running_mean, m.running_var]) for m in mods]), rtol=1e-5, atol=1e-6)
    assert not torch.allclose(st[:, :U], torch.zeros(L, U))


def _trained(kw: dict, updates: int = 20):
    """Three-learner BN agents on both engines after ``updates`` updates on the same minibatches, states off zero mean
    and unit variance (the running statistics far from their start)."""
    torch.manual_seed(2)
    agents = twins(DDPG, "ddpg", seeds="0-2", budget=1000, batch_norm=True, **kw)
    for _ in range(updates):
        batch = _batch(3, 64, _width(agents[0]), scale=2.0)
        for agent in agents:
            agent.update(batch)
    return agents


def _inference_actor(agent, obs: np.ndarray) -> np.ndarray:
    """The agent's actors in inference mode on ``obs [L, n, ds]``: the torch engine's network with its normalization
    (the running statistics), on the agent's own state (either engine's), float32."""
    state = {k: torch.as_tensor(np.asarray(v.cpu() if isinstance(v, torch.Tensor) else v)) for k, v in agent.engine.state_arrays().items()}
    norm = Norm(state["bn_a"], state["st_a"].clone(), len(agent.actor.hidden), False, BN_EPS, BN_MOMENTUM)
    with torch.no_grad():
        return agent.actor(views(state["actor_theta"], agent.actor.shapes), torch.as_tensor(obs, dtype=torch.float32), "gemm", norm).double().numpy()


@pytest.mark.parametrize("kw", [CONFIGS[0], CONFIGS[2], CONFIGS[3]], ids=[IDS[0], IDS[2], IDS[3]])
def test_the_noise_free_action_is_the_actor_in_inference_mode(kw):
    """Each engine's noise-free actions (acting, evaluations) == its actor in inference mode (its running statistics),
    to float32 rounding; and they follow the state: after one more update they change."""
    for agent in _trained(kw):
        obs = np.random.default_rng(0).normal(size=(3, agent.actor.n_in)) * 2.0
        got = agent.act(obs).reshape(3, -1)
        np.testing.assert_allclose(got, _inference_actor(agent, obs[:, None])[:, 0], rtol=1e-5, atol=1e-6)
        assert np.array_equal(agent.engine.policy(obs), agent.act(obs))  # evaluations act with the same policy
        agent.update(_batch(3, 64, _width(agent)))
        assert not np.array_equal(agent.act(obs).reshape(3, -1), got)


@pytest.mark.parametrize("kw", [CONFIGS[0], CONFIGS[2], CONFIGS[3]], ids=[IDS[0], IDS[2], IDS[3]])
def test_final_params_is_the_folded_controller_that_acts_as_the_bn_actor(kw):
    """``final_params`` (``actor_vectors``) is a plain controller of the same size, the actor's inference-mode
    normalisation folded into its layers: acting through acvsdps.core.controller.forward (float64, what the analysis
    draws) it equals the actor in inference mode to float32 rounding, on states near and far from the running mean;
    on both engines, which agree with each other."""
    vecs = []
    for agent in _trained(kw):
        v = agent.actor_vectors()
        assert v.shape == (3, agent.spec.n_params) and v.dtype == np.float64
        s = agent.s
        obs = np.random.default_rng(1).normal(size=(3, 200, agent.actor.n_in)) * 3.0
        got = C.forward(v, agent.actor.hidden, obs, s.activation, s.actor_output, agent.actor.n_in, agent.actor.n_out)
        want = _inference_actor(agent, obs)
        np.testing.assert_allclose(got.reshape(want.shape), want, rtol=1e-5, atol=2e-6)
        # and it is the controller the engine acts with, to the float32 rounding of the engines' forward pass
        np.testing.assert_allclose(agent.act(obs[:, 0]).reshape(3, -1), got[:, 0].reshape(3, -1), rtol=1e-5, atol=1e-6)
        vecs.append(v)
    np.testing.assert_allclose(vecs[0], vecs[1], rtol=1e-4, atol=1e-5)


def test_the_parameters_held_at_zero_have_no_gradient():
    """What the engines hold at zero (:func:`acvsdps.algos.ddpg.engines.held_at_zero`), autograd finds no gradient for
    (but for rounding): the biases of the layers a normalisation follows, and the state input normalisation's betas
    (the next layer's normalisation removes any shift), in the critic's loss and in the actor's objective, both in
    training mode; the torch engine's networks with free biases and betas."""
    torch.manual_seed(3)
    agent = DDPG(make_spec("ddpg", seeds="0", budget=1000, batch_norm=True, engine="torch"))
    e = agent.engine
    ta, tc = (torch.randn_like(t) * 0.3 for t in (e.actor_theta, e.critic_theta))  # biases and betas not zero
    ga, gc = (torch.cat([torch.rand(1, t.shape[1] // 2) + 0.5, torch.randn(1, t.shape[1] // 2)], 1) for t in (e.bn["bn_a"], e.bn["bn_c"]))
    s, a = torch.randn(1, 64, 2) * 2 + 1, torch.rand(1, 64, 1) * 2 - 1
    for t in (ta, tc, ga, gc):
        t.requires_grad_(True)
    na = Norm(ga, e.bn["st_a"].clone(), len(agent.actor.hidden), True, BN_EPS, BN_MOMENTUM)
    nc = Norm(gc, e.bn["st_c"].clone(), agent.critic.join, True, BN_EPS, BN_MOMENTUM)
    critic = lambda act: agent.critic(views(tc, agent.critic.shapes), s, act, "gemm", nc)  # noqa: E731
    masks = [held_at_zero(agent.actor.table(True), agent.actor.n_params), held_at_zero(agent.critic.table(True), agent.critic.n_params)]
    for loss, (theta, gb), (flat, bn) in (
        (critic(a).pow(2).mean(), (tc, gc), masks[1]),
        (-critic(agent.actor(views(ta, agent.actor.shapes), s, "gemm", na)).mean(), (ta, ga), masks[0]),
    ):
        g_theta, g_bn = torch.autograd.grad(loss, (theta, gb), retain_graph=True)
        scale = max(float(g_theta.abs().max()), float(g_bn.abs().max()))
        assert float(g_theta[0, flat].abs().max()) < 1e-5 * scale and float(g_bn[0, bn].abs().max()) < 1e-5 * scale
        assert float(g_theta[0, ~flat].abs().max()) > 1e-3 * scale  # the others do have gradients


def test_a_torch_learners_state_round_trips_through_its_rows():
    """The checkpoints' rows of a torch-engine BN learner (:func:`acvsdps.numerics.engines.row_state`) hold the
    normalization's state, and loaded into fresh learners give the same state and the same next update."""
    torch.manual_seed(5)
    agent, fresh = (DDPG(make_spec("ddpg", seeds="0-1", budget=1000, batch_norm=True, engine="torch")) for _ in range(2))
    for _ in range(3):
        agent.update(_batch(2, 64, _width(agent), scale=2.0))
    rows = [row_state(agent.engine, b, 0) for b in range(2)]
    assert {"bn_a", "bn_c_t", "st_a", "st_c_t", "m_bn_a", "v_bn_c"} <= set(rows[0])
    load_rows(fresh.engine, rows, agent.updates)
    batch = _batch(2, 64, _width(agent))
    for x in (agent, fresh):
        x.update(batch)
    for k, v in agent.engine.state_arrays().items():
        assert torch.equal(v, fresh.engine.state_arrays()[k]), k


def test_batch_norm_is_off_by_default_and_leaves_the_configurations_alone():
    spec = make_spec("ddpg")
    assert spec.settings.batch_norm is False
    assert spec.config_id() == make_spec("ddpg", batch_norm=False).config_id() == "f56c9df685"  # the committed DDPG x1 5x5 folder
    assert make_spec("ddpg", batch_norm=True).config_id() != spec.config_id()
    assert make_spec("ddpg", batch_norm=True, engine="torch").config_id() == make_spec("ddpg", batch_norm=True).config_id()
    agent = DDPG(make_spec("ddpg", seeds="0-1", budget=1000))
    assert agent.engine.extra_state == {} and agent.engine.controller_theta() is agent.engine.actor_theta
    agent = DDPG(make_spec("ddpg", seeds="0-1", budget=1000, engine="torch"))
    assert agent.engine.bn == {} and set(agent.engine.state_arrays()) == {"actor_theta", "critic_theta", "actor_target", "critic_target",
                                                                          "m_a", "v_a", "m_c", "v_c"}  # fmt: skip


def test_refusals_are_one_line():
    with pytest.raises(ConfigError, match=r"^batch_norm must be false with actor_update=cem .*, got True$") as e:
        make_spec("ddpg", batch_norm=True, actor_update="cem")
    assert "\n" not in str(e.value)
    with pytest.raises(ConfigError, match=r"^batch_size must be at least 2 with batch_norm=true .*, got 1$") as e:
        make_spec("ddpg", batch_norm=True, batch_size=1)
    assert "\n" not in str(e.value)
