"""TD3's learners on each engine (:class:`acvsdps.algos.offpolicy.Learners`): ``numba`` (default, CPU), numpy arrays
updated by :func:`acvsdps.algos.td3.kernels.td3_update`; ``torch`` (CPU or ``--device cuda``), torch tensors updated by
autograd (:meth:`TorchTD3.train`): the update's readable form, which the tests check the kernel against.  Both hold
the networks in the same flat ``[learners, parameters]`` float32 layout (:func:`acvsdps.numerics.nets.views`).  The
reference code's one Adam over both critics (TD3.py:85-87) is one Adam per critic at the same count (elementwise).
"""

from __future__ import annotations

import numpy as np
import torch

from acvsdps.algos.td3 import kernels as K
from acvsdps.numerics.engines import GEMM, NumbaLearners, TorchLearners, gradient, polyak_, split_rows
from acvsdps.numerics.nets import Controller, Critic, views

#: The flat ``[L, P]`` networks every TD3 engine holds (current and target actor and critics).
NETWORKS = ("actor_theta", "critic1_theta", "critic2_theta", "actor_target", "critic1_target", "critic2_target")


class NumbaTD3(NumbaLearners):
    """TD3 state as numpy arrays, updated by :func:`acvsdps.algos.td3.kernels.td3_update`."""

    NETWORKS, KERNEL, DRAWS = NETWORKS, staticmethod(K.td3_update), {"noise": (np.float32, 1)}

    def __init__(self, settings, actor: Controller, critic: Critic, actor_theta: torch.Tensor, critic1_theta: torch.Tensor,
                 critic2_theta: torch.Tensor, capacity: int):  # fmt: skip
        self.hold(settings, actor, critic, capacity, {"actor": actor_theta, "critic1": critic1_theta, "critic2": critic2_theta},
                  targets=("actor", "critic1", "critic2"))
        self.moments(a="actor", c1="critic1", c2="critic2")
        s = settings
        self._cfg = (
            actor.table(), critic.table(), s.terminal_mask, s.gamma, s.tau, s.actor_lr, s.critic_lr, s.adam_betas[0], s.adam_betas[1], s.adam_eps,
            s.policy_noise, s.noise_clip, s.policy_delay,
        )  # fmt: skip


class TorchTD3(TorchLearners):
    """TD3 state as torch tensors on ``device``, updated by autograd: the update's readable form."""

    NETWORKS = NETWORKS

    def __init__(self, settings, actor: Controller, critic: Critic, actor_theta: torch.Tensor, critic1_theta: torch.Tensor,
                 critic2_theta: torch.Tensor, capacity: int, device: str = "cpu"):  # fmt: skip
        nets = {"actor": actor_theta, "critic1": critic1_theta, "critic2": critic2_theta}
        self.hold(settings, actor, critic, device, capacity, nets, targets=tuple(nets))
        self.optimisers(a=("actor", settings.actor_lr), c1=("critic1", settings.critic_lr), c2=("critic2", settings.critic_lr))

    def set_steps(self, steps: int) -> None:
        # the critics step on every update, the actor on every policy_delay-th (its Adam count: total_it // d)
        super().set_steps(steps)
        self.actor_opt.t = int(steps) // self.s.policy_delay

    def train(self, batch: torch.Tensor, noise: torch.Tensor) -> None:
        """One TD3 update (sfujim/TD3 ``TD3.py``:104-152) of every learner on ``batch [L, N, width]`` with smoothing
        normals ``noise [L, N da]`` (``torch.randn_like(action)``'s layout): the clipped double-Q target, both critics, and on every ``policy_delay``-th update
        the actor through the updated critic 1 and the three soft updates.  Each loss is the sum over the learners
        of each learner's loss, so that each learner's gradient is its own."""
        c, actor, critic = self.s, self.actor, self.critic
        s, a, r, s2, goal = split_rows(batch, actor.n_in, actor.n_out)
        # target policy smoothing and the clipped double-Q target
        with torch.no_grad():
            smooth = (noise.view(s2.shape[0], s2.shape[1], -1) * c.policy_noise).clamp(-c.noise_clip, c.noise_clip)
            a2 = (actor(views(self.actor_target, actor.shapes), s2, GEMM) + smooth).clamp(-1.0, 1.0)
            q1 = critic(views(self.critic1_target, critic.shapes), s2, a2, GEMM)
            q_next = torch.minimum(q1, critic(views(self.critic2_target, critic.shapes), s2, a2, GEMM))
            y = r + c.gamma * (q_next * (1.0 - goal) if c.terminal_mask else q_next)
        # each critic: mean_N (Q_i(s, a) - y)^2 (one Adam over both in the reference code: the same arithmetic)
        for theta, opt in ((self.critic1_theta, self.critic1_opt), (self.critic2_theta, self.critic2_opt)):
            theta = theta.detach().requires_grad_()
            opt.step(gradient(((critic(views(theta, critic.shapes), s, a, GEMM) - y) ** 2).mean(1).sum(), theta))
        if self.critic1_opt.t % c.policy_delay != 0:
            return
        # delayed actor step: ascend mean_N Q1(s, mu(s)) through the updated critic 1
        theta = self.actor_theta.detach().requires_grad_()
        q = critic(views(self.critic1_theta, critic.shapes), s, actor(views(theta, actor.shapes), s, GEMM), GEMM)
        self.actor_opt.step(gradient(-q.mean(1).sum(), theta))
        # the soft target updates, only on the delayed updates (TD3.py:148-152)
        polyak_(self.critic1_target, self.critic1_theta, c.tau)
        polyak_(self.critic2_target, self.critic2_theta, c.tau)
        polyak_(self.actor_target, self.actor_theta, c.tau)
