"""DDPG's update written with plain ``torch.nn`` modules, autograd and ``torch.optim`` for one learner: the reference
of the DDPG variants that the torch engine does not run (the actor improved by CEM, ``tests/test_actor_search.py``;
CMA-ES's critic ranking, ``tests/test_critic_rank.py``).  DDPG itself, with batch normalization too, is checked
against its torch engine's autograd update (``tests/test_ddpg.py``, ``tests/test_batch_norm.py``, :mod:`twins`)."""

from __future__ import annotations

import torch
import torch.nn as nn

from acvsdps.algos.ddpg.backend import DDPG


class RefActor(nn.Module):
    def __init__(self, h1, h2, act, out, n_in=2, n_out=1):
        super().__init__()
        self.l1, self.l2, self.l3 = nn.Linear(n_in, h1), nn.Linear(h1, h2), nn.Linear(h2, n_out)
        self.act, self.out = act, out

    def forward(self, s):
        return self.out(self.l3(torch.tanh(self.l2(self.act(self.l1(s))))))


class RefCritic(nn.Module):
    def __init__(self, act, n_state=2, n_action=1):
        super().__init__()
        self.l1 = nn.Linear(n_state, 20)
        self.l2 = nn.Linear(20, 10)  # W2, b2: the penalised layer
        self.la = nn.Linear(n_action, 10, bias=False)  # the action joins after the first hidden layer
        self.l3 = nn.Linear(10, 1)
        self.act = act

    def forward(self, s, a):
        return self.l3(torch.tanh(self.l2(self.act(self.l1(s))) + self.la(a)))


def load_reference(agent: DDPG, b: int):
    """Plain modules holding learner ``b``'s current parameters."""
    s = agent.s
    act = nn.functional.relu if s.activation == "relu" else nn.functional.softplus
    out = torch.tanh if s.actor_output == "tanh" else (lambda x: x)
    A1, c1, A2, c2, A3, c3 = [p[b] for p in agent.actor_params]
    actor = RefActor(A1.shape[1], A2.shape[1], act, out, agent.actor.n_in, agent.actor.n_out)
    with torch.no_grad():
        for lin, W, c in ((actor.l1, A1, c1), (actor.l2, A2, c2), (actor.l3, A3, c3)):
            lin.weight.copy_(W.T)
            lin.bias.copy_(c[0])
    return actor, ref_critic([p[b] for p in agent.critic_params], act, agent.actor.n_in, agent.actor.n_out)


def ref_critic(params, act, n_state: int = 2, n_action: int = 1) -> RefCritic:
    """A plain critic module holding one learner's critic layers ``[W1, b1, W2, Wa, b2, W3, b3]`` (internal shapes)."""
    W1, b1, W2, Wa, b2, W3, b3 = params
    critic = RefCritic(act, n_state, n_action)
    with torch.no_grad():
        critic.l1.weight.copy_(W1.T), critic.l1.bias.copy_(b1[0])
        critic.l2.weight.copy_(W2.T), critic.l2.bias.copy_(b2[0])
        critic.la.weight.copy_(Wa.T)
        critic.l3.weight.copy_(W3.T), critic.l3.bias.copy_(b3[0])
    return critic


def flat_ref(actor, critic):
    a = torch.cat([actor.l1.weight.T.flatten(), actor.l1.bias, actor.l2.weight.T.flatten(), actor.l2.bias, actor.l3.weight.T.flatten(), actor.l3.bias])
    c = torch.cat(
        [critic.l1.weight.T.flatten(), critic.l1.bias, critic.l2.weight.T.flatten(), critic.la.weight.T.flatten(), critic.l2.bias,
         critic.l3.weight.T.flatten(), critic.l3.bias]
    )
    return a.detach(), c.detach()


def reference_optimizers(actor, critic, cfg):
    """The reference's torch.optim optimisers of actor and critic: Adam (the paper) or, with ``optimizer=sgd``,
    plain SGD (torch.optim.SGD's defaults: no momentum, dampening, weight decay or Nesterov), the same rates."""
    if cfg.optimizer == "sgd":
        return torch.optim.SGD(actor.parameters(), lr=cfg.actor_lr), torch.optim.SGD(critic.parameters(), lr=cfg.critic_lr)
    return (torch.optim.Adam(actor.parameters(), lr=cfg.actor_lr, betas=cfg.adam_betas, eps=cfg.adam_eps),
            torch.optim.Adam(critic.parameters(), lr=cfg.critic_lr, betas=cfg.adam_betas, eps=cfg.adam_eps))  # fmt: skip
