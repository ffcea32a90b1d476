"""TD3's learners on each engine (:class:`acvsdps.algos.offpolicy.Learners`): the actor, the two critics, their
targets, the Adam moments and the replay buffers of every learner, and the update.

``numba`` (default, CPU)
    numpy arrays updated by :func:`acvsdps.algos.td3.kernels.td3_update` (one call: all the updates of a
    step, every learner).
``torch`` (CPU or ``--device cuda``)
    torch tensors with a leading learner dimension, updated by batched elementwise ops with hand-written
    gradients (no matrix product over learners: the numbers do not depend on the batch), from the
    building blocks of :mod:`acvsdps.numerics.nets` and :mod:`acvsdps.numerics.engines`, as DDPG's torch engine.

Both hold the networks in the same flat ``[learners, parameters]`` float32 layout (:func:`acvsdps.numerics.nets.views`)
and are checked against the same plain ``torch.nn`` + autograd reference (``tests/test_td3.py``).

Adam: the reference code has one Adam over both critics' parameters (sfujim/TD3 ``TD3.py``:85-87, one
``Critic`` module holding Q1 and Q2); Adam is elementwise and the two critics' parameters are disjoint, so
one Adam per critic with the same step count is the same arithmetic, which is what both engines do.
"""

from __future__ import annotations

import numpy as np
import torch

from acvsdps.algos.td3 import kernels as K
from acvsdps.numerics.engines import ACT_GRAD, FTZ, NumbaPolicy, TorchAdam, TorchPolicy, finite_rows, polyak_, row_width, sample_sum
from acvsdps.numerics.nets import Controller, Critic, affine, contract, views

#: The flat ``[L, P]`` networks every TD3 engine holds (current and target actor and critics).
NETWORKS = ("actor_theta", "critic1_theta", "critic2_theta", "actor_target", "critic1_target", "critic2_target")
#: Everything of a TD3 engine's learner state but the replay buffer and the update count: the networks and
#: the Adam moments (first m, second v) of the actor and each critic.
STATE = NETWORKS + ("m_a", "v_a", "m_c1", "v_c1", "m_c2", "v_c2")


class NumbaTD3:
    """TD3 state as numpy arrays, updated by :func:`acvsdps.algos.td3.kernels.td3_update`."""

    name = "numba"

    def __init__(self, settings, actor: Controller, critic: Critic, actor_theta: torch.Tensor, critic1_theta: torch.Tensor,
                 critic2_theta: torch.Tensor, capacity: int):  # fmt: skip
        self.s, self.actor, self.critic = settings, actor, critic
        self.actor_theta = actor_theta.numpy().copy()
        self.critic1_theta = critic1_theta.numpy().copy()
        self.critic2_theta = critic2_theta.numpy().copy()
        self.actor_target = self.actor_theta.copy()
        self.critic1_target = self.critic1_theta.copy()
        self.critic2_target = self.critic2_theta.copy()
        self.m_a, self.v_a = np.zeros_like(self.actor_theta), np.zeros_like(self.actor_theta)
        self.m_c1, self.v_c1 = np.zeros_like(self.critic1_theta), np.zeros_like(self.critic1_theta)
        self.m_c2, self.v_c2 = np.zeros_like(self.critic2_theta), np.zeros_like(self.critic2_theta)
        L = self.actor_theta.shape[0]
        self.buffer = np.zeros((L, capacity, row_width(actor)), dtype=np.float32)
        self.steps = 0  # updates done (total_it, the same for every learner)
        self._rows = np.arange(L)
        self._tensors: dict[str, torch.Tensor] | None = None
        self.policy = NumbaPolicy(actor, self.actor_theta)  # shares memory: always the current actor
        s = settings
        self._cfg = (
            actor.table(), critic.table(), s.terminal_mask, s.gamma, s.tau, s.actor_lr, s.critic_lr, s.adam_betas[0], s.adam_betas[1], s.adam_eps,
            s.policy_noise, s.noise_clip, s.policy_delay,
        )  # fmt: skip

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.policy(obs)

    def store(self, slot: np.ndarray, rows: np.ndarray) -> None:
        self.buffer[self._rows, slot] = rows

    def update(self, idx: np.ndarray, n_updates: int, buffer: np.ndarray | None = None, noise: np.ndarray | None = None) -> None:
        """``n_updates`` updates per learner; minibatch ``k`` is ``buffer[l, idx[l, kN:(k+1)N]]``, its smoothing
        draws ``noise[l, k N da:(k+1) N da]`` (standard normal, ``[L, n_updates N da]``)."""
        buf = self.buffer if buffer is None else buffer
        eps = np.ascontiguousarray(noise, dtype=np.float32)
        with FTZ:
            K.td3_update(self.actor_theta, self.critic1_theta, self.critic2_theta, self.actor_target, self.critic1_target, self.critic2_target,
                         self.m_a, self.v_a, self.m_c1, self.v_c1, self.m_c2, self.v_c2, self.steps, n_updates, buf,
                         np.ascontiguousarray(idx, dtype=np.int64), eps, *self._cfg)  # fmt: skip
        self.steps += n_updates

    def set_steps(self, steps: int) -> None:
        self.steps = int(steps)

    def finite_rows(self) -> np.ndarray:
        return finite_rows(self)

    def state_arrays(self) -> dict[str, np.ndarray]:
        return {k: getattr(self, k) for k in STATE}

    def tensors(self) -> dict[str, torch.Tensor]:
        """The networks as torch tensors ``[L, P]`` sharing the arrays' memory (updated in place, so made once)."""
        if self._tensors is None:
            self._tensors = {k: torch.from_numpy(getattr(self, k)) for k in NETWORKS}
        return self._tensors


class TorchTD3:
    """TD3 state as torch tensors on ``device``, updated by batched tensor ops with hand-written gradients."""

    name = "torch"

    def __init__(self, settings, actor: Controller, critic: Critic, actor_theta: torch.Tensor, critic1_theta: torch.Tensor,
                 critic2_theta: torch.Tensor, capacity: int, device: str = "cpu"):  # fmt: skip
        self.s, self.actor, self.critic, self.device = settings, actor, critic, torch.device(device)
        s = settings
        self.actor_theta = actor_theta.to(self.device).clone()
        self.critic1_theta = critic1_theta.to(self.device).clone()
        self.critic2_theta = critic2_theta.to(self.device).clone()
        self.actor_target = self.actor_theta.clone()
        self.critic1_target = self.critic1_theta.clone()
        self.critic2_target = self.critic2_theta.clone()
        self.actor_opt = TorchAdam(self.actor_theta, s.actor_lr, s.adam_betas, s.adam_eps)
        self.critic1_opt = TorchAdam(self.critic1_theta, s.critic_lr, s.adam_betas, s.adam_eps)
        self.critic2_opt = TorchAdam(self.critic2_theta, s.critic_lr, s.adam_betas, s.adam_eps)
        self._d_act = ACT_GRAD[s.activation]
        # per-layer views, made once: every update writes these flat tensors in place, so the views stay valid
        self.actor_v = views(self.actor_theta, actor.shapes)
        self.critic1_v = views(self.critic1_theta, critic.shapes)
        self.critic2_v = views(self.critic2_theta, critic.shapes)
        self._actor_tv = views(self.actor_target, actor.shapes)
        self._critic1_tv = views(self.critic1_target, critic.shapes)
        self._critic2_tv = views(self.critic2_target, critic.shapes)
        L = self.actor_theta.shape[0]
        self.buffer = torch.zeros((L, capacity, row_width(actor)), dtype=torch.float32, device=self.device)
        self._rows = torch.arange(L, device=self.device)
        self.policy = TorchPolicy(actor, self.actor_v)

    @property
    def steps(self) -> int:
        return self.critic1_opt.t

    def set_steps(self, steps: int) -> None:
        # the critics step on every update, the actor on every policy_delay-th (its Adam count: total_it // d)
        self.critic1_opt.t = self.critic2_opt.t = int(steps)
        self.actor_opt.t = int(steps) // self.s.policy_delay

    def finite_rows(self) -> np.ndarray:
        return finite_rows(self)

    def state_arrays(self) -> dict[str, torch.Tensor]:
        return {**self.tensors(), "m_a": self.actor_opt.m, "v_a": self.actor_opt.v, "m_c1": self.critic1_opt.m, "v_c1": self.critic1_opt.v,
                "m_c2": self.critic2_opt.m, "v_c2": self.critic2_opt.v}  # fmt: skip

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.policy(obs)

    def store(self, slot: np.ndarray, rows: np.ndarray) -> None:
        self.buffer[self._rows, torch.from_numpy(slot).to(self.device)] = torch.from_numpy(rows).to(torch.float32).to(self.device)

    def update(self, idx: np.ndarray, n_updates: int, buffer: torch.Tensor | None = None, noise: np.ndarray | None = None) -> None:
        buf = self.buffer if buffer is None else torch.as_tensor(buffer).to(self.device)
        idx_t = torch.from_numpy(np.ascontiguousarray(idx)).to(self.device)
        N = idx_t.shape[1] // n_updates
        da = self.actor.n_out
        eps = torch.from_numpy(np.ascontiguousarray(noise, dtype=np.float32)).to(self.device).view(-1, n_updates, N, da)
        with FTZ:
            for k in range(n_updates):
                self._update(buf[self._rows[:, None], idx_t[:, k * N : (k + 1) * N]], eps[:, k])

    def tensors(self) -> dict[str, torch.Tensor]:
        return {k: getattr(self, k) for k in NETWORKS}

    def _critic_grad(self, cv: list[torch.Tensor], s: torch.Tensor, a: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        """The gradient ``[L, P]`` of ``mean_N (Q(s, a) - y)^2`` for the critic of views ``cv``."""
        N = s.shape[1]
        W1, b1, W2, Wa, b2, W3, b3 = cv
        z1 = affine(s, W1, b1)
        h1 = self.critic.act1(z1)
        h2 = torch.tanh(affine(h1, W2, b2) + contract(a, Wa))
        q = affine(h2, W3, b3)
        dq = (q - y) * (2.0 / N)  # dL/dq   [L, N, 1]
        dz2 = (dq * W3.transpose(1, 2)) * (1.0 - h2 * h2)  # [L, N, c2]
        dz1 = contract(dz2, W2.transpose(1, 2)) * self._d_act(z1)  # [L, N, c1]
        # per-sample terms of dW1, db1, dW2, dWa, db2, dW3, db3 (the critic's flat layout), summed over N
        return sample_sum([(s, dz1), dz1, (h1, dz2), (a, dz2), dz2, h2 * dq, dq])

    def _update(self, batch: torch.Tensor, eps: torch.Tensor) -> None:
        """One TD3 update (TD3.py:104-152): the clipped double-Q target with smoothing, both critics, and on
        every ``policy_delay``-th update the actor through the updated critic 1 and the three soft updates."""
        c = self.s
        ds, da = self.actor.n_in, self.actor.n_out
        s, a, r = batch[..., 0:ds], batch[..., ds : ds + da], batch[..., ds + da : ds + da + 1]
        s2, d = batch[..., ds + da + 1 : 2 * ds + da + 1], batch[..., 2 * ds + da + 1 : 2 * ds + da + 2]
        N = s.shape[1]
        actor, critic = self.actor, self.critic
        # target policy smoothing and the clipped double-Q target
        smooth = (eps * c.policy_noise).clamp(-c.noise_clip, c.noise_clip)
        a2 = (actor(self._actor_tv, s2) + smooth).clamp(-1.0, 1.0)
        q_next = torch.minimum(critic(self._critic1_tv, s2, a2), critic(self._critic2_tv, s2, a2))
        if c.terminal_mask:
            q_next = q_next * (1.0 - d)
        y = r + c.gamma * q_next
        self.critic1_opt.step(self._critic_grad(self.critic1_v, s, a, y))
        self.critic2_opt.step(self._critic_grad(self.critic2_v, s, a, y))
        if self.critic1_opt.t % c.policy_delay != 0:
            return
        # delayed actor step: ascend mean_N Q1(s, mu(s)) through the updated critic 1
        A1, c1, A2, c2, A3, c3 = self.actor_v
        x1 = affine(s, A1, c1)
        g1 = actor.act1(x1)
        g2 = torch.tanh(affine(g1, A2, c2))
        x3 = affine(g2, A3, c3)
        a_pi = actor.out(x3)
        W1, b1, W2, Wa, b2, W3, b3 = self.critic1_v
        h2 = torch.tanh(affine(critic.act1(affine(s, W1, b1)), W2, b2) + contract(a_pi, Wa))
        dq_da = contract(1.0 - h2 * h2, (W3.transpose(1, 2) * Wa).transpose(1, 2))  # dQ1/da_j  [L, N, da]
        dx3 = dq_da * (-1.0 / N)  # d(-mean Q1)/da
        if c.actor_output == "tanh":
            dx3 = dx3 * (1.0 - a_pi * a_pi)
        dx2 = contract(dx3, A3.transpose(1, 2)) * (1.0 - g2 * g2)
        dx1 = contract(dx2, A2.transpose(1, 2)) * self._d_act(x1)
        self.actor_opt.step(sample_sum([(s, dx1), dx1, (g1, dx2), dx2, (g2, dx3), dx3]))
        # the soft target updates, only on the delayed updates (TD3.py:148-152)
        polyak_(self.critic1_target, self.critic1_theta, c.tau)
        polyak_(self.critic2_target, self.critic2_theta, c.tau)
        polyak_(self.actor_target, self.actor_theta, c.tau)


def make_td3_learners(engine: str, device: str, settings, actor, critic, actor_theta, critic1_theta, critic2_theta, capacity):
    if engine == "numba":
        return NumbaTD3(settings, actor, critic, actor_theta, critic1_theta, critic2_theta, capacity)
    return TorchTD3(settings, actor, critic, actor_theta, critic1_theta, critic2_theta, capacity, device)
