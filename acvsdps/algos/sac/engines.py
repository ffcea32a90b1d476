"""SAC's learners (:class:`acvsdps.algos.offpolicy.Learners`) on each engine: the policy (the controller preset as
its mean, and a log-std head), the twin critics and their targets, the temperature, the Adam moments of each, the
replay buffers, and the update.

``numba`` (default, CPU)
    numpy arrays updated by :func:`acvsdps.algos.sac.kernels.sac_update` (one call: all the updates of a step,
    every learner).
``torch`` (CPU or ``--device cuda``)
    torch tensors with a leading learner dimension, updated by autograd (:meth:`TorchSAC.train`, in the order of
    Stable-Baselines3's ``SAC.train``): the update's readable form, which the tests check the numba kernel against.

Both hold the arrays of :data:`NETWORKS` and the Adam moments in the same flat ``[learners, parameters]`` float32 layout.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from acvsdps.algos.sac import kernels as K
from acvsdps.numerics.engines import FTZ, GEMM, NumbaLearners, TorchLearners, gradient, polyak_, split_rows
from acvsdps.numerics.nets import Controller, Critic, affine, gemm, softplus, views

#: The flat ``[L, P]`` arrays of a SAC learner: the policy's controller (its mean, pre-squash; ``tanh`` of it is the
#: noise-free action) and log-std head, the twin critics (critic 1 then critic 2 in one row) and their targets, log alpha.
NETWORKS = ("actor_theta", "log_std_theta", "critic_theta", "critic_target", "log_alpha")


class NumbaSAC(NumbaLearners):
    """SAC state as numpy arrays, updated by :func:`acvsdps.algos.sac.kernels.sac_update`."""

    NETWORKS, KERNEL, DRAWS = NETWORKS, staticmethod(K.sac_update), {"eps": (np.float64, 2)}

    def __init__(self, settings, actor: Controller, critic: Critic, actor_theta: torch.Tensor, log_std_theta: torch.Tensor,
                 critic_theta: torch.Tensor, capacity: int):  # fmt: skip
        s = settings  # the critics: [L, 2 Pc], critic 1 | critic 2
        self.hold(settings, actor, critic, capacity, {"actor": actor_theta, "log_std": log_std_theta, "critic": critic_theta}, targets=("critic",))
        # SB3 sac.py:192: log_ent_coef = log(ones(1) * init_value), in float32
        self.log_alpha = np.full((len(self.actor_theta), 1), np.log(np.float32(s.init_alpha)), dtype=np.float32)
        self.moments(a="actor", h="log_std", c="critic", al="log_alpha")
        self.target_entropy = s.entropy_target(actor.n_out)
        self.table = actor.table()
        self._cfg = (
            self.table, critic.table(), s.terminal_mask, s.gamma, s.tau, s.target_update_interval,
            s.actor_lr, s.critic_lr, s.alpha_lr, s.adam_betas[0], s.adam_betas[1], s.adam_eps,
            float(s.log_std_bounds[0]), float(s.log_std_bounds[1]), self.target_entropy,
        )  # fmt: skip

    def sample(self, obs: np.ndarray, eps: np.ndarray) -> np.ndarray:
        """The policy's samples ``[L, da]`` (float64) for observations ``[L, ds]`` and standard normals ``eps [L, da]``."""
        obs = np.ascontiguousarray(np.asarray(obs, dtype=np.float64).reshape(len(self.actor_theta), self.actor.n_in))
        lo, hi = self.s.log_std_bounds
        with FTZ:
            return K.sac_sample(self.actor_theta, self.log_std_theta, obs, np.ascontiguousarray(eps, dtype=np.float64), self.table, float(lo), float(hi))


class TorchSAC(TorchLearners):
    """SAC state as torch tensors on ``device``, updated by autograd: the update's readable form."""

    NETWORKS = NETWORKS

    def __init__(self, settings, actor: Controller, critic: Critic, actor_theta: torch.Tensor, log_std_theta: torch.Tensor,
                 critic_theta: torch.Tensor, capacity: int, device: str = "cpu"):  # fmt: skip
        s = settings  # the critics: [L, 2 Pc], critic 1 | critic 2
        self.hold(settings, actor, critic, device, capacity, {"actor": actor_theta, "log_std": log_std_theta, "critic": critic_theta}, targets=("critic",))
        L = self.actor_theta.shape[0]
        # SB3 sac.py:192: log_ent_coef = log(ones(1) * init_value), in float32
        self.log_alpha = torch.full((L, 1), float(np.log(np.float32(s.init_alpha))), dtype=torch.float32, device=self.device)
        # the policy's layers and its log-std head: one Adam over the policy's parameters in SB3 (elementwise: the same)
        self.optimisers(a=("actor", s.actor_lr), h=("log_std", s.actor_lr), c=("critic", s.critic_lr), al=("log_alpha", s.alpha_lr))
        self.target_entropy = s.entropy_target(actor.n_out)
        self.head_shapes = [(actor.hidden[-1], actor.n_out), (1, actor.n_out)]

    def sample(self, obs: np.ndarray, eps: np.ndarray) -> np.ndarray:
        """The policy's samples ``[L, da]`` (float64) for observations ``[L, ds]`` and standard normals ``eps [L, da]``
        (its layers as the noise-free policy's, so that ``eps = 0`` gives the noise-free action)."""
        with torch.no_grad():
            s = torch.from_numpy(np.ascontiguousarray(obs, dtype=np.float32)).to(self.device).view(len(self.actor_theta), 1, -1)
            e = torch.from_numpy(np.ascontiguousarray(eps, dtype=np.float32)).to(self.device).view(len(self.actor_theta), 1, -1)
            a, _ = self.squashed(self.actor_theta, self.log_std_theta, s, e, products="fixed")
            return a[:, 0].to(torch.float64).cpu().numpy()

    def squashed(self, actor_theta: torch.Tensor, head_theta: torch.Tensor, s: torch.Tensor, eps: torch.Tensor, products: str = GEMM):
        """The reparameterised sample ``a = tanh(u)``, ``u = m(s) + exp(l(s)) eps`` (``l`` clipped to the bounds), and
        ``log pi(a|s) [L, N, 1]``: the Gaussian's log-density at ``u`` (whose standardised value is ``eps``) less
        ``log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u))`` (TensorFlow Probability's stable form)."""
        params = views(actor_theta, self.actor.shapes)
        h = self.actor.trunk(params, s, products)  # the last hidden layer: both heads read it
        dense = gemm if products == GEMM else affine
        W, b = views(head_theta, self.head_shapes)
        mean = dense(h, params[-2], params[-1])
        log_std = dense(h, W, b).clamp(*self.s.log_std_bounds)
        u = mean + log_std.exp() * eps
        gaussian = -0.5 * eps * eps - log_std - 0.5 * math.log(2.0 * math.pi)
        logp = (gaussian - 2.0 * (math.log(2.0) - u - softplus(-2.0 * u))).sum(-1, keepdim=True)
        return torch.tanh(u), logp

    def train(self, batch: torch.Tensor, eps: torch.Tensor) -> None:
        """One SAC update of every learner on ``batch [L, N, width]`` (Stable-Baselines3 2.9.2 ``SAC.train``, lines
        229-296), ``eps [L, 2 N da]`` the normals of ``a ~ pi(s)`` (the first ``N da``: sample ``n``, dimension ``j`` at
        ``n da + j``), then of ``a' ~ pi(s')``.  Each loss is the sum over the learners of each learner's loss, so that
        each learner's gradient is its own."""
        c, critic = self.s, self.critic
        s, a, r, s2, goal = split_rows(batch, self.actor.n_in, self.actor.n_out)
        eps, eps_next = eps.view(s.shape[0], 2, s.shape[1], -1).unbind(1)
        P = critic.n_params

        def q_values(theta, states, actions):  # [L, N, 2]: both critics (critic 1 then critic 2 in one flat row)
            return torch.cat([critic(views(theta[:, i * P : (i + 1) * P], critic.shapes), states, actions, GEMM) for i in (0, 1)], -1)

        actor_theta, head_theta = self.actor_theta.detach().requires_grad_(), self.log_std_theta.detach().requires_grad_()
        a_pi, logp = self.squashed(actor_theta, head_theta, s, eps)  # line 230
        alpha = self.log_alpha.exp().view(-1, 1, 1)  # before this update's temperature step (line 238)
        # temperature: -mean_N log_alpha (log pi(a|s) + target_entropy)  (lines 240-252)
        log_alpha = self.log_alpha.detach().requires_grad_()
        alpha_loss = -(log_alpha.view(-1, 1, 1) * (logp.detach() + self.target_entropy)).mean(1).sum()
        self.log_alpha_opt.step(gradient(alpha_loss, log_alpha))
        # the target  y = r + gamma (1 - done) (min_i Q_i'(s', a') - alpha log pi(a'|s')),  a' ~ pi(s')  (lines 254-263)
        with torch.no_grad():
            a2, logp2 = self.squashed(self.actor_theta, self.log_std_theta, s2, eps_next)
            v = q_values(self.critic_target, s2, a2).min(-1, keepdim=True).values - alpha * logp2
            y = r + c.gamma * (v * (1.0 - goal) if c.terminal_mask else v)
        # critics: 0.5 sum_i mean_N (Q_i(s, a) - y)^2  (lines 267-277)
        theta = self.critic_theta.detach().requires_grad_()
        self.critic_opt.step(gradient(0.5 * ((q_values(theta, s, a) - y) ** 2).mean(1).sum(), theta))
        # policy: mean_N (alpha log pi(a|s) - min_i Q_i(s, a)) through the critics as they are after their step  (lines 282-290)
        q_pi = q_values(self.critic_theta, s, a_pi).min(-1, keepdim=True).values  # torch.min: the first critic on a tie
        g_actor, g_head = torch.autograd.grad((alpha * logp - q_pi).mean(1).sum(), (actor_theta, head_theta))
        self.actor_opt.step(g_actor)
        self.log_std_opt.step(g_head)
        if (self.critic_opt.t - 1) % c.target_update_interval == 0:  # softlearning: iteration % target_update_interval == 0
            polyak_(self.critic_target, self.critic_theta, c.tau)
