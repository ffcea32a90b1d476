"""Issue 21 part 2's statistics: the group-sequential test over interim looks (acvsdps.analysis.sequential)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy import special

from acvsdps.analysis import AnalysisError
from acvsdps.analysis import sequential as Q


def _side(times, looks, observed=None):
    t = np.asarray(times, float)
    return t, np.ones(len(t), bool) if observed is None else np.asarray(observed, bool), np.asarray(looks, int)


def test_spending_functions():
    z = -special.ndtri(0.025)
    assert Q.spent_by(1 / 3, 0.05) == pytest.approx(2 - 2 * special.ndtr(z * math.sqrt(3)))  # 0.00069
    assert Q.spent_by(1 / 3, 0.05) == pytest.approx(0.000687, abs=2e-6)
    assert Q.spent_by(1.0, 0.05) == 0.05 and Q.spent_by(0.0, 0.05) == 0.0
    assert Q.spent_by(0.5, 0.05, "pocock") == pytest.approx(0.05 * math.log(1 + (math.e - 1) / 2))
    ts = np.linspace(0.01, 1, 50)
    assert np.all(np.diff([Q.spent_by(t, 0.05) for t in ts]) > 0)
    assert Q.information(10, 10, 30) == pytest.approx(1 / 3) and Q.information(30, 30, 30) == 1.0 and Q.information(0, 5, 30) == 0.0


def test_decisions_and_that_a_decision_stays():
    looks = np.repeat([1, 2, 3, 4], 5)
    good = _side(np.arange(20) % 7 + 1, looks)  # A: 1..7
    bad = _side(np.arange(20) % 7 + 20, looks)  # B: 20..26, every one worse
    r = Q.sequential_test(good, bad, n_max=20)
    assert r.decision == Q.A_BETTER and r.decided_at is not None and r.looks[-1].crossed
    assert all(not lk.crossed for lk in r.looks[:-1]) and len(r.looks) == r.decided_at
    assert r.looks[-1].spent <= r.looks[-1].planned + 1e-12 and r.looks[-1].nominal >= r.looks[-1].spent - r.looks[-2].spent
    assert "type-I error at most 0.05 over all looks" in r.control
    # the other way round: B better; and more looks after the decision change nothing
    assert Q.sequential_test(bad, good, n_max=20).decision == Q.B_BETTER
    more = Q.sequential_test(_side(np.r_[good[0], [50] * 5], np.r_[looks, [5] * 5]),
                             _side(np.r_[bad[0], [0] * 5], np.r_[looks, [5] * 5]), n_max=20)
    assert (more.decision, more.decided_at, more.looks) == (r.decision, r.decided_at, r.looks)
    # deterministic
    assert Q.sequential_test(good, bad, n_max=20) == r
    # no difference only at the last look (both sides at n_max); undecided before
    same = _side(np.arange(20) % 5, looks)
    assert Q.sequential_test(same, same, n_max=40).decision == Q.UNDECIDED
    done = Q.sequential_test(same, same, n_max=20)
    assert done.decision == Q.NO_DIFFERENCE and done.decided_at == 4 and done.looks[-1].information == 1.0
    # O'Brien-Fleming spends almost nothing early: 5 + 5 runs of 20 cannot decide even with no overlap
    first = Q.sequential_test(_side(good[0][:5], [1] * 5), _side(bad[0][:5], [1] * 5), n_max=20)
    assert first.decision == Q.UNDECIDED and math.isinf(first.looks[0].threshold) and first.looks[0].spent == 0.0


def test_error_control_is_exact_over_every_assignment_of_the_labels():
    # 2 looks: 3 + 3 runs, then 2 + 2 more (censored, tied values as sample complexity has). Under the null every
    # within-look assignment of the 10 values to the sides is equally likely; the boundaries come from enumerating
    # them all (20 * 6 = 120 <= permutations), so the share of assignments that decide must be at most alpha.
    t = np.array([1.0, 2.0, 3.0, 5.0, 8.0, 8.0, 4.0, 6.0, 8.0, 9.0])
    ev = np.array([1, 1, 1, 1, 0, 0, 1, 1, 0, 1], bool)
    blocks = [np.arange(6), np.arange(6, 10)]
    for test, spending, alpha in (("mann-whitney", "pocock", 0.3), ("log-rank", "obrien-fleming", 0.3), ("welch", "pocock", 0.2)):
        decided = total = 0
        for pa in itertools.combinations(blocks[0], 3):
            for pb in itertools.combinations(blocks[1], 2):
                ia = np.r_[list(pa), list(pb)]
                ib = np.setdiff1d(np.arange(10), ia)
                looks = lambda idx: np.where(idx < 6, 1, 2)  # noqa: E731
                r = Q.sequential_test((t[ia], ev[ia], looks(ia)), (t[ib], ev[ib], looks(ib)), n_max=5, test=test, alpha=alpha,
                                      spending=spending)
                assert all(lk.exact for lk in r.looks)
                decided += r.decision in (Q.A_BETTER, Q.B_BETTER)
                total += 1
        assert total == 120 and 0 < decided / total <= alpha, (test, decided)


def test_family_and_bad_input():
    looks = np.repeat([1, 2], 6)
    a, b = _side(np.arange(12), looks), _side(np.arange(12) + 30, looks)
    out = Q.sequential_decisions({"x": (a, b), "y": (b, a)}, n_max=12, family="bonferroni")
    assert out["x"].alpha == 0.025 and out["x"].decision == Q.A_BETTER and out["y"].decision == Q.B_BETTER
    assert "over the 2 comparisons (Bonferroni" in out["x"].control
    with pytest.raises(AnalysisError, match="unknown family correction"):
        Q.sequential_decisions({"x": (a, b)}, n_max=12, family="holm")
    with pytest.raises(AnalysisError, match="unknown spending function"):
        Q.sequential_test(a, b, n_max=12, spending="linear")
    with pytest.raises(AnalysisError, match="n_max must be at least 2"):
        Q.sequential_test(a, b, n_max=1)
    with pytest.raises(AnalysisError, match="looks are numbered from 1"):
        Q.sequential_test((a[0], a[1], a[2] - 1), b, n_max=12)
    with pytest.raises(AnalysisError, match="unknown test"):
        Q.sequential_test(a, b, n_max=12, test="z")


def test_the_statistics_benchmark_tests_each_null_rate_against_alpha():
    # the one-sided binomial p of "above alpha": all of n rejecting has probability alpha^n; none, 1
    from acvsdps.bench import stats as S

    assert S.above_alpha_p({"rate": 1.0, "n": 3, "k": 3}, 0.05) == pytest.approx(0.05**3)
    assert S.above_alpha_p({"rate": 0.0, "n": 50, "k": 0}, 0.05) == pytest.approx(1.0)

    def result(seq_k: int, fixed_k: int) -> dict:
        x = {"sequential_decides": S._rate([True] * seq_k + [False] * (4000 - seq_k)), "sequential_mean_seeds": 30.0,
             "fixed10_rejects": S._rate([True] * fixed_k + [False] * (4000 - fixed_k)), "fixed30_rejects": S._rate([True] * 200 + [False] * 3800)}
        sc = {"kind": "null", "a": "X", "b": "X", "a_censored": 0.2, "b_censored": 0.2, "log-rank": x}
        return {"comparisons": 4000, "wall_s": 1.0, "horizon": 1.0, "step": 5, "n_max": 30, "alpha": 0.05, "tests": ["log-rank"],
                "scenarios": [sc], "closed_form": {"d": 0.8, "bootstrap_seeds_for_80": 26, "closed_form_seeds_for_80": 26, "statsmodels_nobs1_for_80": None}}

    ok = S.markdown(result(204, 200))  # 5.1%: chance; 5.0%
    assert "None is significantly above alpha" in ok and "none is significantly above alpha" in ok
    bad = S.markdown(result(260, 260))  # 6.5% of 4,000: p ~ 2e-5
    assert "**At least one is significantly above alpha.**" in bad and "log-rank at n = 10 on X's runs: 6.5%" in bad and "liberal" in bad
