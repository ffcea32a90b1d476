"""DDPG whose actor is improved without its gradient (issue 20, the factor ladder's *analytic gradient* rung):
``--set actor_update=cem``.

The critic learns as DDPG's does (the same minibatch, target, loss, optimiser and soft targets), but the actor
step ``theta <- theta + Adam(grad_theta mean_n Q(s_n, mu_theta(s_n)))`` is replaced by one generation of
CEM-RL's cross-entropy method (:class:`acvsdps.algos.cem_strategy.CEMStrategy`, the ``cem`` algorithm's own
strategy, written once) on the same objective: ``actor_popsize`` candidate actors ``theta_k`` drawn around the
current one, each scored by the updated critic's mean ``J(theta_k) = mean_n Q(s_n, mu_theta_k(s_n))`` over the
update's minibatch states ``s_n`` (the states the gradient step would have used), the new actor the weighted
mean of the elites (its diagonal variance carried from step to step, as CEM's).  So the only difference from
DDPG is how the actor ascends the critic: analytic gradient or gradient-free search on the same surrogate.

One CEM distribution per learner, over the actor's internal flat layout (CEM is coordinate-wise: the layout is
a permutation of its coordinates), its mean the actor (float64; the engine's actor is its float32 rounding);
its normal draws from the learner's lockstep stream ``actor_eps``.  The distribution (``cem_mu``, ``cem_cov``,
``cem_damp``) is part of the engine's checkpointed state.  The candidates are scored in compiled code
(:func:`acvsdps.numerics.blocks.critic_objective`; the mean over the minibatch summed in float64, sample after
sample).  Numba engine only.  A family-level module: the variant is DDPG's loop with this step swapped in, and
neither DDPG's folder nor CEM's imports the other.
"""

from __future__ import annotations

import numpy as np

from acvsdps.algos.cem_strategy import CEMStrategy  # the cem algorithm's strategy, written once
from acvsdps.numerics.blocks import critic_objective
from acvsdps.numerics.kernels import F32, polyak


def cem_settings(popsize: int):
    """The ``cem`` algorithm's settings at its defaults (CEM-RL's), with ``popsize`` candidates."""
    from acvsdps.core.registry import get

    return get("cem").settings(popsize=int(popsize))


class _Draws:
    """The ``standard_normal`` a :class:`CEMStrategy` asks for, served from one learner's lockstep draws."""

    def __init__(self, values: np.ndarray):
        self.values = values

    def standard_normal(self, shape: tuple[int, int]) -> np.ndarray:
        return self.values.reshape(shape)


class ActorSearch:
    """The CEM distributions of every learner's actor, and the step that replaces the actor's gradient step."""

    def __init__(self, engine, cem_settings, stream):
        self.engine, self.stream = engine, stream
        theta = engine.actor_theta.astype(np.float64)
        L, P = theta.shape
        self.strategies = [CEMStrategy(theta[b], None, cem_settings) for b in range(L)]
        self.popsize, self.half = cem_settings.popsize, cem_settings.popsize // 2
        # the distributions as [L, ...] arrays: the engine checkpoints them with its networks
        engine.extra_state = {
            "cem_mu": theta.copy(),
            "cem_cov": np.stack([st.cov for st in self.strategies]),
            "cem_damp": np.array([[st.damp] for st in self.strategies], dtype=np.float64),  # [L, 1]: every state array is [L, ...]
        }
        self._cfg = (engine.actor.table(), engine.critic.table())
        self.tau = F32(engine.s.tau)

    def step(self, idx: np.ndarray, buffer: np.ndarray | None = None) -> None:
        """One CEM generation per learner on its critic's ``J`` over the minibatch ``idx [L, N]``; the actor
        becomes the new mean, and its target moves towards it (``theta' <- theta' + tau (theta - theta')``)."""
        e, x = self.engine, self.engine.extra_state
        eps = self.stream.take(self.half * e.actor_theta.shape[1] if self.strategies[0].antithetic else self.popsize * e.actor_theta.shape[1])
        cands = np.empty((len(self.strategies), self.popsize, e.actor_theta.shape[1]))
        for b, st in enumerate(self.strategies):
            st.mu, st.cov, st.damp = x["cem_mu"][b].copy(), x["cem_cov"][b].copy(), float(x["cem_damp"][b, 0])
            st.rng = _Draws(eps[b])
            cands[b] = st.ask()
        buf = e.buffer if buffer is None else buffer
        J = critic_objective(np.ascontiguousarray(cands, dtype=np.float32), e.critic_theta, buf, np.ascontiguousarray(idx, dtype=np.int64), *self._cfg)
        for b, st in enumerate(self.strategies):
            st.tell(cands[b], -J[b])  # lowest fitness first: the highest mean Q
            x["cem_mu"][b], x["cem_cov"][b], x["cem_damp"][b, 0] = st.mu, st.cov, st.damp
            e.actor_theta[b] = st.mu.astype(np.float32)
            polyak(e.actor_target[b], e.actor_theta[b], self.tau)
