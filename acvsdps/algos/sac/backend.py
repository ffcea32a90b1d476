"""SAC (Haarnoja et al. 2018b, automatic entropy tuning) in the off-policy family (:mod:`acvsdps.algos.offpolicy`):
per learner a tanh-squashed Gaussian policy (the controller preset as its mean, a log-std head from its second
hidden layer), twin critics with their targets, the temperature alpha, Adam for each, and the update::

    temperature: min -mean log_alpha (log pi(a|s) + target_entropy),  a ~ pi(s)            (Adam on log alpha)
    y       = r + gamma (1 - done) (min_i Q_i'(s', a') - alpha log pi(a'|s')),  a' ~ pi(s')
    critics : min 0.5 sum_i mean (Q_i(s, a) - y)^2                                         (Adam, both)
    policy  : min mean (alpha log pi(a|s) - min_i Q_i(s, a)), a reparameterised            (Adam)
    targets : theta_i' <- (1 - tau) theta_i' + tau theta_i

(Stable-Baselines3's ``SAC.train`` order; :func:`acvsdps.algos.sac.kernels.sac_update`).  Exploration is a sample
of the policy, its standard normals from the family's ``noise_eps`` stream (one per action dimension and step);
the update's normals come from a lockstep stream of its own, ``sac_update`` (checkpointed).  The noise-free
action, evaluations and ``final_params`` are the controller preset with its tanh output, ``tanh(mean(s))``.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from acvsdps.algos.offpolicy import OffPolicy
from acvsdps.algos.sac.engines import NumbaSAC, TorchSAC
from acvsdps.algos.sac.settings import SACSettings, head_n_params
from acvsdps.core import rng as rngs
from acvsdps.numerics.nets import Controller, Critic, flatten, views

__all__ = ["SAC", "log_std_head_init"]


def log_std_head_init(gen: torch.Generator, h2: int, da: int) -> torch.Tensor:
    """The log-std head of one learner, flat in the internal layout (``W [h2, da]`` row-major, then ``b [da]``):
    torch.nn.Linear's default, U(+-1/sqrt(h2)) for weights and biases (SB3's ``nn.Linear(last_layer_dim, action_dim)``,
    sac/policies.py:103), drawn W (nn.Linear's ``[da, h2]``, row-major) then b, in float64 and rounded to float32."""
    bound = 1.0 / math.sqrt(h2)
    W = (torch.rand((da, h2), generator=gen, dtype=torch.float64) * 2.0 - 1.0).mul_(bound).float()
    b = (torch.rand((da,), generator=gen, dtype=torch.float64) * 2.0 - 1.0).mul_(bound).float()
    return torch.cat([W.T.reshape(-1), b])


def _tensor(x) -> torch.Tensor:
    """An engine's array as a CPU torch tensor (the numba engine's numpy arrays shared, the torch engine's copied)."""
    return x.detach().cpu() if isinstance(x, torch.Tensor) else torch.from_numpy(x)


class SAC(OffPolicy):
    """Batched SAC learners for ``spec.seeds``."""

    STREAMS = (*OffPolicy.STREAMS, "sac_update")
    SIGMA_SCHEDULE = False

    def __init__(self, spec, env_factory=None):
        assert isinstance(spec.settings, SACSettings), "SAC needs SACSettings"
        super().__init__(spec, env_factory)
        # the update's standard normals: 2 N act_dim per update (a ~ pi(s), then a' ~ pi(s')), read in lockstep
        self.sac_update = rngs.Lockstep([rngs.generator(x, "sac_update") for x in self.seeds], "normal", block=64 * 1024)

    def make_learners(self, n_obs: int, n_act: int, capacity: int) -> NumbaSAC | TorchSAC:
        s, spec = self.s, self.spec
        # the noise-free policy: the controller preset with its tanh output; the update reads its output pre-squash
        self.actor = Controller(spec.hidden, s.activation, "tanh", n_obs, n_act, later=s.later_activation)
        self.critic = Critic(s.critic_hidden, s.activation, n_obs, n_act, s.critic_action, later=s.later_activation)
        gens = [rngs.torch_generator(seed, "init") for seed in self.seeds]
        # from each seed's init stream: policy (trunk + mean head), log-std head, critic 1, critic 2
        actor_theta = flatten(self.actor.init(gens))
        head = torch.stack([log_std_head_init(g, spec.hidden[-1], n_act) for g in gens])
        critic1 = flatten(self.critic.init(gens))
        critic2 = flatten(self.critic.init(gens))
        assert head.shape[1] == head_n_params(spec.hidden, n_act)
        critics = torch.cat([critic1, critic2], dim=1)
        return self.learners(NumbaSAC, TorchSAC, s, self.actor, self.critic, actor_theta, head, critics, capacity)

    # -- acting and learning -----------------------------------------------------------------------
    def explore(self, obs: np.ndarray, mu: np.ndarray, noise: np.ndarray, sigma_e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A sample of each learner's policy, ``tanh(mean(s) + exp(log_std(s)) eps)``, ``eps`` one normal per action
        dimension from the family's ``noise_eps`` stream; the family's noise state is unused (zeros)."""
        a = self.engine.sample(obs, self.noise_eps.take(self.n_act))
        return (a[:, 0] if self.n_act == 1 else a), np.zeros_like(noise)

    def draws(self, samples: int) -> dict[str, np.ndarray]:
        """The standard normals ``eps [L, 2 * samples * act_dim]`` of updates on ``samples`` minibatch samples (each
        update's ``a ~ pi(s)``, then its ``a' ~ pi(s')``), from ``sac_update``."""
        return {"eps": self.sac_update.take(2 * samples * self.n_act)}

    def run(self):
        """The family's run; a finished seed's result also carries its log-std head and temperature (``extra``)."""
        for ev in super().run():
            if ev.finished:
                heads = self.log_std_vectors()
                for res in ev.finished:
                    b = self.seeds.index(res.seed)
                    res.extra["log_std_head"] = heads[b].tolist()
                    res.extra["alpha"] = float(np.exp(np.float64(float(self.engine.log_alpha[b, 0]))))
            yield ev

    # -- parameters --------------------------------------------------------------------------------
    @property
    def actor_params(self) -> list[torch.Tensor]:
        """Per-layer views ``[L, ...]`` of the current controller (W1, b1, W2, b2, W3, b3; W3, b3: the mean head)."""
        return views(_tensor(self.engine.actor_theta), self.actor.shapes)

    @property
    def log_std_params(self) -> list[torch.Tensor]:
        """Views ``[L, h2, da]``, ``[L, 1, da]`` of the log-std head."""
        return views(_tensor(self.engine.log_std_theta), [(self.spec.hidden[-1], self.n_act), (1, self.n_act)])

    def critic_params(self, i: int, target: bool = False) -> list[torch.Tensor]:
        """Per-layer views of critic ``i`` (0 or 1), or of its target."""
        flat = self.engine.critic_target if target else self.engine.critic_theta
        P = self.critic.n_params
        return views(_tensor(flat[:, i * P : (i + 1) * P]), self.critic.shapes)

    def log_std_vectors(self) -> np.ndarray:
        """``[L, h2 da + da]`` float64: each learner's log-std head in the nn.Linear layout (``W [da, h2]`` row-major, ``b``)."""
        W, b = self.log_std_params
        L = W.shape[0]
        return torch.cat([W.transpose(1, 2).reshape(L, -1), b.reshape(L, -1)], dim=1).double().numpy()
