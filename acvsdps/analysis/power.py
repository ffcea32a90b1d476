"""Power and sample size of a comparison, for the test the report uses, by resampling the observed runs (no torch).

For a comparison of side A with side B (each ``(times, observed)``, censored as the comparison censors them:
:func:`acvsdps.analysis.horizon_sides`), :func:`resampling_power` answers two questions with the very test
that gave the comparison's p-value (:mod:`acvsdps.analysis.significance`):

* **power at the observed effect**: draw ``n_a`` runs from A's observed runs and ``n_b`` from B's, with
  replacement, ``resamples`` times (a fixed seed), run the test on each pair of resamples, and count the
  rejections (p < alpha) in the direction the observed effect points (both directions when it points in none);
* **seeds needed**: the smallest ``n`` seeds per side (the same on both sides, 2 to ``n_max``) at which that
  estimate reaches ``target`` (80%); None ("more than ``n_max``") when it does not at ``n_max``.  Found by
  bisection on ``n`` (the estimate grows with ``n`` but for resampling noise: each ``n`` is resampled from the
  same seed, common random numbers, so the curve is smooth), about 8 evaluations.

This is the nonparametric bootstrap power of Efron and Tibshirani (1993, section 25) and of Colas, Sigaud and
Oudeyer (2018, "How many random seeds?", who use it beside the t-test's closed form): the observed runs stand for
each configuration's distribution, censoring included, so no model of censored sample complexity is assumed.
Two caveats (docs/analysis.md): the power at the observed effect is a function of the p-value (Hoenig and Heisey
2001), not evidence of no effect; and the seeds needed take the observed effect for the true one, which with 10
seeds is itself uncertain.  A resample is drawn as multinomial counts over a side's runs and every resample is
tested in one matrix product (:func:`acvsdps.analysis.significance.weighted_test`): about a millisecond per
``n`` for 1,000 resamples of 10 + 10 runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from acvsdps.analysis.options import TEST_NAMES, check_test
from acvsdps.analysis.significance import EFFECT_NULL, effect_size, pool, weighted_test

#: The power the seeds needed are for.
TARGET = 0.8
#: The most seeds per side the search tries; more is reported as "more than N_MAX".
N_MAX = 100


@dataclass(frozen=True)
class Power:
    """The power of one comparison's test (:func:`resampling_power`)."""

    test: str
    alpha: float
    effect_name: str
    """``P(A better)`` (Mann-Whitney), ``hazard ratio`` (log-rank) or ``Cohen's d`` (Welch): :func:`acvsdps.analysis.significance.effect_size`."""
    effect: float
    n_a: int
    n_b: int
    power: float
    """Estimated power at the observed effect with ``n_a`` and ``n_b`` runs (NaN when it cannot be estimated)."""
    n_needed: int | None
    """Seeds per side for ``target`` power (None: more than ``n_max``, or not estimable)."""
    target: float = TARGET
    n_max: int = N_MAX
    resamples: int = 1000

    def effect_text(self) -> str:
        """``PoI 0.82`` (P(A better)), ``hazard ratio 3.1``, ``Cohen's d -0.4``."""
        e = self.effect
        name = "PoI" if self.effect_name == "P(A better)" else self.effect_name
        if e is None or (isinstance(e, float) and math.isnan(e)):
            return f"{name} -"
        if math.isinf(e):
            return f"{name} {'+' if e > 0 else '-'}inf"
        return f"{name} {e:.2f}" if name == "PoI" else f"{name} {e:.3g}"

    def power_text(self) -> str:
        return "-" if math.isnan(self.power) else f"{self.power:.0%}"

    def needed_text(self) -> str:
        """``14``, ``more than 100`` or ``-`` (not estimable)."""
        if math.isnan(self.power):
            return "-"
        return f"more than {self.n_max}" if self.n_needed is None else f"{self.n_needed}"

    def text(self) -> str:
        """One line: effect, power at the runs' n, seeds per side for the target."""
        return (f"{self.effect_text()}; power {self.power_text()} at {self.n_a} / {self.n_b} runs; "
                f"{self.target:.0%} power needs {self.needed_text()} seeds per side")


def _direction(test: str, name: str, effect: float) -> int:
    """+1 when the observed effect says A does better, -1 B, 0 neither."""
    if effect is None or math.isnan(effect):
        return 0
    null = EFFECT_NULL[name]
    return 0 if effect == null else (1 if effect > null else -1)


def resampling_power(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray], test: str = "mann-whitney", alpha: float = 0.05,
                     target: float = TARGET, n_max: int = N_MAX, resamples: int = 1000, seed: int = 0) -> Power:  # fmt: skip
    """The power of ``test`` at the observed effect of ``a`` vs ``b`` (each ``(times, observed)``, smaller is
    better, censored as the comparison censors them) with their run counts, and the seeds per side it needs
    for ``target`` power at ``alpha`` (see the module docstring).  Deterministic: every ``n`` is resampled
    from ``numpy.random.default_rng(seed)``."""
    check_test(test)
    ta, oa = np.asarray(a[0], float), np.asarray(a[1], bool)
    tb, ob = np.asarray(b[0], float), np.asarray(b[1], bool)
    name, eff = effect_size(test, (ta, oa), (tb, ob))
    na, nb = len(ta), len(tb)
    if na < 2 or nb < 2:
        return Power(test, alpha, name, eff, na, nb, float("nan"), None, target, n_max, resamples)
    t, ev, _, _ = pool((ta, oa), (tb, ob))
    f = weighted_test(test)
    sign = _direction(test, name, eff)
    cache: dict[tuple[int, int], float] = {}

    def power_at(ka: int, kb: int) -> float:
        if (ka, kb) not in cache:
            rng = np.random.default_rng(seed)
            wa = np.zeros((resamples, na + nb))
            wb = np.zeros((resamples, na + nb))
            wa[:, :na] = rng.multinomial(ka, np.full(na, 1.0 / na), size=resamples)
            wb[:, na:] = rng.multinomial(kb, np.full(nb, 1.0 / nb), size=resamples)
            z, p = f(t, ev, wa, wb)
            hit = (p < alpha) & ((np.sign(z) == sign) if sign else True)
            cache[(ka, kb)] = float(np.mean(hit))
        return cache[(ka, kb)]

    observed = power_at(na, nb)
    if power_at(n_max, n_max) < target:
        return Power(test, alpha, name, eff, na, nb, observed, None, target, n_max, resamples)
    lo, hi = 1, n_max  # power_at(hi) >= target; lo: below every candidate
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if mid >= 2 and power_at(mid, mid) >= target:
            hi = mid
        else:
            lo = mid
    return Power(test, alpha, name, eff, na, nb, observed, hi, target, n_max, resamples)


def power_line(p: Power, what: str = "") -> str:
    """One comparison's power in words, for a claim's row: ``what: P(A better) 0.82, power 71% (Mann-Whitney,
    alpha 0.05), 80% needs 12 seeds per side``."""
    head = f"{what}: " if what else ""
    return (f"{head}{p.effect_text()}, power {p.power_text()} ({TEST_NAMES[p.test]}, alpha {p.alpha:g}, {p.n_a} / {p.n_b} runs); "
            f"{p.target:.0%} needs {p.needed_text()} seeds per side")
