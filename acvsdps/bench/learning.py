"""Does it learn?  Summarise a runs folder: per configuration, over its seeds, the fraction of runs that
reached the goal, the interactions to the first success, and where the policy ended.

    python -m acvsdps.bench.learning runs_full            # a Markdown table on stdout

"Reached the goal" / "first success" use the episodes the paper plots: DDPG's (noisy) training episodes,
CMA-ES's candidate episodes (counted) -- and, for CMA-ES, also the distribution mean's evaluation.
"""

from __future__ import annotations

import sys

import numpy as np
import pandas as pd

from acvsdps.run.logs import read_run_metas, read_runs


def first_success(g: pd.DataFrame) -> float:
    hit = g[g.reached_goal]
    return float(hit.env_steps.min()) if len(hit) else np.nan


def summarise(path: str) -> pd.DataFrame:
    df = read_runs(path)
    metas = read_run_metas(path)
    wall = {(m["config"]["algo"], m["config"]["minibatches"], m["config"]["size"], m["seed"]): m["wall_time_s"] for m in metas if m.get("complete")}
    rows = []
    for (algo, mb, size), cfg in df.groupby(["algo", "minibatches", "size"], sort=False):
        per = []
        for seed, g in cfg.groupby("seed"):
            tr = g[g.phase == "train"]
            pol = g[g.phase == "eval"] if algo == "cmaes" else tr  # the policy's own episodes
            fs = first_success(tr)
            fs_pol = first_success(pol)
            last = pol.tail(10)
            per.append(
                dict(
                    seed=seed,
                    first=fs,
                    first_policy=fs_pol,
                    final_len=float(last.length.median()),
                    final_success=float(last.reached_goal.mean()),
                    spent=int(tr.env_steps.max()),
                    wall=wall.get((algo, mb, size, seed), np.nan),
                )
            )
        p = pd.DataFrame(per)
        reached = p["first"].notna()
        rows.append(
            {
                "configuration": f"{'DDPG x' + str(mb) if algo == 'ddpg' else 'CMA-ES'} {size}",
                "n": len(p),
                "reached goal": f"{reached.sum()}/{len(p)}",
                "first success: median [min, max]": _fmt(p["first"]),
                "CMA-ES mean / DDPG policy first success: median": _fmt(p["first_policy"], short=True),
                "final 10 episodes: median length (median over runs)": f"{p.final_len.median():.0f}",
                "runs ending with >= 9/10 successes": f"{(p.final_success >= 0.9).sum()}/{len(p)}",
                "interactions spent (median)": f"{p.spent.median():,.0f}",
                "wall s per job": f"{p.wall.max():,.0f}",
            }
        )
    return pd.DataFrame(rows)


def _fmt(s: pd.Series, short: bool = False) -> str:
    x = s.dropna()
    if x.empty:
        return "never"
    if short:
        return f"{x.median():,.0f} ({len(x)}/{len(s)} runs)"
    return f"{x.median():,.0f} [{x.min():,.0f}, {x.max():,.0f}] ({len(x)}/{len(s)} runs)"


def markdown(df: pd.DataFrame) -> str:
    cols = list(df.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(str(v) for v in row) + " |" for row in df.itertuples(index=False)]
    return "\n".join(lines)


if __name__ == "__main__":
    print(markdown(summarise(sys.argv[1] if len(sys.argv) > 1 else "runs")))
