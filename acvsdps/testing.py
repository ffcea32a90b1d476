"""Fakes for exact-count tests (Acme's ``testing/fakes.py`` idea): an environment whose episodes last a fixed length."""

from __future__ import annotations

import numpy as np

from .env import BatchedEnv


class FixedLengthEnv(BatchedEnv):
    """Every episode lasts exactly ``length`` transitions.

    ``goal=True``: the last transition terminates with reward 100 (a "goal"); ``goal=False``: it is
    truncated by the time limit.  Other rewards are ``-0.1 a^2`` as in mountain car.
    """

    name = "fixed"

    def __init__(self, n: int, length: int = 10, goal: bool = True):
        super().__init__(n, max_steps=length if not goal else length + 1)
        self.length = length
        self.goal = goal

    def start_positions(self, rng, k):
        return np.zeros(k)

    def observe(self):
        return np.stack([self.t / self.length, self.p], axis=1)

    def _dynamics(self, a):
        self.p = np.clip(self.p + 0.01 * np.clip(a, -1, 1), -1, 1)
        return (self.t + 1 >= self.length) & self.goal
