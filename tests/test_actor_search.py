"""DDPG whose actor is improved gradient-free (issue 20, ``actor_update=cem``): the critic's step is DDPG's,
the actor's is one generation of CEM-RL's CEM on the updated critic's mean Q over the minibatch - both against a
plain reference written here (torch.nn + autograd + torch.optim for the critic, NumPy for the CEM generation)."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch
from plain_ddpg import flat_ref, load_reference, reference_optimizers

from acvsdps.algos.ddpg.backend import DDPG
from acvsdps.config import make_spec
from acvsdps.core import rng as rngs
from acvsdps.core.errors import ConfigError
from acvsdps.numerics.nets import views


def _actor_from(agent, theta_internal: np.ndarray, like):
    """A reference actor module holding a candidate given in the engines' internal flat layout."""
    net = copy.deepcopy(like)
    W1, b1, W2, b2, W3, b3 = [p[0] for p in views(torch.as_tensor(theta_internal, dtype=torch.float32)[None], agent.actor.shapes)]
    with torch.no_grad():
        for lin, W, c in ((net.l1, W1, b1), (net.l2, W2, b2), (net.l3, W3, b3)):
            lin.weight.copy_(W.T)
            lin.bias.copy_(c[0])
    return net


def _critic_step(critic, critic_t, actor_t, opt_c, batch, cfg):
    """DDPG's critic step and its soft target update (spec §3), autograd."""
    s, a, r, s2 = batch[:, 0:2], batch[:, 2:3], batch[:, 3:4], batch[:, 4:6]
    with torch.no_grad():
        y = r + cfg.gamma * critic_t(s2, actor_t(s2))
    loss = ((critic(s, a) - y) ** 2).mean() + cfg.critic_l2 * (critic.l2.weight.pow(2).sum() + critic.l2.bias.pow(2).sum())
    opt_c.zero_grad()
    loss.backward()
    opt_c.step()
    with torch.no_grad():
        for p, pt in zip(critic.parameters(), critic_t.parameters()):
            pt.mul_(1 - cfg.tau).add_(cfg.tau * p)


def test_one_update_is_ddpgs_critic_step_then_one_cem_generation_on_the_critic():
    agent = DDPG(make_spec("ddpg", seeds="0-2", budget=1000, actor_update="cem", actor_popsize=6))
    cfg, b, K, half = agent.s, 1, 6, 3
    actor, critic = load_reference(agent, b)
    actor_t, critic_t = copy.deepcopy(actor), copy.deepcopy(critic)
    _, opt_c = reference_optimizers(actor, critic, cfg)
    mu = agent.actor_theta[b].double().numpy().copy()  # the CEM mean: the actor, internal layout
    start = agent.actor_theta[b].numpy().copy()
    cov = np.full(mu.size, 1e-3)  # CEM-RL's sigma_init (a variance)
    damp = 1e-3
    eps_all = rngs.generator(agent.seeds[b], "actor_cem").standard_normal(8192)  # the learner's stream (lockstep blocks of 8,192)
    torch.manual_seed(0)
    for step in range(3):
        batch = torch.randn(3, 64, 7)
        batch[..., 6] = 0.0
        agent.update(batch)
        _critic_step(critic, critic_t, actor_t, opt_c, batch[b], cfg)
        # the CEM generation, plainly: mirrored candidates, each scored by the updated critic's mean Q(s, mu_k(s))
        e = eps_all[step * half * mu.size : (step + 1) * half * mu.size].reshape(half, mu.size)
        X = mu + np.concatenate([e, -e]) * np.sqrt(cov)
        s = batch[b][:, 0:2]
        with torch.no_grad():
            J = np.array([float(critic(s, _actor_from(agent, x, actor)(s)).mean()) for x in X])
        order = np.argsort(-J, kind="stable")[: K // 2]
        w = np.log((K // 2 + 1) / np.arange(1, K // 2 + 1))
        w /= w.sum()
        damp = damp * 0.95 + 0.05 * 1e-5
        new_mu = (w[:, None] * X[order]).sum(0)
        cov = (w[:, None] * (X[order] - mu) ** 2).sum(0) / (K // 2) + damp
        mu = new_mu
        _, rc = flat_ref(actor, critic)
        torch.testing.assert_close(agent.critic_theta[b], rc, rtol=1e-5, atol=1e-6)  # the critic: DDPG's step
        np.testing.assert_allclose(agent.actor_theta[b].numpy(), mu.astype(np.float32), rtol=1e-5, atol=1e-6)  # the actor: CEM's mean
        np.testing.assert_allclose(agent.engine.extra_state["cem_cov"][b], cov, rtol=1e-5)
    # the actor moved, by the search alone (no gradient step: Adam's actor moments are untouched)
    assert not np.allclose(agent.actor_theta[b].numpy(), start)
    assert np.all(agent.engine.m_a == 0) and np.all(agent.engine.v_a == 0)


def test_the_search_needs_the_numba_engine_and_a_mirrored_population():
    with pytest.raises(ConfigError, match="actor_update=cem runs on the numba engine"):
        DDPG(make_spec("ddpg", engine="torch", actor_update="cem"))
    with pytest.raises(Exception, match="actor_popsize"):
        make_spec("ddpg", actor_update="cem", actor_popsize=5)
