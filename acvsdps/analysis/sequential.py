"""A group-sequential two-sample test over interim looks, for adding seeds in rounds (no torch).

The procedure (what ``sweep --until-decided`` runs after each round; docs/analysis.md, "Adding seeds until
decided", and docs/deviations.md 85-87 say why each choice):

* **Looks.** A comparison of configuration A with configuration B is tested after each round of seeds.  Each
  run belongs to the look at which it was first there (its *block*: ``look`` = 1, 2, ...); look ``k`` tests
  every run of blocks ``1..k``.  A run's value is fixed once it is run: its time (interactions to the event)
  and whether the event was observed, censored at a ``horizon`` fixed before the first look
  (:func:`acvsdps.analysis.at_horizon`; +inf: as the runs are).
* **The test at each look** is the report's test (``test``: :mod:`acvsdps.analysis.significance`; Mann-Whitney
  U by default, censored runs ranked last; log-rank; Welch), through its standardised statistic ``Z_k``
  (``Z_k > 0``: A does better, i.e. needs fewer interactions), two-sided.
* **Error spending.** The type-I error alpha is spent over the looks by the Lan-DeMets spending function of
  O'Brien-Fleming type, ``alpha(t) = 2 - 2 Phi(z_{1 - alpha/2} / sqrt(t))`` (Lan and DeMets 1983; the
  two-sided form of Jennison and Turnbull 2000, section 7.2), or Pocock's, ``alpha log(1 + (e - 1) t)``, where
  ``t_k`` is the information fraction at look ``k``: ``t_k = min(1, h_k / (n_max / 2))`` with ``h_k = n_a n_b /
  (n_a + n_b)`` (the two-sample information, ``n/2`` when both sides have ``n``), ``n_max`` the most seeds per
  side the sweep may run.  Little is spent early (O'Brien-Fleming): at 10 of 30 seeds, 0.0007 of 0.05.
* **Boundaries by permutation, not by the normal approximation.**  Under the null hypothesis (A's and B's
  values have one distribution), the runs of one block are exchangeable, whatever the censoring and ties.
  So look ``k``'s boundary ``c_k`` is calibrated on the permutations of the labels *within each block* of
  ``1..k`` (all of them when there are at most ``permutations``, else the observed assignment and that many drawn at
  random from ``numpy.random.default_rng([seed, k])``, the observed one counted among them, Phipson and Smyth 2010):
  ``c_k`` is the smallest value such that the share of
  permutations that did not cross an earlier boundary (``|Z_j| < c_j``, each ``Z_j`` on the permutation's
  blocks ``1..j``) and have ``|Z_k| >= c_k`` is at most ``alpha(t_k)`` minus what was spent before.  What is
  actually spent is that share (at most the planned increment; ties in ``Z`` make it smaller, and the rest
  carries to later looks); a look where no boundary fits spends nothing (``c_k = +inf``).  This is the
  group-sequential permutation test of AdaStop (Mathieu et al. 2023, "AdaStop: adaptive statistical testing
  for sound comparisons of Deep RL agents"), with a stated spending function instead of AdaStop's; with
  one comparison and these looks the two coincide in kind.
* **Decisions.** At look ``k``: ``|Z_k| >= c_k`` decides **"A better"** (``Z_k > 0``) or **"B better"**; else,
  when ``t_k = 1`` (both sides at ``n_max``), **"no difference"** (not rejected with every seed the sweep may
  run: no difference detected, not a proof of equality; no futility stop before that); else **"undecided"**.
  A decision is final: the looks after it are not tested, so the runs added after it (for another comparison
  that shares a configuration) change nothing.  Everything is deterministic (the permutations are seeded by
  look), so calling again with the same runs and more looks gives the same first looks.
* **Error control.** Under the null, the probability of deciding "A better" or "B better" at any look is at
  most ``alpha`` (exactly at most with enumerated permutations, up to Monte Carlo error with drawn ones), for
  any number of looks, because each look's crossing probability given the blocks' values is at most its
  increment, and the increments sum to at most ``alpha(1) = alpha``.  This holds when the number of runs each
  side adds at each look does not depend on this comparison's labels (the sweep adds ``--seeds-step`` to both
  sides of every undecided comparison).  :func:`sequential_decisions` tests several comparisons, each at
  ``alpha`` (``family="none"``: the error rate of each comparison) or at ``alpha / m`` (``family="bonferroni"``:
  the family-wise error rate of the ``m`` comparisons, Bonferroni).  ``python -m acvsdps.bench.stats``
  measures it on simulated comparisons censored as the paper's grid (docs/results/stats/).

The API (the next layer, ``sweep --until-decided``, builds on it):

``sequential_test(a, b, n_max, test="mann-whitney", alpha=0.05, spending="obrien-fleming", permutations=2000,
seed=0, horizon=inf) -> Sequential``, where ``a`` and ``b`` are :class:`Side` (or ``(times, observed, looks)``
arrays, one entry per run, ``looks`` the 1-based look at which the run was first there) and the result holds
``decision`` (:data:`A_BETTER`, :data:`B_BETTER`, :data:`NO_DIFFERENCE`, :data:`UNDECIDED`), ``decided_at`` (the
look, or None), one :class:`Look` per look tested (``threshold``: the boundary ``c_k`` on ``|Z|``; ``nominal``:
the share of all permutations with ``|Z_k| >= c_k``, the fixed-n level that boundary amounts to; ``spent``,
``planned``, ``z``, ``p``: the test's fixed-n p-value, for reading) and ``control`` (the statement of the error
control, for the report).  ``sequential_decisions({name: (a, b)}, n_max, family=..., ...) -> {name: Sequential}``.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy import special

from acvsdps.analysis.complexity import at_horizon
from acvsdps.analysis.options import TEST_LONG, AnalysisError, check_test
from acvsdps.analysis.significance import weighted_test

A_BETTER, B_BETTER, NO_DIFFERENCE, UNDECIDED = "A better", "B better", "no difference", "undecided"
DECISIONS = (A_BETTER, B_BETTER, NO_DIFFERENCE, UNDECIDED)
SPENDINGS = ("obrien-fleming", "pocock")
FAMILIES = ("none", "bonferroni")


def spent_by(t: float, alpha: float, spending: str = "obrien-fleming") -> float:
    """The Lan-DeMets spending function: the type-I error spent by information fraction ``t`` in [0, 1]:
    O'Brien-Fleming type ``2 - 2 Phi(z_{1-alpha/2} / sqrt(t))`` or Pocock type ``alpha log(1 + (e - 1) t)``;
    ``alpha`` at ``t = 1``, 0 at ``t = 0``."""
    if spending not in SPENDINGS:
        raise AnalysisError(f"unknown spending function {spending!r}: choose one of {', '.join(SPENDINGS)}")
    t = min(max(float(t), 0.0), 1.0)
    if t <= 0:
        return 0.0
    if t >= 1:
        return float(alpha)
    if spending == "pocock":
        return float(alpha * math.log(1 + (math.e - 1) * t))
    z = -special.ndtri(alpha / 2)
    return float(2 * special.ndtr(-z / math.sqrt(t)))


def information(n_a: int, n_b: int, n_max: int) -> float:
    """The information fraction of a look with ``n_a`` and ``n_b`` runs, of ``n_max`` per side at most:
    ``min(1, [n_a n_b / (n_a + n_b)] / (n_max / 2))``."""
    if n_a <= 0 or n_b <= 0:
        return 0.0
    return min(1.0, (n_a * n_b / (n_a + n_b)) / (n_max / 2))


@dataclass(frozen=True)
class Side:
    """One side's runs: ``times``, ``observed`` (False: censored at its time), ``looks`` (the 1-based look at
    which each run was first there), one entry per run."""

    times: np.ndarray
    observed: np.ndarray
    looks: np.ndarray

    @classmethod
    def of(cls, x: Side | tuple) -> Side:
        if isinstance(x, Side):
            return x
        t, o, k = x
        t, o, k = np.asarray(t, float), np.asarray(o, bool), np.asarray(k, int)
        if not (len(t) == len(o) == len(k)):
            raise AnalysisError("a side's times, observed and looks must have one entry per run")
        if len(k) and k.min() < 1:
            raise AnalysisError("looks are numbered from 1")
        return cls(t, o, k)


@dataclass(frozen=True)
class Look:
    """One interim look of :func:`sequential_test`."""

    look: int
    n_a: int
    n_b: int
    information: float
    planned: float
    """``alpha(t_k)``: what the spending function allows by this look."""
    spent: float
    """What the boundaries have spent by this look (at most ``planned``)."""
    threshold: float
    """The boundary ``c_k`` on ``|Z_k|`` (+inf: none fits, or a side has fewer than 2 runs: not tested)."""
    nominal: float
    """The share of all permutations with ``|Z_k| >= c_k``: the fixed-n level the boundary amounts to."""
    z: float
    """The observed statistic (> 0: A better)."""
    p: float
    """The test's own fixed-n two-sided p-value at this look (for reading; the decision is ``|z| >= threshold``)."""
    crossed: bool
    permutations: int
    exact: bool
    """Whether every within-block permutation was enumerated (else ``permutations`` drawn)."""


@dataclass(frozen=True)
class Sequential:
    """What :func:`sequential_test` decided."""

    decision: str
    decided_at: int | None
    looks: tuple[Look, ...]
    test: str
    alpha: float
    n_max: int
    spending: str
    control: str
    """The error control, in words (the report prints it)."""


def _assignments(blocks: list[tuple[int, int]], limit: int, rng: np.random.Generator) -> tuple[np.ndarray, bool]:
    """Within-block label assignments (True: side A) over the runs of ``blocks`` [(a_j, b_j)], laid out block
    after block, A's runs first in each: every one when there are at most ``limit`` (the first row is the
    observed assignment), else the observed assignment and ``limit`` drawn at random (each block's labels permuted):
    counting the observed one among the draws makes a Monte Carlo permutation test exact (Phipson and Smyth 2010)."""
    sizes = [a + b for a, b in blocks]
    count = 1
    for (a, _), s in zip(blocks, sizes):
        count *= math.comb(s, a)
        if count > limit:
            break
    if count <= limit:
        per_block = []
        for (a, _), s in zip(blocks, sizes):
            rows = []
            for pick in itertools.combinations(range(s), a):
                r = np.zeros(s, bool)
                r[list(pick)] = True
                rows.append(r)
            per_block.append(rows)
        out = np.array([np.concatenate(combo) for combo in itertools.product(*per_block)])
        return out, True
    cols = []
    for (a, _), s in zip(blocks, sizes):
        base = np.zeros(s, bool)
        base[:a] = True
        keys = rng.random((limit, s))
        cols.append(np.vstack([base[None, :], base[np.argsort(keys, axis=1)]]))  # the observed assignment first, then the draws
    return np.concatenate(cols, axis=1), False


def sequential_test(a: Side | tuple, b: Side | tuple, n_max: int, test: str = "mann-whitney", alpha: float = 0.05,
                    spending: str = "obrien-fleming", permutations: int = 2000, seed: int = 0,
                    horizon: float = math.inf) -> Sequential:  # fmt: skip
    """The group-sequential test of A vs B over the looks their runs name (the module docstring says exactly
    what it does and what it controls).  ``a``, ``b``: :class:`Side` or ``(times, observed, looks)``; smaller
    times are better.  ``n_max``: the most seeds per side the sweep may run (the information fraction's
    denominator; at ``n_max`` per side the last look spends all of ``alpha``)."""
    check_test(test)
    if spending not in SPENDINGS:
        raise AnalysisError(f"unknown spending function {spending!r}: choose one of {', '.join(SPENDINGS)}")
    if int(n_max) < 2:
        raise AnalysisError(f"n_max must be at least 2 seeds per side, got {n_max}")
    if not (0.0 < float(alpha) < 1.0):
        raise AnalysisError(f"alpha must be in (0, 1), got {alpha}")
    if int(permutations) < 100:
        raise AnalysisError(f"permutations must be at least 100, got {permutations}")
    sa, sb = Side.of(a), Side.of(b)
    ta, oa = at_horizon(sa.times, sa.observed, horizon)
    tb, ob = at_horizon(sb.times, sb.observed, horizon)
    f = weighted_test(test, need_p=False)
    f_p = weighted_test(test)
    n_looks = int(max(sa.looks.max(initial=0), sb.looks.max(initial=0)))
    control = (f"type-I error at most {alpha:g} over all looks: {TEST_LONG[test]} statistic, Lan-DeMets "
               f"{'O' + chr(39) + 'Brien-Fleming' if spending == 'obrien-fleming' else 'Pocock'}-type alpha spending over the information "
               f"fraction (up to {n_max} seeds per side), each look's boundary calibrated by permuting the labels within each round of seeds")
    looks: list[Look] = []
    thresholds: list[float] = []
    spent = 0.0
    for k in range(1, n_looks + 1):
        # the pool of looks 1..k, block after block, A's runs first in each
        order_t, order_e, blocks = [], [], []
        for j in range(1, k + 1):
            ia, ib = sa.looks == j, sb.looks == j
            order_t += [ta[ia], tb[ib]]
            order_e += [oa[ia], ob[ib]]
            blocks.append((int(ia.sum()), int(ib.sum())))
        t, ev = np.concatenate(order_t), np.concatenate(order_e)
        block_of = np.concatenate([np.full(x + y, j) for j, (x, y) in enumerate(blocks, 1)])
        n_a, n_b = sum(x for x, _ in blocks), sum(y for _, y in blocks)
        info = information(n_a, n_b, n_max)
        planned = spent_by(info, alpha, spending)
        observed = np.concatenate([np.r_[np.ones(x, bool), np.zeros(y, bool)] for x, y in blocks])
        if n_a < 2 or n_b < 2:
            looks.append(Look(k, n_a, n_b, info, planned, spent, math.inf, 0.0, float("nan"), float("nan"), False, 0, True))
            thresholds.append(math.inf)
            continue
        assign, exact = _assignments(blocks, int(permutations), np.random.default_rng([int(seed), k]))
        alive = np.ones(len(assign), bool)
        for j in range(1, k):
            if math.isfinite(thresholds[j - 1]):
                inside = block_of <= j
                zj, _ = f(t, ev, (assign & inside).astype(float), (~assign & inside).astype(float))
                alive &= ~(np.abs(zj) >= thresholds[j - 1] - 1e-9 * max(1.0, thresholds[j - 1]))
        zk = np.abs(f(t, ev, assign.astype(float), (~assign).astype(float))[0])
        allow = max(planned - spent, 0.0)
        # the smallest boundary whose rejection share among the permutations still alive fits the increment
        asc = np.sort(zk[alive])
        cands = np.unique(asc[asc > 1e-12])[::-1]  # largest first; the share grows as the boundary falls
        shares = (len(asc) - np.searchsorted(asc, cands - 1e-9 * np.maximum(1.0, cands), "left")) / len(assign)
        last = int(np.searchsorted(shares, allow + 1e-12, "right")) - 1  # shares is non-decreasing
        c, mass = (float(cands[last]), float(shares[last])) if last >= 0 else (math.inf, 0.0)
        nominal = float(np.mean(zk >= c - 1e-9 * max(1.0, c))) if math.isfinite(c) else 0.0
        spent += mass
        z_obs, p_obs = f_p(t, ev, observed[None, :].astype(float), (~observed)[None, :].astype(float))
        z_obs, p_obs = float(z_obs[0]), float(p_obs[0])
        crossed = math.isfinite(c) and abs(z_obs) >= c - 1e-9 * max(1.0, c)
        looks.append(Look(k, n_a, n_b, info, planned, spent, c, nominal, z_obs, p_obs, crossed, len(assign), exact))
        thresholds.append(c)
        if crossed:
            return Sequential(A_BETTER if z_obs > 0 else B_BETTER, k, tuple(looks), test, alpha, int(n_max), spending, control)
        if info >= 1.0:
            return Sequential(NO_DIFFERENCE, k, tuple(looks), test, alpha, int(n_max), spending, control)
    return Sequential(UNDECIDED, None, tuple(looks), test, alpha, int(n_max), spending, control)


def sequential_decisions(comparisons: Mapping[str, tuple[Side | tuple, Side | tuple]], n_max: int, family: str = "none",
                         alpha: float = 0.05, **kw) -> dict[str, Sequential]:  # fmt: skip
    """:func:`sequential_test` for each named comparison ``{name: (a, b)}``: at ``alpha`` each (``family="none"``:
    each comparison's error rate at most ``alpha``) or at ``alpha / m`` (``family="bonferroni"``: the
    probability that any of the ``m`` comparisons decides wrongly under its null is at most ``alpha``).
    ``kw``: :func:`sequential_test`'s other keywords (``test``, ``spending``, ``permutations``, ``seed``, ``horizon``)."""
    return {name: family_test(a, b, n_max, len(comparisons), family, alpha, **kw) for name, (a, b) in comparisons.items()}


def family_level(alpha: float, m: int, family: str = "none") -> float:
    """The alpha each of ``m`` comparisons is tested at: ``alpha`` (``family="none"``) or ``alpha / m``
    (``family="bonferroni"``)."""
    if family not in FAMILIES:
        raise AnalysisError(f"unknown family correction {family!r}: choose one of {', '.join(FAMILIES)}")
    return alpha / max(1, m) if family == "bonferroni" else alpha


def family_test(a: Side | tuple, b: Side | tuple, n_max: int, m: int, family: str = "none", alpha: float = 0.05, **kw) -> Sequential:
    """:func:`sequential_test` of one of ``m`` comparisons at :func:`family_level`; with Bonferroni, its ``control``
    states the family-wise error rate.  ``kw``: :func:`sequential_test`'s other keywords."""
    level = family_level(alpha, m, family)
    r = sequential_test(a, b, n_max, alpha=level, **kw)
    if family == "bonferroni":
        r = dataclasses.replace(r, control=r.control.replace(f"at most {level:g}", f"at most {alpha:g} over the {m} comparisons "
                                                                                   f"(Bonferroni: {level:.3g} each) and"))
    return r
