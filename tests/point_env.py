"""A tiny Gymnasium task with several observations and actions, registered as ``AcvsdpsPoint-v0`` on
import (pure Python: no extra needed), for the tests of ``--env gym:<ID>`` beyond one action.

A point in the plane pushed towards the origin: observation ``(x, y, t / 50)``, action ``(ax, ay)`` in
the asymmetric box ``[-1, 1] x [-2, 0.5]`` (so scaling to the bounds is visible), reward ``-|p|^2 -
0.01 |a|^2``; terminates within 0.05 of the origin, truncated at 50 steps by its TimeLimit; the start is
uniform in ``[-1, 1]^2`` from the env's own generator (seeded by ``reset(seed=...)``).  ``AcvsdpsPointLong-v0``:
the same, never terminating, truncated at 1,600 steps.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

ID = "AcvsdpsPoint-v0"


class Point(gym.Env):
    def __init__(self, terminates: bool = True):
        self.terminates = terminates
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (3,), np.float64)
        self.action_space = gym.spaces.Box(np.array([-1.0, -2.0], np.float32), np.array([1.0, 0.5], np.float32))
        self.p = np.zeros(2)
        self.t = 0

    def _obs(self):
        return np.array([self.p[0], self.p[1], self.t / 50.0])

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.p = self.np_random.uniform(-1.0, 1.0, 2)
        self.t = 0
        return self._obs(), {}

    def step(self, action):
        a = np.clip(np.asarray(action, dtype=np.float64), self.action_space.low, self.action_space.high)
        self.p = 0.9 * self.p + 0.1 * a
        self.t += 1
        reward = -float(self.p @ self.p) - 0.01 * float(a @ a)
        return self._obs(), reward, self.terminates and bool(np.hypot(*self.p) < 0.05), False, {}


if ID not in gym.registry:
    gym.register(id=ID, entry_point=Point, max_episode_steps=50, reward_threshold=-1.0)

#: The same task without a reward threshold in its spec (a task acvsdps has no success definition for).
ID_NO_THRESHOLD = "AcvsdpsPointNoThreshold-v0"
if ID_NO_THRESHOLD not in gym.registry:
    gym.register(id=ID_NO_THRESHOLD, entry_point=Point, max_episode_steps=50)

#: The same task that never terminates and is truncated at 1,600 steps (BipedalWalker-v3's limit): episodes
#: longer than the 1,000 rows the replay buffer once had beyond the budget.
ID_LONG = "AcvsdpsPointLong-v0"
if ID_LONG not in gym.registry:
    gym.register(id=ID_LONG, entry_point=Point, kwargs={"terminates": False}, max_episode_steps=1600, reward_threshold=-1.0)
