"""The report's tables for reading: sample complexity, pairwise comparisons, the factor ladder's rungs and
gaps, and the claims of a study, as text cells (the formatters are :mod:`acvsdps.analysis.format`)."""

from __future__ import annotations

import math
from typing import Any

import pandas as pd

from acvsdps import analysis as A
from acvsdps.analysis.format import FORMATTER, duration, interval, p_value, percent, table_count
from acvsdps.analysis.power import power_line
from acvsdps.report import results as R

_n, _ci, _pct, _p, _dur = table_count, interval, percent, p_value, duration


def sc_display(table: pd.DataFrame) -> pd.DataFrame:
    """A sample-complexity table (:func:`acvsdps.analysis.sample_complexity_table`) formatted for reading."""
    return pd.DataFrame({
        "configuration": table["label"],
        "n": table["n"],
        "reached": [f"{r} ({_pct(f)})" for r, f in zip(table["n_reached"], table["frac_reached"])],
        "KM P(T <= end)": [_pct(x) for x in table["km_final"]],
        "KM median": [_n(x) for x in table["median"]],
        "95% CI (bootstrap)": [_ci(lo, hi) for lo, hi in zip(table["median_lo"], table["median_hi"])],
        "KM quartiles": [f"{_n(a)} / {_n(b)}" for a, b in zip(table["q25"], table["q75"])],
        "runs end at": [f"{_n(a)}-{_n(b)}" if a != b else _n(a) for a, b in zip(table["min_end"], table["max_end"])],
    })


def _effect(name: Any, value: float) -> str:
    """An effect size (:func:`acvsdps.analysis.significance.effect_size`) for reading: ``0.82`` (a probability of
    improvement), ``HR 3.1``, ``d -0.41``."""
    if not isinstance(name, str) or value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if math.isinf(value):
        word = {"hazard ratio": "HR", "Cohen's d": "d"}.get(name, name)
        return f"{word} {'+' if value > 0 else '-'}inf"
    if name == "hazard ratio":
        return f"HR {value:.3g}"
    if name == "Cohen's d":
        return f"d {value:.2f}"
    return f"{value:.2f}"


def _needed(n: Any, power: float, n_max: Any) -> str:
    if power is None or (isinstance(power, float) and math.isnan(power)):
        return "-"
    return f"more than {int(n_max)}" if n is None or (isinstance(n, float) and math.isnan(n)) else f"{int(n)}"


def compare_display(cmp: pd.DataFrame) -> pd.DataFrame:
    """Pairwise comparisons (:func:`acvsdps.analysis.compare_configs`) formatted for reading: the p-value of the
    test they used (named in its column), and, with their power columns, the effect size, the power at the runs'
    numbers and the seeds per side for 80% power."""
    test = str(cmp["test"].iloc[0]) if "test" in cmp.columns and len(cmp) else "mann-whitney"
    ratio = []
    for r, lower in zip(cmp["ratio"], cmp["ratio_lower"]):
        if not math.isnan(r):
            ratio.append(f"{r:.2f}x")
        elif not math.isnan(lower):
            ratio.append(f"> {lower:.2f}x")
        else:
            ratio.append("-")
    out = pd.DataFrame({
        "A": cmp["a"], "B": cmp["b"], "n A / B": [f"{a} / {b}" for a, b in zip(cmp["n_a"], cmp["n_b"])],
        "within (horizon)": [_n(x) for x in cmp["horizon"]],
        "P(A needs fewer)": [f"{x:.2f}" for x in cmp["p_a_better"]],
        f"{A.TEST_NAMES[test]} p": [_p(x) for x in (cmp["p"] if "p" in cmp.columns else cmp["mwu_p"])],
        "median A": [_n(x) for x in cmp["median_a"]], "median B": [_n(x) for x in cmp["median_b"]],
        "median B / median A": ratio,
    })
    if "power" in cmp.columns and cmp["power"].notna().any():
        alpha, target = float(cmp["alpha"].iloc[0]), float(cmp["target"].iloc[0])
        if test != "mann-whitney":  # Mann-Whitney's effect size is P(A needs fewer), shown already
            out[_EFFECT_HEAD[test]] = [_effect(n, e) for n, e in zip(cmp["effect_name"], cmp["effect"])]
        out[f"power (alpha {alpha:g})"] = ["-" if math.isnan(x) else f"{x:.0%}" for x in cmp["power"].astype(float)]
        out[f"seeds per side for {target:.0%} power"] = [_needed(n, w, m) for n, w, m in zip(cmp["n_needed"], cmp["power"], cmp["n_max"])]
    return out


#: How each test treats a censored run, for the comparisons' note.
_TEST_HOW = {"mann-whitney": "",
             "log-rank": (" (each run censored at the horizon is at risk up to it; asymptotic, and liberal at about 10 seeds per side "
                          "with tied times: above alpha under the null on the paper's censoring, docs/results/stats; Mann-Whitney is not)"),
             "welch": " on the times within the horizon, a censored run counting as the horizon (a difference of restricted means)"}


def _power_note(o: A.Options) -> str:
    """What the power columns mean (claims and comparisons)."""
    return (f"Power: the share of {o.n_resamples} resamples (seed {o.boot_seed}) of each side's runs, drawn with replacement at the "
            f"runs' numbers, in which the {A.TEST_LONG[o.test]} test rejects at {o.alpha:g} in the observed direction; seeds per side "
            "for 80% power: the fewest seeds per side at which that share reaches 80% ('more than 100': not at 100). They take the "
            "observed runs for the configurations' distributions (censoring included); the power at the observed effect is a "
            "function of the p-value, not evidence of no effect. docs/analysis.md, 'Power and seeds needed'.")


#: The effect-size column's heading, by test.
_EFFECT_HEAD = {"log-rank": "effect: hazard ratio A / B", "welch": "effect: Cohen's d (B - A)"}


def _times(x: float) -> str:
    """A ratio of interaction counts: ``92.8x``, ``533x``, ``0.17x``; +inf "unbounded"; NaN ``-``."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    if math.isinf(x):
        return "unbounded"
    return f"{x:,.0f}x" if abs(x) >= 100 else f"{x:.3g}x"


def ratio_text(value: float, lo: float, hi: float, kind: Any, a: str = "the rung's", b: str = "the endpoint's") -> str:
    """A ratio of medians (:class:`acvsdps.analysis.ladder.Ratio`'s fields) in words: ``2.5x [1.1x, 6x]`` (both
    medians reached: the value and its bootstrap CI), ``> 1.7x (a bound: ...)`` (``a``'s median, the numerator's, not
    reached), ``< 0.01x (a bound: ...)`` (``b``'s, the denominator's), ``-`` (neither reached), ``1 (itself)``."""
    if not isinstance(kind, str):
        return "-"
    if kind == "itself":
        return "1 (itself)"
    if kind == "undefined":
        return "- (neither median reached)"
    if kind == "lower bound":
        return f"> {_times(value)} (a bound: {a} median is not reached)"
    if kind == "upper bound":
        return f"< {_times(value)} (a bound: {b} median is not reached)"
    if lo is None or (isinstance(lo, float) and math.isnan(lo)):
        return _times(value)
    return f"{_times(value)} [{_times(lo)}, {_times(hi)}]"


def ladder_display(lad: Any, study: Any, test: str = "mann-whitney") -> pd.DataFrame:
    """One measure of a factor ladder (:func:`acvsdps.analysis.factor_ladder`) for reading: per rung its KM median
    (a bound when not reached) and CI, its ratio to each endpoint, and its comparison with the rung below."""
    t = lad.rows
    names = {r.name: r for r in study.ladder}
    bottom, top = lad.endpoints

    def median(m: float, largest: float) -> str:
        if m is None or (isinstance(m, float) and math.isnan(m)):
            return "-" if largest is None or math.isnan(largest) else f"not reached (> {_n(largest)})"
        return _n(m)

    return pd.DataFrame({
        "rung": [f"{n} (endpoint)" if e else n for n, e in zip(t["rung"], t["endpoint"])],
        "configuration": [lab if isinstance(lab, str) else f"{names[n].config.label()} (no runs)" for n, lab in zip(t["rung"], t["label"])],
        "n": ["-" if pd.isna(n) else f"{int(n)}" for n in t["n"]],
        "reached": ["-" if pd.isna(n) else f"{int(k)} ({_pct(k / n)})" for n, k in zip(t["n"], t["n_reached"])],
        "KM median": [median(m, x) for m, x in zip(t["median"].astype(float), t["largest"].astype(float))],
        "95% CI (bootstrap)": [_ci(lo, hi) for lo, hi in zip(t["median_lo"].astype(float), t["median_hi"].astype(float))],
        f"median / {bottom}'s (95% CI)": [ratio_text(*x) for x in zip(t["ratio0"], t["ratio0_lo"], t["ratio0_hi"], t["ratio0_kind"])],
        f"median / {top}'s (95% CI)": [ratio_text(*x) for x in zip(t["ratio1"], t["ratio1_lo"], t["ratio1_hi"], t["ratio1_kind"])],
        "vs the rung below": [b if isinstance(b, str) else "-" for b in t["below"]],
        "P(fewer than below)": ["-" if pd.isna(x) else f"{x:.2f}" for x in t["poi_below"]],
        f"{A.TEST_NAMES[test]} p": [_p(x) for x in t["p_below"].astype(float)],
        "within (horizon)": ["-" if pd.isna(x) else _n(x) for x in t["horizon_below"]],
    })


def ladder_gap_text(lad: Any, what: str, alpha: float = 0.05, test: str = "mann-whitney") -> str:
    """Which way the gap between a ladder's endpoints points on one measure, with its numbers."""
    g = lad.gap
    bottom, top = lad.endpoints
    if not g:
        return f"{what}: an endpoint has no runs, so the gap is not measured."
    r = g["ratio"]
    lead = {"top": f"{top} needs fewer interactions than {bottom}", "bottom": f"{bottom} needs fewer interactions than {top}",
            "none": f"neither {top} nor {bottom} needs fewer interactions"}[g["direction"]]
    sig = f"significant at {alpha:g}" if g["p"] < alpha else f"not significant at {alpha:g}"
    ratio = ratio_text(r.value, r.lo, r.hi, r.kind, f"{bottom}'s", f"{top}'s")
    return (f"{what}: {lead} - KM median {top} {FORMATTER.format('{m:count}', m=g['median_top'])} vs {bottom} "
            f"{FORMATTER.format('{m:count}', m=g['median_bottom'])}, {bottom}'s median / {top}'s {ratio}; "
            f"P({top} needs fewer) = {g['top_fewer']:.2f}, {A.TEST_NAMES[test]} p = {_p(g['p'])} ({sig}; both censored at "
            f"{_n(g['horizon'])}).")


def rungs_table(study: Any, res: Any) -> pd.DataFrame:
    """The rungs of a study's ladder as data: what each neutralises, what else it changes, its settings, budget and source."""
    from acvsdps.analysis.episodes import default_settings, settings_text
    from acvsdps.studies import config_settings

    rows = []
    for i, r in enumerate(study.ladder, 1):
        c = r.config
        lab, want = A.resolve(res.configs, c, res.options.protocol, res.options.env)
        base = default_settings(c.algo, res.options.protocol, res.options.env) or {}
        named = [(k, v) for k, v in config_settings(c)[1].items() if k not in base or base[k] != (list(v) if isinstance(v, tuple) else v)]
        budget = ", ".join(x for x in ((f"{r.budget:,} interactions" if r.budget else ""), (f"{r.generations} generations" if r.generations else "")) if x)
        rows.append({"#": i, "rung": r.name + (" (endpoint)" if r.endpoint else ""), "configuration": lab or f"{want} (no runs)",
                     "settings off the defaults": settings_text(tuple(named)) or "-", "the study's budget": budget or "default",
                     "neutralises": r.factor, "also changes": r.changes or "-", "source": r.source})
    return pd.DataFrame(rows)


def _ladder_blocks(res: R.Results) -> list[tuple]:
    """A study's factor ladder: its rungs, then per measure the gap between the endpoints and the rungs' numbers."""
    study, o = res.study, res.options
    B: list[tuple] = [("h2", study.ladder_title or "Factor ladder")]
    if study.ladder_note:
        B.append(("p", study.ladder_note))
    B.append(("h3", "The rungs"))
    B.append(("table", rungs_table(study, res)))
    stays = f"stay at or under {o.stay.threshold:g} steps"
    words = {"stay": f"Interactions until the chosen episodes {stays} (the report's default measure)",
             "first_success": "Interactions until the first success"}
    B.append(("p", "Which way the gap between the endpoints points, per measure: "
                   + " ".join(ladder_gap_text(res.ladder[m], w.split(" (")[0], o.alpha, o.test) for m, w in words.items())))
    for m in ("stay", "first_success"):
        B.append(("h3", words[m]))
        B.append(("table", ladder_display(res.ladder[m], study, o.test)))
    conf = f"{int(round(o.confidence * 100))}%"
    B.append(("p", f"KM median: Kaplan-Meier median over the rung's runs, runs that never got there right-censored at their end (as in "
                   f"Sample complexity); 'not reached (> N)': the KM estimate stays under 1/2, so the median lies beyond N, the rung's "
                   f"largest time - a bound, not a number. {conf} CI: percentile bootstrap over runs ({o.n_resamples} resamples, seed "
                   f"{o.boot_seed}). Median / an endpoint's: the rung's KM median over the endpoint's, with a {conf} percentile bootstrap "
                   "CI (the runs of both resampled independently; a median not reached in a resample counts as +infinity, so the ratio "
                   "is unbounded or 0, and a resample in which neither is reached is left out); '>' when only the rung's median is not "
                   "reached (its largest time over the endpoint's median: a lower bound), '<' when only the endpoint's is not (an upper "
                   "bound). P(fewer than below) = P(T_rung < T_below) + 0.5 P(tie) over all pairs of runs of the rung and of the nearest "
                   "rung below it with runs, both censored at their common horizon (the shorter of their shortest runs), censored runs "
                   f"ranked after every observed one; {A.TEST_LONG[o.test]} p-value. Definitions: docs/analysis.md, docs/factors.md."))
    if res.ladder_missing:
        B.append(("p", "Rungs without runs: " + ", ".join(res.ladder_missing) + " (acvsdps sweep --study " + study.name + " runs every rung)."))
    return B


def claims_table(results: list[Any]) -> pd.DataFrame:
    """The claims' findings (:func:`acvsdps.studies.evaluate`) in words: one row per claim, ``claim,
    text, verdict, statistic, n, explanation, power``; each claim's numbers rendered with its templates
    (a claim inconclusive for missing or thin configurations says which); ``power``: per comparison the claim's
    test makes, its effect size, power and the seeds per side for 80% power (:func:`acvsdps.analysis.power.power_line`)."""
    rows = []
    for r in results:
        f, c = r.finding, r.claim
        says = {"thin": "{problems}", **c.explanations}
        statistic = "" if f.form == "none" else FORMATTER.format(c.statistic[f.form], **f.numbers)
        explanation = "; ".join(FORMATTER.format(says[w], **f.numbers) for w in f.why)
        power = "; ".join(power_line(pw, what) for what, pw in f.numbers.get("power", ())) or "-"
        rows.append({"claim": c.id, "text": c.text, "verdict": f.verdict, "statistic": statistic, "n": r.n, "explanation": explanation,
                     "power": power})
    return pd.DataFrame(rows, columns=["claim", "text", "verdict", "statistic", "n", "explanation", "power"])
