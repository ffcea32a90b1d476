"""The report's two-sample tests, on censored or uncensored values, computed for many weightings of one
pool of runs at once (no torch).

Every test here compares side A with side B, where smaller is better (interactions needed; a value where
larger is better is negated first).  A *pool* is the runs of both sides, one entry each: ``time`` (a
censored run's censoring time) and ``event`` (False: censored).  A *weighting* says how often each run of
the pool enters side A and side B: two integer arrays ``wa, wb`` of shape ``[R, N]``.  The observed
comparison is one weighting (A's runs weight 1 in ``wa``, B's in ``wb``); a bootstrap resample of each side
is another (multinomial counts over that side's runs: :mod:`acvsdps.analysis.power`); a permutation of the
labels is another (0/1 membership: :mod:`acvsdps.analysis.sequential`).  So one matrix product tests
thousands of resamples, and every number is the same test as the one the report prints.

The tests (:data:`acvsdps.analysis.options.TESTS`), each two-sided, returning ``(z, p)`` per row, ``z > 0``
where A does better:

* ``mann-whitney``: ``scipy.stats.mannwhitneyu`` exactly (method ``auto``: the exact distribution when a
  side has at most 8 values and no value ties, else the normal approximation with tie correction and
  continuity correction), a censored run ranked after every observed one (its value +inf) and tying with
  another censored run; p = 1 when every value ties (as :func:`acvsdps.analysis.mann_whitney_p`).
  ``z = (n_a n_b / 2 - U_A) / sigma`` (no continuity correction; 0 when sigma is 0).
* ``log-rank``: ``scipy.stats.logrank`` exactly: ``z = (O_A - E_A) / sqrt(V)`` over the distinct event times,
  ``E_A = sum d_j r_Aj / r_j`` and the hypergeometric ``V = sum d_j (r_Aj / r_j)(1 - r_Aj / r_j)(r_j - d_j)/(r_j - 1)``,
  a run censored at ``t`` at risk at ``t``; p = 2 Phi(-|z|); p = 1 when ``V = 0`` (no event at all: no evidence;
  scipy gives NaN).
* ``welch``: ``scipy.stats.ttest_ind(equal_var=False)`` on the values (a censored time counts as its
  censoring time: within a common horizon, every censored run is censored at the horizon, and the mean is
  the restricted mean time to the event, the RMST), ``z = t = (mean_B - mean_A) / se`` with
  Welch-Satterthwaite's degrees of freedom; p = 1 when both sides are constant and equal (scipy: NaN), 0
  when they are constant and differ; NaN when a side has fewer than 2 runs.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable

import numpy as np
from scipy import special, stats

from acvsdps.analysis.options import check_test

# ---------------------------------------------------------------------------------------------------
# the tests on weightings
# ---------------------------------------------------------------------------------------------------


def mwu_weighted(value: np.ndarray, wa: np.ndarray, wb: np.ndarray, need_p: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Two-sided Mann-Whitney U of side A vs side B per row of the weightings ``wa, wb`` [R, N] over the
    pool's ``value`` [N] (+inf allowed): ``(z, p)`` as ``scipy.stats.mannwhitneyu(method="auto")``;
    ``need_p=False``: ``z`` alone (``p`` NaN), without the exact distribution's calls."""
    x = np.asarray(value, dtype=float)
    wa, wb = np.atleast_2d(wa).astype(float), np.atleast_2d(wb).astype(float)
    gt = (x[:, None] > x[None, :]) + 0.5 * (x[:, None] == x[None, :])  # gt[i, l]: x_i > x_l (U counts A's values above B's)
    u1 = ((wa @ gt) * wb).sum(1)
    n1, n2 = wa.sum(1), wb.sum(1)
    n = n1 + n2
    _, inv = np.unique(x, return_inverse=True)
    onehot = np.zeros((len(x), int(inv.max()) + 1 if len(x) else 0))
    onehot[np.arange(len(x)), inv] = 1.0
    t = (wa + wb) @ onehot  # [R, distinct values]: how many of the row's values tie at each
    tie = (t**3 - t).sum(1)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.sqrt(np.maximum(n1 * n2 / 12 * ((n + 1) - tie / (n * (n - 1))), 0.0))
        u = np.maximum(u1, n1 * n2 - u1)
        zc = (u - n1 * n2 / 2 - 0.5) / s
        p = np.clip(2 * special.ndtr(-zc), 0.0, 1.0)
        z = np.where(s > 0, (n1 * n2 / 2 - u1) / s, 0.0)
    if not need_p:
        return z, np.full(len(z), np.nan)
    exact = ~((n1 > 8) & (n2 > 8)) & (t.max(1, initial=0) <= 1) & (n1 > 0) & (n2 > 0)
    for k in set(zip(n1[exact].astype(int), n2[exact].astype(int))):  # scipy's exact distribution, one call per pair of sizes
        rows = np.nonzero(exact & (n1 == k[0]) & (n2 == k[1]))[0]
        xa = np.stack([np.repeat(x, wa[r].astype(int)) for r in rows])
        xb = np.stack([np.repeat(x, wb[r].astype(int)) for r in rows])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            p[rows] = stats.mannwhitneyu(xa, xb, axis=1, method="exact").pvalue
    p = np.where(s > 0, p, 1.0)  # every value tied: no evidence (acvsdps.analysis.mann_whitney_p)
    p = np.where((n1 > 0) & (n2 > 0), p, np.nan)
    return z, p


def logrank_weighted(time: np.ndarray, event: np.ndarray, wa: np.ndarray, wb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two-sided log-rank test of A vs B per row of ``wa, wb`` [R, N] over the pool's ``time``, ``event`` [N]:
    ``(z, p)`` as ``scipy.stats.logrank`` (``z > 0``: A has more events than expected, it gets there sooner)."""
    t = np.asarray(time, dtype=float)
    ev = np.asarray(event, dtype=bool)
    wa, wb = np.atleast_2d(wa).astype(float), np.atleast_2d(wb).astype(float)
    times = np.unique(t[ev])
    if len(times) == 0:
        r = wa.shape[0]
        return np.zeros(r), np.ones(r)
    dmat = (ev[:, None] & (t[:, None] == times[None, :])).astype(float)
    rmat = (t[:, None] >= times[None, :]).astype(float)
    da, db, ra, rb = wa @ dmat, wb @ dmat, wa @ rmat, wb @ rmat
    d, r = da + db, ra + rb
    with np.errstate(divide="ignore", invalid="ignore"):
        e = np.where(r > 0, ra * d / r, 0.0).sum(1)
        v = np.where(r > 1, ra * rb * d * (r - d) / (r**2 * (r - 1)), 0.0).sum(1)
        z = np.where(v > 0, (da.sum(1) - e) / np.sqrt(v), 0.0)
    p = np.where(v > 0, 2 * special.ndtr(-np.abs(z)), 1.0)
    return z, p


def welch_weighted(value: np.ndarray, wa: np.ndarray, wb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two-sided Welch's t-test of A vs B per row of ``wa, wb`` [R, N] over the pool's ``value`` [N] (finite):
    ``(t, p)`` as ``scipy.stats.ttest_ind(equal_var=False)``, ``t > 0`` where A's mean is smaller."""
    y = np.asarray(value, dtype=float)
    wa, wb = np.atleast_2d(wa).astype(float), np.atleast_2d(wb).astype(float)
    c = float(np.mean(y)) if len(y) else 0.0
    y = y - c  # centred: the variances without cancellation
    n1, n2 = wa.sum(1), wb.sum(1)
    with np.errstate(divide="ignore", invalid="ignore"):
        m1, m2 = wa @ y / n1, wb @ y / n2
        v1 = np.maximum(wa @ y**2 - n1 * m1**2, 0.0) / (n1 - 1)
        v2 = np.maximum(wb @ y**2 - n2 * m2**2, 0.0) / (n2 - 1)
        # rounding: a side whose values all equal has variance 0 exactly
        v1 = np.where(np.isclose(v1, 0.0, atol=1e-12 * (1.0 + m1**2)), 0.0, v1)
        v2 = np.where(np.isclose(v2, 0.0, atol=1e-12 * (1.0 + m2**2)), 0.0, v2)
        s1, s2 = v1 / n1, v2 / n2
        se = np.sqrt(s1 + s2)
        t = (m2 - m1) / se
        df = (s1 + s2) ** 2 / (s1**2 / (n1 - 1) + s2**2 / (n2 - 1))
        p = 2 * special.stdtr(df, -np.abs(t))
        same = np.isclose(m1, m2, rtol=1e-12, atol=1e-12)
        t = np.where(se > 0, t, np.where(same, 0.0, np.where(m2 > m1, np.inf, -np.inf)))
        p = np.where(se > 0, p, np.where(same, 1.0, 0.0))
    bad = (n1 < 2) | (n2 < 2)
    return np.where(bad, np.nan, t), np.where(bad, np.nan, p)


def weighted_test(test: str, need_p: bool = True) -> Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """``f(time, event, wa, wb) -> (z, p)`` for ``test`` (on the pool's censored values: Mann-Whitney ranks a
    censored run last, log-rank takes the censoring, Welch the censoring time); ``need_p=False``: Mann-Whitney's
    ``p`` is not computed (NaN; the permutation calibration needs ``z`` alone)."""
    check_test(test)
    if test == "mann-whitney":
        return lambda t, ev, wa, wb: mwu_weighted(np.where(ev, t, np.inf), wa, wb, need_p)
    if test == "log-rank":
        return logrank_weighted
    return lambda t, ev, wa, wb: welch_weighted(t, wa, wb)


# ---------------------------------------------------------------------------------------------------
# one comparison
# ---------------------------------------------------------------------------------------------------


def pool(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The pool of sides ``a = (times, observed)`` and ``b`` and the observed weighting: ``(time, event, wa, wb)``
    with ``wa, wb`` of shape [1, N]."""
    ta, oa = (np.asarray(x) for x in a)
    tb, ob = (np.asarray(x) for x in b)
    t = np.concatenate([ta.astype(float), tb.astype(float)])
    ev = np.concatenate([oa.astype(bool), ob.astype(bool)])
    wa = np.concatenate([np.ones(len(ta)), np.zeros(len(tb))])[None, :]
    return t, ev, wa, 1.0 - wa


def two_sample(test: str, a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray]) -> tuple[float, float]:
    """``(z, p)`` of ``test`` on the sides ``a = (times, observed)`` and ``b`` (smaller is better; ``z > 0``: A
    better); NaN when a side is empty (or, for Welch, has fewer than 2 runs)."""
    if len(a[0]) == 0 or len(b[0]) == 0:
        return float("nan"), float("nan")
    t, ev, wa, wb = pool(a, b)
    z, p = weighted_test(test)(t, ev, wa, wb)
    return float(z[0]), float(p[0])


def value_p(test: str, x: np.ndarray, y: np.ndarray) -> float:
    """Two-sided p-value of ``test`` on uncensored values ``x`` (A) and ``y`` (B), smaller better (negate a
    value where larger is better: the log-rank test is not symmetric in the direction)."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    return two_sample(test, (x, np.ones(len(x), bool)), (y, np.ones(len(y), bool)))[1]


def effect_size(test: str, a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray]) -> tuple[str, float]:
    """The effect size that goes with ``test``, oriented so that A better reads as more than the null value:

    * ``mann-whitney``: ``P(A better) = P(X_A < X_B) + 0.5 P(tie)`` (censored last; null 0.5), the probability of
      improvement, also called Vargha and Delaney's A;
    * ``log-rank``: the hazard ratio of A to B, ``(O_A / E_A) / (O_B / E_B)`` (the log-rank estimate; null 1; > 1:
      A gets there sooner), +inf when B has no event, NaN without events;
    * ``welch``: Cohen's d, ``(mean_B - mean_A) / sqrt((s_A^2 + s_B^2) / 2)`` (null 0; > 0: A's mean smaller).
    Returns ``(name, value)``."""
    check_test(test)
    if len(a[0]) == 0 or len(b[0]) == 0:
        return {"mann-whitney": "P(A better)", "log-rank": "hazard ratio", "welch": "Cohen's d"}[test], float("nan")
    t, ev, wa, wb = pool(a, b)
    if test == "mann-whitney":
        x = np.where(ev, t, np.inf)
        xa, xb = x[wa[0] > 0][:, None], x[wb[0] > 0][None, :]
        return "P(A better)", float(np.mean((xa < xb) + 0.5 * (xa == xb)))
    if test == "log-rank":
        times = np.unique(t[ev])
        if len(times) == 0:
            return "hazard ratio", float("nan")
        dmat = (ev[:, None] & (t[:, None] == times[None, :])).astype(float)
        rmat = (t[:, None] >= times[None, :]).astype(float)
        da, db, ra, rb = wa[0] @ dmat, wb[0] @ dmat, wa[0] @ rmat, wb[0] @ rmat
        r, d = ra + rb, da + db
        with np.errstate(divide="ignore", invalid="ignore"):
            ea, eb = np.where(r > 0, ra * d / r, 0).sum(), np.where(r > 0, rb * d / r, 0).sum()
            hr = (da.sum() / ea) / (db.sum() / eb)
        return "hazard ratio", float(hr) if not math.isnan(hr) else float("nan")
    ya, yb = t[wa[0] > 0], t[wb[0] > 0]
    sd = math.sqrt((np.var(ya, ddof=1) + np.var(yb, ddof=1)) / 2) if min(len(ya), len(yb)) > 1 else float("nan")
    diff = float(np.mean(yb) - np.mean(ya))
    if sd == 0 or math.isnan(sd):
        return "Cohen's d", (0.0 if diff == 0 else math.copysign(math.inf, diff)) if sd == 0 else float("nan")
    return "Cohen's d", diff / sd


#: Each effect size's null value (no difference).
EFFECT_NULL = {"P(A better)": 0.5, "hazard ratio": 1.0, "Cohen's d": 0.0}
