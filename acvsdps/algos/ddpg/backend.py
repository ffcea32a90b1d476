"""DDPG (spec §3) in the off-policy family (:mod:`acvsdps.algos.offpolicy`): an actor and a critic per
learner, their targets, Adam, and the update::

    y      = r + gamma Q'(s', mu'(s'))                    (no terminal mask unless switched on)
    critic : min mean (Q(s,a) - y)^2 + 0.0064 (|W2|^2 + |b2|^2)       (Adam)
    actor  : max mean Q(s, mu(s)) through the updated critic          (Adam)
    targets: theta' <- (1 - tau) theta' + tau theta

done by its learners on an engine (:mod:`acvsdps.algos.ddpg.engines`): compiled per-learner kernels (``numba``, default) or batched
torch tensors (``torch``, CPU or GPU).  Everything else (noise, replay rule, accounting, records,
checkpoints) is the family's.
"""

from __future__ import annotations

import numpy as np
import torch

from acvsdps.algos.ddpg.engines import NumbaDDPG, TorchDDPG
from acvsdps.algos.ddpg.settings import DDPGSettings
from acvsdps.algos.offpolicy import OffPolicy
from acvsdps.core import rng as rngs
from acvsdps.core.errors import ConfigError
from acvsdps.envs import env_dims
from acvsdps.numerics.nets import Controller, Critic, flatten, views
from acvsdps.numerics.rollout import SATURATION

# replay row layout: s (obs_dim) | a (act_dim) | r (1) | s' (obs_dim) | goal (1): 7 floats on the mountain car
# (:func:`acvsdps.numerics.engines.row_width`)


class DDPG(OffPolicy):
    """Batched DDPG learners for ``spec.seeds``."""

    def __init__(self, spec, env_factory=None):
        assert isinstance(spec.settings, DDPGSettings), "DDPG needs DDPGSettings"
        super().__init__(spec, env_factory)

    def make_learners(self, n_obs: int, n_act: int, capacity: int):
        s, spec = self.s, self.spec
        self.actor = Controller(spec.hidden, s.activation, s.actor_output, n_obs, n_act, later=s.later_activation)
        self.critic = Critic(s.critic_hidden, s.activation, n_obs, n_act, s.critic_action, later=s.later_activation)
        gens = [rngs.torch_generator(seed, "init") for seed in self.seeds]
        # actor first, then critic, from each seed's init stream; each network is one flat [L, P] tensor
        actor_theta = flatten(self.actor.init(gens))
        critic_theta = flatten(self.critic.init(gens))
        engine = self.learners(NumbaDDPG, TorchDDPG, s, self.actor, self.critic, actor_theta, critic_theta, capacity)
        if s.actor_update == "cem":  # the actor improved gradient-free on the critic (issue 20): its normal draws, a lockstep stream
            from acvsdps.algos.actor_search import ActorSearch, cem_settings

            if spec.engine != "numba":
                raise ConfigError("actor_update=cem runs on the numba engine (--engine numba)")
            self.actor_eps = rngs.Lockstep([rngs.generator(x, "actor_cem") for x in self.seeds], "normal")
            self.STREAMS = (*OffPolicy.STREAMS, "actor_eps")  # checkpointed with the family's
            engine.search = ActorSearch(engine, cem_settings(s.actor_popsize), self.actor_eps)
        return engine

    # -- parameters ------------------------------------------------------------------------------
    @property
    def actor_params(self) -> list[torch.Tensor]:
        """Per-layer views ``[L, ...]`` of the current actor (W1, b1, W2, b2, W3, b3)."""
        return views(self.actor_theta, self.actor.shapes)

    @property
    def critic_params(self) -> list[torch.Tensor]:
        return views(self.critic_theta, self.critic.shapes)

    def actor_vectors(self) -> np.ndarray:
        """Actor parameters as flat vectors in the nn.Linear layout (spec §2 order).  With ``batch_norm``: the
        controller the learner acts with, its normalisation in inference mode folded into its layers (the
        engine's ``controller_theta``; ``docs/deviations.md`` 80)."""
        if self.s.batch_norm:
            theta = torch.from_numpy(self.engine.controller_theta().copy())
            return self.actor.to_vectors(views(theta, self.actor.shapes)).double().numpy()
        return super().actor_vectors()


__all__ = ["DDPG", "SATURATION", "env_dims"]
