"""The cross-entropy method's strategy (CEM-RL's ``sepCEM``, Pourchot & Sigaud 2019; apourchot/CEM-RL ``ES.py``
lines 438-529 at commit 1a45822), written once: a diagonal Gaussian, its mean the weighted elites, its variance
theirs plus an added variance that decays.  The ``cem`` algorithm (:mod:`acvsdps.algos.cem.backend`) searches with
it in the ask-evaluate-tell family; DDPG's ``actor_update=cem`` (:mod:`acvsdps.algos.actor_search`) improves its
actor with it.  A family-level module, so that neither algorithm's folder imports the other's.

Sums over candidates run in a fixed order (candidate by candidate, NumPy elementwise), not through a BLAS product,
so that a seed's numbers depend on nothing but its own."""

from __future__ import annotations

import math

import numpy as np

from acvsdps.core.state import StateMismatch


def elites(s) -> int:
    """The number of elites ``K = floor(elite_frac * popsize)`` (5 of the default 10) of CEM's settings ``s``."""
    return math.floor(s.elite_frac * s.popsize + 1e-9)  # 1e-9: 0.29 * 100 is 28.999999999999996, 29 elites


def elite_weights(k: int) -> np.ndarray:
    """CEM-RL's elite weights (ES.py:483-485): ``log((k + 1) / i)`` for ranks ``i = 1..k``, normalised to sum 1."""
    w = np.array([np.log((k + 1) / i) for i in range(1, k + 1)])
    return w / w.sum()


def weighted_sum(w: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """``sum_i w_i rows_i`` in the order of the rows (no BLAS)."""
    out = w[0] * rows[0]
    for i in range(1, len(w)):
        out = out + w[i] * rows[i]
    return out


class CEMStrategy:
    """One seed's sepCEM (a :class:`acvsdps.algos.search.Strategy`); ``s``: CEM's settings
    (:class:`acvsdps.algos.cem.settings.CEMSettings`: popsize, elite_frac, antithetic, sigma_init, damp, damp_tau,
    damp_limit, update)."""

    def __init__(self, x0: np.ndarray, rng: np.random.Generator, s):
        self.rng, self.popsize, self.n = rng, s.popsize, len(x0)
        self.parents = elites(s)
        self.weights = elite_weights(self.parents)
        self.antithetic = bool(s.antithetic)
        self.tau, self.damp_limit = float(s.damp_tau), float(s.damp_limit)
        self.mu = np.array(x0, dtype=np.float64)  # CEM-RL: mu_init = the actor's initial parameters (es_grad.py:399)
        self.cov = s.sigma_init * np.ones(self.n)  # ES.py:466
        self.damp = float(s.damp)
        self.shrink = 1 / self.parents if s.update == "code" else 1.0  # CEM-RL's code's extra 1/K, or its paper's formula

    def ask(self) -> np.ndarray:
        if self.antithetic:  # ES.py:491-493: the second half is the first half mirrored
            half = self.rng.standard_normal((self.popsize // 2, self.n))
            eps = np.concatenate([half, -half])
        else:
            eps = self.rng.standard_normal((self.popsize, self.n))
        return self.mu + eps * np.sqrt(self.cov)  # ES.py:498

    def tell(self, candidates: np.ndarray, fitness: np.ndarray) -> None:
        X = np.asarray(candidates, dtype=np.float64)
        best = np.argsort(np.asarray(fitness), kind="stable")[: self.parents]  # lowest fitness = highest score first (ES.py:508-510)
        old_mu = self.mu
        self.damp = self.damp * self.tau + (1 - self.tau) * self.damp_limit  # ES.py:513, before the update
        self.mu = weighted_sum(self.weights, X[best])  # ES.py:514
        z = X[best] - old_mu  # ES.py:516
        self.cov = self.shrink * weighted_sum(self.weights, z * z) + self.damp * np.ones(self.n)  # ES.py:517-518 (paper: no 1/K)

    @property
    def mean(self) -> np.ndarray:
        return self.mu

    @property
    def sigma(self) -> float:
        """The root mean variance ``sqrt(mean(cov))`` (logged; CEM has no scalar step size)."""
        return float(np.sqrt(np.mean(self.cov)))

    def state(self, arrays: dict[str, np.ndarray], prefix: str) -> dict:
        arrays[prefix + "mu"], arrays[prefix + "cov"] = self.mu.copy(), self.cov.copy()
        return {"n": self.n, "mu": prefix + "mu", "cov": prefix + "cov", "damp": self.damp}

    def load_state(self, state: dict, arrays: dict[str, np.ndarray]) -> None:
        if not isinstance(state, dict) or state.get("n") != self.n or {"mu", "cov", "damp"} - set(state):
            raise StateMismatch(f"not a CEM state of {self.n} parameters")
        self.mu, self.cov, self.damp = np.array(arrays[state["mu"]], dtype=np.float64), np.array(arrays[state["cov"]], dtype=np.float64), float(state["damp"])
