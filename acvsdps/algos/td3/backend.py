"""TD3 (Fujimoto, van Hoof & Meger 2018) in the off-policy family (:mod:`acvsdps.algos.offpolicy`): an actor and
two critics per learner, their targets, Adam, and the update of sfujim/TD3's ``TD3.py`` ``train()`` (lines 104-152)::

    a'      = clip(mu'(s') + clip(policy_noise eps, -noise_clip, noise_clip), -1, 1)    (target policy smoothing)
    y       = r + gamma (1 - d) min(Q1'(s', a'), Q2'(s', a'))                          (clipped double Q)
    critics : min MSE(Q1(s, a), y) + MSE(Q2(s, a), y)                                  (Adam)
    every policy_delay-th update (counted over all updates, total_it):
      actor : max mean Q1(s, mu(s)) through the updated critic 1                       (Adam)
      targets: theta' <- (1 - tau) theta' + tau theta, actor and both critics

and the behaviour policy ``clip(mu(s) + N(0, noise_scale), -1, 1)`` after ``random_steps`` uniform actions.
The smoothing draws ``eps`` come from each seed's lockstep ``td3_target`` stream (``minibatches * batch_size
* act_dim`` a step), checkpointed with the family's streams.  Everything else (replay, accounting, records,
evaluations, checkpoints) is the family's.
"""

from __future__ import annotations

import numpy as np

from acvsdps.algos.offpolicy import OffPolicy
from acvsdps.algos.td3.engines import NumbaTD3, TorchTD3
from acvsdps.algos.td3.settings import TD3Settings
from acvsdps.core import rng as rngs
from acvsdps.numerics.nets import Controller, Critic, flatten


class TD3(OffPolicy):
    """Batched TD3 learners for ``spec.seeds``."""

    #: The family's streams and the target policy smoothing draws (standard normal, lockstep).
    STREAMS = OffPolicy.STREAMS + ("target_eps",)
    #: No per-episode exploration scale: sigma_e stays 1 (the noise is N(0, noise_scale) throughout).
    SIGMA_SCHEDULE = False

    def __init__(self, spec, env_factory=None):
        assert isinstance(spec.settings, TD3Settings), "TD3 needs TD3Settings"
        super().__init__(spec, env_factory)
        self.target_eps = rngs.Lockstep([rngs.generator(x, "td3_target") for x in self.seeds], "normal", block=64 * 1024)

    def make_learners(self, n_obs: int, n_act: int, capacity: int):
        s, spec = self.s, self.spec
        self.actor = Controller(spec.hidden, s.activation, s.actor_output, n_obs, n_act, later=s.later_activation)
        self.critic = Critic(s.critic_hidden, s.activation, n_obs, n_act, s.critic_action, later=s.later_activation)
        gens = [rngs.torch_generator(seed, "init") for seed in self.seeds]
        # from each seed's init stream: the actor first (the same actor a DDPG learner of the seed starts from),
        # then critic 1, then critic 2 (critic 1 is the critic a DDPG learner of the seed starts from)
        actor_theta = flatten(self.actor.init(gens))
        critic1_theta = flatten(self.critic.init(gens))
        critic2_theta = flatten(self.critic.init(gens))
        return self.learners(NumbaTD3, TorchTD3, s, self.actor, self.critic, actor_theta, critic1_theta, critic2_theta, capacity)

    def explore(self, obs: np.ndarray, mu: np.ndarray, noise: np.ndarray, sigma_e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``clip(mu(s) + n, -1, 1)`` (main.py:120-123, ``max_action`` 1 here: the task scales [-1, 1] to its
        bounds), ``n`` the family's noise (``noise_theta = 0``: N(0, noise_scale) per action dimension)."""
        action, noise = super().explore(obs, mu, noise, sigma_e)
        return np.clip(action, -1.0, 1.0), noise

    def draws(self, samples: int) -> dict[str, np.ndarray]:
        """The standard normal draws ``noise [L, samples * act_dim]`` of the target smoothing, from ``td3_target``."""
        return {"noise": self.target_eps.take(samples * self.n_act)}


__all__ = ["TD3"]
