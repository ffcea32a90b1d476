"""The paper as a study: "Actor-critic versus direct policy search: a comparison based on sample
complexity" (DDPG vs CMA-ES on a continuous mountain car, 2016).

Its grid (spec §6), the colours of its configurations, its figures (Figs. 1-4, then the sample
complexity and outcome figures) and its six claims (spec §6; the sixth is the paper's reading of
Fig. 1).  Each claim's test returns numbers; the templates below are the prose the report prints.
"Converges" is the sample-complexity measure of the options (default ``stay``: time until the chosen
episodes stay at or under the threshold, 200 steps), both configurations censored at their common
horizon (:func:`acvsdps.analysis.compare_pair`); "significant" is a two-sided p-value of the options' test
(``options.test``: Mann-Whitney U by default; log-rank, Welch) under ``options.alpha``; PoI is the probability of improvement.  The exact tests:

1. DDPG x1 5x5 vs CMA-ES 5x5.  Faster: PoI(T_DDPG < T_CMA) > 0.5 and p < alpha.  Less variance:
   the KM interquartile range q75 - q25 of T is smaller for DDPG (a configuration whose q75 is not
   reached has IQR > max_end - q25; inconclusive if that cannot decide it).  Supported iff both.
2. Per run, the best episode = the shortest ``length`` among all its logged episodes (every phase:
   DDPG training and eval episodes, every CMA-ES candidate and mean).  CMA-ES 5x5 vs DDPG x1 5x5:
   supported iff PoI(best_CMA < best_DDPG) > 0.5 and p >= alpha (better, not significantly).
3. DDPG x4 5x5 vs DDPG x1 5x5: supported iff PoI(T_x4 < T_x1) > 0.5 and p < alpha.
4. (a) DDPG x1 20x10 vs DDPG x1 5x5: no significant difference in T (p >= alpha);
   (b) CMA-ES 20x10 worse than CMA-ES 5x5 in convergence, PoI(T_5x5 < T_20x10) > 0.5, and in
   long-run stability, PoI(s_5x5 < s_20x10) > 0.5 with s = the standard deviation of the lengths
   of the last quarter of the run's chosen episodes ("slightly": the direction is required,
   significance is not).  Supported iff (a) and (b).
5. (a) CMA-ES 20x10 slower than CMA-ES 5x5: PoI(T_5x5 < T_20x10) > 0.5 and p < alpha;
   (b) memory: the log-log slope of pycma's retained memory (:func:`cmaes_memory_bytes`) between
   281 and 1000 parameters is >= 1.8 (quadratic); with ``memory=False`` the covariance's known
   ``8 n^2`` bytes is used (slope 2).  Supported iff (a) and (b).
6. Every final policy run from a grid of start states over the whole state plane
   (:func:`acvsdps.analysis.generalization.policy_generalization`; without it the claim is inconclusive).
   DDPG x1 5x5 vs CMA-ES 5x5 on ``success_frac``, the fraction of the grid's starts from which the
   policy reaches the goal (:func:`acvsdps.analysis.compare_generalization`): supported iff
   PoI(s_DDPG > s_CMA) > 0.5 and p < alpha; inconclusive when fewer than ``min_runs`` runs of either
   have a final policy.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd

from acvsdps.algos.pycma_strategy import default_popsize, pycma_options
from acvsdps.analysis.complexity import compare_pair, compare_values, horizon_sides, kaplan_meier
from acvsdps.analysis.episodes import RUN_KEYS, Config
from acvsdps.analysis.options import TEST_SHORT
from acvsdps.analysis.outcomes import stability
from acvsdps.analysis.policies import compare_generalization, generalization_values
from acvsdps.analysis.power import resampling_power
from acvsdps.analysis.sequential import NO_DIFFERENCE
from acvsdps.studies import (
    INCONCLUSIVE,
    NOT_SUPPORTED,
    SUPPORTED,
    Claim,
    Evidence,
    FigureSpec,
    Finding,
    GenVariant,
    Panel,
    Planned,
    Study,
    generalization_verdict,
    register,
)
from acvsdps.studies.decided import Comparison

DDPG_X1_5 = Config("ddpg", "5x5", 1)
DDPG_X4_5 = Config("ddpg", "5x5", 4)
DDPG_X1_20 = Config("ddpg", "20x10", 1)
DDPG_X4_20 = Config("ddpg", "20x10", 4)
CMAES_5 = Config("cmaes", "5x5")
CMAES_20 = Config("cmaes", "20x10")

#: The paper's grid of configurations (protocol ``paper``, env ``mountaincar``): Figs. 2-4.
GRID = (DDPG_X1_5, DDPG_X4_5, DDPG_X1_20, CMAES_5, CMAES_20)

#: What ``acvsdps sweep --study paper2016`` runs (``make reproduce``'s grid): DDPG with 1 and 4 minibatches and
#: CMA-ES, both sizes, at the paper's budgets (200,000 interactions; 200 generations).
RUNS = tuple(Planned(c) for c in (DDPG_X1_5, DDPG_X4_5, DDPG_X1_20, DDPG_X4_20, CMAES_5, CMAES_20))

#: Fixed colours of the paper's configurations (the same in every figure).
COLORS = {
    DDPG_X1_5: "#1f77b4",  # blue
    DDPG_X4_5: "#2ca02c",  # green
    DDPG_X1_20: "#17becf",  # cyan
    DDPG_X4_20: "#7f7f00",  # olive
    CMAES_5: "#d62728",  # red
    CMAES_20: "#ff7f0e",  # orange
}

#: The episode length (steps) under which the paper's curves count as converged (its Figs. 2-4).
THRESHOLD = 200

FIGURES = (
    FigureSpec("fig1_policies", "Fig. 1 - final policies", "policies", configs=(CMAES_5, DDPG_X1_5),
               policy_names=("final distribution mean", "final actor")),
    FigureSpec("fig2_ddpg_vs_cmaes", "Fig. 2 - DDPG vs CMA-ES: time (a) and reward (b) per episode ({view})", "curves",
               (Panel("length", (DDPG_X1_5, CMAES_5), "(a) time per episode"),
                Panel("episode_return", (DDPG_X1_5, CMAES_5), "(b) reward per episode"))),
    FigureSpec("fig3_minibatches", "Fig. 3 - DDPG with 1 vs 4 minibatches per step: time per episode ({view})", "curves",
               (Panel("length", (DDPG_X1_5, DDPG_X4_5)),)),
    FigureSpec("fig4_sizes", "Fig. 4 - actors of 51 (5x5) vs 281 (20x10) parameters: time per episode ({view})", "curves",
               (Panel("length", (DDPG_X1_5, DDPG_X1_20), "(a) DDPG", optional=(DDPG_X4_5, DDPG_X4_20)),
                Panel("length", (CMAES_5, CMAES_20), "(b) CMA-ES"))),
    FigureSpec("fig5_sample_complexity", "Sample complexity - fraction of runs that got there, over interactions", "km", configs=GRID),
    FigureSpec("fig6_outcomes", "Run outcomes per configuration", "outcomes"),
)


def cmaes_memory_bytes(n: int, popsize: int | None = None) -> int:
    """Bytes that a pycma ``CMAEvolutionStrategy`` in ``n`` dimensions, made with training's options
    (:func:`acvsdps.algos.pycma_strategy.pycma_options`, full covariance, pycma's default population unless
    ``popsize``), holds after one ask/tell (``tracemalloc``; numpy reports its buffers to it).  Its
    covariance matrix alone is ``n^2`` float64 = ``8 n^2`` bytes."""
    import tracemalloc

    import cma

    opts = pycma_options(popsize or default_popsize(n), False, np.random.default_rng(0))  # training's options
    tracemalloc.start()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            es = cma.CMAEvolutionStrategy(np.zeros(n), 0.5, opts)
            X = es.ask()
            es.tell(X, [float(np.sum(np.square(x))) for x in X])
        current, _ = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    del es
    return int(current)


# ---------------------------------------------------------------------------------------------------
# the claims' tests: numbers out (the templates at the end are the prose)
# ---------------------------------------------------------------------------------------------------


def _power(ev: Evidence, what: str, a: tuple, b: tuple) -> list:
    """``[(what, Power)]`` of the options' test on sides ``a`` and ``b`` (smaller better), or ``[]`` when the
    evidence asks for none (the sensitivity's re-tests)."""
    o = ev.options
    if not ev.power:
        return []
    return [(what, resampling_power(a, b, o.test, o.alpha, resamples=o.n_resamples, seed=o.boot_seed))]


def _value_power(ev: Evidence, what: str, x: np.ndarray, y: np.ndarray, larger_is_better: bool = False) -> list:
    x, y = (-x, -y) if larger_is_better else (x, y)
    return _power(ev, what, (x, np.ones(len(x), bool)), (y, np.ones(len(y), bool)))


def _pair(ev: Evidence, a: pd.DataFrame, b: pd.DataFrame, what: str = "") -> dict:
    o = ev.options
    r = compare_pair(a, b, o.measure, test=o.test)
    side_a, side_b, _ = horizon_sides(a, b, o.measure)
    return {"poi": r.poi, "p": r.p, "median_a": r.median_a, "median_b": r.median_b, "horizon": r.horizon, "tname": TEST_SHORT[o.test],
            "power": _power(ev, what, side_a, side_b)}


def _per_run(values: pd.Series, runs: pd.DataFrame) -> np.ndarray:
    """``values`` (indexed by the run keys) for the runs of ``runs``, in order."""
    return values.reindex(pd.MultiIndex.from_frame(runs[list(RUN_KEYS)])).to_numpy(dtype=float)


def _iqr(ev: Evidence, s: pd.DataFrame) -> tuple[float, str]:
    km = kaplan_meier(s[ev.options.measure].to_numpy(float), s[f"{ev.options.measure}_observed"].to_numpy(bool))
    q25, q75 = km.quantile(0.25), km.quantile(0.75)
    if math.isnan(q25):
        return float("nan"), "undefined"
    if math.isnan(q75):
        return float(s["end"].max()) - q25, "lower bound"
    return q75 - q25, "exact"


def _claim1(ev: Evidence, found) -> Finding:
    (ld, d), (lc, c) = found
    n = {"a": ld, "b": lc, "what": ev.options.measure_text(), **_pair(ev, d, c, "DDPG faster")}
    (vd, kd), (vc, kc) = _iqr(ev, d), _iqr(ev, c)
    n.update(iqr_a=vd, iqr_b=vc, iqr_a_lower=kd == "lower bound", iqr_b_lower=kc == "lower bound")
    # an IQR from an unreached q75 is only a lower bound on the spread: decide only what it can decide
    if kd == "exact" and kc == "exact":
        less_var = vd < vc
    elif kd == "exact" and kc == "lower bound":
        less_var = True if vd < vc else None
    elif kd == "lower bound" and kc == "exact":
        less_var = False if vd >= vc else None
    else:
        less_var = None
    if not (n["poi"] > 0.5 and n["p"] < ev.options.alpha):
        return Finding(NOT_SUPPORTED, ("not significantly faster" if n["poi"] > 0.5 else "not faster",), n)
    if less_var is None:
        return Finding(INCONCLUSIVE, ("spread unknown",), n)
    return Finding(SUPPORTED, ("supported",), n) if less_var else Finding(NOT_SUPPORTED, ("spreads more",), n)


def _claim2(ev: Evidence, found) -> Finding:
    (lc, c), (ld, d) = found
    best = ev.episodes.groupby(list(RUN_KEYS))["length"].min()
    bc, bd = _per_run(best, c), _per_run(best, d)
    poi, p = compare_values(bc, bd, test=ev.options.test)
    n = {"a": lc, "b": ld, "median_a": float(np.median(bc)), "min_a": float(bc.min()), "median_b": float(np.median(bd)),
         "min_b": float(bd.min()), "poi": poi, "p": p, "tname": TEST_SHORT[ev.options.test],
         "power": _value_power(ev, "CMA-ES's best shorter", bc, bd)}
    if poi > 0.5 and p >= ev.options.alpha:
        return Finding(SUPPORTED, ("supported",), n)
    return Finding(NOT_SUPPORTED, ("significantly" if poi > 0.5 else "not shorter",), n)


def _claim3(ev: Evidence, found) -> Finding:
    (l4, d4), (l1, d1) = found
    n = {"a": l4, "b": l1, "what": ev.options.measure_text(), **_pair(ev, d4, d1, "x4 fewer")}
    if n["poi"] > 0.5 and n["p"] < ev.options.alpha:
        return Finding(SUPPORTED, ("supported",), n)
    return Finding(NOT_SUPPORTED, ("not significantly" if n["poi"] > 0.5 else "not fewer",), n)


def _claim4(ev: Evidence, found) -> Finding:
    (_, d5), (_, d20), (_, c5), (_, c20) = found
    pd_, pc = _pair(ev, d5, d20, "(a) DDPG 5x5 vs 20x10"), _pair(ev, c5, c20, "(b) CMA-ES 5x5 vs 20x10")
    stab = stability(ev.episodes, ev.options.episodes)
    s5, s20 = _per_run(stab, c5), _per_run(stab, c20)
    s5, s20 = s5[~np.isnan(s5)], s20[~np.isnan(s20)]
    poi_s, p_s = compare_values(s5, s20, test=ev.options.test)
    n = {"tname": pd_["tname"], "power": pd_["power"] + pc["power"] + _value_power(ev, "(b) CMA-ES stability", s5, s20),
         "what": ev.options.measure_text(), "md5": pd_["median_a"], "md20": pd_["median_b"], "poi_d": pd_["poi"], "p_d": pd_["p"],
         "hz_d": pd_["horizon"], "mc5": pc["median_a"], "mc20": pc["median_b"], "poi_c": pc["poi"], "p_c": pc["p"], "hz_c": pc["horizon"],
         "sd5": float(np.median(s5)) if len(s5) else float("nan"), "sd20": float(np.median(s20)) if len(s20) else float("nan"),
         "poi_s": poi_s, "p_s": p_s}
    failed = [k for k, bad in (("ddpg changes", pd_["p"] < ev.options.alpha), ("cmaes not later", not pc["poi"] > 0.5),
                               ("cmaes not less stable", not poi_s > 0.5)) if bad]
    return Finding(NOT_SUPPORTED, tuple(failed), n) if failed else Finding(SUPPORTED, ("supported",), n)


def _claim5(ev: Evidence, found) -> Finding:
    (l5, c5), (l20, c20) = found
    n = {"a": l5, "b": l20, "what": ev.options.measure_text(), **_pair(ev, c5, c20, "(a) CMA-ES 5x5 faster")}
    n5, n20 = int(c5["n_params"].iloc[0]), int(c20["n_params"].iloc[0])
    n.update(n5=n5, n20=n20, cov5_kb=8 * n5 * n5 / 1e3, cov20_kb=8 * n20 * n20 / 1e3)
    if ev.memory:
        sizes = (n20, 1000) if n20 < 1000 else (n5, n20)
        m_lo, m_hi = cmaes_memory_bytes(sizes[0]), cmaes_memory_bytes(sizes[1])
        n.update(size_lo=sizes[0], size_hi=sizes[1], mem_lo_mb=m_lo / 1e6, mem_hi_mb=m_hi / 1e6,
                 slope=math.log(m_hi / m_lo) / math.log(sizes[1] / sizes[0]))
        form = "measured"
    else:
        n["slope"], form = 2.0, "known"
    if n["slope"] < 1.8:
        return Finding(NOT_SUPPORTED, ("not quadratic",), n, form)
    if n["poi"] > 0.5 and n["p"] < ev.options.alpha:
        return Finding(SUPPORTED, ("supported",), n, form)
    return Finding(NOT_SUPPORTED, ("not significantly" if n["poi"] > 0.5 else "not later",), n, form)


def _claim6(ev: Evidence, found) -> Finding:
    (ld, d), (lc, c) = found
    if ev.gen is None:
        return Finding(INCONCLUSIVE, ("not run",), {}, "none")
    r = compare_generalization(ev.gen, d, c, "success_frac", ev.options.test)
    r_len = compare_generalization(ev.gen, d, c, "mean_length", ev.options.test)
    verdict, why = generalization_verdict(r, ev.options.alpha, ev.options.min_runs)
    grid = ev.gen.attrs.get("grid", {})
    n = {**r, "a": ld, "b": lc, "len_a": r_len["median_a"], "len_b": r_len["median_b"], "min_runs": ev.options.min_runs,
         "n_pos": grid.get("n_pos"), "n_vel": grid.get("n_vel"), "n_starts": grid["n_pos"] * grid["n_vel"] if grid else None,
         "tname": TEST_SHORT[ev.options.test]}
    if min(r["n_a"], r["n_b"]) >= 2:
        n["power"] = _value_power(ev, "DDPG generalises more", generalization_values(ev.gen, d, "success_frac"),
                                  generalization_values(ev.gen, c, "success_frac"), larger_is_better=True)
    form = "none" if why == "thin" and not min(r["n_a"], r["n_b"]) else ("grid" if grid else "no grid")
    return Finding(verdict, ("few policies" if why == "thin" else why,), n, form)


_KM_PAIR = "{what}: KM median {a} {median_a:count} vs {b} {median_b:count}"

CLAIMS = (
    Claim(1, "DDPG converges in fewer interactions than CMA-ES, with less variance across runs.", (DDPG_X1_5, CMAES_5), _claim1,
          {"": _KM_PAIR + "; PoI(DDPG<CMA-ES)={poi:.2f}, {tname} p={p:p} (within {horizon:count}); "
               "KM IQR {iqr_a:count}{iqr_a_lower:ge} vs {iqr_b:count}{iqr_b_lower:ge}"},
          {"not significantly faster": "DDPG is not significantly faster (PoI={poi:.2f}, p={p:p})",
           "not faster": "DDPG is not faster (PoI={poi:.2f}, p={p:p})",
           "spread unknown": "DDPG is significantly faster, but the spread across runs cannot be compared (KM quartiles not reached)",
           "supported": "DDPG is significantly faster and its runs spread less",
           "spreads more": "DDPG is significantly faster, but its runs do not spread less than CMA-ES's"}),
    Claim(2, "The best CMA-ES evaluation is slightly better than DDPG's, but not significantly.", (CMAES_5, DDPG_X1_5), _claim2,
          {"": "best episode length (all logged episodes): median {a} {median_a:.0f} (min {min_a:.0f}) vs "
               "{b} {median_b:.0f} (min {min_b:.0f}); PoI(CMA-ES<DDPG)={poi:.2f}, {tname} p={p:p}"},
          {"supported": "CMA-ES's best episodes tend to be shorter than DDPG's, and the difference is not significant",
           "significantly": "CMA-ES's best episodes are significantly shorter than DDPG's (the paper says: not significantly)",
           "not shorter": "CMA-ES's best episodes are not shorter than DDPG's"}),
    Claim(3, "DDPG with 4 minibatches per step needs fewer interactions than with 1.", (DDPG_X4_5, DDPG_X1_5), _claim3,
          {"": _KM_PAIR + "; PoI(x4<x1)={poi:.2f}, {tname} p={p:p} (within {horizon:count})"},
          {"supported": "4 minibatches per step need significantly fewer interactions than 1",
           "not significantly": "4 minibatches tend to need fewer interactions, but not significantly (p={p:p})",
           "not fewer": "4 minibatches do not need fewer interactions than 1"}),
    Claim(4, "The 281-parameter actor changes nothing for DDPG, and is slightly worse for CMA-ES in convergence and stability.",
          (DDPG_X1_5, DDPG_X1_20, CMAES_5, CMAES_20), _claim4,
          {"": "DDPG {what}: KM median 5x5 {md5:count} vs 20x10 {md20:count}, PoI(5x5<20x10)={poi_d:.2f}, {tname} p={p_d:p} (within {hz_d:count}); "
               "CMA-ES: KM median 5x5 {mc5:count} vs 20x10 {mc20:count}, PoI(5x5<20x10)={poi_c:.2f}, {tname} p={p_c:p} (within {hz_c:count}); "
               "CMA-ES long-run length SD: median 5x5 {sd5:.0f} vs 20x10 {sd20:.0f}, PoI(5x5<20x10)={poi_s:.2f}, {tname} p={p_s:p}"},
          {"ddpg changes": "the 20x10 actor significantly changes DDPG's {what} (p={p_d:p})",
           "cmaes not later": "CMA-ES 20x10 does not converge later than 5x5",
           "cmaes not less stable": "CMA-ES 20x10 is not less stable on the long run than 5x5",
           "supported": "no significant change for DDPG (p={p_d:p}, which with n this small is weak evidence of no effect); "
                        "CMA-ES 20x10 converges later and varies more on the long run"}),
    Claim(5, "CMA-ES is slower to converge with larger actors and its memory grows quadratically with the parameter count.",
          (CMAES_5, CMAES_20), _claim5,
          {form: "CMA-ES " + _KM_PAIR + ", PoI(5x5<20x10)={poi:.2f}, {tname} p={p:p} (within {horizon:count}); "
                 "covariance {cov5_kb:.1f} kB (n={n5}) vs {cov20_kb:.1f} kB (n={n20}); " + mem
           for form, mem in (("measured", "pycma memory measured {mem_lo_mb:.2f} MB at n={size_lo}, {mem_hi_mb:.2f} MB at n={size_hi}: "
                                          "log-log slope {slope:.2f}"),
                             ("known", "memory not measured: covariance n^2 float64 (slope 2 by construction)"))},
          {"supported": "the larger actor converges significantly later and memory grows ~quadratically",
           "not significantly": "memory grows ~quadratically, but the larger actor tends to converge later, but not significantly (p={p:p})",
           "not later": "memory grows ~quadratically, but the larger actor does not converge later (p={p:p})",
           "not quadratic": "measured memory does not grow quadratically (slope {slope:.2f})"}),
    Claim(6, "The policy found with DDPG shows a better generalization outside the illustrated trajectory than the one found with CMA-ES (Fig. 1).",
          (DDPG_X1_5, CMAES_5), _claim6,
          {form: "fraction of " + starts + " over the whole plane from which the final policy reaches the goal: median {a} "
                 "{median_a:.0%} (mean {mean_a:.0%}; {full_a}/{n_a} from every start) vs {b} {median_b:.0%} "
                 "(mean {mean_b:.0%}; {full_b}/{n_b}); PoI(DDPG>CMA-ES)={poi:.2f}, {tname} p={p:p}; "
                 "mean episode length over the grid (a failure counts 999): median {len_a:.0f} vs {len_b:.0f} steps"
           for form, starts in (("grid", "{n_starts} starts ({n_pos} x {n_vel})"), ("no grid", "the grid's starts"))},
          {"not run": "the final policies were not run from the start grid (no run metadata)",
           "few policies": "only {n_a} {a} / {n_b} {b} runs have a final policy to run (< {min_runs})",
           "better": "DDPG's final policies reach the goal from significantly more of the plane than CMA-ES's",
           "not significantly": "DDPG's final policies tend to reach the goal from more of the plane, but not significantly (p={p:p})",
           "worse": "CMA-ES's final policies reach the goal from significantly more of the plane than DDPG's (PoI={poi:.2f}, p={p:p})",
           "not better": "DDPG's final policies do not reach the goal from more of the plane than CMA-ES's (PoI={poi:.2f}, p={p:p})"}),
)

#: Claim 6's sensitivity variants: the claim itself; the mean episode length over the grid; only the
#: runs that learned; the 20x10 actors.
GENERALIZATION = (
    GenVariant("claim", DDPG_X1_5, CMAES_5, "success_frac",
               text="as in the claim: share of the grid's starts from which the policy reaches the goal; every final policy"),
    GenVariant("steps", DDPG_X1_5, CMAES_5, "mean_length",
               text="mean episode length over the grid's starts (a failure counts as its 999 steps); every final policy"),
    GenVariant("learned", DDPG_X1_5, CMAES_5, "success_frac", learned_only=True,
               text="share of the grid's starts; only the runs that learned ({learned})"),
    GenVariant("20x10", DDPG_X1_20, CMAES_20, "success_frac", text="share of the grid's starts; the 20x10 actors (281 parameters)"),
)

#: The comparisons the claims rest on, which ``sweep --until-decided`` adds seeds to until each is decided (claim 1's
#: spread, and claim 5's memory, are no comparison of runs; claim 4 asks only the direction of its (b) parts, the
#: sequential test their significance).
DECIDE = (
    Comparison("claim 1: DDPG faster", DDPG_X1_5, CMAES_5, "measure", (1,), text="time to stay"),
    Comparison("claim 2: CMA-ES's best episode", CMAES_5, DDPG_X1_5, "best", (2,), NO_DIFFERENCE, "best episode length"),
    Comparison("claim 3: x4 faster", DDPG_X4_5, DDPG_X1_5, "measure", (3,), text="time to stay"),
    Comparison("claim 4 (a): DDPG 5x5 vs 20x10", DDPG_X1_5, DDPG_X1_20, "measure", (4,), NO_DIFFERENCE, "time to stay"),
    Comparison("claims 4 (b), 5 (a): CMA-ES 5x5 faster", CMAES_5, CMAES_20, "measure", (4, 5), text="time to stay"),
    Comparison("claim 4 (b): CMA-ES 5x5 more stable", CMAES_5, CMAES_20, "stability", (4,), text="long-run episode-length SD"),
    Comparison("claim 6: DDPG generalises more", DDPG_X1_5, CMAES_5, "generalization", (6,), text="share of the start grid reached"),
)

STUDY = register(Study(
    name="paper2016",
    title="DDPG vs CMA-ES sample complexity on continuous mountain car",
    grid=GRID,
    colors=COLORS,
    threshold=THRESHOLD,
    figures=FIGURES,
    claims=CLAIMS,
    generalization=GENERALIZATION,
    generalization_claim=6,
    generalization_note="Every final policy (CMA-ES: the distribution mean; DDPG: the actor) is run without noise from each of the "
                        "{n_pos} x {n_vel} start states at the centres of equal cells over the whole plane the policy can be in "
                        "(position from the left wall to the goal, velocity over its clip range; docs/analysis.md), to the goal or the "
                        "999-step limit. Claim 6 compares the share of starts from which each policy reaches the goal; below, the same "
                        "comparison on the mean episode length over the grid, on the runs that learned only, and on the 20x10 actors. "
                        "P(DDPG better) = P(x_DDPG better than x_CMA-ES) + 0.5 P(tie) over all pairs of policies; {test}.",
    generalization_pair=("DDPG", "CMA-ES"),
    runs=RUNS,
    decide=DECIDE,
    aliases=("paper",),
    sensitivity_note="The same tests with another measure of convergence (claims 1 and 3-5; claims 2 and 6 do not use it). "
                     "Memory is not re-measured here (claim 5 uses the covariance's n^2 size).",
))
