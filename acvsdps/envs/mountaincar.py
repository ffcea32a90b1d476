"""Batched continuous mountain car: many independent episodes held as numpy arrays, reset by mask.

Two dynamics, both with the same interface (:class:`BatchedEnv`):

``mountaincar`` (spec §1, the paper's task and the default)
    ========================  ===========================================================
    state                     position p, velocity v; start always (-0.5, 0.0)
    force                     f = clip(a, -1, 1) (for the dynamics only)
    velocity                  v' = clip(v + 0.0015 f - 0.0025 cos(3 p), -0.07, 0.07)
    position                  p' = p + v' (new velocity)
    left wall                 p' <= -1.4: p' = -1.4, v' = 0 (inelastic); no right bound
    goal                      p' >= 0.45 (no velocity condition): terminates
    reward                    100 [goal] - 0.1 a^2, ``a`` as sent (noise included, unclipped)
    time limit                999 transitions, then truncated (not a goal)
    observation               (p + 0.5, v * 100 / 7)
    ========================  ===========================================================

``gymnasium`` (spec §1b, Gymnasium's ``MountainCarContinuous-v0``)
    start p ~ U(-0.6, -0.4), v = 0; position clipped to [-1.2, 0.6], v zeroed at the left bound only
    when negative; goal p >= 0.45 and v >= 0; state rounded to float32 after every step; raw
    observation.  Step-for-step equal to the ``gymnasium`` package when actions are float64 (tested).

No automatic reset: a row that terminated or was truncated stays as it is until the caller calls
:meth:`BatchedEnv.reset` on it (Gymnasium's autoreset semantics are what broke users' counters).
"""

from __future__ import annotations

import math

import numpy as np

# spec §1 and §1b constants (acvsdps.envs.constants; the original code's mountain car, NOT Gymnasium's, then Gymnasium's)
from acvsdps.envs.constants import (  # noqa: F401  (re-exported: the cars' constants)
    ACTION_COST,
    GOAL_POSITION,
    GOAL_REWARD,
    GRAVITY,
    GYM_GOAL_VELOCITY,
    GYM_MAX_POSITION,
    GYM_MIN_POSITION,
    GYM_START_HIGH,
    GYM_START_LOW,
    MAX_SPEED,
    MAX_STEPS,
    PAPER_LEFT_WALL,
    PAPER_OBS_SHIFT,
    PAPER_OBS_VSCALE,
    PAPER_START,
    POWER,
)


def _f32(x):
    return np.asarray(x, dtype=np.float64).astype(np.float32).astype(np.float64)


# -- observations: pure functions of the state, shared by observe() and the figures' policy map ------
def paper_observation(p: np.ndarray, v: np.ndarray) -> np.ndarray:
    """What the controller sees on the paper's car (spec §1): ``(p + 0.5, v * 100/7)``, float64.
    ``p``, ``v`` of one shape ``[...]`` -> ``[..., 2]``."""
    p, v = np.asarray(p, dtype=np.float64), np.asarray(v, dtype=np.float64)
    out = np.empty((*p.shape, 2))  # written in place: np.stack's copies were a tenth of a DDPG step's Python
    np.add(p, PAPER_OBS_SHIFT, out=out[..., 0])
    np.multiply(v, PAPER_OBS_VSCALE, out=out[..., 1])
    return out


def gym_observation(p: np.ndarray, v: np.ndarray) -> np.ndarray:
    """What the controller sees on Gymnasium's car (spec §1b): the raw state, rounded to float32 (as
    Gymnasium's float32 state), held as float64.  ``[...]`` -> ``[..., 2]``."""
    return _f32(np.stack([np.asarray(p, dtype=np.float64), np.asarray(v, dtype=np.float64)], axis=-1))


class BatchedEnv:
    """``n`` independent mountain-car episodes.  Arrays are float64 of shape ``[n]``.

    Use: ``env.reset(rows, rng)`` for rows to (re)start, then repeatedly
    ``obs, r, terminated, truncated = env.step(actions)``; the caller resets finished rows.
    ``env.t`` holds each row's transitions so far in its current episode.
    """

    name = "base"
    random_start = False

    def __init__(self, n: int, max_steps: int = MAX_STEPS):
        self.n = int(n)
        self.max_steps = int(max_steps)
        self.p = np.zeros(self.n)
        self.v = np.zeros(self.n)
        self.t = np.zeros(self.n, dtype=np.int64)

    # -- checkpoints -----------------------------------------------------------------------------
    def row_state(self, b: int) -> dict[str, np.ndarray]:
        """Row ``b``'s state: every per-row array of the environment (position, velocity, time, ...)."""
        return {k: v[b].copy() for k, v in vars(self).items() if isinstance(v, np.ndarray) and v.shape[:1] == (self.n,)}

    def load_rows(self, states: list[dict[str, np.ndarray]]) -> None:
        """Set every row from :meth:`row_state` dicts (one per row, in order)."""
        if len(states) != self.n:
            raise ValueError(f"{len(states)} row states for {self.n} rows")
        for k in states[0] if states else ():
            cur = getattr(self, k)
            setattr(self, k, np.stack([st[k] for st in states]).astype(cur.dtype, copy=False))

    # -- interface -------------------------------------------------------------------------------
    def start_positions(self, rng: np.random.Generator | None, k: int) -> np.ndarray:
        """``k`` start positions drawn from ``rng`` (deterministic envs ignore it)."""
        raise NotImplementedError

    def test_starts(self, k: int) -> np.ndarray:
        """The starts of test episodes ``0 .. k-1`` (``--eval-episodes``): the same for every run, seed and
        configuration.  Episode ``i`` starts where Gymnasium's ``reset(seed=i)`` puts the car: one draw from
        ``Generator(PCG64(SeedSequence(i)))`` (``gymnasium.utils.seeding.np_random``); the paper's car
        always starts at rest at its fixed position."""
        return np.array([self.start_positions(np.random.Generator(np.random.PCG64(np.random.SeedSequence(i))), 1)[0] for i in range(int(k))])

    def reset(self, rows: np.ndarray | slice | None = None, positions: np.ndarray | float | None = None) -> None:
        """Start a new episode in ``rows`` (bool mask, index array, or ``None`` for all)."""
        rows = slice(None) if rows is None else rows
        if positions is None:
            if self.random_start:
                raise ValueError(f"{self.name}: reset needs start positions (use start_positions(rng, k))")
            positions = PAPER_START[0]
        self.p[rows] = positions
        self.v[rows] = 0.0
        self.t[rows] = 0

    def observe(self) -> np.ndarray:
        """Observations ``[n, 2]`` float64."""
        raise NotImplementedError

    def step(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Advance every row by one transition.  Returns ``obs [n,2], reward [n], terminated [n], truncated [n]``."""
        a = np.asarray(action, dtype=np.float64).reshape(self.n)
        goal = self._dynamics(a)
        reward = GOAL_REWARD * goal - self._action_cost(a)  # raw action, noise included, unclipped
        self.t += 1
        truncated = (self.t >= self.max_steps) & ~goal
        return self.observe(), reward, goal, truncated

    def _dynamics(self, a: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _action_cost(self, a: np.ndarray) -> np.ndarray:
        return ACTION_COST * (a * a)


class MountainCar(BatchedEnv):
    """The paper's mountain car (spec §1): deterministic start, left wall at -1.4, scaled observation."""

    name = "mountaincar"

    def start_positions(self, rng, k):
        return np.full(k, PAPER_START[0])

    def observe(self):
        return paper_observation(self.p, self.v)

    def _dynamics(self, a):
        # compiled, row by row: acvsdps.envs.dynamics.mc_dynamics (also what compiled rollouts step with)
        #   f = clip(a, -1, 1); v = clip(v + POWER f - GRAVITY cos(3 p), -MAX_SPEED, MAX_SPEED); p = p + v
        #   p <= LEFT_WALL: p = LEFT_WALL, v = 0; goal: p >= GOAL_POSITION
        from acvsdps.envs.dynamics import mc_step_rows

        goal = np.empty(self.n, dtype=bool)
        mc_step_rows(self.p, self.v, np.ascontiguousarray(a, dtype=np.float64), goal)
        return goal


class GymMountainCar(BatchedEnv):
    """Gymnasium's ``MountainCarContinuous-v0`` dynamics (spec §1b), batched, bit for bit.

    Gymnasium steps one car with Python scalars: its state is a float32 array (float64 right after
    ``reset``), and under NumPy 2's promotion rules a step's arithmetic happens in float64 or in float32
    depending on the operands' types: a clipped force or velocity becomes a Python float, and a float32
    plus a Python float stays float32, as do comparisons against Python constants.  Those per-row
    precisions are reproduced here, so trajectories match the ``gymnasium`` package exactly when its
    actions are given as float64 arrays (``tests/test_env.py``).
    """

    name = "gymnasium"
    random_start = True

    def __init__(self, n, max_steps=MAX_STEPS):
        super().__init__(n, max_steps)
        self.fresh = np.ones(self.n, dtype=bool)  # state still float64 (just reset)

    def start_positions(self, rng, k):
        return rng.uniform(low=GYM_START_LOW, high=GYM_START_HIGH, size=k)

    def reset(self, rows=None, positions=None):
        super().reset(rows, positions)
        self.fresh[slice(None) if rows is None else rows] = True

    def observe(self):
        return gym_observation(self.p, self.v)

    def _action_cost(self, a):
        # Gymnasium: math.pow(a, 2) * 0.1; libm's pow(a, 2) is not always a * a (1 ulp apart)
        return np.fromiter((math.pow(x, 2) for x in a), dtype=np.float64, count=len(a)) * ACTION_COST

    def _dynamics(self, a):
        fresh = self.fresh
        force_py = (a < -1.0) | (a > 1.0)  # min/max return the Python constant when clipping
        f = np.clip(a, -1.0, 1.0)
        arg = np.where(fresh, 3.0 * self.p, _f32(3.0 * self.p))  # 3 * float32 stays float32
        dv = f * POWER - GRAVITY * np.cos(arg)
        v32 = ~fresh & force_py  # float32 velocity + Python float: float32 arithmetic
        v = np.where(v32, _f32(self.v + _f32(dv)), self.v + dv)
        hi = np.where(v32, _f32(MAX_SPEED), MAX_SPEED)
        v_clip = (v > hi) | (v < -hi)
        v = np.where(v > hi, MAX_SPEED, np.where(v < -hi, -MAX_SPEED, v))
        p32 = ~fresh & (v32 | v_clip)  # float32 position + (float32 or Python float): float32
        p = np.where(p32, _f32(self.p + _f32(v)), self.p + v)
        p_hi = np.where(p32, _f32(GYM_MAX_POSITION), GYM_MAX_POSITION)
        p_lo = np.where(p32, _f32(GYM_MIN_POSITION), GYM_MIN_POSITION)
        p_clip = (p > p_hi) | (p < p_lo)
        p = np.where(p > p_hi, GYM_MAX_POSITION, np.where(p < p_lo, GYM_MIN_POSITION, p))
        at_left = p == np.where(p32 & ~p_clip, _f32(GYM_MIN_POSITION), GYM_MIN_POSITION)
        v = np.where(at_left & (v < 0), 0.0, v)
        goal_pos = np.where(p32 & ~p_clip, _f32(GOAL_POSITION), GOAL_POSITION)
        goal = (p >= goal_pos) & (v >= GYM_GOAL_VELOCITY)  # checked before the float32 rounding
        self.p = _f32(p)
        self.v = _f32(v)
        self.fresh[:] = False
        return goal


ENV_CLASSES: dict[str, type[BatchedEnv]] = {"mountaincar": MountainCar, "gymnasium": GymMountainCar}
#: Each environment's observation of a state ``(p, v)``: what its ``observe()`` returns for its rows.
OBSERVATIONS = {"mountaincar": paper_observation, "gymnasium": gym_observation}


def make_env(name: str, n: int, max_steps: int = MAX_STEPS) -> BatchedEnv:
    """A batched environment of ``n`` rows by name: ``mountaincar``, ``gymnasium``, or ``gym:<ID>``
    (any Gymnasium task through the package itself, :class:`acvsdps.envs.tasks.GymTask`; its own time limit)."""
    if name.startswith("gym:"):
        from acvsdps.envs.tasks import GymTask

        return GymTask(name, n)  # type: ignore[return-value]
    try:
        cls = ENV_CLASSES[name]
    except KeyError:
        raise ValueError(f"unknown environment {name!r}: choose one of {', '.join(ENV_CLASSES)}") from None
    return cls(n, max_steps)
