"""The off-policy actor-critic family, written once: DDPG is one algorithm of it.

Each learner (one seed per leading index) has its own networks, optimiser states, replay buffer,
exploration noise and sampling streams; the learners share only the arithmetic.  All of them take one
environment step per loop iteration, so their interaction counts stay in lockstep and so does "the buffer
holds more than ``learning_starts`` samples"; each ends at its first episode boundary at or after the
budget.  One step, per learner::

    a   = mu(s) + n,   n <- theta n + scale sigma_e eps      (AR(1) noise per action dimension, reset
                                                              each episode; sigma_e = 1, then U(0, 1))
    store (s, a, r, s', goal) in the buffer                  (spec §3: the first F slots kept once full;
                                                              `replay`: a random slot of the last M - F, or the oldest)
    steps += 1                                               (counted interactions, the same for every learner)
    if the buffer holds > learning_starts samples and steps % train_freq == 0:
        repeat `minibatches` times:                          (`train_freq` 1, the paper: every step)
            the algorithm's update on a fresh minibatch      (uniform, with replacement)

The family owns all of that - the step loop, the replay rule and its lockstep draws, the exploration
noise, the interaction accounting, the records, the noise-free evaluations, the divergence checks and
checkpoint/restore.  An algorithm of the family (a subclass of :class:`OffPolicy`) supplies its settings
(a dataclass with the fields of :class:`OffPolicySettings`, and its own), the state of its networks and
its update, as a :class:`Learners` object (:meth:`OffPolicy.make_learners`), and the final controller of
each learner (:meth:`OffPolicy.actor_vectors`, of the :class:`acvsdps.numerics.nets.Controller` it sets as
``self.actor``; the test episodes of ``eval_episodes`` run it).  ``docs/design.md``, *Adding an off-policy algorithm*.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from typing import Any, Protocol

import numpy as np
import torch

from acvsdps.algos.settings import OFFPOLICY_RANGES, OffPolicySettings, check_replay, replay_capacity  # noqa: F401  (re-exported: the family's settings)
from acvsdps.config import TrainSpec
from acvsdps.core import rng as rngs
from acvsdps.core.protocols import Event, SeedResult
from acvsdps.envs import EnvCache, EnvFactory, default_env_factory, env_dims
from acvsdps.numerics import engines
from acvsdps.numerics.nets import views
from acvsdps.numerics.rollout import EpisodeStats


class Learners(Protocol):
    """An algorithm's learners on one engine: their networks, optimiser states and replay buffers, and the
    arithmetic of acting and updating (``numba`` or ``torch``, :mod:`acvsdps.numerics.engines`)."""

    buffer: Any
    """The replay buffers ``[L, capacity, width]`` (rows s | a | r | s' | goal), numpy or torch."""
    steps: int
    """Updates done so far (the same for every learner)."""
    policy: Any
    """The current actors as an :data:`acvsdps.numerics.engines.Policy` (noise-free evaluation episodes)."""

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Noise-free actions ``mu(s)`` ``[L]`` (``[L, act_dim]`` with several actions; float64)."""

    def store(self, slot: np.ndarray, rows: np.ndarray) -> None:
        """Write one transition ``[L, width]`` per learner into its buffer at ``slot`` ``[L]``."""

    def update(self, idx: np.ndarray, n_updates: int, buffer: Any = None) -> None:
        """``n_updates`` updates per learner; minibatch ``k`` is ``buffer[l, idx[l, kN:(k+1)N]]``."""

    def set_steps(self, steps: int) -> None: ...

    def state_arrays(self) -> dict[str, Any]:
        """Every ``[L, ...]`` array of the learners' state but the buffer (checkpointed, checked finite)."""


class OffPolicy:
    """Batched off-policy learners for ``spec.seeds``.  A subclass implements :meth:`make_learners` and
    :meth:`actor_vectors`; it may replace :meth:`explore` (how the action sent is made from ``mu(s)``)."""

    #: The lockstep streams the family draws from (uniform slots and indices, normal noise, uniform
    #: warm-up actions) and the per-episode generators; every one is checkpointed.
    STREAMS = ("noise_eps", "replay_u", "batch_u", "warmup_u")
    GENERATORS = ("sigma_gens", "env_gens", "eval_gens")
    #: The paper's per-episode exploration scale (spec §3): sigma_e = 1 in the first episode, then
    #: U(0, 1) drawn per episode.  An algorithm without it (TD3, SAC) sets False: sigma_e stays 1.
    SIGMA_SCHEDULE = True

    def explore(self, obs: np.ndarray, mu: np.ndarray, noise: np.ndarray, sigma_e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The action sent and stored ``[L]`` (``[L, act_dim]``), and the noise state carried to the next step
        (reset to zeros at each learner's episode start), from the noise-free actions ``mu``.  The family's:
        AR(1) noise per action dimension, ``n <- noise_theta n + noise_scale sigma_e eps`` (spec §3; with
        ``noise_theta = 0`` plain Gaussian noise), the action sent unclipped.  One draw of ``noise_eps`` per
        action dimension and step, whatever an algorithm makes of it (lockstep)."""
        s = self.s
        if self.n_act == 1:
            noise = s.noise_theta * noise + s.noise_scale * sigma_e * self.noise_eps.take(1)[:, 0]
        else:  # one AR(1) process per action dimension, one normal draw each
            noise = s.noise_theta * noise + s.noise_scale * sigma_e[:, None] * self.noise_eps.take(self.n_act)
        if self.clip_actions:  # Stable-Baselines3's: the noisy action clipped to the bounds before it is sent and stored
            return np.clip(mu + noise, -1.0, 1.0), noise
        return mu + noise, noise

    def make_learners(self, n_obs: int, n_act: int, capacity: int) -> Learners:
        """The learners of ``self.seeds`` (initialised from each seed's ``init`` stream), replay buffers of ``capacity`` rows."""
        raise NotImplementedError

    def actor_vectors(self) -> np.ndarray:
        """``[L, P]`` float64: each learner's current controller, flat in the nn.Linear layout (spec §2 order)."""
        return self.actor.to_vectors(views(self.actor_theta.cpu(), self.actor.shapes)).double().numpy()

    def learners(self, numba: type, torch_engine: type, *args) -> Learners:
        """The learners on the spec's engine: ``numba(*args)``, or ``torch_engine(*args, device)``."""
        return numba(*args) if self.spec.engine == "numba" else torch_engine(*args, self.spec.device)

    def draws(self, samples: int) -> dict[str, np.ndarray]:
        """The random draws of updates on ``samples`` minibatch samples in all, besides their minibatches, as the keywords
        of the engine's ``update`` (TD3's target smoothing, SAC's normals), taken from the algorithm's lockstep streams;
        none by default."""
        return {}

    def __getattr__(self, name: str):
        """The engine's flat ``[L, P]`` networks (its ``NETWORKS``: ``actor_theta``, ``critic_target``...) as torch tensors."""
        engine = self.__dict__.get("engine")
        if engine is not None and name in engine.NETWORKS:
            return engine.tensors()[name]
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def __init__(self, spec: TrainSpec, env_factory: EnvFactory | None = None):
        self.spec = spec
        self.s = s = spec.settings
        self.seeds = list(spec.seeds)
        self.L = len(self.seeds)
        self.env_factory = env_factory or default_env_factory(spec.env)
        n_obs, self.n_act = env_dims(spec.env)  # 2 and 1 on the mountain car; a Gymnasium task's own
        self.engine = self.make_learners(n_obs, self.n_act, replay_capacity(spec))  # never more rows than the run can fill
        self.count = 0  # samples ever stored (the same for every learner)

        self.noise_eps = rngs.Lockstep([rngs.generator(x, "noise") for x in self.seeds], "normal")
        self.replay_u = rngs.Lockstep([rngs.generator(x, "replay") for x in self.seeds], "uniform")
        self.batch_u = rngs.Lockstep([rngs.generator(x, "batch") for x in self.seeds], "uniform", block=64 * 1024)
        self.warmup_u = rngs.Lockstep([rngs.generator(x, "warmup") for x in self.seeds], "uniform", block=1024)  # read only while random_steps last
        self.random_steps = int(getattr(s, "random_steps", 0))
        # optional family settings (an algorithm without the field keeps the class's choice): the paper's
        # per-episode sigma_e, and clipping the explored action into [-1, 1] (DDPG: on and off by default)
        self.sigma_schedule = bool(getattr(s, "sigma_schedule", self.SIGMA_SCHEDULE))
        self.clip_actions = bool(getattr(s, "clip_actions", False))
        # the factor ladder's (issue 20; OFFPOLICY_NEUTRAL: the paper's loop): updates every train_freq-th counted
        # interaction only, and which slot a new sample overwrites once the buffer is full
        self.train_freq = int(getattr(s, "train_freq", 1))
        self.fifo = getattr(s, "replay", "random") == "fifo"
        self.sigma_gens = [rngs.generator(x, "sigma") for x in self.seeds]
        self.env_gens = [rngs.generator(x, "env") for x in self.seeds]
        self.eval_gens = [rngs.generator(x, "eval_env") for x in self.seeds]
        self.loop: dict | None = None  # the run's state between events (see _fresh_loop)
        self._eval_envs = EnvCache(spec.env, self.env_factory)  # a Gymnasium task's evaluation environments, made once

    # -- replay buffer (spec §3) -----------------------------------------------------------------
    @property
    def buffer(self):
        """The replay buffers ``[L, capacity, width]`` (rows s | a | r | s' | goal; width 7 on the mountain car), numpy or torch by engine."""
        return self.engine.buffer

    def store(self, rows: np.ndarray) -> None:
        """Store one transition ``[L, width]`` per learner."""
        M, F = self.s.buffer_size, self.s.buffer_keep
        u = self.replay_u.take(1)[:, 0]  # drawn every step so the stream stays in lockstep (read by the random rule only)
        if self.count < M:
            slot = np.full(self.L, self.count, dtype=np.int64)
        elif self.fifo:
            # replay=fifo: once full, overwrite the oldest of the last M - F (a ring over slots F..M-1); the first F are kept
            slot = np.full(self.L, F + (self.count - M) % (M - F), dtype=np.int64)
        else:
            # once full, overwrite a uniformly random slot among the last M - F; the first F are kept
            slot = F + np.minimum((u * (M - F)).astype(np.int64), M - F - 1)
        self.engine.store(slot, np.asarray(rows, dtype=np.float32))
        self.count += 1

    def sample_indices(self, n_batches: int = 1) -> np.ndarray:
        """Indices ``[L, n_batches * N]`` of ``n_batches`` minibatches, uniform with replacement over the filled part."""
        size = min(self.count, self.s.buffer_size)
        u = self.batch_u.take(self.s.batch_size * n_batches)
        return np.minimum((u * size).astype(np.int64), size - 1)

    def train_step(self) -> None:
        """The ``minibatches`` updates of one environment step, each on a fresh minibatch (and fresh :meth:`draws`)."""
        n = self.s.minibatches
        self.engine.update(self.sample_indices(n), n, **self.draws(n * self.s.batch_size))

    def update(self, batch, **draws: np.ndarray) -> None:
        """One update of every learner on the minibatch ``batch [L, N, width]`` (tests: the checks against the readable
        form), with the given draws (by default the next of the algorithm's streams: :meth:`draws`)."""
        batch = batch.cpu().numpy() if isinstance(batch, torch.Tensor) else np.asarray(batch)
        batch = np.ascontiguousarray(batch, dtype=np.float32)
        idx = np.tile(np.arange(batch.shape[1]), (batch.shape[0], 1))
        self.engine.update(idx, 1, buffer=batch, **(draws or self.draws(batch.shape[1])))

    @property
    def updates(self) -> int:
        """Updates done so far (the same for every learner)."""
        return self.engine.steps

    # -- acting ----------------------------------------------------------------------------------
    def act(self, obs: np.ndarray) -> np.ndarray:
        """Noise-free actions ``mu(s)`` ``[L]`` (float64) of the current actors."""
        return self.engine.act(obs)

    def evaluate(self) -> dict[str, np.ndarray]:
        """One noise-free episode per learner on a separate environment (not counted).  A Gymnasium task's
        environments are made once (each evaluation resets every row from its evaluation stream)."""
        env = self._eval_envs.get(self.L)
        pos = np.concatenate([env.start_positions(g, 1) for g in self.eval_gens])
        return engines.episodes(self.engine.policy, env, pos, self.s.gamma)

    def test(self, rows: np.ndarray) -> dict[str, np.ndarray]:
        """The ``eval_episodes`` test episodes of learners ``rows`` (not counted): each learner's current
        controller, noise-free, from the fixed starts (:meth:`acvsdps.envs.mountaincar.BatchedEnv.test_starts`);
        episode ``i * K + k`` is learner ``rows[i]``'s from start ``k``."""
        K = int(self.s.eval_episodes)
        vecs = self.actor_vectors()[np.asarray(rows)]
        return engines.test_episodes(self.spec.engine, self.actor, vecs, self._eval_envs.get(len(rows) * K), K, self.s.gamma, self.spec.device)

    def _test_records(self, rows: np.ndarray, test_episode: np.ndarray, steps: int, now: float) -> list[dict]:
        """The test episodes of ``rows`` as log rows (``phase=test``, ``candidate`` = the start's index)."""
        K = int(self.s.eval_episodes)
        ev = self.test(rows)
        out = []
        for i, b in enumerate(rows):
            for k in range(K):
                j = i * K + k
                rec = self._record(b, int(test_episode[b]), "test", steps, now, ev["length"][j], ev["episode_return"][j], ev["discounted_return"][j],
                                   ev["reached_goal"][j], 0.0, ev["action_abs_mean"][j], ev["saturated_frac"][j])  # fmt: skip
                rec["candidate"] = k
                out.append(rec)
                test_episode[b] += 1
        return out

    # -- the run ---------------------------------------------------------------------------------
    def _fresh_loop(self) -> dict:
        """The run's state at interaction 0 (what :meth:`checkpoint` saves and :meth:`restore` sets)."""
        L = self.L
        env = self.env_factory(L)
        env.reset(None, np.concatenate([env.start_positions(g, 1) for g in self.env_gens]))
        return {
            "env": env,
            "obs": env.observe(),
            "noise": np.zeros(L) if self.n_act == 1 else np.zeros((L, self.n_act)),  # per action dimension
            "sigma_e": np.ones(L),  # spec §3: sigma_e = 1 in the first episode, then U(0, 1) per episode
            "stats": EpisodeStats(L, self.s.gamma),
            "episode": np.zeros(L, dtype=np.int64),
            "eval_episode": np.zeros(L, dtype=np.int64),
            "test_episode": np.zeros(L, dtype=np.int64),
            "active": np.ones(L, dtype=bool),
            "steps": 0,  # counted interactions per learner (lockstep)
            "first_goal": {seed: None for seed in self.seeds},
            "last_yield": 0,
            "elapsed": 0.0,
        }

    def run(self) -> Iterator[Event]:
        s = self.s
        budget = self.spec.budget
        if self.loop is None:
            self.loop = self._fresh_loop()
        st = self.loop
        env, obs, noise, sigma_e, stats = st["env"], st["obs"], st["noise"], st["sigma_e"], st["stats"]
        episode, eval_episode, active, first_goal = st["episode"], st["eval_episode"], st["active"], st["first_goal"]
        test_episode = st["test_episode"]
        tests = int(getattr(s, "eval_episodes", 0))  # K test episodes per evaluation point, and at each learner's end
        steps, last_yield = st["steps"], st["last_yield"]
        t0 = time.perf_counter() - st["elapsed"]
        pending: list[dict] = []
        diverged = np.zeros(self.L, dtype=bool)

        any_diverged = False
        while np.count_nonzero(active):  # count_nonzero: one C call (ndarray.any() about 4 us a step, twice)
            mu = self.act(obs)
            flat = mu.ravel()
            if not math.isfinite(flat @ flat):  # a NaN or inf in an actor (a cheap test first): that learner stops here
                bad = active & ~np.isfinite(mu.reshape(self.L, -1)).all(1)
                diverged |= bad
                any_diverged |= bool(bad.any())
            action, noise = self.explore(obs, mu, noise, sigma_e)  # DDPG: sent unclipped (the env clips for dynamics, the reward uses it raw)
            if steps < self.random_steps:  # warm-up: uniform actions in [-1, 1] (TD3's start_timesteps), the exploration above still drawn
                u = self.warmup_u.take(self.n_act) * 2.0 - 1.0
                action = u[:, 0] if self.n_act == 1 else u
            obs2, r, term, trunc = env.step(action)
            self.store(np.concatenate([obs, action.reshape(self.L, -1), r[:, None], obs2, term[:, None]], axis=1, dtype=np.float32))
            steps += 1
            # the step's updates: after its transition is stored and counted, before its episode's end is handled; with
            # train_freq > 1 only at the counted interactions k * train_freq (SB3 trains after collecting train_freq steps)
            if self.count > s.learning_starts and (self.train_freq == 1 or steps % self.train_freq == 0):
                self.train_step()
            stats.add(r, mu)

            done = term | trunc
            done_any = bool(np.count_nonzero(done))
            if done_any:
                now = time.perf_counter() - t0
                for b in np.flatnonzero(done):
                    if active[b] and not diverged[b]:
                        seed = self.seeds[b]
                        if term[b] and first_goal[seed] is None:
                            first_goal[seed] = steps
                        n = int(env.t[b])
                        pending.append(
                            self._record(b, int(episode[b]), "train", steps, now, n, stats.ret[b], stats.disc[b], term[b],
                                         sigma_e[b], stats.abs_action[b] / n, stats.saturated[b] / n)  # fmt: skip
                        )
                    episode[b] += 1
                    if self.sigma_schedule:
                        sigma_e[b] = self.sigma_gens[b].random()
                rows = np.flatnonzero(done)
                env.reset(rows, np.concatenate([env.start_positions(self.env_gens[b], 1) for b in rows]))
                noise[rows] = 0.0
                stats.clear(rows)
                obs2 = env.observe()
            obs = obs2

            tested_now = False
            if s.eval_every and steps % s.eval_every == 0:
                ev = self.evaluate()
                now = time.perf_counter() - t0
                for b in np.flatnonzero(active & ~diverged):
                    pending.append(self._eval_record(b, ev, int(eval_episode[b]), steps, now))
                    eval_episode[b] += 1
                if tests and (active & ~diverged).any():
                    pending += self._test_records(np.flatnonzero(active & ~diverged), test_episode, steps, now)
                    tested_now = True

            finished = []
            if steps % 1000 == 0:  # every parameter and optimiser moment, not only the action, now and then
                bad = active & ~engines.finite_rows(self.engine)
                diverged |= bad
                any_diverged |= bool(bad.any())
            at_end = budget is not None and steps >= budget and done_any
            ended = (active & diverged) | (active & done if at_end else False) if (any_diverged or at_end) else None
            if ended is not None and ended.any():
                diverged |= ended & ~engines.finite_rows(self.engine)  # and at the end of every run
                last = np.flatnonzero(ended & ~diverged)
                if tests and not tested_now and len(last):  # the final test of each learner that ends here
                    pending += self._test_records(last, test_episode, steps, time.perf_counter() - t0)
                vecs = self.actor_vectors()
                for b in np.flatnonzero(ended):
                    active[b] = False
                    seed = self.seeds[b]
                    extra = {"updates": self.updates, "episodes": int(episode[b]), "first_goal_env_steps": first_goal[seed]}
                    if diverged[b]:  # the counted interaction whose action (or a parameter after it) was not finite
                        extra["diverged_at_env_steps"] = steps
                    finished.append(
                        SeedResult(seed=seed, env_steps=steps, final_params=vecs[b].copy(), extra=extra, status="diverged" if diverged[b] else "complete")
                    )
            if pending or finished or steps - last_yield >= 1000:
                last_yield = steps
                frac = 1.0 if budget is None else float(np.mean(np.where(active, min(steps / budget, 1.0), 1.0)))
                st.update(obs=obs, noise=noise, steps=steps, last_yield=last_yield, elapsed=time.perf_counter() - t0)
                yield Event(
                    records=pending,
                    finished=finished,
                    env_steps={self.seeds[b]: steps for b in np.flatnonzero(active)},
                    fraction=frac,
                )
                pending = []

    # -- checkpoints ---------------------------------------------------------------------------------
    def checkpoint(self) -> dict[int, tuple[dict, dict[str, np.ndarray]]]:
        """Each active learner's whole state, ``{seed: (json, arrays)}``, between two events of :meth:`run`."""
        st = self.loop
        if st is None:
            return {}
        filled = min(self.count, self.engine.buffer.shape[1])
        out = {}
        for b in np.flatnonzero(st["active"]):
            arrays = {f"engine/{k}": v for k, v in engines.row_state(self.engine, b, filled).items()}
            arrays.update({f"env/{k}": v for k, v in st["env"].row_state(b).items()})
            arrays.update({f"stats/{k}": v for k, v in st["stats"].row_state(b).items()})
            streams = {}
            for name in self.STREAMS:
                gen_state, unread = getattr(self, name).row_state(b)
                arrays[f"unread/{name}"] = unread
                streams[name] = gen_state
            meta = {
                "steps": st["steps"], "count": self.count, "updates": self.updates, "last_yield": st["last_yield"],
                "elapsed": st["elapsed"], "episode": int(st["episode"][b]), "eval_episode": int(st["eval_episode"][b]),
                "test_episode": int(st["test_episode"][b]),
                "first_goal": st["first_goal"][self.seeds[b]], "obs": st["obs"][b].tolist(), "noise": st["noise"][b].tolist(),
                "sigma_e": float(st["sigma_e"][b]), "streams": streams,
                "generators": {name: getattr(self, name)[b].bit_generator.state for name in self.GENERATORS},
            }  # fmt: skip
            out[self.seeds[b]] = (meta, arrays)
        return out

    @staticmethod
    def group_key(meta: dict, arrays: dict[str, np.ndarray]) -> tuple:
        """Learners that can go on together: the same interaction, update and stream positions (lockstep)."""
        unread = tuple(len(arrays[f"unread/{n}"]) for n in sorted(meta["streams"]))
        return (meta["steps"], meta["count"], meta["updates"], meta["last_yield"], *unread)

    def restore(self, states: list[tuple[dict, dict[str, np.ndarray]]]) -> None:
        """Set every learner (``self.seeds`` order) from :meth:`checkpoint` states taken at the same point."""
        metas = [m for m, _ in states]
        if len({self.group_key(m, a) for m, a in states}) > 1:
            raise ValueError("learners resumed together must be at the same point")
        m0 = metas[0]
        loop = self._fresh_loop()
        self.count = int(m0["count"])
        engines.load_rows(self.engine, [{k[7:]: v for k, v in a.items() if k.startswith("engine/")} for _, a in states], m0["updates"])
        loop["env"].load_rows([{k[4:]: v for k, v in a.items() if k.startswith("env/")} for _, a in states])
        loop["stats"].load_rows([{k[6:]: v for k, v in a.items() if k.startswith("stats/")} for _, a in states])
        for name in self.STREAMS:
            getattr(self, name).load_rows([m["streams"][name] for m in metas], [a[f"unread/{name}"] for _, a in states])
        for name in self.GENERATORS:
            for g, m in zip(getattr(self, name), metas):
                g.bit_generator.state = m["generators"][name]
        loop.update(
            obs=np.array([m["obs"] for m in metas], dtype=np.float64),
            noise=np.array([m["noise"] for m in metas], dtype=np.float64),
            sigma_e=np.array([m["sigma_e"] for m in metas], dtype=np.float64),
            episode=np.array([m["episode"] for m in metas], dtype=np.int64),
            eval_episode=np.array([m["eval_episode"] for m in metas], dtype=np.int64),
            test_episode=np.array([m.get("test_episode", 0) for m in metas], dtype=np.int64),
            first_goal={seed: m["first_goal"] for seed, m in zip(self.seeds, metas)},
            steps=int(m0["steps"]), last_yield=int(m0["last_yield"]), elapsed=float(m0["elapsed"]),
        )  # fmt: skip
        self.loop = loop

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


def warm_up(name: str) -> None:
    """Compile (or load from numba's on-disk cache) the numba kernels of the off-policy algorithm ``name`` by running it:
    one learner of a tiny spec on the paper's car, updating from its 9th step to its first episode's end (the kernels
    take the networks' shapes, depths and activations as runtime values, so that one compilation serves every run)."""
    from acvsdps.config import make_spec
    from acvsdps.core.registry import get_backend

    spec = make_spec(name, budget=32, batch_size=4, learning_starts=8, random_steps=0)
    for _ in get_backend(name)(spec).run():
        pass
