"""Layer 3 - a factor ladder: configurations ordered from one endpoint to the other, each neutralising one
candidate source of the gap between the endpoints (the paper's closing question: what explains DDPG's
advantage over CMA-ES?), compared on one sample-complexity measure.

Per rung (:class:`Step`): the Kaplan-Meier median of the measure with its percentile-bootstrap CI (the
sample-complexity table's: :func:`acvsdps.analysis.km_median_ci`, censored runs handled the same way); the
ratio of its median to each endpoint's, with a bootstrap CI (:func:`median_ratio`; a bound, not a number,
when a median is not reached); and the comparison with the rung below it (:func:`acvsdps.analysis.compare_pair`:
probability of improvement and two-sided Mann-Whitney U, both censored at the pair's common horizon).  Between
the endpoints: which one needs fewer interactions (:attr:`Ladder.gap`).  Nothing here knows a study: a study
resolves its rungs to labels (:mod:`acvsdps.studies`) and hands them over.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from acvsdps.analysis.complexity import compare_pair, km_median_ci, km_quantile
from acvsdps.analysis.options import check_measure

#: How a ratio of medians is known: ``exact`` (both medians reached), ``lower bound`` (the rung's median is not
#: reached: ratio > its largest time / the endpoint's median), ``upper bound`` (the endpoint's is not: ratio < the
#: rung's median / the endpoint's largest time), ``undefined`` (neither is), ``itself`` (the rung is the endpoint: 1).
RATIO_KINDS = ("exact", "lower bound", "upper bound", "undefined", "itself")


@dataclass(frozen=True)
class Step:
    """A rung as the analysis sees it: its ``name``, the ``label`` of its configuration in the
    sample-complexity table (None: no runs), and whether it is one of the two endpoints."""

    name: str
    label: str | None
    endpoint: bool = False


@dataclass(frozen=True)
class Ratio:
    """``median_a / median_b`` of one measure (:func:`median_ratio`): the point value (or its bound, see
    :data:`RATIO_KINDS`), the bootstrap CI and how many resamples defined it."""

    value: float
    lo: float
    hi: float
    kind: str
    n_defined: int = 0


def _times(s: pd.DataFrame, measure: str) -> tuple[np.ndarray, np.ndarray]:
    return s[measure].to_numpy(float), s[f"{measure}_observed"].to_numpy(bool)


def _median_or_inf(t: np.ndarray, obs: np.ndarray) -> float:
    m = km_quantile(t, obs) if obs.any() else float("nan")
    return math.inf if math.isnan(m) else m


def median_ratio(a: pd.DataFrame, b: pd.DataFrame, measure: str = "stay", confidence: float = 0.95, n_resamples: int = 1000,
                 seed: int = 0) -> Ratio:  # fmt: skip
    """The ratio of A's KM median of ``measure`` to B's (rows of :func:`acvsdps.analysis.sample_complexity`),
    how it is known (:data:`RATIO_KINDS`), and its percentile-bootstrap CI: the runs of A and of B resampled
    with replacement, independently, ``n_resamples`` times (``numpy`` generator seeded by ``seed``); in a
    resample a median not reached counts as +inf, so the ratio is +inf (A's not reached), 0 (B's) or undefined
    (neither: that resample is left out; ``n_defined`` counts the others); inverted-CDF quantiles, so that an
    end may be unbounded (+inf).  Each median is the one of the sample-complexity table (no horizon)."""
    check_measure(measure)
    ta, oa = _times(a, measure)
    tb, ob = _times(b, measure)
    if len(ta) == 0 or len(tb) == 0:
        return Ratio(math.nan, math.nan, math.nan, "undefined")
    ma, mb = _median_or_inf(ta, oa), _median_or_inf(tb, ob)
    if math.isfinite(ma) and math.isfinite(mb):
        value, kind = ma / mb, "exact"
    elif math.isfinite(mb):
        value, kind = float(ta.max()) / mb, "lower bound"  # A's median lies beyond its largest time
    elif math.isfinite(ma):
        value, kind = ma / float(tb.max()), "upper bound"
    else:
        value, kind = math.nan, "undefined"
    rng = np.random.default_rng(seed)
    boots = []
    for _ in range(n_resamples):
        ia, ib = rng.integers(0, len(ta), len(ta)), rng.integers(0, len(tb), len(tb))
        ra, rb = _median_or_inf(ta[ia], oa[ia]), _median_or_inf(tb[ib], ob[ib])
        if math.isinf(ra) and math.isinf(rb):
            continue
        boots.append(math.inf if math.isinf(ra) else (0.0 if math.isinf(rb) else ra / rb))
    if len(boots) < 2:
        return Ratio(value, math.nan, math.nan, kind, len(boots))
    q = (1.0 - confidence) / 2.0
    lo, hi = np.quantile(np.asarray(boots), [q, 1.0 - q], method="inverted_cdf")
    return Ratio(value, float(lo), float(hi), kind, len(boots))


@dataclass
class Ladder:
    """A factor ladder on one measure (:func:`factor_ladder`): ``rows`` (one per rung, bottom first), the two
    ``endpoints`` (their names, bottom first) and ``gap``, the endpoints compared."""

    measure: str
    rows: pd.DataFrame
    endpoints: tuple[str, str]
    gap: dict[str, Any] = field(default_factory=dict)
    """``top_fewer``: P(T_top < T_bottom) (PoI, common horizon), ``p``: the two-sided test (``test``), ``horizon``,
    ``median_top``, ``median_bottom`` (NaN: not reached), ``ratio``: the bottom's median / the top's (a
    :class:`Ratio`: how many times the top endpoint's interactions the bottom one needs), ``direction``: ``top``
    (the top endpoint needs fewer: PoI > 0.5), ``bottom`` (PoI < 0.5) or ``none``; empty when an endpoint has no runs."""


#: The columns of :attr:`Ladder.rows`.
LADDER_COLUMNS = ["rung", "label", "endpoint", "n", "n_reached", "median", "median_lo", "median_hi", "largest",
                  *[f"ratio{j}{x}" for j in (0, 1) for x in ("", "_lo", "_hi", "_kind")],
                  "below", "poi_below", "p_below", "horizon_below"]  # fmt: skip


def factor_ladder(sc: pd.DataFrame, steps: Sequence[Step], measure: str = "stay", confidence: float = 0.95, n_resamples: int = 1000,
           seed: int = 0, test: str = "mann-whitney") -> Ladder:  # fmt: skip
    """The ladder ``steps`` (bottom rung first, exactly two of them endpoints) on ``measure`` of ``sc``
    (:func:`acvsdps.analysis.sample_complexity`; runs without a chosen episode left out).  Per rung: ``n``,
    ``n_reached``, the KM ``median`` (NaN: not reached) with its bootstrap CI ``median_lo, median_hi``
    (:func:`acvsdps.analysis.km_median_ci`, as the sample-complexity table); ``largest``, its largest time (a
    median not reached lies beyond it); ``ratio{j}*``, its median over endpoint ``j``'s (0: the bottom one, 1:
    the top one; :func:`median_ratio`); ``below``, the nearest rung below it with runs, and ``poi_below`` =
    P(T_rung < T_below) + 0.5 P(tie), ``p_below`` (two-sided ``test``, Mann-Whitney U by default) and ``horizon_below``,
    both censored at their common horizon (:func:`acvsdps.analysis.compare_pair`).  A rung without runs has NaNs."""
    check_measure(measure)
    sc = sc[sc["n_episodes"] > 0]
    ends = [i for i, s in enumerate(steps) if s.endpoint]
    if len(ends) != 2:
        raise ValueError(f"a ladder has two endpoints, these steps {len(ends)}")
    runs = {s.label: sc[sc["label"] == s.label] for s in steps if s.label is not None and (sc["label"] == s.label).any()}
    kw = dict(confidence=confidence, n_resamples=n_resamples, seed=seed)
    rows, below = [], None
    for s in steps:
        row: dict[str, Any] = {"rung": s.name, "label": s.label, "endpoint": s.endpoint}
        r = runs.get(s.label)
        if r is None:
            rows.append(row)
            continue
        t, obs = _times(r, measure)
        med, lo, hi = km_median_ci(t, obs, **kw)
        row.update(n=len(r), n_reached=int(obs.sum()), median=med, median_lo=lo, median_hi=hi, largest=float(t.max()))
        for j, e in enumerate(ends):
            other = runs.get(steps[e].label)
            if other is None:
                continue
            q = Ratio(1.0, 1.0, 1.0, "itself") if steps[e].label == s.label else median_ratio(r, other, measure, **kw)
            row.update({f"ratio{j}": q.value, f"ratio{j}_lo": q.lo, f"ratio{j}_hi": q.hi, f"ratio{j}_kind": q.kind})
        if below is not None:
            pr = compare_pair(r, runs[below.label], measure, test=test)
            row.update(below=below.name, poi_below=pr.poi, p_below=pr.p, horizon_below=pr.horizon)
        below = s
        rows.append(row)
    rows_df = pd.DataFrame(rows).reindex(columns=LADDER_COLUMNS)
    bottom, top = steps[ends[0]], steps[ends[1]]
    gap: dict[str, Any] = {}
    if bottom.label in runs and top.label in runs:
        pr = compare_pair(runs[top.label], runs[bottom.label], measure, test=test)
        gap = {"top_fewer": pr.poi, "p": pr.p, "horizon": pr.horizon, "median_top": pr.median_a, "median_bottom": pr.median_b,
               "ratio": median_ratio(runs[bottom.label], runs[top.label], measure, **kw),
               "direction": "top" if pr.poi > 0.5 else ("bottom" if pr.poi < 0.5 else "none")}
    return Ladder(measure, rows_df, (bottom.name, top.name), gap)
