"""DDPG (spec §3), batched over independent learners: one seed per leading index.

Each learner has its own actor, critic, targets, Adam states, replay buffer, exploration noise and
sampling streams; they share only the arithmetic.  All learners take one environment step per loop
iteration, so their interaction counts stay in lockstep and so does "the buffer holds more than 100
samples"; each ends at its first episode boundary at or after the budget.

One step, per learner (paper protocol):

    a   = mu(s) + n,   n <- 0.4 n + 0.4 sigma_e eps          (AR(1) noise, reset each episode)
    store (s, a, r, s', goal) in the buffer                   (first F slots kept once full)
    repeat `minibatches` times, once the buffer holds > 100 samples:
        y      = r + gamma Q'(s', mu'(s'))                    (no terminal mask unless switched on)
        critic : min mean (Q(s,a) - y)^2 + 0.0064 (|W2|^2 + |b2|^2)       (Adam)
        actor  : max mean Q(s, mu(s)) through the updated critic          (Adam)
        targets: theta' <- (1 - tau) theta' + tau theta
"""

from __future__ import annotations

import time
from typing import Iterator

import numpy as np
import torch

from .. import rng as rngs
from ..config import DDPGSettings, TrainSpec
from ..nets import Controller, Critic, affine, flatten, sigmoid, views
from ..rollout import SATURATION, EpisodeStats, rollout
from . import EnvFactory, Event, SeedResult, default_env_factory

def _d_relu(z: torch.Tensor) -> torch.Tensor:
    return (z > 0).to(z.dtype)


_ACT_GRAD = {"relu": _d_relu, "softplus": sigmoid, "tanh": lambda z: 1.0 - torch.tanh(z) ** 2}


class Adam:
    """Adam on one flat ``[L, P]`` tensor, elementwise, hence independent per learner.

    Same arithmetic as ``torch.optim.Adam`` (default, non-amsgrad)::

        m <- b1 m + (1 - b1) g ;  v <- b2 v + (1 - b2) g^2
        theta <- theta - lr / (1 - b1^t) * m / (sqrt(v) / sqrt(1 - b2^t) + eps)
    """

    def __init__(self, theta: torch.Tensor, lr: float, betas: tuple[float, float], eps: float):
        self.theta, self.lr, (self.b1, self.b2), self.eps = theta, lr, betas, eps
        self.m = torch.zeros_like(theta)
        self.v = torch.zeros_like(theta)
        self.t = 0

    def step(self, g: torch.Tensor) -> None:
        self.t += 1
        self.m.lerp_(g, 1.0 - self.b1)
        self.v.mul_(self.b2).addcmul_(g, g, value=1.0 - self.b2)
        bc1 = 1.0 - self.b1**self.t
        bc2_sqrt = (1.0 - self.b2**self.t) ** 0.5
        denom = (self.v.sqrt() / bc2_sqrt).add_(self.eps)
        self.theta.addcdiv_(self.m, denom, value=-self.lr / bc1)


# replay row layout: s (2) | a (1) | r (1) | s' (2) | goal (1)
_S, _A, _R, _S2, _D = slice(0, 2), slice(2, 3), slice(3, 4), slice(4, 6), slice(6, 7)
_ROW = 7


class DDPG:
    """Batched DDPG learners for ``spec.seeds``."""

    def __init__(self, spec: TrainSpec, env_factory: EnvFactory | None = None):
        assert isinstance(spec.settings, DDPGSettings), "DDPG needs DDPGSettings"
        self.spec = spec
        self.s: DDPGSettings = spec.settings
        self.seeds = list(spec.seeds)
        self.L = L = len(self.seeds)
        self.env_factory = env_factory or default_env_factory(spec.env)
        s = self.s

        self.actor = Controller(spec.hidden, s.activation, s.actor_output)
        self.critic = Critic(s.critic_hidden, s.activation)
        gens = [rngs.torch_generator(seed, "init") for seed in self.seeds]
        # actor first, then critic, from each seed's init stream; each network is one flat [L, P] tensor
        self.actor_theta = flatten(self.actor.init(gens))
        self.critic_theta = flatten(self.critic.init(gens))
        self.actor_target = self.actor_theta.clone()
        self.critic_target = self.critic_theta.clone()
        self.actor_opt = Adam(self.actor_theta, s.actor_lr, s.adam_betas, s.adam_eps)
        self.critic_opt = Adam(self.critic_theta, s.critic_lr, s.adam_betas, s.adam_eps)
        self._d_act = self._d_act_actor = _ACT_GRAD[s.activation]
        # per-layer views, made once: every update writes these flat tensors in place, so the views stay valid
        self._actor_v = views(self.actor_theta, self.actor.shapes)
        self._critic_v = views(self.critic_theta, self.critic.shapes)
        self._actor_tv = views(self.actor_target, self.actor.shapes)
        self._critic_tv = views(self.critic_target, self.critic.shapes)

        cap = s.buffer_size
        if spec.budget is not None:  # never allocate more than the run can fill
            cap = min(cap, spec.budget + 1000)
        self.buffer = torch.zeros((L, cap, _ROW), dtype=torch.float32)
        self.count = 0  # samples ever stored (the same for every learner)

        self.noise_eps = rngs.Lockstep([rngs.generator(x, "noise") for x in self.seeds], "normal")
        self.replay_u = rngs.Lockstep([rngs.generator(x, "replay") for x in self.seeds], "uniform")
        self.batch_u = rngs.Lockstep([rngs.generator(x, "batch") for x in self.seeds], "uniform", block=64 * 1024)
        self.sigma_gens = [rngs.generator(x, "sigma") for x in self.seeds]
        self.env_gens = [rngs.generator(x, "env") for x in self.seeds]
        self.eval_gens = [rngs.generator(x, "eval_env") for x in self.seeds]
        self.updates = 0
        self._rows = torch.arange(L)

    # -- replay buffer (spec §3) -----------------------------------------------------------------
    def store(self, rows: torch.Tensor) -> None:
        """Store one transition ``[L, 7]`` per learner."""
        M, F = self.s.buffer_size, self.s.buffer_keep
        u = self.replay_u.take(1)[:, 0]  # drawn every step so the stream stays in lockstep
        if self.count < M:
            slot = torch.full((self.L,), self.count, dtype=torch.long)
        else:
            # once full, overwrite a uniformly random slot among the last M - F; the first F are kept
            slot = torch.from_numpy(F + np.minimum((u * (M - F)).astype(np.int64), M - F - 1))
        self.buffer[self._rows, slot] = rows
        self.count += 1

    def sample(self) -> torch.Tensor:
        """A minibatch ``[L, N, 7]`` drawn uniformly with replacement from each learner's buffer."""
        size = min(self.count, self.s.buffer_size)
        u = self.batch_u.take(self.s.batch_size)
        idx = torch.from_numpy(np.minimum((u * size).astype(np.int64), size - 1))
        return self.buffer[self._rows[:, None], idx]

    # -- one full update ---------------------------------------------------------------------------
    def update(self, batch: torch.Tensor) -> None:
        """Critic step, actor step through the updated critic, both soft target updates.

        Gradients are written out by hand (no autograd): the networks are three small layers, and
        per-op overhead, not arithmetic, is what costs here.  ``tests/test_ddpg.py`` checks this
        update against a plain ``torch.nn`` + autograd + ``torch.optim.Adam`` reference.
        """
        c = self.s
        s, a, r, s2, d = batch[..., _S], batch[..., _A], batch[..., _R], batch[..., _S2], batch[..., _D]
        N = s.shape[1]
        actor, critic = self.actor, self.critic
        act1, d_act1 = critic.act1, self._d_act
        # target: y = r + gamma Q'(s', mu'(s'))   (times (1 - goal) only with the terminal mask)
        q_next = critic(self._critic_tv, s2, actor(self._actor_tv, s2))
        if c.terminal_mask:
            q_next = q_next * (1.0 - d)
        y = r + c.gamma * q_next

        # critic: L = mean_N (Q(s,a) - y)^2 + l2 (|W2|^2 + |b2|^2)
        W1, b1, W2, Wa, b2, W3, b3 = self._critic_v
        z1 = affine(s, W1, b1)
        h1 = act1(z1)
        h2 = torch.tanh(affine(h1, W2, b2) + a * Wa)
        q = affine(h2, W3, b3)
        dq = (q - y) * (2.0 / N)  # dL/dq   [L, N, 1]
        dz2 = (dq * W3.transpose(1, 2)) * (1.0 - h2 * h2)  # [L, N, c2]  (outer product as a broadcast)
        dz1 = torch.bmm(dz2, W2.transpose(1, 2)) * d_act1(z1)  # [L, N, c1]
        g = torch.cat(
            [
                torch.bmm(s.transpose(1, 2), dz1).flatten(1),
                dz1.sum(1),
                (torch.bmm(h1.transpose(1, 2), dz2) + (2.0 * c.critic_l2) * W2).flatten(1),
                (a * dz2).sum(1),  # dWa; a sum, not a 1-row bmm, whose kernel depends on the batch size
                (dz2.sum(1, keepdim=True) + (2.0 * c.critic_l2) * b2).flatten(1),
                (h2 * dq).sum(1),
                dq.sum(1),
            ],
            dim=1,
        )
        self.critic_opt.step(g)

        # actor: ascend mean_N Q(s, mu(s)) through the updated critic (deterministic policy gradient)
        A1, c1, A2, c2, A3, c3 = self._actor_v
        x1 = affine(s, A1, c1)
        g1 = actor.act1(x1)
        g2 = torch.tanh(affine(g1, A2, c2))
        x3 = affine(g2, A3, c3)
        a_pi = actor.out(x3)
        W1, b1, W2, Wa, b2, W3, b3 = self._critic_v
        h2 = torch.tanh(affine(act1(affine(s, W1, b1)), W2, b2) + a_pi * Wa)
        dq_da = ((1.0 - h2 * h2) * (W3.transpose(1, 2) * Wa)).sum(2, keepdim=True)  # dQ/da  [L, N, 1]
        if c.inverting_gradients:
            # Hausknecht & Stone: scale dQ/da by the room left towards the bound it pushes to
            lo, hi = c.invert_bounds
            dq_da = torch.where(dq_da > 0, dq_da * (hi - a_pi) / (hi - lo), dq_da * (a_pi - lo) / (hi - lo))
        dx3 = dq_da * (-1.0 / N)  # d(-mean Q)/da
        if c.actor_output == "tanh":
            dx3 = dx3 * (1.0 - a_pi * a_pi)
        dx2 = (dx3 * A3.transpose(1, 2)) * (1.0 - g2 * g2)
        dx1 = torch.bmm(dx2, A2.transpose(1, 2)) * self._d_act_actor(x1)
        g = torch.cat(
            [
                torch.bmm(s.transpose(1, 2), dx1).flatten(1),
                dx1.sum(1),
                torch.bmm(g1.transpose(1, 2), dx2).flatten(1),
                dx2.sum(1),
                (g2 * dx3).sum(1),
                dx3.sum(1),
            ],
            dim=1,
        )
        self.actor_opt.step(g)
        # theta' <- (1 - tau) theta' + tau theta, for both targets
        self.actor_target.lerp_(self.actor_theta, c.tau)
        self.critic_target.lerp_(self.critic_theta, c.tau)
        self.updates += 1

    # -- acting ----------------------------------------------------------------------------------
    def act(self, obs: np.ndarray) -> np.ndarray:
        x = torch.from_numpy(obs).to(torch.float32).unsqueeze(1)
        return self.actor(self.actor_params, x)[:, 0, 0].to(torch.float64).numpy()

    @property
    def actor_params(self) -> list[torch.Tensor]:
        return self._actor_v

    @property
    def critic_params(self) -> list[torch.Tensor]:
        return self._critic_v

    def actor_vectors(self) -> np.ndarray:
        """Actor parameters as flat vectors in the nn.Linear layout (spec §2 order)."""
        return self.actor.to_vectors(self.actor_params).double().numpy()

    def evaluate(self) -> dict[str, np.ndarray]:
        """One noise-free episode per learner on a separate environment (not counted)."""
        env = self.env_factory(self.L)
        pos = np.concatenate([env.start_positions(g, 1) for g in self.eval_gens])
        return rollout(self.actor, self.actor_params, env, pos, self.s.gamma)

    # -- the run ---------------------------------------------------------------------------------
    def run(self) -> Iterator[Event]:
        s = self.s
        L = self.L
        budget = self.spec.budget
        t0 = time.perf_counter()
        env = self.env_factory(L)
        env.reset(None, np.concatenate([env.start_positions(g, 1) for g in self.env_gens]))
        obs = env.observe()
        noise = np.zeros(L)
        sigma_e = np.ones(L)  # spec §3: sigma_e = 1 in the first episode, then U(0, 1) per episode
        stats = EpisodeStats(L, s.gamma)
        episode = np.zeros(L, dtype=np.int64)
        eval_episode = np.zeros(L, dtype=np.int64)
        active = np.ones(L, dtype=bool)
        steps = 0  # counted interactions per learner (lockstep)
        first_goal: dict[int, int | None] = {seed: None for seed in self.seeds}
        pending: list[dict] = []
        last_yield = 0

        while active.any():
            mu = self.act(obs)
            noise = s.noise_theta * noise + s.noise_scale * sigma_e * self.noise_eps.take(1)[:, 0]
            action = mu + noise  # sent unclipped: the env clips for dynamics, the reward uses it raw
            obs2, r, term, trunc = env.step(action)
            row = np.concatenate([obs, action[:, None], r[:, None], obs2, term[:, None].astype(np.float64)], axis=1)
            self.store(torch.from_numpy(row).to(torch.float32))
            steps += 1
            if self.count > s.learning_starts:
                for _ in range(s.minibatches):
                    self.update(self.sample())
            stats.add(r, mu)

            done = term | trunc
            if done.any():
                now = time.perf_counter() - t0
                for b in np.flatnonzero(done):
                    if active[b]:
                        seed = self.seeds[b]
                        if term[b] and first_goal[seed] is None:
                            first_goal[seed] = steps
                        n = int(env.t[b])
                        pending.append(
                            self._record(b, int(episode[b]), "train", steps, now, n, stats.ret[b], stats.disc[b], term[b],
                                         sigma_e[b], stats.abs_action[b] / n, stats.saturated[b] / n)  # fmt: skip
                        )
                    episode[b] += 1
                    sigma_e[b] = self.sigma_gens[b].random()
                rows = np.flatnonzero(done)
                env.reset(rows, np.concatenate([env.start_positions(self.env_gens[b], 1) for b in rows]))
                noise[rows] = 0.0
                stats.clear(rows)
                obs2 = env.observe()
            obs = obs2

            if s.eval_every and steps % s.eval_every == 0:
                ev = self.evaluate()
                now = time.perf_counter() - t0
                for b in np.flatnonzero(active):
                    pending.append(self._eval_record(b, ev, int(eval_episode[b]), steps, now))
                    eval_episode[b] += 1

            finished = []
            if budget is not None and steps >= budget and done.any():
                ended = active & done
                if ended.any():
                    vecs = self.actor_vectors()
                    for b in np.flatnonzero(ended):
                        active[b] = False
                        seed = self.seeds[b]
                        finished.append(
                            SeedResult(
                                seed=seed,
                                env_steps=steps,
                                final_params=vecs[b].copy(),
                                extra={"updates": self.updates, "episodes": int(episode[b]), "first_goal_env_steps": first_goal[seed]},
                            )
                        )
            if pending or finished or steps - last_yield >= 1000:
                last_yield = steps
                frac = 1.0 if budget is None else float(np.mean(np.where(active, min(steps / budget, 1.0), 1.0)))
                yield Event(
                    records=pending,
                    finished=finished,
                    env_steps={self.seeds[b]: steps for b in np.flatnonzero(active)},
                    fraction=frac,
                )
                pending = []

    def _eval_record(self, b: int, ev: dict, episode: int, steps: int, now: float) -> dict:
        return self._record(b, episode, "eval", steps, now, ev["length"][b], ev["episode_return"][b], ev["discounted_return"][b],
                            ev["reached_goal"][b], 0.0, ev["action_abs_mean"][b], ev["saturated_frac"][b])  # fmt: skip

    def _record(self, b, episode, phase, steps, now, length, ret, disc, goal, sigma_e, abs_mean, sat) -> dict:
        """One log row (docs/schema.md) for learner ``b``."""
        return {
            "seed": self.seeds[b],
            "episode": int(episode),
            "phase": phase,
            "env_steps": int(steps),
            "length": int(length),
            "episode_return": float(ret),
            "discounted_return": float(disc),
            "reached_goal": bool(goal),
            "generation": -1,
            "candidate": -1,
            "updates": self.updates,
            "wall_time_s": now,
            "sigma_e": float(sigma_e),
            "action_abs_mean": float(abs_mean),
            "saturated_frac": float(sat),
        }


__all__ = ["DDPG", "SATURATION"]
