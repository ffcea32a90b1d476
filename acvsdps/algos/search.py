"""The ask-evaluate-tell family (direct policy search), written once: CMA-ES is one strategy of it.

Per seed and generation::

    X   = strategy.ask()                       [popsize, n] candidate controllers
    f_k = fitness of candidate k               one noise-free episode each (or the mean of
                                               ``episodes_per_candidate``, every one counted)
    strategy.tell(X, f)                        (minimised; with obs_stats=... when the family is asked
                                               for the visited states' statistics: Search.obs_stats)
    evaluate strategy.mean once                (logged as phase=eval, NOT counted)
    test strategy.mean on K fixed starts       (eval_episodes = K > 0, at each eval_every point and at the
                                               run's end: phase=test, NOT counted)

The family owns everything but the strategy: the batched rollout of every candidate of every seed (on
the paper's car with the numba engine entirely in compiled code: :func:`acvsdps.numerics.engines.episodes`),
episodes per candidate, the count of interactions (as if the candidates had run one after another, in
the order the strategy returned them), the budget checked at a generation boundary, the mean's
noise-free evaluation record, the divergence checks, the records and checkpoint/restore.

A strategy (:class:`Strategy`) is one seed's search distribution, in the spirit of evosax's
``ask``/``tell``: it draws only from the generator it is given, and its state is JSON plus arrays.  An
algorithm of this family is a subclass of :class:`Search` that names its random stream and makes its
strategies (:meth:`Search.make_strategy`), and a settings dataclass with the fields of
:class:`SearchSettings` (``docs/design.md``, *Adding a search strategy*).
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from typing import Any, ClassVar, Protocol

import numpy as np

from acvsdps.algos.settings import SearchSettings  # noqa: F401  (re-exported: the family's settings)
from acvsdps.config import TrainSpec
from acvsdps.core import rng as rngs
from acvsdps.core.errors import CheckpointError
from acvsdps.core.protocols import Event, SeedResult
from acvsdps.core.state import StateMismatch
from acvsdps.envs import EnvCache, EnvFactory, default_env_factory, env_dims
from acvsdps.numerics import engines
from acvsdps.numerics.nets import make_controller


class Strategy(Protocol):
    """One seed's search distribution over flat controller vectors (``n`` parameters)."""

    popsize: int
    """Candidates per generation (the same every generation)."""

    def ask(self) -> np.ndarray:
        """``[popsize, n]`` float64 candidates."""

    def tell(self, candidates: np.ndarray, fitness: np.ndarray) -> None:
        """Update from the candidates :meth:`ask` gave and their fitness (lower is better).

        A strategy of a :class:`Search` whose :attr:`Search.obs_stats` is true is told
        ``tell(candidates, fitness, obs_stats={"count": [E], "sum": [E, obs_dim], "sq": [E, obs_dim]})``:
        for each of the seed's ``E = popsize * episodes_per_candidate`` counted episodes, in the
        order they are counted, its length and the float64 sums of the observations acted on and of their
        squares (:func:`acvsdps.numerics.engines.episodes`)."""

    @property
    def mean(self) -> np.ndarray:
        """``[n]``: the distribution's centre (evaluated noise-free each generation; the run's final controller)."""

    @property
    def sigma(self) -> float:
        """Its overall step size (logged with every record)."""

    def state(self, arrays: dict[str, np.ndarray], prefix: str) -> Any:
        """Its whole state as JSON, its arrays added to ``arrays`` under ``prefix`` (a checkpoint)."""

    def load_state(self, state: Any, arrays: dict[str, np.ndarray]) -> None:
        """Go on from :meth:`state`; raise :class:`acvsdps.core.state.StateMismatch` if it does not fit."""


class Search:
    """Independent strategies, one per seed, all their candidates rolled out in one batch per generation.

    A subclass sets :attr:`stream` (the name of the seeds' random stream its strategies draw from) and
    :attr:`display`, and implements :meth:`make_strategy`."""

    stream: ClassVar[str]
    """The random stream (:func:`acvsdps.core.rng.generator`) each seed's strategy draws from."""
    display: ClassVar[str] = "strategy"
    """How errors name the strategy's state (``pycma's optimiser``)."""
    obs_stats: bool = False
    """True: the candidates' rollouts also sum the observations visited and their squares, and
    :meth:`Strategy.tell` receives them (``obs_stats=``; ARS V2's state normalisation).  False (CMA-ES):
    neither is computed nor passed.  A subclass or an instance sets it; the mean's evaluation never has them."""

    def make_strategy(self, x0: np.ndarray, rng: np.random.Generator) -> Strategy:
        """A seed's strategy, centred on ``x0`` (a freshly initialised controller, float64), drawing from ``rng`` alone."""
        raise NotImplementedError

    def __init__(self, spec: TrainSpec, env_factory: EnvFactory | None = None):
        self.spec = spec
        self.s = spec.settings
        self.seeds = list(spec.seeds)
        self.env_factory = env_factory or default_env_factory(spec.env)
        # obs_dim -> h1 -> h2 -> act_dim: 2 -> h1 -> h2 -> 1 on the mountain car, a task's own on gym:<ID>
        # the controller settings are optional for a plug-in (read with the MLP's defaults when it has none)
        kind, basis, steps = (getattr(self.s, k, d) for k, d in (("controller", "mlp"), ("basis", 10), ("dmp_steps", 200)))
        self.controller = make_controller(kind, spec.hidden, self.s.activation, self.s.actor_output, *env_dims(spec.env), basis=basis, steps=steps,
                                          later=getattr(self.s, "later_activation", "tanh"))  # a plug-in's settings may predate it
        self.rngs = [rngs.generator(seed, self.stream) for seed in self.seeds]
        self.strategies: list[Strategy] = []
        for seed, g in zip(self.seeds, self.rngs):
            # the initial mean: a freshly initialised controller (spec §4), not zeros
            x0 = self.controller.init_vector(rngs.torch_generator(seed, "init")).double().numpy()
            self.strategies.append(self.make_strategy(x0, g))
        self.popsize = self.strategies[0].popsize if self.strategies else 0
        self.env_gens = [rngs.generator(x, "env") for x in self.seeds]
        self.eval_gens = [rngs.generator(x, "eval_env") for x in self.seeds]
        self.loop: dict | None = None  # the run's state between generations (see _fresh_loop)
        self._envs = EnvCache(spec.env, self.env_factory)
        #: The critic ranking of the candidates (CMA-ES's ``critic_runs``, :mod:`acvsdps.algos.critic_rank`), or None: every
        #: candidate is run.  With one, each generation after the first runs only the candidates it picks, every
        #: run's transitions go to its seed's replay and the strategy is told the critic's ranks for the others.
        self.ranking = None

    def fitness(self, ev: dict[str, np.ndarray]) -> np.ndarray:
        if self.s.fitness == "discounted":
            return -ev["discounted_return"]  # paper: -sum_t gamma^t r_t
        return 100.0 - ev["episode_return"]  # original code: 100 - sum_t r_t

    def _rollout(self, vecs: np.ndarray, gens: list[np.random.Generator], per_gen: int, obs_stats: bool = False,
                 transitions: bool = False) -> dict[str, np.ndarray]:
        env = self._envs.get(len(vecs))  # every row reset below
        pos = np.concatenate([env.start_positions(g, per_gen) for g in gens])
        policy = engines.make_policy(self.spec.engine, self.controller, vecs, self.spec.device)
        return engines.episodes(policy, env, pos, self.s.gamma, obs_stats=obs_stats, transitions=transitions)

    def test(self, means: np.ndarray) -> dict[str, np.ndarray]:
        """The ``eval_episodes`` test episodes of each mean of ``means [n, P]`` (not counted): noise-free,
        from the fixed starts (:meth:`acvsdps.envs.mountaincar.BatchedEnv.test_starts`); episode
        ``i * K + k`` is mean ``i``'s from start ``k``."""
        K = int(self.s.eval_episodes)
        return engines.test_episodes(self.spec.engine, self.controller, means, self._envs.get(len(means) * K), K, self.s.gamma, self.spec.device)

    def _first_episode(self, gen: int, per: int) -> int:
        """The index of generation ``gen``'s first counted episode (``per`` of them per generation; with a critic
        ranking all ``popsize`` candidates' episodes in generation 0, then ``per`` per generation)."""
        if self.ranking is None or gen == 0:
            return gen * per
        return self.popsize * self.s.episodes_per_candidate + (gen - 1) * per

    def _fresh_loop(self) -> dict:
        n = len(self.seeds)
        return {
            "env_steps": np.zeros(n, dtype=np.int64),
            "best": [(math.inf, None) for _ in self.seeds],
            "first_goal": [None] * n,
            "active": list(range(n)),
            "tested": np.zeros(n, dtype=np.int64),  # eval_every periods whose test is done (env_steps // eval_every)
            "gen": 0,
            "elapsed": 0.0,
        }

    def run(self) -> Iterator[Event]:
        s, lam = self.s, self.popsize
        budget = self.spec.budget
        if self.loop is None:
            self.loop = self._fresh_loop()
        st = self.loop
        env_steps, best, first_goal, active = st["env_steps"], st["best"], st["first_goal"], st["active"]
        gen = st["gen"]
        t0 = time.perf_counter() - st["elapsed"]
        reps = s.episodes_per_candidate  # episodes per candidate, every one counted; the fitness is their mean
        es = self.strategies
        ranking = self.ranking
        while active:
            X = {b: es[b].ask() for b in active}
            # the candidates run: all, or (critic ranking, after the first generation) those the critic ranks best
            screened = ranking is not None and gen > 0
            run, rest = {}, {}
            for b in active:
                run[b], rest[b] = ranking.choose(b, X[b]) if screened else (np.arange(lam), np.arange(0))
            n_run = len(run[active[0]])  # the same for every seed
            per = n_run * reps  # episodes per seed and generation
            vecs = np.concatenate([np.asarray(X[b])[run[b]] for b in active])
            learns = ranking is not None and ranking.learns  # a critic: the episodes' transitions are recorded for it
            ev = self._rollout(vecs if reps == 1 else np.repeat(vecs, reps, axis=0), [self.env_gens[b] for b in active], per, self.obs_stats,
                               learns)  # fmt: skip
            fit_ep = self.fitness(ev)  # per episode
            fit = fit_ep if reps == 1 else fit_ep.reshape(-1, reps).mean(axis=1)  # per candidate run
            ends = np.cumsum(ev["length"]) if learns else None  # the episodes' transitions, row after row
            records = []
            diverged = []
            now = time.perf_counter() - t0
            first = self._first_episode(gen, per)
            for i, b in enumerate(active):
                sl = slice(i * n_run, (i + 1) * n_run)
                counted = env_steps[b] + np.cumsum(ev["length"][i * per : (i + 1) * per])  # as if run one after another
                sigma = float(es[b].sigma)  # the step size the candidates were drawn with
                for e in range(per):
                    j, k = i * per + e, e // reps  # episode j of the batch is one of candidate k's (run[b][k] of the strategy's)
                    if ev["reached_goal"][j] and first_goal[b] is None:
                        first_goal[b] = int(counted[e])
                    records.append(self._record(b, first + e, "train", int(counted[e]), ev, j, gen, run[b][k], now, fit[i * n_run + k], sigma))
                env_steps[b] = counted[-1]
                if not (np.isfinite(vecs[sl]).all() and np.isfinite(fit[sl]).all()):
                    diverged.append(b)  # NaN or inf in a candidate or its fitness: this seed stops here (issue 7)
                    continue
                k_best = int(np.argmin(fit[sl]))  # the best candidate run (the others' fitness is the critic's rank)
                if fit[sl][k_best] < best[b][0]:
                    best[b] = (float(fit[sl][k_best]), np.asarray(X[b][run[b][k_best]]).copy())
                told = ranking.fitness(fit[sl], run[b], rest[b]) if screened else fit[sl]
                if self.obs_stats:
                    eps = slice(i * per, (i + 1) * per)  # this seed's episodes, in counting order
                    es[b].tell(X[b], told, obs_stats={"count": ev["length"][eps], "sum": ev["obs_sum"][eps], "sq": ev["obs_sq"][eps]})
                else:
                    es[b].tell(X[b], told)
                if not (np.isfinite(es[b].mean).all() and np.isfinite(es[b].sigma)):
                    diverged.append(b)
                elif learns:  # the episodes' transitions into the seed's replay; its critic learns towards the new mean
                    lo = int(ends[i * per - 1]) if i else 0
                    ranking.learn(b, ev["transitions"][lo : int(ends[(i + 1) * per - 1])], es[b].mean)
            # the distribution mean after the update: one noise-free episode each, logged, NOT counted
            told = [b for b in active if b not in diverged]
            if told:
                means = np.stack([es[b].mean for b in told])
                ev_m = self._rollout(means, [self.eval_gens[b] for b in told], 1)
                fit_m = self.fitness(ev_m)
                for i, b in enumerate(told):
                    records.append(self._record(b, gen, "eval", int(env_steps[b]), ev_m, i, gen, -1, now, fit_m[i], float(es[b].sigma)))
                K, every = int(getattr(s, "eval_episodes", 0)), int(getattr(s, "eval_every", 0))
                last = gen + 1 >= s.generations
                due = [i for i, b in enumerate(told) if K and (last or (budget is not None and env_steps[b] >= budget)
                                                               or (every and env_steps[b] // every > st["tested"][b]))]  # fmt: skip
                if due:  # the mean's K test episodes from the fixed starts, logged, NOT counted
                    ev_t = self.test(means[due])
                    fit_t = self.fitness(ev_t)
                    for d, i in enumerate(due):
                        b = told[i]
                        if every:
                            st["tested"][b] = env_steps[b] // every
                        for k in range(K):
                            j = d * K + k
                            records.append(self._record(b, gen * K + k, "test", int(env_steps[b]), ev_t, j, gen, k, now, fit_t[j], float(es[b].sigma)))
            gen += 1
            finished = []
            for b in list(active):
                stop = b in diverged or gen >= s.generations or (budget is not None and env_steps[b] >= budget)
                if stop:
                    active.remove(b)
                    extra = {
                        "generations": gen,
                        "popsize": lam,
                        "sigma": float(es[b].sigma),
                        "best_fitness": best[b][0],
                        "best_params": None if best[b][1] is None else best[b][1].tolist(),
                        "first_goal_env_steps": first_goal[b],
                    }
                    if b in diverged:
                        extra["diverged_at_env_steps"] = int(env_steps[b])
                    finished.append(
                        SeedResult(
                            seed=self.seeds[b],
                            env_steps=int(env_steps[b]),
                            final_params=np.asarray(es[b].mean, dtype=np.float64).copy(),
                            extra=extra,
                            status="diverged" if b in diverged else "complete",
                        )
                    )
            frac = gen / s.generations
            if budget is not None:
                frac = max(frac, float(np.mean(np.minimum(env_steps / budget, 1.0))))
            st.update(gen=gen, elapsed=time.perf_counter() - t0)
            yield Event(
                records=records,
                finished=finished,
                env_steps={self.seeds[b]: int(env_steps[b]) for b in active},
                fraction=1.0 if not active else min(frac, 1.0),
            )

    # -- checkpoints ---------------------------------------------------------------------------------
    def checkpoint(self) -> dict[int, tuple[dict, dict[str, np.ndarray]]]:
        """Each active seed's whole state, ``{seed: (json, arrays)}``, between two generations."""
        st = self.loop
        if st is None:
            return {}
        out = {}
        for b in st["active"]:
            arrays: dict[str, np.ndarray] = {}
            best_f, best_x = st["best"][b]
            if best_x is not None:
                arrays["best_params"] = np.asarray(best_x)
            meta = {
                "gen": st["gen"],
                "elapsed": st["elapsed"],
                "env_steps": int(st["env_steps"][b]),
                "first_goal": st["first_goal"][b],
                "best_fitness": best_f,
                "tested": int(st["tested"][b]),
                "generators": {self.stream: self.rngs[b].bit_generator.state, "env": self.env_gens[b].bit_generator.state,
                               "eval_env": self.eval_gens[b].bit_generator.state},  # fmt: skip
                "strategy": self.strategies[b].state(arrays, "es/"),
            }
            if self.ranking is not None:
                meta["ranking"] = self.ranking.state(b, arrays, "critic/")
            out[self.seeds[b]] = (meta, arrays)
        return out

    @staticmethod
    def group_key(meta: dict, arrays: dict[str, np.ndarray]) -> tuple:
        return (meta["gen"],)

    def restore(self, states: list[tuple[dict, dict[str, np.ndarray]]]) -> None:
        """Set every seed (``self.seeds`` order) from :meth:`checkpoint` states of the same generation."""
        if len({self.group_key(m, a) for m, a in states}) > 1:
            raise ValueError("seeds resumed together must be at the same generation")
        loop = self._fresh_loop()
        for b, (meta, arrays) in enumerate(states):
            self.rngs[b].bit_generator.state = meta["generators"][self.stream]
            self.env_gens[b].bit_generator.state = meta["generators"]["env"]
            self.eval_gens[b].bit_generator.state = meta["generators"]["eval_env"]
            try:
                self.strategies[b].load_state(meta["strategy"], arrays)
                if self.ranking is not None:
                    if "ranking" not in meta:
                        raise StateMismatch("no critic ranking state")
                    self.ranking.load_state(b, meta["ranking"], arrays, "critic/")
            except StateMismatch as e:
                raise CheckpointError(f"checkpoint of seed {self.seeds[b]} does not fit this {self.display} ({e}): pass --restart to discard it") from None
            loop["env_steps"][b] = meta["env_steps"]
            loop["first_goal"][b] = meta["first_goal"]
            loop["tested"][b] = int(meta.get("tested", 0))
            loop["best"][b] = (meta["best_fitness"], np.array(arrays["best_params"]) if "best_params" in arrays else None)
        loop["gen"] = int(states[0][0]["gen"])
        loop["elapsed"] = float(states[0][0]["elapsed"])
        self.loop = loop

    def _record(self, b, episode, phase, steps, ev, j, gen, cand, now, fitness, sigma) -> dict:
        return {
            "seed": self.seeds[b],
            "episode": int(episode),
            "phase": phase,
            "env_steps": steps,
            "length": int(ev["length"][j]),
            "episode_return": float(ev["episode_return"][j]),
            "discounted_return": float(ev["discounted_return"][j]),
            "reached_goal": bool(ev["reached_goal"][j]),
            "generation": int(gen),
            "candidate": int(cand),
            "updates": int(gen + 1) if phase in ("eval", "test") else int(gen),
            "wall_time_s": now,
            "fitness": float(fitness),
            "sigma": sigma,
            "action_abs_mean": float(ev["action_abs_mean"][j]),
            "saturated_frac": float(ev["saturated_frac"][j]),
        }
