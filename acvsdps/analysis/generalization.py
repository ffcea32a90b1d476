"""How far a final policy generalises beyond the one trajectory it was trained on (the paper's sixth
claim, made with its Fig. 1), measured from a grid of start states over the whole state plane (no torch).

The paper's task has one start state, (-0.5, 0): a final policy is trained, and judged, only along the
trajectory from there.  Fig. 1 draws the action over the whole (position, velocity) plane, and the paper
reads off it that "the policy found with DDPG shows a better generalization outside the illustrated
trajectory than the one found with CMA-ES".  Here that is measured instead of read off a picture:

* **Start states**: the centres of an ``n_pos x n_vel`` grid of equal cells (default 21 x 15 = 315)
  over the plane the policy can be in: positions from the env's left bound (the paper's inelastic wall
  at -1.4; Gymnasium's -1.2) to the goal at 0.45, velocities over the whole clip range [-0.07, 0.07].
  Cell centres, so that every start stands for the same area of the plane and none lies on a bound
  (the middle velocity row is v = 0, the start states the task itself uses).
* **Episodes**: from each start, one noise-free episode of the policy in the run's own environment
  (:mod:`acvsdps.envs.mountaincar`, through its observation, with the NumPy controller :func:`acvsdps.core.controller.policy`
  that Fig. 1's map and trajectory use), to the goal or the 999-step time limit
  (:func:`acvsdps.numerics.rollout.rollout`, every start of every policy as one batch).
* **Per policy**: ``success_frac`` = the fraction of the grid's starts from which it reaches the goal
  (the claim's measure: the share of the plane, by area, it generalises to); ``mean_length`` = its mean
  episode length over all starts, a failure counting as the 999 steps it ran (the paper's "time per
  episode", over the grid); ``mean_steps_success`` / ``median_steps_success`` over the starts that
  reached the goal (NaN if none did).

A 41 x 29 grid gives the same fractions to about 0.01 on the committed runs (checked once), at four
times the cost; 21 x 15 takes about a second per 20 policies of 51 parameters.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np
import pandas as pd

from acvsdps.analysis.episodes import RUN_KEYS, meta_policy
from acvsdps.analysis.options import AnalysisError
from acvsdps.core import controller
from acvsdps.envs.mountaincar import GOAL_POSITION, GYM_MIN_POSITION, MAX_SPEED, MAX_STEPS, PAPER_LEFT_WALL, make_env
from acvsdps.numerics.rollout import rollout

#: Default grid: positions x velocities (cell centres).
N_POS, N_VEL = 21, 15
#: The left end of each environment's state plane (its wall or bound).
LEFT_BOUND = {"mountaincar": PAPER_LEFT_WALL, "gymnasium": GYM_MIN_POSITION}
#: Most policies per batch (rows = policies x starts).
_CHUNK = 64


def start_grid(env: str = "mountaincar", n_pos: int = N_POS, n_vel: int = N_VEL) -> tuple[np.ndarray, np.ndarray]:
    """The start states: ``(p [n_pos * n_vel], v [n_pos * n_vel])``, the centres of an ``n_pos x n_vel``
    grid of equal cells over positions [left bound, 0.45) x velocities [-0.07, 0.07], position-major
    (``p`` changes slowest)."""
    if env not in LEFT_BOUND:
        raise ValueError(f"no start grid for environment {env!r}: choose one of {', '.join(LEFT_BOUND)}")
    if n_pos < 1 or n_vel < 1:
        raise ValueError(f"a start grid needs at least one position and one velocity, got {n_pos} x {n_vel}")
    lo = LEFT_BOUND[env]
    p = lo + (np.arange(n_pos) + 0.5) * ((GOAL_POSITION - lo) / n_pos)
    v = -MAX_SPEED + (np.arange(n_vel) + 0.5) * (2 * MAX_SPEED / n_vel)
    P, V = np.meshgrid(p, v, indexing="ij")
    return P.ravel(), V.ravel()


def grid_episodes(
    params: np.ndarray, hidden: tuple[int, int], p0: np.ndarray, v0: np.ndarray, activation: str = "relu",
    output: str = "tanh", env: str = "mountaincar", max_steps: int = MAX_STEPS, later: str = "tanh",
) -> dict[str, np.ndarray]:
    """One noise-free episode of each policy from each start state: ``params [L, n_params]`` (flat,
    nn.Linear layout), starts ``(p0 [S], v0 [S])`` -> ``length [L, S]`` and ``reached_goal [L, S]``."""
    params = np.atleast_2d(np.asarray(params, dtype=np.float64))
    p0, v0 = np.asarray(p0, dtype=np.float64).ravel(), np.asarray(v0, dtype=np.float64).ravel()
    L, S = params.shape[0], p0.size
    e = make_env(env, L * S, max_steps=max_steps)

    act = controller.policy(params, hidden, activation, output, later=later)

    def policy(obs: np.ndarray) -> np.ndarray:  # row l * S + s: policy l from start s
        return act(obs.reshape(L, S, 2)).reshape(L * S)

    r = rollout(policy, e, np.tile(p0, L), 1.0, velocities=np.tile(v0, L))
    return {"length": r["length"].reshape(L, S), "reached_goal": r["reached_goal"].reshape(L, S)}


def summarize(length: np.ndarray, reached_goal: np.ndarray) -> dict[str, np.ndarray]:
    """Per policy (rows of ``[L, S]``): ``success_frac``, ``mean_length`` (failures count as the steps
    they ran: the time limit), ``mean_steps_success``, ``median_steps_success`` (NaN without a success)."""
    length = np.asarray(length, dtype=float)
    goal = np.asarray(reached_goal, dtype=bool)
    n_goal = goal.sum(axis=1)
    some = n_goal > 0
    # nan-reductions warn on all-NaN rows: rows without a success are filled, then masked
    steps = np.where(goal | ~some[:, None], length, np.nan)
    return {
        "success_frac": goal.mean(axis=1),
        "mean_length": length.mean(axis=1),
        "mean_steps_success": np.where(some, np.where(goal, length, 0.0).sum(axis=1) / np.maximum(n_goal, 1), np.nan),
        "median_steps_success": np.where(some, np.nanmedian(steps, axis=1), np.nan),
    }


def _policy_of(meta: dict[str, Any]) -> tuple[tuple, np.ndarray] | None:
    """``((hidden, activation, output, env, later), params)`` of a complete run's final policy, or None."""
    if not meta.get("complete", False):
        return None
    try:
        params, hidden, act, out, env, later = meta_policy(meta, "final")
    except (AnalysisError, KeyError, TypeError):  # no final parameters, or not of the controller's size
        return None
    return (hidden, act, out, env, later), params


def policy_on_grid(meta: dict[str, Any], n_pos: int = N_POS, n_vel: int = N_VEL, max_steps: int = MAX_STEPS) -> dict[str, np.ndarray]:
    """One run's final policy from every start of :func:`start_grid` (for Fig. 1): ``p, v, length,
    reached_goal``, each ``[n_pos * n_vel]``.  AnalysisError when the run has no usable final parameters."""
    params, hidden, act, out, env, later = meta_policy(meta, "final")
    p0, v0 = start_grid(env, n_pos, n_vel)
    ep = grid_episodes(params[None], hidden, p0, v0, act, out, env, max_steps, later)
    return {"p": p0, "v": v0, "length": ep["length"][0], "reached_goal": ep["reached_goal"][0]}


def policy_generalization(
    metas: Iterable[dict[str, Any]], n_pos: int = N_POS, n_vel: int = N_VEL, configs: Iterable[str] | None = None,
    max_steps: int = MAX_STEPS,
) -> pd.DataFrame:
    """Every complete run's final policy (``final_params`` of ``_run.json``) from every start of
    :func:`start_grid` in its own environment; one row per run.

    ``configs``: only the runs of these ``config_id`` values (default: every run).  Runs without final
    parameters, or in an environment without a start grid, are left out.  Returns the run keys
    (:data:`acvsdps.analysis.RUN_KEYS`; ``cfg`` = ``config_id``, as in the episodes table), ``n_starts`` and the
    measures of :func:`summarize`; ``attrs["grid"]`` holds ``n_pos, n_vel``.
    """
    wanted = None if configs is None else set(configs)
    groups: dict[tuple, list[tuple[dict[str, Any], np.ndarray]]] = {}
    for m in metas:
        if wanted is not None and m.get("config_id") not in wanted:
            continue
        got = _policy_of(m)
        if got is None or got[0][3] not in LEFT_BOUND:
            continue
        groups.setdefault(got[0], []).append((m, got[1]))
    rows = []
    for (hidden, act, out, env, later), members in groups.items():
        p0, v0 = start_grid(env, n_pos, n_vel)
        for k in range(0, len(members), _CHUNK):
            chunk = members[k : k + _CHUNK]
            ep = grid_episodes(np.stack([x for _, x in chunk]), hidden, p0, v0, act, out, env, max_steps, later)
            s = summarize(ep["length"], ep["reached_goal"])
            for i, (m, _) in enumerate(chunk):
                c = m["config"]
                rows.append({"algo": c.get("algo"), "minibatches": int(c.get("minibatches", 0)), "size": c.get("size"),
                             "protocol": c.get("protocol", "paper"), "env": env, "cfg": m.get("config_id"), "seed": int(m.get("seed")),
                             "n_starts": p0.size, **{name: float(v[i]) for name, v in s.items()}})
    cols = [*RUN_KEYS, "n_starts", "success_frac", "mean_length", "mean_steps_success", "median_steps_success"]
    t = pd.DataFrame(rows, columns=cols)
    t.attrs["grid"] = {"n_pos": int(n_pos), "n_vel": int(n_vel)}
    return t
