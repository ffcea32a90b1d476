"""DDPG's learners on each engine (:class:`acvsdps.algos.offpolicy.Learners`): the networks, targets, Adam
moments and replay buffers of every learner, and the update (Adam, or plain SGD with ``optimizer=sgd``: then
the moments are kept, zeros, so that the state and the checkpoints have one layout).

``numba`` (default, CPU)
    numpy arrays updated by :func:`acvsdps.algos.ddpg.kernels.ddpg_update` (one call: all the updates of
    a step, every learner).
    With ``batch_norm=true``: the same kernel in its normalised mode, the normalisation's
    state in ``extra_state`` (:data:`BN_STATE`), and the policy the actors with their normalisation folded in
    (:meth:`NumbaDDPG.controller_theta`; ``docs/deviations.md`` 77-80).
``torch`` (CPU or ``--device cuda``)
    torch tensors with a leading learner dimension, updated by autograd (:meth:`TorchDDPG.train`: the losses,
    their gradients, the optimiser steps, as Stable-Baselines3's ``train()``), the layers batched matrix products
    over the learners (:func:`acvsdps.numerics.nets.gemm`): the update's readable form, which the tests check the
    numba kernel against.  No batch normalization and no ``actor_update=cem`` (refused).

Both hold the networks in the same flat ``[learners, parameters]`` float32 layout (:func:`acvsdps.numerics.nets.views`).
"""

from __future__ import annotations

import numpy as np
import torch

from acvsdps.algos.ddpg import kernels as K
from acvsdps.numerics import kernels as NK
from acvsdps.numerics.engines import FTZ, GEMM, NumbaLearners, NumbaPolicy, TorchLearners, gradient, minibatches, polyak_, split_rows
from acvsdps.numerics.nets import Controller, Critic, views

#: The flat ``[L, P]`` networks every DDPG engine holds (current and target actor and critic); with the Adam
#: moments of actor and critic (``m_a v_a m_c v_c``, :meth:`NumbaLearners.moments`) the learner's state but the
#: replay buffer and the update count.
NETWORKS = ("actor_theta", "critic_theta", "actor_target", "critic_target")
#: ``batch_norm=true`` (numba engine): the normalisation's state, each ``[L, 2U]`` (``U`` normalised units of the
#: network: actor ``obs + h1 + h2``, critic ``obs + c1``), in the engine's ``extra_state`` (checkpointed with the
#: rest): ``bn_*`` ``[gamma | beta]`` and their targets ``bn_*_t``, their Adam moments ``m_bn_*``, ``v_bn_*``,
#: and the running statistics ``st_*`` ``[mean | var]`` and the targets' ``st_*_t``.
BN_STATE = ("bn_a", "bn_c", "bn_a_t", "bn_c_t", "st_a", "st_c", "st_a_t", "st_c_t", "m_bn_a", "v_bn_a", "m_bn_c", "v_bn_c")
#: Batch normalization's constants: torch.nn.BatchNorm1d's defaults (eps added to the variance; the running
#: statistics' weight of each minibatch, ``r <- (1 - m) r + m x``), which lasagne's (rllab's) alpha = 0.1 shares.
BN_EPS = 1e-5
BN_MOMENTUM = 0.1


class NumbaDDPG(NumbaLearners):
    """DDPG state as numpy arrays, updated by :func:`acvsdps.algos.ddpg.kernels.ddpg_update`."""

    NETWORKS = NETWORKS

    def __init__(self, settings, actor: Controller, critic: Critic, actor_theta: torch.Tensor, critic_theta: torch.Tensor, capacity: int):
        self.hold(settings, actor, critic, capacity, {"actor": actor_theta, "critic": critic_theta}, targets=("actor", "critic"))
        self.moments(a="actor", c="critic")
        L = self.actor_theta.shape[0]
        s = settings
        self.batch_norm = bool(getattr(s, "batch_norm", False))
        #: the networks' tables (:func:`acvsdps.numerics.kernels.table`), with batch normalization when it is on
        self.actor_table, self.critic_table = actor.table(self.batch_norm), critic.table(self.batch_norm)
        self._cfg = (
            self.actor_table, self.critic_table, s.inverting_gradients, float(s.invert_bounds[0]), float(s.invert_bounds[1]), s.terminal_mask,
            s.gamma, s.tau, s.critic_l2, s.actor_lr, s.critic_lr, s.adam_betas[0], s.adam_betas[1], s.adam_eps,
            s.optimizer == "sgd", s.actor_update == "gradient", self.batch_norm, BN_EPS, BN_MOMENTUM,
        )  # fmt: skip
        #: ``actor_update=cem``: the actor's gradient-free search (:class:`acvsdps.algos.actor_search.ActorSearch`,
        #: set by the backend), one generation after each critic update; its distributions in ``extra_state``
        self.search = None
        self.extra_state: dict[str, np.ndarray] = {}
        self._bn_args = (np.zeros((L, 0), np.float32),) * len(BN_STATE)
        if self.batch_norm:
            self._init_batch_norm()

    def _init_batch_norm(self) -> None:
        """``batch_norm=true``: gammas 1, betas 0, running means 0 and variances 1 (torch.nn.BatchNorm1d's and
        lasagne's initial values), the targets copies, the moments zeros; the normalised layers' biases (the actor's
        hidden layers', the critic's before the action joins) set to zero and held there (beta replaces them: Ioffe &
        Szegedy 2015 section 3.2, lasagne's ``batch_norm`` removes them).  The policy acts as the folded controller
        (:meth:`controller_theta`)."""
        L = self.actor_theta.shape[0]
        x = self.extra_state
        nets = (("a", self.actor_table, (self.actor_theta, self.actor_target)), ("c", self.critic_table, (self.critic_theta, self.critic_target)))
        for net, t, thetas in nets:
            for theta in thetas:
                for row in t[t[:, NK.T_BN] == 1]:
                    theta[:, row[NK.T_B] : row[NK.T_B] + row[NK.T_OUT]] = 0.0
            U = NK.table_units(t)
            ones_zeros = np.concatenate([np.ones((L, U), np.float32), np.zeros((L, U), np.float32)], axis=1)
            x[f"bn_{net}"], x[f"bn_{net}_t"] = ones_zeros.copy(), ones_zeros.copy()
            x[f"st_{net}"], x[f"st_{net}_t"] = ones_zeros[:, ::-1].copy(), ones_zeros[:, ::-1].copy()  # [mean 0 | var 1]
            x[f"m_bn_{net}"], x[f"v_bn_{net}"] = np.zeros((L, 2 * U), np.float32), np.zeros((L, 2 * U), np.float32)
        self._bn_args = tuple(x[k] for k in BN_STATE)  # in ddpg_update's order
        self._folded = np.empty_like(self.actor_theta)
        self._bn_policy = NumbaPolicy(self.actor, self._folded)  # shares memory with the folded controllers

    def controller_theta(self) -> np.ndarray:
        """``[L, P]`` float32, internal layout: the controllers the learners act with (noise-free actions, evaluations,
        tests, ``final_params``): the current actors, or with ``batch_norm`` the current actors with their batch
        normalization in inference mode folded into their affine layers (:func:`acvsdps.numerics.kernels.fold_bn_actor`,
        made afresh at every call, so that it follows every change of the state: updates, restores)."""
        if not self.batch_norm:
            return self.actor_theta
        x = self.extra_state
        NK.fold_bn_actor(self.actor_theta, x["bn_a"], x["st_a"], self._folded, self.actor_table, float(np.float32(BN_EPS)))
        return self._folded

    @property
    def policy(self) -> NumbaPolicy:
        """The current actors as a compiled policy (with ``batch_norm``, the folded controllers, refolded now)."""
        if self.batch_norm:
            self.controller_theta()
            return self._bn_policy
        return self._policy

    @policy.setter
    def policy(self, value: NumbaPolicy) -> None:
        self._policy = value

    def update(self, idx: np.ndarray, n_updates: int, buffer: np.ndarray | None = None) -> None:
        """``n_updates`` full updates per learner; minibatch ``k`` is ``buffer[l, idx[l, kN:(k+1)N]]``."""
        buf = self.buffer if buffer is None else buffer
        idx = np.ascontiguousarray(idx, dtype=np.int64)
        with FTZ:
            if self.search is None:
                K.ddpg_update(self.actor_theta, self.critic_theta, self.actor_target, self.critic_target, self.m_a, self.v_a,
                              self.m_c, self.v_c, *self._bn_args, self.steps, n_updates, buf, idx, *self._cfg)  # fmt: skip
            else:  # each update: the critic's step (the kernel, the actor left alone), then the actor's search on the updated critic
                N = idx.shape[1] // n_updates
                for k in range(n_updates):
                    part = np.ascontiguousarray(idx[:, k * N : (k + 1) * N])
                    K.ddpg_update(self.actor_theta, self.critic_theta, self.actor_target, self.critic_target, self.m_a, self.v_a,
                                  self.m_c, self.v_c, *self._bn_args, self.steps + k, 1, buf, part, *self._cfg)  # fmt: skip
                    self.search.step(part, buf)
        self.steps += n_updates

    def state_arrays(self) -> dict[str, np.ndarray]:
        return {**super().state_arrays(), **self.extra_state}


class TorchDDPG(TorchLearners):
    """DDPG state as torch tensors on ``device``, updated by autograd: the update's readable form."""

    NETWORKS = NETWORKS

    def __init__(self, settings, actor: Controller, critic: Critic, actor_theta: torch.Tensor, critic_theta: torch.Tensor, capacity: int, device: str = "cpu"):
        self.hold(settings, actor, critic, device, capacity, {"actor": actor_theta, "critic": critic_theta}, targets=("actor", "critic"))
        self.optimisers(a=("actor", settings.actor_lr), c=("critic", settings.critic_lr))

    def update(self, idx: np.ndarray, n_updates: int, buffer: torch.Tensor | None = None) -> None:
        with FTZ:
            for batch in minibatches(self, idx, n_updates, buffer):
                self.train(batch)

    def train(self, batch: torch.Tensor) -> None:
        """One DDPG update of every learner on its minibatch ``batch [L, N, width]`` (spec §3).  Each loss is the sum
        over the learners of each learner's loss, so that each learner's gradient is its own."""
        c, actor, critic = self.s, self.actor, self.critic
        s, a, r, s2, goal = split_rows(batch, actor.n_in, actor.n_out)
        # the target  y = r + gamma Q'(s', mu'(s'))  (times 1 - goal with the terminal mask; TorchLearners.td_target)
        y = self.td_target(s2, r, goal)
        # critic: mean_N (Q(s, a) - y)^2 + l2 (|W2|^2 + |b2|^2)
        theta = self.critic_theta.detach().requires_grad_()
        params = views(theta, critic.shapes)
        W2, b2 = (params[k] for k in critic.penalised)
        loss = ((critic(params, s, a, GEMM) - y) ** 2).mean(1).sum() + c.critic_l2 * (W2.square().sum() + b2.square().sum())
        self.critic_opt.step(gradient(loss, theta))
        # actor: ascend mean_N Q(s, mu(s)) through the updated critic (the deterministic policy gradient)
        theta = self.actor_theta.detach().requires_grad_()
        a_pi = actor(views(theta, actor.shapes), s, GEMM)
        q = critic(views(self.critic_theta, critic.shapes), s, a_pi, GEMM)
        if c.inverting_gradients:  # Hausknecht & Stone: dQ/da scaled by the room left towards the bound it pushes to
            dq_da = gradient(q.sum(), a_pi, retain_graph=True)
            lo, hi = c.invert_bounds
            room = torch.where(dq_da > 0, (hi - a_pi.detach()) / (hi - lo), (a_pi.detach() - lo) / (hi - lo))
            g = gradient(a_pi, theta, grad_outputs=dq_da * room * (-1.0 / s.shape[1]))
        else:
            g = gradient(-q.mean(1).sum(), theta)
        self.actor_opt.step(g)
        # theta' <- (1 - tau) theta' + tau theta, for both targets
        polyak_(self.actor_target, self.actor_theta, c.tau)
        polyak_(self.critic_target, self.critic_theta, c.tau)
