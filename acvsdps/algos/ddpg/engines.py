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
    numba kernel against; with ``batch_norm=true`` its networks normalised (:class:`acvsdps.numerics.nets.Norm`) and
    the policy the folded actors, as the numba engine's.  No ``actor_update=cem`` (refused).

Both hold the networks in the same flat ``[learners, parameters]`` float32 layout (:func:`acvsdps.numerics.nets.views`).
"""

from __future__ import annotations

import numpy as np
import torch

from acvsdps.algos.ddpg import kernels as K
from acvsdps.numerics import kernels as NK
from acvsdps.numerics.engines import FTZ, GEMM, NumbaLearners, NumbaPolicy, TorchLearners, TorchPolicy, gradient, minibatches, optimiser, polyak_, split_rows
from acvsdps.numerics.nets import Controller, Critic, Norm, views

#: The flat ``[L, P]`` networks every DDPG engine holds (current and target actor and critic); with the Adam
#: moments of actor and critic (``m_a v_a m_c v_c``, :meth:`NumbaLearners.moments`) the learner's state but the
#: replay buffer and the update count.
NETWORKS = ("actor_theta", "critic_theta", "actor_target", "critic_target")
#: ``batch_norm=true`` (both engines): the normalisation's state, each ``[L, 2U]`` (``U`` normalised units of the
#: network: actor ``obs + h1 + h2``, critic ``obs + c1``), in the engine's ``extra_state`` (checkpointed with the
#: rest): ``bn_*`` ``[gamma | beta]`` and their targets ``bn_*_t``, their Adam moments ``m_bn_*``, ``v_bn_*``,
#: and the running statistics ``st_*`` ``[mean | var]`` and the targets' ``st_*_t``.
BN_STATE = ("bn_a", "bn_c", "bn_a_t", "bn_c_t", "st_a", "st_c", "st_a_t", "st_c_t", "m_bn_a", "v_bn_a", "m_bn_c", "v_bn_c")
#: Batch normalization's constants: torch.nn.BatchNorm1d's defaults (eps added to the variance; the running
#: statistics' weight of each minibatch, ``r <- (1 - m) r + m x``), which lasagne's (rllab's) alpha = 0.1 shares.
BN_EPS = 1e-5
BN_MOMENTUM = 0.1


def batch_norm_state(actor_table: np.ndarray, critic_table: np.ndarray, *thetas) -> dict[str, np.ndarray]:
    """``batch_norm=true``'s initial state (:data:`BN_STATE`, numpy, both engines): gammas 1, betas 0, running means 0
    and variances 1 (torch.nn.BatchNorm1d's and lasagne's initial values), the targets' copies, the moments zeros.
    The normalised layers' biases in ``thetas`` (the actor, its target, the critic, its target: ``[L, P]``, numpy or
    torch) are set to zero, where the update holds them: beta replaces them (Ioffe & Szegedy 2015 section 3.2,
    lasagne's ``batch_norm`` removes them)."""
    L = thetas[0].shape[0]
    x = {}
    for (net, t), pair in zip((("a", actor_table), ("c", critic_table)), (thetas[:2], thetas[2:])):
        flat = held_at_zero(t, pair[0].shape[1])[0]
        for theta in pair:
            theta[:, flat] = 0.0
        U = NK.table_units(t)
        ones_zeros = np.concatenate([np.ones((L, U), np.float32), np.zeros((L, U), np.float32)], axis=1)
        x[f"bn_{net}"], x[f"bn_{net}_t"] = ones_zeros.copy(), ones_zeros.copy()
        x[f"st_{net}"], x[f"st_{net}_t"] = ones_zeros[:, ::-1].copy(), ones_zeros[:, ::-1].copy()  # [mean 0 | var 1]
        x[f"m_bn_{net}"], x[f"v_bn_{net}"] = np.zeros((L, 2 * U), np.float32), np.zeros((L, 2 * U), np.float32)
    return {k: x[k] for k in BN_STATE}


def fold(table: np.ndarray, theta: np.ndarray, bn: np.ndarray, st: np.ndarray, out: np.ndarray) -> np.ndarray:
    """``out``: the actors ``theta [L, P]`` with their normalization in inference mode folded into their layers
    (:func:`acvsdps.numerics.kernels.fold_bn_actor`), the controllers either engine acts with."""
    NK.fold_bn_actor(theta, bn, st, out, table, float(np.float32(BN_EPS)))
    return out


def held_at_zero(table: np.ndarray, n_params: int) -> tuple[np.ndarray, np.ndarray]:
    """``batch_norm=true``: the entries of a network's flat vector ``[P]`` (its normalised layers' biases) and of its
    ``[gamma | beta]`` (the input's betas: the next layer's normalization removes any shift of the input) that the
    update holds at zero (their gradients written 0), as boolean masks."""
    flat, bn = np.zeros(n_params, bool), np.zeros(2 * NK.table_units(table), bool)
    for row in table[table[:, NK.T_BN] == 1]:
        flat[row[NK.T_B] : row[NK.T_B] + row[NK.T_OUT]] = True
    bn[bn.shape[0] // 2 : bn.shape[0] // 2 + table[0, NK.T_IN]] = True
    return flat, bn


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
        """``batch_norm=true``: :func:`batch_norm_state` (the normalised layers' biases zeroed, held there by the
        kernel); the policy acts as the folded controller (:meth:`controller_theta`)."""
        self.extra_state = batch_norm_state(self.actor_table, self.critic_table, self.actor_theta, self.actor_target, self.critic_theta,
                                            self.critic_target)  # fmt: skip
        self._bn_args = tuple(self.extra_state[k] for k in BN_STATE)  # in ddpg_update's order
        self._folded = np.empty_like(self.actor_theta)
        self._bn_policy = NumbaPolicy(self.actor, self._folded)  # shares memory with the folded controllers

    def controller_theta(self) -> np.ndarray:
        """``[L, P]`` float32, internal layout: the controllers the learners act with (noise-free actions, evaluations,
        tests, ``final_params``): the current actors, or with ``batch_norm`` the current actors with their batch
        normalization in inference mode folded into their affine layers (:func:`acvsdps.numerics.kernels.fold_bn_actor`,
        made afresh at every call, so that it follows every change of the state: updates, restores)."""
        if not self.batch_norm:
            return self.actor_theta
        return fold(self.actor_table, self.actor_theta, self.extra_state["bn_a"], self.extra_state["st_a"], self._folded)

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

    def update(self, idx: np.ndarray, n_updates: int, buffer: np.ndarray | None = None, **draws: np.ndarray) -> None:
        """``n_updates`` full updates per learner; minibatch ``k`` is ``buffer[l, idx[l, kN:(k+1)N]]``.  DDPG draws
        nothing (a draw given is refused, as the family's :meth:`checked` refuses any it does not take)."""
        buf = self.buffer if buffer is None else buffer
        idx = self.checked(idx, n_updates, draws)[0]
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
        self.batch_norm = bool(getattr(settings, "batch_norm", False))
        #: ``batch_norm=true``: :data:`BN_STATE`'s tensors but the moments (the optimisers ``bn_a``, ``bn_c`` hold those)
        self.bn: dict[str, torch.Tensor] = {}
        if self.batch_norm:
            self.actor_table, self.critic_table = actor.table(True), critic.table(True)
            init = batch_norm_state(self.actor_table, self.critic_table, self.actor_theta, self.actor_target, self.critic_theta, self.critic_target)
            self.bn = {k: torch.from_numpy(v).to(self.device) for k, v in init.items() if not k.startswith(("m_", "v_"))}
            self.opts["bn_a"] = optimiser(settings, self.bn["bn_a"], settings.actor_lr)
            self.opts["bn_c"] = optimiser(settings, self.bn["bn_c"], settings.critic_lr)
            masks = [held_at_zero(self.actor_table, actor.n_params), held_at_zero(self.critic_table, critic.n_params)]
            self.zero = {net: [torch.from_numpy(m).to(self.device) for m in pair] for net, pair in zip("ac", masks)}  # [flat, bn]

    def norm(self, net: str, target: bool, train: bool, gb: torch.Tensor | None = None) -> Norm | None:
        """The batch normalization of network ``net`` (``"a"``, ``"c"``; its target's with ``target``), in training or
        inference mode, on the gammas and betas ``gb`` (the leaves being learnt) or its own (None without
        ``batch_norm``)."""
        if not self.batch_norm:
            return None
        t = "_t" if target else ""
        layers = len(self.actor.hidden) if net == "a" else self.critic.join
        return Norm(self.bn[f"bn_{net}{t}"] if gb is None else gb, self.bn[f"st_{net}{t}"], layers, train, BN_EPS, BN_MOMENTUM)

    def update(self, idx: np.ndarray, n_updates: int, buffer: torch.Tensor | None = None) -> None:
        with FTZ:
            for batch in minibatches(self, idx, n_updates, buffer):
                self.train(batch)

    def train(self, batch: torch.Tensor) -> None:
        """One DDPG update of every learner on its minibatch ``batch [L, N, width]`` (spec §3): the critic's step, then
        the actor's through the updated critic.  Each loss is the sum over the learners of each learner's loss, so that
        each learner's gradient is its own.  With ``batch_norm`` (Lillicrap et al. 2016 section 7): the targets in
        inference mode, the critic learning in training mode, the actor learning in training mode through the updated
        critic in inference mode; the gammas and betas stepped by their network's optimiser, the normalised layers'
        biases and the inputs' betas held at zero."""
        self.critic_step(batch)
        self.actor_step(batch)

    def critic_step(self, batch: torch.Tensor) -> None:
        """The critic's step on ``batch`` and its target's soft update (also the readable form of the critic steps of
        ``actor_update=cem`` and of CMA-ES's critic ranking, whose target actor is set by their search)."""
        c, actor, critic = self.s, self.actor, self.critic
        s, a, r, s2, goal = split_rows(batch, actor.n_in, actor.n_out)
        # the target  y = r + gamma Q'(s', mu'(s'))  (times 1 - goal with the terminal mask; TorchLearners.td_target)
        y = self.td_target(s2, r, goal, self.norm("a", True, False), self.norm("c", True, False))
        # critic: mean_N (Q(s, a) - y)^2 + l2 (|W2|^2 + |b2|^2)
        theta, gb = self._learning("critic", "c")
        params = views(theta, critic.shapes)
        W2, b2 = (params[k] for k in critic.penalised)
        q = critic(params, s, a, GEMM, self.norm("c", False, True, gb))
        loss = ((q - y) ** 2).mean(1).sum() + c.critic_l2 * (W2.square().sum() + b2.square().sum())
        self._step("c", torch.autograd.grad(loss, [theta] + ([gb] if self.batch_norm else [])))
        # theta' <- (1 - tau) theta' + tau theta (and the normalization's gammas, betas and statistics)
        self._soft_update("critic", "c")

    def actor_step(self, batch: torch.Tensor) -> None:
        """The actor's step on ``batch``: ascend mean_N Q(s, mu(s)) through the current critic (the deterministic
        policy gradient), and its target's soft update."""
        c, actor, critic = self.s, self.actor, self.critic
        s = split_rows(batch, actor.n_in, actor.n_out)[0]
        theta, gb = self._learning("actor", "a")
        a_pi = actor(views(theta, actor.shapes), s, GEMM, self.norm("a", False, True, gb))
        q = critic(views(self.critic_theta, critic.shapes), s, a_pi, GEMM, self.norm("c", False, False))
        wrt = [theta] + ([gb] if self.batch_norm else [])
        if c.inverting_gradients:  # Hausknecht & Stone: dQ/da scaled by the room left towards the bound it pushes to
            dq_da = gradient(q.sum(), a_pi, retain_graph=True)
            lo, hi = c.invert_bounds
            room = torch.where(dq_da > 0, (hi - a_pi.detach()) / (hi - lo), (a_pi.detach() - lo) / (hi - lo))
            grads = torch.autograd.grad(a_pi, wrt, grad_outputs=dq_da * room * (-1.0 / s.shape[1]))
        else:
            grads = torch.autograd.grad(-q.mean(1).sum(), wrt)
        self._step("a", grads)
        self._soft_update("actor", "a")

    def _soft_update(self, name: str, net: str) -> None:
        """``theta' <- (1 - tau) theta' + tau theta`` for network ``name``'s target (and its normalization's)."""
        polyak_(getattr(self, f"{name}_target"), getattr(self, f"{name}_theta"), self.s.tau)
        for k in (f"bn_{net}", f"st_{net}") if self.batch_norm else ():
            polyak_(self.bn[f"{k}_t"], self.bn[k], self.s.tau)

    def _learning(self, name: str, net: str) -> tuple[torch.Tensor, torch.Tensor | None]:
        """The flat network ``name`` and (with ``batch_norm``) its gammas and betas, as leaves to differentiate."""
        gb = self.bn[f"bn_{net}"].detach().requires_grad_() if self.batch_norm else None
        return getattr(self, f"{name}_theta").detach().requires_grad_(), gb

    def _step(self, net: str, grads) -> None:
        """The optimiser steps of network ``net`` (``"a"``, ``"c"``) on its gradients (flat, then ``[gamma | beta]``)."""
        if self.batch_norm:
            for g, mask in zip(grads, self.zero[net]):
                g[:, mask] = 0.0
            self.opts[f"bn_{net}"].step(grads[1])
        self.opts[net].step(grads[0])

    # -- with batch normalization: the folded controllers act, and the normalization's state is the learners' too
    def controller_theta(self) -> np.ndarray:
        """``[L, P]`` float32 (numpy, internal layout): the controllers the learners act with, as
        :meth:`NumbaDDPG.controller_theta` (with ``batch_norm``, folded afresh from the current state)."""
        theta = self.actor_theta.detach().cpu().numpy()
        if not self.batch_norm:
            return theta
        return fold(self.actor_table, theta, self.bn["bn_a"].cpu().numpy(), self.bn["st_a"].cpu().numpy(), np.empty_like(theta))

    @property
    def policy(self) -> TorchPolicy:
        """The current actors as a policy (with ``batch_norm``, the folded controllers, refolded now)."""
        if self.batch_norm:
            folded = torch.from_numpy(self.controller_theta()).to(self.device)
            return TorchPolicy(self.actor, views(folded, self.actor.shapes))
        return self._policy

    @policy.setter
    def policy(self, value: TorchPolicy) -> None:
        self._policy = value

    def state_arrays(self) -> dict[str, torch.Tensor]:
        return {**super().state_arrays(), **self.bn}
