"""``python -m acvsdps.bench.stats``: are the report's statistics right?  (issue 21 part 3; not a timed test)

Simulated comparisons with the censoring of the paper's grid: each side's runs are drawn with replacement from
the committed runs' sample complexity (``docs/results/runs``, time to stay <= 200 steps, censored at the
common horizon, 200,000 interactions for DDPG), so that the share of censored runs and the ties among them are
the paper's.  Under the **null** both sides are drawn from one configuration's runs (DDPG x1 5x5: 6 of 10
censored; DDPG x4 5x5: 2 of 10); under the **alternative** A from DDPG x4 5x5's and B from DDPG x1 5x5's (the
effect of claim 3: P(x4 needs fewer) 0.82 on the committed runs).  For each scenario and test:

* the **sequential procedure** (:func:`acvsdps.analysis.sequential_test`: looks after every ``step`` seeds per
  side up to ``n_max``): its rate of deciding "A better" or "B better" (false positives under the null, power
  under the alternative), with a binomial 95% interval, and how many seeds it used;
* the **fixed-n tests** at n = 10 and at n = ``n_max`` seeds per side: their rejection rates;
* the **bootstrap power** the report prints (:func:`acvsdps.analysis.resampling_power` from the 10 committed
  runs per side) beside the simulated fixed-n power it estimates.

Writes ``docs/results/stats/stats.json`` and ``stats.md`` (``--out``).  ``--comparisons`` per scenario (1,000),
``--workers`` processes.  About 5 minutes on 2 cores at the defaults (4,000 per scenario).

Under the null each rate is also tested against alpha (one-sided exact binomial test, ``above_alpha_p``): a
simulated rate can exceed alpha by chance, so "at or under alpha" reads as "not significantly above it"; the
exactness itself is tested by enumeration (tests/test_sequential.py).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from acvsdps.analysis import power as P
from acvsdps.analysis import sequential as Q
from acvsdps.analysis.significance import two_sample

HORIZON = 200_000.0
SCENARIOS = (("null", "DDPG x1 5x5", "DDPG x1 5x5"), ("null", "DDPG x4 5x5", "DDPG x4 5x5"), ("alternative", "DDPG x4 5x5", "DDPG x1 5x5"))


def committed_runs(runs_dir: str = "docs/results/runs") -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per configuration label: the committed runs' time to stay (censored at 200,000 interactions) and whether observed."""
    from acvsdps import analysis as A
    from acvsdps.analysis.episodes import cfg_names, cfg_settings, with_labels

    df, metas = A.load_runs(runs_dir)
    df = with_labels(df, cfg_names(metas), cfg_settings(metas))
    sc = A.sample_complexity(df, "paper", A.StayRule())
    out = {}
    for label, s in sc.groupby("label"):
        t, o = A.at_horizon(s["stay"].to_numpy(float), s["stay_observed"].to_numpy(bool), HORIZON)
        out[str(label)] = (t, o)
    return out


def _one(job: tuple) -> dict[str, Any]:
    """One simulated comparison: draws, the sequential test per test, the fixed-n tests."""
    k, a, b, tests, step, n_max, seed = job
    rng = np.random.default_rng([seed, k])
    ia, ib = rng.integers(0, len(a[0]), n_max), rng.integers(0, len(b[0]), n_max)
    ta, oa, tb, ob = a[0][ia], a[1][ia], b[0][ib], b[1][ib]
    looks = np.repeat(np.arange(1, n_max // step + 1), step)[:n_max]
    out: dict[str, Any] = {}
    for test in tests:
        r = Q.sequential_test((ta, oa, looks), (tb, ob, looks), n_max, test=test, seed=k)
        out[f"seq_{test}"] = r.decision
        out[f"seq_n_{test}"] = r.looks[-1].n_a
        for n in (10, n_max):
            z, p = two_sample(test, (ta[:n], oa[:n]), (tb[:n], ob[:n]))
            out[f"fixed{n}_{test}"] = bool(p < 0.05)
            out[f"fixed{n}_{test}_dir"] = bool(p < 0.05 and z > 0)
    return out


def _rate(x: list[bool]) -> dict[str, float]:
    """A share with its Wilson 95% interval."""
    n, k = len(x), int(sum(x))
    p = k / n
    z = 1.959964
    c = (p + z * z / (2 * n)) / (1 + z * z / n)
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return {"rate": p, "lo": max(0.0, c - h), "hi": min(1.0, c + h), "n": n, "k": k}


def above_alpha_p(x: dict[str, float], alpha: float) -> float:
    """The one-sided exact binomial p-value of "the rate is above ``alpha``" for a share ``x`` of :func:`_rate`
    (small: the simulated rate is significantly above ``alpha``)."""
    from scipy import stats

    return float(stats.binomtest(int(x["k"]), int(x["n"]), alpha, alternative="greater").pvalue)


def run(comparisons: int = 4000, workers: int = 2, step: int = 5, n_max: int = 30, seed: int = 0,
        tests: tuple[str, ...] = ("mann-whitney", "log-rank")) -> dict[str, Any]:  # fmt: skip
    runs = committed_runs()
    result: dict[str, Any] = {"comparisons": comparisons, "step": step, "n_max": n_max, "alpha": 0.05, "horizon": HORIZON,
                              "tests": list(tests), "scenarios": []}
    start = time.perf_counter()
    with ProcessPoolExecutor(workers) as pool:
        for kind, la, lb in SCENARIOS:
            a, b = runs[la], runs[lb]
            rows = list(pool.map(_one, [(k, a, b, tests, step, n_max, seed) for k in range(comparisons)], chunksize=20))
            sc: dict[str, Any] = {"kind": kind, "a": la, "b": lb, "a_censored": float(np.mean(~a[1])), "b_censored": float(np.mean(~b[1]))}
            for test in tests:
                dec = [r[f"seq_{test}"] for r in rows]
                sc[test] = {
                    "sequential_decides": _rate([d in (Q.A_BETTER, Q.B_BETTER) for d in dec]),
                    "sequential_a_better": _rate([d == Q.A_BETTER for d in dec]),
                    "sequential_no_difference": _rate([d == Q.NO_DIFFERENCE for d in dec]),
                    "sequential_mean_seeds": float(np.mean([r[f"seq_n_{test}"] for r in rows])),
                    "fixed10_rejects": _rate([r[f"fixed10_{test}"] for r in rows]),
                    "fixed10_a_better": _rate([r[f"fixed10_{test}_dir"] for r in rows]),
                    f"fixed{n_max}_rejects": _rate([r[f"fixed{n_max}_{test}"] for r in rows]),
                    f"fixed{n_max}_a_better": _rate([r[f"fixed{n_max}_{test}_dir"] for r in rows]),
                }
                if kind == "alternative":
                    pw = P.resampling_power(a, b, test, 0.05)
                    sc[test]["bootstrap_power_at_10"] = pw.power
                    sc[test]["bootstrap_seeds_for_80"] = pw.n_needed
            result["scenarios"].append(sc)
    result["wall_s"] = time.perf_counter() - start
    result["closed_form"] = closed_form_check()
    return result


def closed_form_check() -> dict[str, Any]:
    """The bootstrap power of Welch's test from normal 'runs' (400 quantiles per side, d = 0.8) beside the
    noncentral t's closed form, and statsmodels' TTestIndPower where it is installed."""
    from scipy import special, stats

    m, d = 400, 0.8
    q = special.ndtri((np.arange(m) + 0.5) / m)
    q = q / q.std(ddof=1)
    one = np.ones(m, bool)
    pw = P.resampling_power((q, one), (q + d, one), "welch", 0.05, resamples=4000, seed=1)

    def closed(n: int) -> float:
        df, nc = 2 * n - 2, d * math.sqrt(n / 2)
        c = stats.t.ppf(0.975, df)
        return float(stats.nct.sf(c, df, nc) + stats.nct.cdf(-c, df, nc))

    out: dict[str, Any] = {"d": d, "bootstrap_seeds_for_80": pw.n_needed,
                           "closed_form_seeds_for_80": next(n for n in range(2, 500) if closed(n) >= 0.8)}
    try:
        from statsmodels.stats.power import TTestIndPower

        out["statsmodels_nobs1_for_80"] = float(TTestIndPower().solve_power(effect_size=d, alpha=0.05, power=0.8))
    except ImportError:
        out["statsmodels_nobs1_for_80"] = None
    return out


def markdown(r: dict[str, Any]) -> str:
    def pct(x: dict[str, float]) -> str:
        return f"{x['rate']:.1%} [{x['lo']:.1%}, {x['hi']:.1%}]"

    n_max = r["n_max"]
    lines = ["# Do the report's statistics hold? (issue 21 part 3)", "",
             f"`python -m acvsdps.bench.stats` ({r['comparisons']:,} simulated comparisons per scenario; {r['wall_s']:.0f} s). Each "
             "side's runs are drawn with replacement from the committed runs' time to stay <= 200 steps (docs/results/runs, censored "
             f"at {r['horizon']:,.0f} interactions), so censoring and ties are the paper grid's. Sequential: looks after every "
             f"{r['step']} seeds per side up to {n_max} (acvsdps.analysis.sequential_test: O'Brien-Fleming-type spending, "
             "boundaries by permutation, alpha 0.05). Rates with Wilson 95% intervals.", ""]
    lines += ["| scenario | A (censored) | B (censored) | test | sequential decides | sequential: mean seeds per side | "
              f"fixed n=10 rejects | fixed n={n_max} rejects | bootstrap power at 10 (report) | seeds for 80% (report) |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for sc in r["scenarios"]:
        for test in r["tests"]:
            x = sc[test]
            lines.append(f"| {sc['kind']} | {sc['a']} ({sc['a_censored']:.0%}) | {sc['b']} ({sc['b_censored']:.0%}) | {test} | "
                         f"{pct(x['sequential_decides'])} | {x['sequential_mean_seeds']:.1f} | {pct(x['fixed10_rejects'])} | "
                         f"{pct(x[f'fixed{n_max}_rejects'])} | "
                         f"{x['bootstrap_power_at_10']:.0%} | {x['bootstrap_seeds_for_80'] or 'more than 100'} |"
                         if "bootstrap_power_at_10" in x else
                         f"| {sc['kind']} | {sc['a']} ({sc['a_censored']:.0%}) | {sc['b']} ({sc['b_censored']:.0%}) | {test} | "
                         f"{pct(x['sequential_decides'])} | {x['sequential_mean_seeds']:.1f} | {pct(x['fixed10_rejects'])} | "
                         f"{pct(x[f'fixed{n_max}_rejects'])} | - | - |")
    alpha = r["alpha"]
    seq, seq_p, fixed = [], [], []
    for sc in r["scenarios"]:
        if sc["kind"] != "null":
            continue
        for test in r["tests"]:
            x = sc[test]
            seq_p.append(above_alpha_p(x["sequential_decides"], alpha))
            seq.append(f"{sc['a']}, {test}: {pct(x['sequential_decides'])}, p = {seq_p[-1]:.2f}")
            for key, n in (("fixed10_rejects", 10), (f"fixed{n_max}_rejects", n_max)):
                q = above_alpha_p(x[key], alpha)
                if q < 0.01:
                    fixed.append(f"{test} at n = {n} on {sc['a']}'s runs: {pct(x[key])}, p = {q:.1g}")
    lines += ["", f"**Under the null, is a false-positive rate above alpha = {alpha:g}?** One-sided exact binomial test of each "
              "simulated rate against alpha (a rate a little above alpha can be chance; a small p says it is not).", "",
              "* The sequential procedure: " + "; ".join(seq) + ". "
              + ("None is significantly above alpha (all p >= 0.05)." if all(q >= 0.05 for q in seq_p)
                 else "**At least one is significantly above alpha.**")
              + " Its exactness is tested by enumerating every assignment of the labels (tests/test_sequential.py).",
              "* The fixed-n tests: " + ("; ".join(fixed) + " (p < 0.01: liberal; the report's note on the log-rank test says so)."
                                         if fixed else "none is significantly above alpha (p >= 0.01).")]
    c = r["closed_form"]
    sm = f"{c['statsmodels_nobs1_for_80']:.2f}" if c["statsmodels_nobs1_for_80"] is not None else "not installed"
    lines += ["", f"Closed form: Welch's test at d = {c['d']}: the bootstrap from normal 'runs' needs {c['bootstrap_seeds_for_80']} seeds "
              f"per side for 80% power, the noncentral t {c['closed_form_seeds_for_80']}, statsmodels' TTestIndPower.solve_power {sm}.", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m acvsdps.bench.stats", description=__doc__.splitlines()[0])
    ap.add_argument("--comparisons", type=int, default=4000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="docs/results/stats")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    r = run(args.comparisons, args.workers, seed=args.seed)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "stats.json").write_text(json.dumps(r, indent=1) + "\n")
    (out / "stats.md").write_text(markdown(r))
    print(markdown(r))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
