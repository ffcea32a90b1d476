"""Issue 21: the report's tests (Mann-Whitney, log-rank, Welch) on weightings of runs, the bootstrap power and
the seeds a comparison needs, checked against scipy, a closed form and cases computed by hand."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy import special, stats

from acvsdps import analysis as A
from acvsdps.analysis import significance as S
from acvsdps.analysis.power import resampling_power


def _side(t, o=None):
    t = np.asarray(t, float)
    return t, (np.ones(len(t), bool) if o is None else np.asarray(o, bool))


def test_the_tests_are_scipys_on_censored_data_and_on_weightings():
    rng = np.random.default_rng(3)
    for it in range(60):
        na, nb = rng.integers(2, 13, 2)
        if it % 2:  # many ties, as censored sample complexity has
            ta, tb = rng.integers(1, 6, na).astype(float), rng.integers(1, 6, nb).astype(float)
        else:
            ta, tb = rng.normal(size=na), rng.normal(size=nb) + 0.7
        oa, ob = rng.random(na) < 0.7, rng.random(nb) < 0.7
        oa[0] = True
        z, p = S.two_sample("mann-whitney", (ta, oa), (tb, ob))
        assert p == pytest.approx(A.mann_whitney_p(A.censored_values(ta, oa), A.censored_values(tb, ob)), rel=1e-9, abs=1e-12)
        ref = stats.logrank(stats.CensoredData.right_censored(ta, ~oa), stats.CensoredData.right_censored(tb, ~ob))
        z, p = S.two_sample("log-rank", (ta, oa), (tb, ob))
        assert (z, p) == pytest.approx((ref.statistic, ref.pvalue), rel=1e-9, abs=1e-12)
        ref = stats.ttest_ind(ta, tb, equal_var=False)
        z, p = S.two_sample("welch", (ta, oa), (tb, ob))
        if np.isfinite(ref.pvalue):
            assert (z, p) == pytest.approx((-ref.statistic, ref.pvalue), rel=1e-9, abs=1e-12)
    # a weighting (counts per run) is the sample with each run repeated that often: one matrix row per resample
    t, ev = np.array([3.0, 1.0, 4.0, 1.0, 5.0, 9.0, 2.0, 6.0]), np.array([1, 1, 0, 1, 1, 0, 1, 1], bool)
    wa = np.array([[2, 0, 1, 1, 0, 0, 0, 0], [0, 3, 0, 1, 0, 0, 0, 0]])
    wb = np.array([[0, 0, 0, 0, 1, 2, 0, 1], [0, 0, 0, 0, 0, 1, 2, 2]])
    for test in A.TESTS:
        z, p = S.weighted_test(test)(t, ev, wa, wb)
        for r in range(2):
            ia, ib = np.repeat(np.arange(8), wa[r]), np.repeat(np.arange(8), wb[r])
            assert (z[r], p[r]) == pytest.approx(S.two_sample(test, (t[ia], ev[ia]), (t[ib], ev[ib])), rel=1e-9, abs=1e-12)


def test_hand_computed_cases():
    # log-rank: A events at 1 and 3, B an event at 2 and one censored at 4.  Event times 1, 2, 3:
    # t=1: r=4 (2 A), d=1 (A): E_A = 2/4, V = 2*2*1*3 / (4^2 * 3) = 1/4
    # t=2: r=3 (1 A), d=1 (B): E_A = 1/3, V = 1*2*1*2 / (3^2 * 2) = 2/9
    # t=3: r=2 (1 A), d=1 (A): E_A = 1/2, V = 1*1*1*1 / (2^2 * 1) = 1/4
    # O_A = 2, E_A = 4/3, V = 13/18: z = (2/3) / sqrt(13/18)
    z, p = S.two_sample("log-rank", _side([1, 3]), _side([2, 4], [True, False]))
    assert z == pytest.approx((2 / 3) / math.sqrt(13 / 18), rel=1e-12)
    assert p == pytest.approx(math.erfc(((2 / 3) / math.sqrt(13 / 18)) / math.sqrt(2)), rel=1e-12)
    # hazard ratio, the log-rank estimate (O_A / E_A) / (O_B / E_B): O_B = 1, E_B = 3 - 4/3 = 5/3
    assert S.effect_size("log-rank", _side([1, 3]), _side([2, 4], [True, False])) == ("hazard ratio", pytest.approx((2 / (4 / 3)) / (1 / (5 / 3))))
    # Welch: A = 1, 2, 3 (mean 2, var 1), B = 4, 6, 8 (mean 6, var 4): se^2 = 1/3 + 4/3 = 5/3, t = 4 / sqrt(5/3),
    # df = (5/3)^2 / ((1/3)^2 / 2 + (4/3)^2 / 2) = 50/17
    z, p = S.two_sample("welch", _side([1, 2, 3]), _side([4, 6, 8]))
    assert z == pytest.approx(4 / math.sqrt(5 / 3), rel=1e-12)
    assert p == pytest.approx(2 * special.stdtr(50 / 17, -4 / math.sqrt(5 / 3)), rel=1e-12)
    assert S.effect_size("welch", _side([1, 2, 3]), _side([4, 6, 8])) == ("Cohen's d", pytest.approx(4 / math.sqrt(2.5)))
    # Mann-Whitney, no ties and 2 + 3 values: the exact distribution, U_A = 0 of C(5, 2) = 10 orders: p = 2 * 1/10
    z, p = S.two_sample("mann-whitney", _side([1, 2]), _side([3, 4, 5]))
    assert p == pytest.approx(0.2, rel=1e-12) and z > 0
    # a censored run ranks after every observed one and ties with another censored run: A = 1, 2; B = censored, censored
    # -> U_A = 0 with ties (asymptotic): sigma^2 = 2*2/12 * (5 - (2^3 - 2) / (4 * 3)) = 1.5, z = (2 - 0.5) / sqrt(1.5)
    z, p = S.two_sample("mann-whitney", _side([1, 2]), _side([7, 9], [False, False]))
    assert p == pytest.approx(math.erfc((1.5 / math.sqrt(1.5)) / math.sqrt(2)), rel=1e-12)
    # every value tied: no evidence; no event at all: the log-rank test has none either
    assert S.two_sample("mann-whitney", _side([5, 5], [False, False]), _side([5, 5], [False, False]))[1] == 1.0
    assert S.two_sample("log-rank", _side([5, 5], [False, False]), _side([5, 5], [False, False]))[1] == 1.0
    assert S.two_sample("welch", _side([3, 3]), _side([3, 3]))[1] == 1.0 and S.two_sample("welch", _side([3, 3]), _side([4, 4]))[1] == 0.0


def _welch_power(d: float, n: int, alpha: float = 0.05) -> float:
    """The closed form: a two-sided two-sample t-test of n per side at effect d (unit variances), noncentral t."""
    df, nc = 2 * n - 2, d * math.sqrt(n / 2)
    c = stats.t.ppf(1 - alpha / 2, df)
    return float(stats.nct.sf(c, df, nc) + stats.nct.cdf(-c, df, nc))


def test_bootstrap_power_matches_the_closed_form_on_normal_data():
    # "observed runs" that are the normal distribution itself (400 quantiles each): resampling them at n is drawing
    # from N(0, 1) and N(d, 1), so the bootstrap power of Welch's test is the noncentral t's power (statsmodels'
    # TTestIndPower gives the same numbers)
    m, d = 400, 0.8
    q = special.ndtri((np.arange(m) + 0.5) / m)
    q = q / q.std(ddof=1)
    a, b = _side(q), _side(q + d)
    pw = resampling_power(a, b, "welch", 0.05, resamples=2000, seed=1)
    closed_n = next(n for n in range(2, 200) if _welch_power(d, n) >= 0.8)  # 26
    assert closed_n == 26
    assert pw.n_needed is not None and abs(pw.n_needed - closed_n) <= 2, (pw.n_needed, closed_n)
    # the power at n = 10 and 20 per side: the same resampling, checked point by point
    t, ev, _, _ = S.pool(a, b)
    rng = np.random.default_rng(5)
    for n in (10, 20):
        wa = np.zeros((3000, 2 * m))
        wb = np.zeros((3000, 2 * m))
        wa[:, :m] = rng.multinomial(n, np.full(m, 1 / m), size=3000)
        wb[:, m:] = rng.multinomial(n, np.full(m, 1 / m), size=3000)
        z, p = S.weighted_test("welch")(t, ev, wa, wb)
        assert np.mean((p < 0.05) & (z > 0)) == pytest.approx(_welch_power(d, n), abs=0.03)  # z > 0: A (the smaller mean) better


def test_power_is_deterministic_directional_and_says_more_than_the_cap():
    a = _side([10, 12, 14, 16, 30, 50], [1, 1, 1, 1, 1, 0])
    b = _side([20, 40, 60, 80, 90, 100], [1, 1, 1, 0, 0, 0])
    for test in A.TESTS:
        p1 = resampling_power(a, b, test, resamples=500, seed=4)
        assert p1 == resampling_power(a, b, test, resamples=500, seed=4)
        assert 0 < p1.power < 1 and p1.n_needed is not None and 2 <= p1.n_needed <= 100
        swapped = resampling_power(b, a, test, resamples=500, seed=4)
        assert swapped.power == pytest.approx(p1.power, abs=0.08)  # the same question, the sides named the other way
    same = resampling_power(a, a, "mann-whitney", resamples=500)
    assert same.power < 0.1 and same.n_needed is None and same.needed_text() == "more than 100"
    assert "more than 100 seeds per side" in same.text()
    # only rejections in the observed direction count: A far better, the power of "A better" is 1
    far = resampling_power(_side([1, 2, 3, 4, 5]), _side([10, 11, 12, 13, 14]), "mann-whitney", resamples=300)
    assert far.power == 1.0 and far.n_needed == 4  # 4 + 4 without ties: exact p = 2/70 < 0.05; 3 + 3: 2/20 = 0.1


def _sc(label, times, observed, end, size):
    return pd.DataFrame({"label": label, "algo": "ddpg", "minibatches": 1, "size": size, "protocol": "paper", "env": "mountaincar",
                         "cfg": label, "seed": range(len(times)), "end": end, "n_episodes": 5,
                         "stay": np.asarray(times, float), "stay_observed": np.asarray(observed, bool)})


def test_compare_configs_power_columns_and_the_default_test():
    a = _sc("A", [100, 200, 300, 400, 1000, 1000], [1, 1, 1, 1, 0, 0], 1000, "5x5")
    b = _sc("B", [500, 600, 700, 900, 1200, 1500], [1, 1, 1, 1, 1, 0], 1500, "20x10")
    sc = pd.concat([a, b], ignore_index=True)
    row = A.compare_configs(sc, "stay", n_resamples=400, seed=3).iloc[0]
    assert row["test"] == "mann-whitney" and row["p"] == row["mwu_p"]  # the default: the report's verdicts unchanged
    sa, sb, h = A.horizon_sides(a, b, "stay")
    assert h == 1000 and not sb[1][-2:].any()  # B's 1,200 is past the common horizon: censored there
    ref = resampling_power(sa, sb, "mann-whitney", 0.05, resamples=400, seed=3)
    assert (row["effect"], row["power"], row["n_needed"]) == (ref.effect, ref.power, ref.n_needed) and row["effect"] == row["p_a_better"]
    lr = A.compare_configs(sc, "stay", test="log-rank", n_resamples=400).iloc[0]
    assert lr["p"] == pytest.approx(S.two_sample("log-rank", sa, sb)[1]) and lr["effect_name"] == "hazard ratio"
    assert lr["mwu_p"] == row["mwu_p"]
    pair = A.compare_pair(a, b, "stay", test="welch")
    assert pair.test == "welch" and pair.p == pytest.approx(stats.ttest_ind(sa[0], sb[0], equal_var=False).pvalue)


def test_the_test_option_is_validated_in_one_line():
    assert A.Options().test == "mann-whitney"
    assert A.Options.make(test="log-rank").test == "log-rank"
    with pytest.raises(A.AnalysisError, match=r"unknown test 't-test': choose one of mann-whitney, log-rank, welch"):
        A.Options.make(test="t-test")
    assert "two-sided log-rank p < 0.05" in " ".join(A.Options(test="log-rank").describe())
    with pytest.raises(A.AnalysisError, match="unknown test"):
        A.compare_values(np.ones(3), np.ones(3), test="nope")


def test_power_is_the_share_of_resamples_rejecting_in_the_observed_direction():
    # a weak effect with a wide spread: resamples reject both ways; only "A better" (the observed direction) counts
    a = _side([1, 1, 1, 9, 9, 9, 5, 4])
    b = _side([2, 2, 2, 8, 8, 8, 6, 7])
    pw = resampling_power(a, b, "mann-whitney", 0.05, resamples=2000, seed=7)
    assert pw.effect > 0.5
    t, ev, _, _ = S.pool(a, b)
    rng = np.random.default_rng(7)  # the resamples resampling_power draws at the runs' numbers
    wa, wb = np.zeros((2000, 16)), np.zeros((2000, 16))
    wa[:, :8] = rng.multinomial(8, np.full(8, 1 / 8), size=2000)
    wb[:, 8:] = rng.multinomial(8, np.full(8, 1 / 8), size=2000)
    z, p = S.weighted_test("mann-whitney")(t, ev, wa, wb)
    assert np.mean((p < 0.05) & (z < 0)) > 0.01  # the other way happens
    assert pw.power == np.mean((p < 0.05) & (z > 0))


def test_report_takes_test_in_one_line_and_plot_does_not(tmp_path, capsys):
    from acvsdps import cli
    from acvsdps.cli.analysis import register

    if not any(c.name == "plot" for c in cli.app.registered_commands):
        register(cli.app)

    for argv, msg in ((["report", str(tmp_path), "--test", "t-test", "--out", str(tmp_path / "r")], "unknown test 't-test'"),
                      (["plot", str(tmp_path), "--test", "log-rank", "--out", str(tmp_path / "f")], "--test")):
        assert cli.main(argv) == 2, argv
        err = capsys.readouterr().err.strip()
        assert msg in err and len(err.splitlines()) <= 5, err
    assert not (tmp_path / "r").exists() and not (tmp_path / "f").exists()
