"""DDPG whose actor is improved gradient-free (issue 20, ``actor_update=cem``): the critic's step is DDPG's,
the actor's is one generation of CEM-RL's CEM on the updated critic's mean Q over the minibatch - the critic's
against the torch engine's autograd critic step, the generation against a plain NumPy one written here."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from acvsdps.algos.ddpg.backend import DDPG
from acvsdps.config import make_spec
from acvsdps.core import rng as rngs
from acvsdps.core.errors import ConfigError
from acvsdps.numerics.nets import views


def test_one_update_is_ddpgs_critic_step_then_one_cem_generation_on_the_critic():
    """Each update: DDPG's critic step (the torch engine's autograd ``critic_step``, from the same initial networks),
    then one CEM generation, written plainly here in NumPy: mirrored candidates scored by the updated critic's mean
    Q(s, mu_k(s)) (the torch engine's networks), the best half's weighted mean and variance, the target actor soft-
    updated towards the new mean."""
    agent = DDPG(make_spec("ddpg", seeds="0-2", budget=1000, actor_update="cem", actor_popsize=6))
    readable = DDPG(make_spec("ddpg", seeds="0-2", budget=1000, engine="torch"))  # the same seeds: the same networks
    cfg, b, K, half = agent.s, 1, 6, 3
    torch.testing.assert_close(readable.critic_theta, agent.critic_theta, rtol=0, atol=0)
    mu = agent.actor_theta[b].double().numpy().copy()  # the CEM mean: the actor, internal layout
    start = agent.actor_theta[b].numpy().copy()
    cov = np.full(mu.size, 1e-3)  # CEM-RL's sigma_init (a variance)
    damp = 1e-3
    eps_all = rngs.generator(agent.seeds[b], "actor_cem").standard_normal(8192)  # the learner's stream (lockstep blocks of 8,192)
    torch.manual_seed(0)
    e_ = readable.engine
    for step in range(3):
        batch = torch.randn(3, 64, 7)
        batch[..., 6] = 0.0
        agent.update(batch)
        e_.critic_step(batch)
        # the CEM generation, plainly: mirrored candidates, each scored by the updated critic's mean Q(s, mu_k(s))
        e = eps_all[step * half * mu.size : (step + 1) * half * mu.size].reshape(half, mu.size)
        X = mu + np.concatenate([e, -e]) * np.sqrt(cov)
        s = batch[b][None, :, 0:2].expand(K, -1, -1)
        thetas = torch.as_tensor(X, dtype=torch.float32)
        with torch.no_grad():
            q = e_.critic(views(e_.critic_theta[b : b + 1].expand(K, -1), e_.critic.shapes), s, e_.actor(views(thetas, e_.actor.shapes), s, "gemm"), "gemm")
        J = q[:, :, 0].double().mean(1).numpy()
        order = np.argsort(-J, kind="stable")[: K // 2]
        w = np.log((K // 2 + 1) / np.arange(1, K // 2 + 1))
        w /= w.sum()
        damp = damp * 0.95 + 0.05 * 1e-5
        new_mu = (w[:, None] * X[order]).sum(0)
        cov = (w[:, None] * (X[order] - mu) ** 2).sum(0) / (K // 2) + damp
        mu = new_mu
        with torch.no_grad():  # the target follows the actor, now the mean
            e_.actor_target[b].mul_(1 - cfg.tau).add_(cfg.tau * torch.as_tensor(mu, dtype=torch.float32))
        torch.testing.assert_close(agent.critic_theta[b], e_.critic_theta[b], rtol=1e-5, atol=1e-6)  # the critic: DDPG's step
        torch.testing.assert_close(agent.critic_target[b], e_.critic_target[b], rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(agent.actor_theta[b].numpy(), mu.astype(np.float32), rtol=1e-5, atol=1e-6)  # the actor: CEM's mean
        torch.testing.assert_close(agent.actor_target[b], e_.actor_target[b], rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(agent.engine.extra_state["cem_cov"][b], cov, rtol=1e-5)
    # the actor moved, by the search alone (no gradient step: Adam's actor moments are untouched)
    assert not np.allclose(agent.actor_theta[b].numpy(), start)
    assert np.all(agent.engine.m_a == 0) and np.all(agent.engine.v_a == 0)


def test_the_search_needs_the_numba_engine_and_a_mirrored_population():
    with pytest.raises(ConfigError, match="actor_update=cem runs on the numba engine"):
        DDPG(make_spec("ddpg", engine="torch", actor_update="cem"))
    with pytest.raises(Exception, match="actor_popsize"):
        make_spec("ddpg", actor_update="cem", actor_popsize=5)
