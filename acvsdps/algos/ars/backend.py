"""ARS (Mania, Guy & Recht 2018, Algorithm 2; modestyachts/ARS ``code/ars.py``, ``filter.py``) as a strategy of
the ask-evaluate-tell family (:mod:`acvsdps.algos.search`): one :class:`ARSStrategy` per seed.

Per generation j, with theta the strategy's own (unfolded) parameters::

    delta_1..N ~ N(0, I)                                   (the seed's stream "ars")
    candidates theta + nu delta_k, theta - nu delta_k      (k = 1..N, in that order: popsize 2N)
    r+_k, r-_k their returns (the family's fitness, negated; minus ``shift`` per step)
    "t": keep the b directions of largest max(r+_k, r-_k)
    theta += alpha / (b sigma_R) sum_k (r+_k - r-_k) delta_k        sigma_R: std of the 2b returns used

V2 normalises every observation x as (x - mu) / (sd + 1e-8) (``filter.py:211-213``), mu and sd the running
mean and std of every state the candidates' episodes acted on in the generations before (the reference
pushes the training rollouts' states and folds them into the statistics once per iteration, after its
rollouts: ``ars.py:326-342``; sd < 1e-7 counts as infinite, ``filter.py:223``).  The normalisation is
folded into each controller's first layer, exactly: W1' = W1 / (sd + 1e-8), b1' = b1 - W1' mu, so that every
candidate and the mean are ordinary controllers acting on raw observations.
"""

from __future__ import annotations

import numpy as np

from acvsdps.algos.ars.settings import ARSSettings, used_directions
from acvsdps.algos.search import Search
from acvsdps.core.state import StateMismatch

FILTER_EPS = 1e-8
"""Added to the std before dividing (modestyachts/ARS code/filter.py:213)."""
MIN_STD = 1e-7
"""A state coordinate whose std is below this is divided by infinity: normalised to 0 (filter.py:220-223)."""


class RunningStat:
    """The count, mean and sum of squared deviations of the states seen (filter.py ``RunningStat``), merged
    a generation at a time (``RunningStat.update``, Chan et al.'s pairwise formula) from the generation's
    sums of states and of their squares (float64)."""

    def __init__(self, d: int):
        self.n = 0
        self.mean = np.zeros(d)
        self.s = np.zeros(d)

    def add(self, count: np.ndarray, sums: np.ndarray, squares: np.ndarray) -> None:
        """Merge the states of a generation's episodes (``count [E]``, ``sums [E, d]``, ``squares [E, d]``)."""
        n2 = int(np.sum(count))
        if n2 == 0:
            return
        tot, sq = np.zeros_like(self.mean), np.zeros_like(self.mean)
        for e in range(len(count)):  # episode after episode: a fixed order
            tot += sums[e]
            sq += squares[e]
        m2 = tot / n2
        s2 = np.maximum(sq - tot * m2, 0.0)  # sum of squared deviations from the generation's mean
        n1 = self.n
        n = n1 + n2
        delta = self.mean - m2
        self.mean = (n1 * self.mean + n2 * m2) / n
        self.s = self.s + s2 + delta * delta * n1 * n2 / n
        self.n = n

    @property
    def std(self) -> np.ndarray:
        """filter.py:127-132: sqrt(S / (n - 1)), or |mean| for a single state."""
        var = self.s / (self.n - 1) if self.n > 1 else np.square(self.mean)
        return np.sqrt(var)


class ARSStrategy:
    """One seed's ARS (:class:`acvsdps.algos.search.Strategy`).  ``theta`` is the unfolded controller; with V2,
    ``mu`` and ``sd`` are the normalisation the current generation uses (0 and 1 before any state is seen,
    ``filter.py:153-154``) and ``stat`` the running statistics of every state seen."""

    def __init__(self, x0: np.ndarray, rng: np.random.Generator, s: ARSSettings, n_in: int, h1: int):
        self.rng, self.s = rng, s
        self.n_in, self.h1 = int(n_in), int(h1)
        self.N, self.b = s.directions, used_directions(s)
        self.popsize = 2 * self.N
        self.normalise = s.version.startswith("v2")
        self.theta = np.array(x0, dtype=np.float64)
        self.stat = RunningStat(self.n_in)
        self.mu = np.zeros(self.n_in)
        self.sd = np.ones(self.n_in)
        self._deltas: np.ndarray | None = None

    # -- the fold ----------------------------------------------------------------------------------
    def fold(self, theta: np.ndarray) -> np.ndarray:
        """The controller that acts on raw observations as ``theta`` acts on normalised ones (V1: ``theta``)."""
        if not self.normalise:
            return np.array(theta, dtype=np.float64)
        return fold(theta, self.mu, self.sd, self.n_in, self.h1)

    # -- ask / tell --------------------------------------------------------------------------------
    def ask(self) -> np.ndarray:
        self._deltas = self.rng.standard_normal((self.N, len(self.theta)))
        X = np.empty((self.popsize, len(self.theta)))
        for k in range(self.N):
            X[2 * k] = self.fold(self.theta + self.s.noise * self._deltas[k])
            X[2 * k + 1] = self.fold(self.theta - self.s.noise * self._deltas[k])
        return X

    def tell(self, candidates: np.ndarray, fitness: np.ndarray, obs_stats: dict | None = None) -> None:
        deltas, self._deltas = self._deltas, None
        assert deltas is not None, "tell without ask"
        r = -np.asarray(fitness, dtype=np.float64).reshape(self.N, 2)  # returns (up to a constant): [:, 0] r+, [:, 1] r-
        self.theta = step(self.theta, deltas, r, self.b, self.s.step_size)
        if self.normalise:
            assert obs_stats is not None, "ARS V2 needs the candidates' state statistics (Search.obs_stats)"
            self.stat.add(obs_stats["count"], obs_stats["sum"], obs_stats["sq"])
            self.mu = self.stat.mean.copy()  # stats_increment (filter.py:216-224): the next generation's normalisation
            sd = self.stat.std
            self.sd = np.where(sd < MIN_STD, np.inf, sd)

    @property
    def mean(self) -> np.ndarray:
        """theta folded with the normalisation the next generation uses (the run's ``final_params``)."""
        return self.fold(self.theta)

    @property
    def sigma(self) -> float:
        return float(self.s.noise)

    # -- checkpoints -------------------------------------------------------------------------------
    def state(self, arrays: dict[str, np.ndarray], prefix: str) -> dict:
        for k in ("theta", "mu", "sd"):
            arrays[prefix + k] = getattr(self, k).copy()
        arrays[prefix + "stat_mean"] = self.stat.mean.copy()
        arrays[prefix + "stat_s"] = self.stat.s.copy()
        return {"n": len(self.theta), "n_in": self.n_in, "version": self.s.version, "count": int(self.stat.n), "prefix": prefix}

    def load_state(self, state: dict, arrays: dict[str, np.ndarray]) -> None:
        if state["n"] != len(self.theta) or state["n_in"] != self.n_in:
            raise StateMismatch(f"{state['n']} parameters and {state['n_in']} observations, not {len(self.theta)} and {self.n_in}")
        if state["version"] != self.s.version:
            raise StateMismatch(f"version {state['version']}, not {self.s.version}")
        p = state["prefix"]
        self.theta, self.mu, self.sd = (np.array(arrays[p + k], dtype=np.float64) for k in ("theta", "mu", "sd"))
        self.stat.mean, self.stat.s, self.stat.n = np.array(arrays[p + "stat_mean"]), np.array(arrays[p + "stat_s"]), int(state["count"])
        self._deltas = None


def fold(theta: np.ndarray, mu: np.ndarray, sd: np.ndarray, n_in: int, h1: int) -> np.ndarray:
    """``theta`` (flat, nn.Linear layout: ``W1 [h1, n_in]`` then ``b1 [h1]`` first) with the normalisation
    x -> (x - mu) / (sd + 1e-8) folded into its first layer: W1' = W1 / (sd + 1e-8), b1' = b1 - W1' mu (the
    product summed input after input, a fixed order).  An infinite sd gives a zero column."""
    out = np.array(theta, dtype=np.float64)
    w = h1 * n_in
    W = out[:w].reshape(h1, n_in) / (sd + FILTER_EPS)
    shift = np.zeros(h1)
    for i in range(n_in):
        shift += W[:, i] * mu[i]
    out[:w] = W.reshape(-1)
    out[w : w + h1] -= shift
    return out


def step(theta: np.ndarray, deltas: np.ndarray, r: np.ndarray, b: int, alpha: float) -> np.ndarray:
    """Algorithm 2's update: the b directions of largest max(r+, r-) (ties: the earlier direction; all when
    b = N), sigma_R the std of their 2b returns, theta + alpha / (b sigma_R) sum_k (r+_k - r-_k) delta_k,
    summed direction after direction (in the directions' order).  sigma_R = 0 (all 2b returns equal, so
    every difference is 0): no step."""
    N = len(r)
    keep = np.arange(N) if b >= N else np.sort(np.argsort(-np.max(r, axis=1), kind="stable")[:b])
    used = r[keep]
    sigma_r = float(np.std(used))
    if not sigma_r > 0.0:
        return theta.copy()
    g = np.zeros_like(theta)
    for k in keep:
        g += (r[k, 0] - r[k, 1]) * deltas[k]
    return theta + (alpha / (b * sigma_r)) * g


class ARS(Search):
    """Independent ARS strategies, one per seed, all candidates rolled out in one batch per generation."""

    stream = "ars"  # the directions delta_k ~ N(0, I)
    display = "ARS state"

    def __init__(self, spec, env_factory=None):
        assert isinstance(spec.settings, ARSSettings), "ARS needs ARSSettings"
        self.obs_stats = spec.settings.version.startswith("v2")  # V2: the candidates' states (Search.obs_stats)
        super().__init__(spec, env_factory)

    def make_strategy(self, x0: np.ndarray, rng: np.random.Generator) -> ARSStrategy:
        return ARSStrategy(x0, rng, self.s, self.controller.n_in, self.controller.first_out if self.s.version.startswith("v2") else 0)

    def fitness(self, ev: dict[str, np.ndarray]) -> np.ndarray:
        """The family's fitness of the return with ``shift`` subtracted from every reward (ars.py:77)."""
        f = super().fitness(ev)
        c = self.s.shift
        if c == 0.0:
            return f
        L = ev["length"].astype(np.float64)
        if self.s.fitness == "discounted":
            g = self.s.gamma
            return f + c * (L if g == 1.0 else (1.0 - g**L) / (1.0 - g))  # -sum_t gamma^t (r_t - c)
        return f + c * L  # 100 - sum_t (r_t - c)
