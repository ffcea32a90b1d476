"""Did learning change?  Compare two runs folders of the same grid, configuration by configuration.

    python -m acvsdps.bench.compare_runs OLD_RUNS NEW_RUNS        # a Markdown table on stdout

Used when the numerics change (a new engine, a new kernel): the new runs are not bit-identical to the
old ones, so the question is whether they are the same *distribution*.  Per configuration (label) and
per measure, over the seeds of each folder:

* ``first_success`` and ``stay`` (the report's sample-complexity measures, ``docs/analysis.md``; a run
  where the event never happens is censored and ranks last, as +inf): two-sided Mann-Whitney U p-value
  and the probability that a new run beats an old one (0.5 = no difference);
* runs that ``stay`` (a proportion): Fisher's exact test;
* the median length of the last 10 policy episodes (DDPG's training episodes, the CMA-ES mean's
  evaluations): Mann-Whitney U.

p-values are adjusted for the number of tests with Holm's method; the verdict is "no detectable change"
when every adjusted p-value is >= 0.05.  With 10 seeds per side, only large changes are detectable: the
table also shows the medians, so a reader can judge the size of any difference.
"""

from __future__ import annotations

import sys

import numpy as np
import pandas as pd
from scipy import stats

from acvsdps.analysis import mann_whitney_p, probability_of_improvement, sample_complexity, select_episodes, with_labels
from acvsdps.run.logs import read_runs


def _values(sc: pd.DataFrame, measure: str) -> np.ndarray:
    return np.where(sc[f"{measure}_observed"], sc[measure], np.inf)


def _final_length(df: pd.DataFrame) -> pd.Series:
    sel = with_labels(select_episodes(df, "paper"))
    return sel.sort_values("env_steps").groupby(["label", "seed"]).tail(10).groupby(["label", "seed"])["length"].median()


def _med(x: np.ndarray) -> str:
    m = float(np.median(x))
    return "not reached" if not np.isfinite(m) else f"{m:,.0f}"


def compare(old_path: str, new_path: str) -> pd.DataFrame:
    old_df, new_df = read_runs(old_path), read_runs(new_path)
    old_sc, new_sc = sample_complexity(old_df), sample_complexity(new_df)
    old_len, new_len = _final_length(old_df), _final_length(new_df)
    rows = []
    for label in old_sc["label"].drop_duplicates():
        a, b = old_sc[old_sc.label == label], new_sc[new_sc.label == label]
        if b.empty:
            continue
        for measure in ("first_success", "stay"):
            x, y = _values(a, measure), _values(b, measure)
            rows.append(dict(configuration=label, measure=f"{measure} (interactions)", old=_med(x), new=_med(y),
                             n=f"{len(x)} / {len(y)}", test="Mann-Whitney U", p=mann_whitney_p(x, y),
                             p_new_better=probability_of_improvement(y, x)))  # fmt: skip
        ka, kb = int(a["stay_observed"].sum()), int(b["stay_observed"].sum())
        table = [[ka, len(a) - ka], [kb, len(b) - kb]]
        rows.append(dict(configuration=label, measure="runs that stay", old=f"{ka}/{len(a)}", new=f"{kb}/{len(b)}",
                         n=f"{len(a)} / {len(b)}", test="Fisher exact", p=float(stats.fisher_exact(table).pvalue), p_new_better=np.nan))  # fmt: skip
        la, lb = old_len.loc[label].to_numpy(), new_len.loc[label].to_numpy()
        rows.append(dict(configuration=label, measure="final length (median of last 10)", old=_med(la), new=_med(lb),
                         n=f"{len(la)} / {len(lb)}", test="Mann-Whitney U", p=mann_whitney_p(la, lb),
                         p_new_better=probability_of_improvement(lb, la)))  # fmt: skip
    out = pd.DataFrame(rows)
    out["p_holm"] = _holm(out["p"].to_numpy())
    return out


def _holm(p: np.ndarray) -> np.ndarray:
    p = np.asarray(p, dtype=float)
    order = np.argsort(p)
    m = len(p)
    adj = np.empty(m)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p[i]))
        adj[i] = running
    return adj


def markdown(t: pd.DataFrame) -> str:
    cols = ["configuration", "measure", "old", "new", "n", "test", "p", "p_holm", "p_new_better"]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in t.itertuples(index=False):
        d = r._asdict()
        cells = [str(d[c]) if c not in ("p", "p_holm", "p_new_better") else ("" if not np.isfinite(d[c]) else f"{d[c]:.3f}") for c in cols]
        lines.append("| " + " | ".join(cells) + " |")
    worst = t["p_holm"].min()
    verdict = "no detectable change" if worst >= 0.05 else "CHANGED"
    lines.append("")
    lines.append(f"{len(t)} tests; smallest raw p = {t['p'].min():.3f}; smallest Holm-adjusted p = {worst:.3f}: **{verdict}** (alpha 0.05).")
    return "\n".join(lines)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit("usage: python -m acvsdps.bench.compare_runs OLD_RUNS NEW_RUNS")
    print(markdown(compare(sys.argv[1], sys.argv[2])))
