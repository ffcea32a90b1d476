"""A toy off-policy algorithm registered from outside the package (issues 18, 31): DDPG's actor and critic trained
by plain SGD, with hard target updates (the targets copied every ``target_every`` updates) instead of Polyak
averaging, on both engines: the update written once for speed (a numba kernel composed of
:mod:`acvsdps.numerics.blocks`) and once for reading (autograd on the torch engine, which the tests check it against).

One module - its settings, its two forms, its entry - and no edit of acvsdps: the family
(:mod:`acvsdps.algos.offpolicy`) gives it the step loop, the replay rule, exploration noise, exact counts, records,
evaluations, divergence checks, checkpoints, the engines' update loops and the kernels' warm-up.  Importing it
registers it, as a plug-in would (``ACVSDPS_PLUGINS=toy_offpolicy``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import torch
from numba import njit

from acvsdps.algos.offpolicy import OffPolicy
from acvsdps.algos.settings import OFFPOLICY_RANGES, OffPolicySettings, offpolicy_entry
from acvsdps.core import rng as rngs
from acvsdps.core.ranges import OUTPUT, integer
from acvsdps.numerics.blocks import BN_OFF, T_IN, T_OUT, batch_scratch, critic_grad, dpg_grad, gather, no_norm, scratch, td_target
from acvsdps.numerics.engines import GEMM, NumbaLearners, TorchLearners, gradient, split_rows
from acvsdps.numerics.kernels import F32, ONE, ZERO, sgd
from acvsdps.numerics.nets import Controller, Critic, flatten, views


@dataclass(frozen=True)
class HardTargetSettings(OffPolicySettings):
    """The family's settings (``tau``, ``adam_*``: unused) at a toy's sizes, and its own."""

    RANGES: ClassVar = {**OFFPOLICY_RANGES, "target_every": (integer(1), "a positive integer (updates between two copies of the targets)"),
                        "actor_output": OUTPUT}  # fmt: skip
    optimizer: ClassVar[str] = "sgd"  # the torch engine's optimisers: plain SGD at actor_lr, critic_lr
    batch_size: int = 16
    buffer_size: int = 5000
    buffer_keep: int = 500
    learning_starts: int = 50
    critic_lr: float = 0.01
    critic_hidden: tuple[int, ...] = (8, 4)
    target_every: int = 25
    """The targets are copied from the networks every this many updates."""
    actor_output: str = "tanh"


NETWORKS = ("actor_theta", "critic_theta", "actor_target", "critic_target")


@njit(cache=True, error_model="numpy")
def hard_target_update(actor, critic, actor_t, critic_t, m_a, v_a, m_c, v_c, t0, n_updates, buffer, idx, Ta, Tc, terminal_mask, gamma,
                       lr_a, lr_c, target_every):  # fmt: skip
    """``n_updates`` updates of every learner (the moments: SGD's, unused): y = r + gamma Q'(s', mu'(s')), SGD on the critic's
    mean_N (Q(s, a) - y)^2, then on the actor's -mean_N Q(s, mu(s)) through the updated critic; the targets copied
    after every ``target_every``-th update."""
    N = idx.shape[1] // n_updates
    ds, da = Ta[0, T_IN], Ta[Ta.shape[0] - 1, T_OUT]
    S, S2, W, V = batch_scratch(ds, da, N, 3, 3)
    A, API, DA, R, Dn, Y = W[0], W[1], W[2], V[0], V[1], V[2]
    Za, Ha, Da = scratch(Ta, N)
    Zc, Hc, Dc = scratch(Tc, N)
    none = no_norm()  # no batch normalization
    gc, ga = np.empty(critic.shape[1], F32), np.empty(actor.shape[1], F32)
    for l in range(actor.shape[0]):
        for k in range(n_updates):
            gather(buffer[l], idx, l, k, N, S, A, R, Dn, S2)
            td_target(actor_t[l], Ta, critic_t[l], Tc, S2, R, Dn, Y, Za, Ha, Zc, Hc, API, N, F32(gamma), terminal_mask, none, none, BN_OFF, ZERO,
                      ZERO)  # fmt: skip
            critic_grad(critic[l], Tc, S, A, Y, Zc, Hc, Dc, gc, N, F32(2.0 / N), ZERO, none, BN_OFF, ZERO, ZERO)
            sgd(critic[l], gc, F32(lr_c))
            dpg_grad(actor[l], Ta, critic[l], Tc, S, Za, Ha, Da, Zc, Hc, Dc, API, DA, ga, N, False, -ONE, ONE, F32(-1.0 / N), none, none, BN_OFF,
                     ZERO, ZERO)  # fmt: skip
            sgd(actor[l], ga, F32(lr_a))
            if (t0 + k + 1) % target_every == 0:  # the different target update: a hard copy
                actor_t[l, :] = actor[l]
                critic_t[l, :] = critic[l]


class NumbaHardTarget(NumbaLearners):
    NETWORKS, KERNEL = NETWORKS, staticmethod(hard_target_update)

    def __init__(self, s, actor: Controller, critic: Critic, actor_theta: torch.Tensor, critic_theta: torch.Tensor, capacity: int):
        self.hold(s, actor, critic, capacity, {"actor": actor_theta, "critic": critic_theta}, targets=("actor", "critic"))
        self.moments(a="actor", c="critic")  # SGD's: zeros, as the torch engine's TorchSGD keeps them
        self._cfg = (actor.table(), critic.table(), s.terminal_mask, s.gamma, s.actor_lr, s.critic_lr, s.target_every)


class TorchHardTarget(TorchLearners):
    NETWORKS = NETWORKS

    def __init__(self, s, actor: Controller, critic: Critic, actor_theta: torch.Tensor, critic_theta: torch.Tensor, capacity: int, device: str = "cpu"):
        self.hold(s, actor, critic, device, capacity, {"actor": actor_theta, "critic": critic_theta}, targets=("actor", "critic"))
        self.optimisers(a=("actor", s.actor_lr), c=("critic", s.critic_lr))

    def train(self, batch: torch.Tensor) -> None:
        """One update of every learner on ``batch [L, N, width]``, each loss summed over the learners."""
        c, actor, critic = self.s, self.actor, self.critic
        s, a, r, s2, goal = split_rows(batch, actor.n_in, actor.n_out)
        y = self.td_target(s2, r, goal)
        theta = self.critic_theta.detach().requires_grad_()
        self.critic_opt.step(gradient(((critic(views(theta, critic.shapes), s, a, GEMM) - y) ** 2).mean(1).sum(), theta))
        theta = self.actor_theta.detach().requires_grad_()
        q = critic(views(self.critic_theta, critic.shapes), s, actor(views(theta, actor.shapes), s, GEMM), GEMM)
        self.actor_opt.step(gradient(-q.mean(1).sum(), theta))
        if self.critic_opt.t % c.target_every == 0:  # the different target update: a hard copy
            self.actor_target.copy_(self.actor_theta)
            self.critic_target.copy_(self.critic_theta)


class HardTargetDDPG(OffPolicy):
    def make_learners(self, n_obs: int, n_act: int, capacity: int):
        s = self.s
        self.actor = Controller(self.spec.hidden, s.activation, s.actor_output, n_obs, n_act, later=s.later_activation)
        self.critic = Critic(s.critic_hidden, s.activation, n_obs, n_act, s.critic_action, later=s.later_activation)
        gens = [rngs.torch_generator(seed, "init") for seed in self.seeds]
        actor_theta, critic_theta = flatten(self.actor.init(gens)), flatten(self.critic.init(gens))
        return self.learners(NumbaHardTarget, TorchHardTarget, s, self.actor, self.critic, actor_theta, critic_theta, capacity)


TOY_OFFPOLICY = offpolicy_entry("toy_offpolicy", "ToyOffPolicy", HardTargetSettings, "toy_offpolicy:HardTargetDDPG", terminal_mask_default="off",
                                default_budget=2000)  # fmt: skip
