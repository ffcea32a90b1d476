"""CMA-ES whose candidates are ranked in part by a critic (issue 20, the factor ladder's *critic* rung):
``--set critic_runs=K``.

The paper's third explanation of DDPG's advantage (§5) is its critic, which "summarises" the performance of an
action without running the trajectory that follows.  This gives a direct search the same: each seed keeps a
critic ``Q(s, a)`` learned from every transition its real episodes have produced, and each generation only
``K`` of the ``lambda`` candidates are run, the ``K`` the critic ranks best; the others are ranked by the critic
alone.  This is surrogate pre-selection (pre-screening) as in metamodel-assisted evolution strategies
(Emmerich, Giotis, Oezdemir, Baeck & Giannakoglou 2002; Jin 2005, *A comprehensive survey of fitness
approximation in evolutionary computation*), with the surrogate an actor-critic's critic, as CEM-RL and ERL
bring DDPG's critic to a population (Pourchot & Sigaud 2019; Khadka & Tumer 2018).

Per seed and generation (after the first, whose ``lambda`` candidates are all run, the critic having seen nothing):

    X [lambda, n]        = strategy.ask()
    J_k                  = mean_m Q(s_m, mu_{X_k}(s_m))     over M = :data:`SCORE_STATES` states drawn uniformly
                                                           from the replay (the same states for every candidate)
    run                  = the K candidates of highest J (run in the strategy's order, every step counted)
    f                    = their real fitness; the others ranked after them, in the order of J
                           (fitness max(f_run) + 1, + 2, ...: pycma is rank-based)
    strategy.tell(X, f)
    replay += the K episodes' transitions ``s | a | r | s' | goal``
    critic: one DDPG critic update per new transition (minibatch 64 drawn uniformly from the replay), its TD
            target r + gamma Q'(s', mu_m(s')) with mu_m the strategy's new mean (the policy whose neighbourhood the
            next generation samples)

``J`` is DDPG's actor objective (the one the *gradient-free actor* rung's CEM ascends: the same compiled
:func:`acvsdps.numerics.blocks.critic_objective`); the critic update is DDPG's (spec §3: its network, Adam, L2,
soft target and learning rate, the paper's settings) without the actor step: DDPG's critic step
(:func:`acvsdps.numerics.blocks.critic_update`, which DDPG's kernel calls too), so that the critic is written once.
``docs/deviations.md`` 93-96 give the choices; numba engine, the paper's network controllers (``mlp``).

A family-level module, built from the shared blocks: it imports no algorithm's folder.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from acvsdps.core import rng as rngs
from acvsdps.core.state import StateMismatch
from acvsdps.numerics.blocks import critic_objective, critic_update, gather, no_norm, scratch
from acvsdps.numerics.engines import FTZ, row_width
from acvsdps.numerics.kernels import F32, T_IN, T_OUT
from acvsdps.numerics.nets import Controller, Critic, flatten

#: States of the replay each generation's candidates are scored on (drawn uniformly, with replacement, the same
#: states for every candidate of the seed: common random numbers).
SCORE_STATES = 1000
#: The random stream of a seed's critic: its score states and its minibatch indices.
STREAM = "critic_rank"


@njit(cache=True, error_model="numpy")
def critic_updates(critic, critic_t, m, v, policy, t0, n_updates, buffer, idx, Ta, Tc, terminal_mask, gamma, tau, l2, lr, beta1, beta2, eps, use_sgd):
    """``n_updates`` of DDPG's critic steps for every learner ``l`` (:func:`acvsdps.numerics.blocks.critic_update`, Adam
    step ``t0 + k + 1``), its TD target through the target policy ``policy[l]``: update ``k`` on the minibatch
    ``buffer[l, idx[l, kN:(k+1)N]]``."""
    L = critic.shape[0]
    N = idx.shape[1] // n_updates
    ds, da = Ta[0, T_IN], Ta[Ta.shape[0] - 1, T_OUT]
    S, S2 = np.empty((ds, N), F32), np.empty((ds, N), F32)
    A, API = np.empty((da, N), F32), np.empty((da, N), F32)
    R, Dn, Y = np.empty(N, F32), np.empty(N, F32), np.empty(N, F32)
    Za, Ha, _ = scratch(Ta, N)
    Zc, Hc, Dc = scratch(Tc, N)
    gc = np.empty(critic.shape[1], F32)
    none, e0 = no_norm(), np.empty(0, F32)  # no batch normalization
    for l in range(L):
        for k in range(n_updates):
            gather(buffer[l], idx, l, k, N, S, A, R, Dn, S2)
            critic_update(critic[l], critic_t[l], m[l], v[l], policy[l], Ta, Tc, t0 + k + 1, (S, A, R, Dn, S2, Y), (Za, Ha, Zc, Hc, Dc, API), gc,
                          N, terminal_mask, gamma, tau, l2, lr, beta1, beta2, eps, use_sgd, none, (e0, e0), none, none, False, F32(0.0),
                          F32(0.0))  # fmt: skip


def ddpg_critic_settings():
    """DDPG's settings of the paper's protocol (spec §3): the critic's network, optimiser and targets."""
    from acvsdps.core.registry import get

    return get("ddpg").make_settings("paper", {})


def fitness_told(popsize: int, real: np.ndarray, run: np.ndarray, rest: np.ndarray) -> np.ndarray:
    """The fitness told for all ``popsize`` candidates: ``real`` for those run (``run``), then the others after the
    worst of them in the ranking's order (``rest``): ``max(real) + 1, + 2, ...`` (pycma is rank-based)."""
    f = np.empty(popsize)
    f[run] = real
    f[rest] = float(np.max(real)) + 1.0 + np.arange(len(rest))
    return f


class RandomRanking:
    """The critic ranking's control (``ranker=random``): the same pre-selection with the critic's ranks replaced by a
    uniformly random order (a permutation per seed and generation from the seed's :data:`STREAM`); no critic, no
    replay.  What remains is the effect of running ``runs`` of the ``popsize`` candidates and telling the others'
    ranks without information."""

    learns = False

    def __init__(self, seeds: list[int], runs: int, popsize: int):
        self.runs, self.popsize = int(runs), int(popsize)
        self.rngs = [rngs.generator(seed, STREAM) for seed in seeds]

    def choose(self, b: int, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        order = self.rngs[b].permutation(self.popsize)
        return np.sort(order[: self.runs]), order[self.runs :]

    def fitness(self, real: np.ndarray, run: np.ndarray, rest: np.ndarray) -> np.ndarray:
        return fitness_told(self.popsize, real, run, rest)

    def state(self, b: int, arrays: dict[str, np.ndarray], prefix: str) -> dict:
        return {"generator": self.rngs[b].bit_generator.state}

    def load_state(self, b: int, state: dict, arrays: dict[str, np.ndarray], prefix: str) -> None:
        if "generator" not in state or "steps" in state:
            raise StateMismatch("not a random ranking's state")
        self.rngs[b].bit_generator.state = state["generator"]


class CriticRanking:
    """The critics of every seed of a search, their replays, and the pre-selection of the candidates to run.

    ``controller``: the search's (the paper's network); ``gamma``: the search's discount (its fitness's).
    """

    learns = True
    """Its search records the episodes' transitions and calls :meth:`learn` (:class:`RandomRanking`: no)."""

    def __init__(self, seeds: list[int], controller: Controller, gamma: float, runs: int, popsize: int):
        d = ddpg_critic_settings()
        self.runs, self.popsize = int(runs), int(popsize)
        self.controller = controller
        ds, da = controller.n_in, controller.n_out
        self.net = Critic(d.critic_hidden, controller.activation, ds, da)
        gens = [rngs.torch_generator(seed, "critic_init") for seed in seeds]
        self.critic = flatten(self.net.init(gens)).numpy().copy()  # [L, P] float32, the internal layout
        self.critic_t = self.critic.copy()
        self.m, self.v = np.zeros_like(self.critic), np.zeros_like(self.critic)
        L, P = len(seeds), controller.n_params
        self.mean = np.zeros((L, P), np.float32)  # the target policy of each critic: its search's mean (internal layout)
        self.steps = np.zeros(L, np.int64)  # critic updates made (Adam's step count)
        self.width = row_width(controller)
        self.buffers = [np.zeros((4096, self.width), np.float32) for _ in seeds]
        self.filled = np.zeros(L, np.int64)
        self.rngs = [rngs.generator(seed, STREAM) for seed in seeds]
        self.batch = int(d.batch_size)
        Ta, Tc = controller.table(), self.net.table()
        self._score_cfg = (Ta, Tc)
        self._cfg = (Ta, Tc, d.terminal_mask, float(gamma), d.tau, d.critic_l2, d.critic_lr, d.adam_betas[0], d.adam_betas[1], d.adam_eps, d.optimizer == "sgd")

    def _internal(self, vecs: np.ndarray) -> np.ndarray:
        """Flat controllers (the nn.Linear layout, float64) in the engines' internal layout, float32 ``[k, P]``."""
        return np.ascontiguousarray(flatten(self.controller.from_vectors(np.asarray(vecs, dtype=np.float64))).numpy(), dtype=np.float32)

    def scores(self, b: int, X: np.ndarray) -> np.ndarray:
        """``J [lambda]`` (float64): seed ``b``'s critic's mean ``Q(s, mu_x(s))`` of each candidate of ``X``."""
        filled = int(self.filled[b])
        idx = self.rngs[b].integers(0, filled, size=(1, SCORE_STATES))
        cands = self._internal(X)[None]
        buf = self.buffers[b][None, :filled]
        return critic_objective(cands, self.critic[b : b + 1], buf, idx, *self._score_cfg)[0]

    def choose(self, b: int, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The indices of the ``runs`` candidates of ``X`` to run (ascending: the strategy's order) and the order of
        the others (best ``J`` first; ties by index)."""
        J = self.scores(b, X)
        order = np.argsort(-J, kind="stable")
        return np.sort(order[: self.runs]), order[self.runs :]

    def fitness(self, real: np.ndarray, run: np.ndarray, rest: np.ndarray) -> np.ndarray:
        """The fitness told for all ``lambda`` candidates (:func:`fitness_told`, ``rest`` in the critic's order)."""
        return fitness_told(self.popsize, real, run, rest)

    def learn(self, b: int, rows: np.ndarray, mean: np.ndarray) -> None:
        """Seed ``b``'s new transitions ``rows [T, width]`` into its replay, then ``T`` critic updates towards the
        new mean ``mean`` (flat, nn.Linear layout)."""
        filled, T = int(self.filled[b]), len(rows)
        buf = self.buffers[b]
        if filled + T > len(buf):
            grown = np.zeros((max(2 * len(buf), filled + T), self.width), np.float32)
            grown[:filled] = buf[:filled]
            self.buffers[b] = buf = grown
        buf[filled : filled + T] = rows
        self.filled[b] = filled = filled + T
        if T == 0:
            return
        self.mean[b] = self._internal(mean[None])[0]
        idx = self.rngs[b].integers(0, filled, size=(1, T * self.batch))
        with FTZ:
            critic_updates(self.critic[b : b + 1], self.critic_t[b : b + 1], self.m[b : b + 1], self.v[b : b + 1], self.mean[b : b + 1],
                           int(self.steps[b]), T, buf[None, :filled], idx, *self._cfg)  # fmt: skip
        self.steps[b] += T

    # -- checkpoints ------------------------------------------------------------------------------
    def state(self, b: int, arrays: dict[str, np.ndarray], prefix: str) -> dict:
        """Seed ``b``'s critic, target, moments and replay (arrays under ``prefix``), its update count and stream."""
        for k in ("critic", "critic_t", "m", "v"):
            arrays[prefix + k] = getattr(self, k)[b].copy()
        arrays[prefix + "replay"] = self.buffers[b][: int(self.filled[b])].copy()
        return {"steps": int(self.steps[b]), "generator": self.rngs[b].bit_generator.state}

    def load_state(self, b: int, state: dict, arrays: dict[str, np.ndarray], prefix: str) -> None:
        try:
            for k in ("critic", "critic_t", "m", "v"):
                a = getattr(self, k)
                if arrays[prefix + k].shape != a[b].shape:
                    raise StateMismatch(f"{k} of shape {arrays[prefix + k].shape}, not {a[b].shape}")
                a[b] = arrays[prefix + k]
            replay = arrays[prefix + "replay"]
            if replay.ndim != 2 or replay.shape[1] != self.width:
                raise StateMismatch(f"a replay of rows of {replay.shape[-1]}, not {self.width}")
            self.steps[b] = int(state["steps"])
        except (KeyError, TypeError) as e:
            raise StateMismatch(f"no critic ranking state ({e.args[0]})") from None
        self.buffers[b] = np.zeros((max(4096, 2 * len(replay)), self.width), np.float32)
        self.buffers[b][: len(replay)] = replay
        self.filled[b] = len(replay)
        self.rngs[b].bit_generator.state = state["generator"]
