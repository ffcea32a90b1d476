"""Final policies (Fig. 1 and claim 6): a run's policy over the state plane, its trajectory from the
start state, and per-policy generalization measures compared between configurations.  The forward pass
is the controller's own (:func:`acvsdps.core.controller.policy`), the observation the env's
(:data:`acvsdps.envs.mountaincar.OBSERVATIONS`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

import acvsdps.analysis.generalization as G
from acvsdps.analysis.complexity import compare_values
from acvsdps.analysis.episodes import RUN_KEYS, meta_policy
from acvsdps.core import controller
from acvsdps.envs.mountaincar import GOAL_POSITION, MAX_STEPS, OBSERVATIONS, PAPER_START, make_env

# ---------------------------------------------------------------------------------------------------

def policy_map(
    meta: dict[str, Any], n_pos: int = 201, n_vel: int = 141, which: str = "final",
    positions: tuple[float, float] = (-1.4, 0.6), velocities: tuple[float, float] = (-0.07, 0.07),
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """A run's policy over the (position, velocity) plane: ``(p [n_pos], v [n_vel], action [n_vel, n_pos])``
    on a grid of positions [-1.4, 0.6] x velocities [-0.07, 0.07], through the run's environment's
    observation (:data:`acvsdps.envs.mountaincar.OBSERVATIONS`, what its ``observe()`` returns) and the NumPy
    controller (:func:`acvsdps.core.controller.policy`).  An open-loop controller (a DMP) has no such map:
    ``action`` is None."""
    params, hidden, act, out, env, later = meta_policy(meta, which)
    p = np.linspace(*positions, n_pos)
    v = np.linspace(*velocities, n_vel)
    if controller.open_loop(hidden):
        return p, v, None
    P, V = np.meshgrid(p, v)
    a = controller.policy(params, hidden, act, out, later=later)(OBSERVATIONS[env](P.ravel(), V.ravel())).reshape(n_vel, n_pos)
    return p, v, a


def policy_trajectory(meta: dict[str, Any], which: str = "final", max_steps: int = MAX_STEPS) -> pd.DataFrame:
    """The noise-free episode of a run's policy from the paper's start state (-0.5, 0) in the run's
    environment (``acvsdps.envs.mountaincar``; Gymnasium's random start is replaced by -0.5 as well).

    Returns one row per state visited: ``t, p, v, action`` (action taken there; NaN at the last state)
    and the attrs ``reached_goal`` and ``length``."""
    params, hidden, act, out, env_name, later = meta_policy(meta, which)
    env = make_env(env_name, 1, max_steps=max_steps)
    env.reset(None, PAPER_START[0])
    ps, vs, acts = [float(env.p[0])], [float(env.v[0])], []
    goal = False
    policy = controller.policy(params, hidden, act, out, later=later)
    while True:
        a = policy(env.observe())
        _, _, term, trunc = env.step(a)
        acts.append(float(a[0]))
        ps.append(float(env.p[0]))
        vs.append(float(env.v[0]))
        if term[0] or trunc[0]:
            goal = bool(term[0])
            break
    acts.append(float("nan"))
    t = pd.DataFrame({"t": np.arange(len(ps)), "p": ps, "v": vs, "action": acts})
    t.attrs.update(reached_goal=goal, length=len(ps) - 1, goal_position=GOAL_POSITION)
    return t


#: Per-policy measures of :func:`acvsdps.analysis.generalization.policy_generalization` that claim 6 compares,
#: and whether a larger value is better.
GEN_MEASURES = {"success_frac": True, "mean_length": False}


def generalization_values(gen: pd.DataFrame, runs: pd.DataFrame, column: str = "success_frac") -> np.ndarray:
    """``column`` of ``gen`` (one row per run) for the runs of ``runs`` (rows with the run keys, e.g.
    of :func:`sample_complexity`) that have a row there, in ``runs``' order."""
    if runs.empty or gen.empty:
        return np.zeros(0)
    g = gen.drop_duplicates(list(RUN_KEYS)).set_index(list(RUN_KEYS))[column]
    x = g.reindex(pd.MultiIndex.from_frame(runs[list(RUN_KEYS)])).to_numpy(dtype=float)
    return x[~np.isnan(x)]


def compare_generalization(gen: pd.DataFrame, a: pd.DataFrame, b: pd.DataFrame, column: str = "success_frac",
                           test: str = "mann-whitney") -> dict[str, Any]:
    """Runs ``a`` vs runs ``b`` on a per-policy generalization measure (:data:`GEN_MEASURES`), by the
    shared value comparison (:func:`acvsdps.analysis.compare_values`): ``poi`` = P(A better) + 0.5 P(tie)
    over all pairs of one policy of each (better = larger ``success_frac``, smaller ``mean_length``),
    ``p`` = two-sided ``test`` (Mann-Whitney U by default).  Also ``n``, ``median``, ``mean`` and ``full`` (policies that
    reach the goal from every start) of each, suffixed ``_a`` / ``_b``."""
    xa, xb = generalization_values(gen, a, column), generalization_values(gen, b, column)
    out: dict[str, Any] = {"column": column}
    for k, x in (("a", xa), ("b", xb)):
        out.update({f"n_{k}": len(x), f"median_{k}": float(np.median(x)) if len(x) else float("nan"),
                    f"mean_{k}": float(np.mean(x)) if len(x) else float("nan"),
                    f"full_{k}": int(np.sum(x >= 1.0)) if column == "success_frac" else 0})
    out["poi"], out["p"] = compare_values(xa, xb, larger_is_better=GEN_MEASURES[column], test=test)
    return out


@dataclass(frozen=True)
class PolicyView:
    """What Fig. 1 draws of one policy (:func:`policy_view`)."""

    p: np.ndarray
    v: np.ndarray
    action: np.ndarray | None
    """The action over the plane, ``[len(v), len(p)]``; None for an open-loop controller (a DMP), which
    Fig. 1 shows by its trajectory alone."""
    trajectory: pd.DataFrame
    """:func:`policy_trajectory` from the start state."""
    starts: dict[str, np.ndarray] | None
    """The final policy from every start of claim 6's grid (:func:`acvsdps.analysis.generalization.policy_on_grid`), or None."""


def policy_view(meta: dict[str, Any], which: str = "final", n_pos: int = 201, n_vel: int = 141, starts: bool = True) -> PolicyView:
    """A run's policy over the plane (:func:`policy_map`), its trajectory (:func:`policy_trajectory`) and,
    with ``starts`` (final policy only), its episodes from the start grid of claim 6."""
    p, v, a = policy_map(meta, n_pos=n_pos, n_vel=n_vel, which=which)
    grid = G.policy_on_grid(meta) if starts and which == "final" else None
    return PolicyView(p, v, a, policy_trajectory(meta, which=which), grid)
