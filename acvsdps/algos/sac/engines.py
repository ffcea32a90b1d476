"""SAC's learners (:class:`acvsdps.algos.offpolicy.Learners`) on the numba engine: the policy (the controller
preset as its mean, and a log-std head), the twin critics and their targets, the temperature, the Adam
moments of each, the replay buffers, and the update (:func:`acvsdps.algos.sac.kernels.sac_update`).

The torch engine is not written (``engines=("numba",)`` in the entry): ``--engine torch`` is refused.
"""

from __future__ import annotations

import numpy as np
import torch

from acvsdps.algos.sac import kernels as K
from acvsdps.numerics.engines import FTZ, NumbaPolicy, finite_rows, row_width
from acvsdps.numerics.nets import Controller, Critic

#: The flat ``[L, P]`` arrays of a SAC learner: the policy's controller (its mean, pre-squash; ``tanh`` of it is the
#: noise-free action) and log-std head, the twin critics (critic 1 then critic 2 in one row) and their targets, log alpha.
NETWORKS = ("actor_theta", "log_std_theta", "critic_theta", "critic_target", "log_alpha")
#: Everything of a learner's state but the replay buffer and the Adam step count: the networks and the Adam moments
#: (first m, second v) of the controller, the log-std head, the critics and log alpha.
STATE = NETWORKS + ("m_a", "v_a", "m_h", "v_h", "m_c", "v_c", "m_al", "v_al")


class NumbaSAC:
    """SAC state as numpy arrays, updated by :func:`acvsdps.algos.sac.kernels.sac_update`."""

    name = "numba"

    def __init__(self, settings, actor: Controller, critic: Critic, actor_theta: torch.Tensor, log_std_theta: torch.Tensor,
                 critic_theta: torch.Tensor, capacity: int):  # fmt: skip
        s = self.s = settings
        self.actor, self.critic = actor, critic
        self.actor_theta = actor_theta.numpy().copy()
        self.log_std_theta = log_std_theta.numpy().copy()
        self.critic_theta = critic_theta.numpy().copy()  # [L, 2 Pc]: critic 1 | critic 2
        self.critic_target = self.critic_theta.copy()
        L = self.actor_theta.shape[0]
        # SB3 sac.py:192: log_ent_coef = log(ones(1) * init_value), in float32
        self.log_alpha = np.full((L, 1), np.log(np.float32(s.init_alpha)), dtype=np.float32)
        for name in ("actor_theta", "log_std_theta", "critic_theta", "log_alpha"):
            a = getattr(self, name)
            key = {"actor_theta": "a", "log_std_theta": "h", "critic_theta": "c", "log_alpha": "al"}[name]
            setattr(self, f"m_{key}", np.zeros_like(a))
            setattr(self, f"v_{key}", np.zeros_like(a))
        self.buffer = np.zeros((L, capacity, row_width(actor)), dtype=np.float32)
        self.steps = 0  # Adam steps taken (the same for every learner and optimiser)
        self._rows = np.arange(L)
        self.policy = NumbaPolicy(actor, self.actor_theta)  # shares memory: tanh(mean(s)), always the current policy
        self.target_entropy = s.entropy_target(actor.n_out)
        self.table = actor.table()
        self._cfg = (
            self.table, critic.table(), s.terminal_mask, s.gamma, s.tau, s.target_update_interval,
            s.actor_lr, s.critic_lr, s.alpha_lr, s.adam_betas[0], s.adam_betas[1], s.adam_eps,
            float(s.log_std_bounds[0]), float(s.log_std_bounds[1]), self.target_entropy,
        )  # fmt: skip

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.policy(obs)

    def sample(self, obs: np.ndarray, eps: np.ndarray) -> np.ndarray:
        """The policy's samples ``[L, da]`` (float64) for observations ``[L, ds]`` and standard normals ``eps [L, da]``."""
        obs = np.ascontiguousarray(np.asarray(obs, dtype=np.float64).reshape(len(self.actor_theta), self.actor.n_in))
        lo, hi = self.s.log_std_bounds
        with FTZ:
            return K.sac_sample(self.actor_theta, self.log_std_theta, obs, np.ascontiguousarray(eps, dtype=np.float64), self.table, float(lo), float(hi))

    def store(self, slot: np.ndarray, rows: np.ndarray) -> None:
        self.buffer[self._rows, slot] = rows

    def update(self, idx: np.ndarray, n_updates: int, buffer: np.ndarray | None = None, eps: np.ndarray | None = None) -> None:
        """``n_updates`` updates per learner; minibatch ``k`` is ``buffer[l, idx[l, kN:(k+1)N]]``, its normals
        ``eps[l, 2kN da : 2(k+1)N da]`` (:func:`acvsdps.algos.sac.kernels.sac_update`)."""
        buf = self.buffer if buffer is None else buffer
        if eps is None:
            raise ValueError("SAC's update needs its standard normals (eps [L, n_updates * 2 * N * act_dim])")
        N = idx.shape[1] // n_updates
        if eps.shape != (len(self.actor_theta), n_updates * 2 * N * self.actor.n_out):
            raise ValueError(f"eps of shape {eps.shape} for {n_updates} updates of {N} samples")
        with FTZ:
            K.sac_update(self.actor_theta, self.log_std_theta, self.critic_theta, self.critic_target, self.log_alpha,
                         self.m_a, self.v_a, self.m_h, self.v_h, self.m_c, self.v_c, self.m_al, self.v_al, self.steps, n_updates, buf,
                         np.ascontiguousarray(idx, dtype=np.int64), np.ascontiguousarray(eps, dtype=np.float64), *self._cfg)  # fmt: skip
        self.steps += n_updates

    def set_steps(self, steps: int) -> None:
        self.steps = int(steps)

    def finite_rows(self) -> np.ndarray:
        return finite_rows(self)

    def state_arrays(self) -> dict[str, np.ndarray]:
        return {k: getattr(self, k) for k in STATE}
