"""acvsdps.analysis on small hand-made logs whose answers are computed by hand."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from acvsdps import analysis as A
from acvsdps import studies as S
from acvsdps.report import render as report
from acvsdps.report import results as R
from acvsdps.studies import paper2016

PAPER = dict(protocol="paper", env="mountaincar")


def episodes(
    algo: str = "ddpg",
    seed: int = 0,
    lengths=(999,),
    env_steps=None,
    goal=None,
    phase: str = "train",
    minibatches: int | None = None,
    size: str = "5x5",
    saturated: float = 0.0,
    abs_action: float = 0.5,
    returns=None,
    cfg: str | None = None,
    candidate: int = -1,
) -> pd.DataFrame:
    """A tidy per-episode table of one run, as acvsdps.run.logs.read_runs returns it."""
    lengths = np.asarray(lengths, dtype=int)
    n = len(lengths)
    steps = np.cumsum(lengths) if env_steps is None else np.asarray(env_steps)
    goal = lengths < 999 if goal is None else np.asarray(goal, bool)
    mb = (1 if algo == "ddpg" else 0) if minibatches is None else minibatches
    return pd.DataFrame({
        "algo": algo, "minibatches": mb, "size": size, "protocol": "paper", "env": "mountaincar",
        "cfg": cfg or f"{algo}{mb}{size}", "seed": seed, "n_params": 51 if size == "5x5" else 281,
        "episode": np.arange(n), "phase": phase, "env_steps": steps, "length": lengths,
        "episode_return": np.zeros(n) if returns is None else np.asarray(returns, float),
        "discounted_return": 0.0, "reached_goal": goal, "generation": -1 if algo == "ddpg" else np.arange(n),
        "candidate": candidate, "updates": 0, "wall_time_s": 0.0, "sigma_e": np.nan, "fitness": np.nan, "sigma": np.nan,
        "action_abs_mean": abs_action, "saturated_frac": saturated,
    })


# -- labels and colours ---------------------------------------------------------------------------


def test_labels_and_colours_are_stable():
    assert A.config_label("ddpg", 1, "5x5") == "DDPG x1 5x5"
    assert A.config_label("ddpg", 4, "20x10") == "DDPG x4 20x10"
    assert A.config_label("cmaes", 0, "5x5") == "CMA-ES 5x5"
    assert A.config_label("cmaes", 0, "5x5", "original", "gymnasium") == "CMA-ES 5x5 (original, gymnasium)"
    assert A.config_label("ddpg", 1, "5x5", env="gymnasium") == "DDPG x1 5x5 (gymnasium)"
    colours = {paper2016.COLORS[c] for c in paper2016.GRID}
    assert len(colours) == len(paper2016.GRID)  # distinct
    assert A.config_color("CMA-ES 5x5 (original)") == A.config_color("CMA-ES 5x5 (original)")
    # order from the configuration columns, not from the labels' text
    df = pd.concat([episodes("cmaes"), episodes("ddpg", minibatches=4), episodes("ddpg", size="20x10"), episodes("ddpg"),
                    episodes("cmaes").assign(protocol="original", cfg="orig")], ignore_index=True)
    assert A.ordered_labels(A.with_labels(df)) == ["DDPG x1 5x5", "DDPG x4 5x5", "DDPG x1 20x10", "CMA-ES 5x5", "CMA-ES 5x5 (original)"]
    # the study's colours go to its configurations (every hash of one), a hash colour to the others
    df = pd.concat([df, episodes("ddpg", cfg="other", seed=1), episodes("cmaes", cfg="orig2", seed=1).assign(protocol="original")], ignore_index=True)
    res = R.compute((df, []), A.Options(n_resamples=10))
    assert res.study is paper2016.STUDY
    assert res.color("DDPG x1 5x5 [other]") == res.color("DDPG x1 5x5 [ddpg15x5]") == paper2016.COLORS[paper2016.DDPG_X1_5]
    assert res.color("CMA-ES 5x5") == paper2016.COLORS[paper2016.CMAES_5]
    # outside the study: the hash colour of the label its columns make, and two settings under one label
    # (two hashes) get two colours, so no figure shows two configurations in one colour
    two = {res.color("CMA-ES 5x5 (original) [orig]"), res.color("CMA-ES 5x5 (original) [orig2]")}
    assert A.config_color("CMA-ES 5x5 (original)") in two and len(two) == 2 and not two & colours
    generic = R.compute((df, []), A.Options(n_resamples=10, study="none"))
    assert generic.configs["color"].nunique() == len(generic.configs) == 7


def test_two_cfgs_with_one_label_are_kept_apart():
    df = pd.concat([episodes(cfg="aaa"), episodes(cfg="bbb")])
    labels = set(A.with_labels(df)["label"])
    assert labels == {"DDPG x1 5x5 [aaa]", "DDPG x1 5x5 [bbb]"}


def test_cfgs_sharing_a_label_are_named_by_the_settings_in_which_they_differ():
    def meta(cid, budget=None, **settings):
        base = {"activation": "relu", "generations": 200, "sigma0": 0.5, "diagonal": False}
        return {"config_id": cid, "config": {"algo": "cmaes", "minibatches": 0, "size": "5x5", "protocol": "paper", "env": "mountaincar",
                                             "budget": budget, "settings": base | settings}}

    a1 = meta("a1", generations=34, episodes_per_candidate=3)
    two = [a1, meta("b2", generations=100, episodes_per_candidate=1), a1]  # a configuration's runs: one _run.json each
    assert A.cfg_names(two) == {"a1": "episodes_per_candidate=3, generations=34", "b2": "episodes_per_candidate=1, generations=100"}
    assert A.cfg_names([meta("a1", budget=1000), meta("b2", sigma0=0.25, diagonal=True)]) == {
        "a1": "budget=1000, diagonal=false, sigma0=0.5", "b2": "budget=none, diagonal=true, sigma0=0.25"}
    assert A.cfg_names([meta("a1")]) == {}  # alone under its label: nothing to tell apart
    long = [meta("a1", activation="a" * 60), meta("b2")]
    assert A.cfg_names(long) == {"a1": "a1", "b2": "b2"}  # too long for a legend: the hash
    df = pd.concat([episodes("cmaes", cfg="a1"), episodes("cmaes", cfg="b2")])
    assert set(A.with_labels(df, A.cfg_names(two))["label"]) == {"CMA-ES 5x5 [episodes_per_candidate=3, generations=34]",
                                                                "CMA-ES 5x5 [episodes_per_candidate=1, generations=100]"}


def test_episode_views_select_the_paper_default():
    d = episodes("ddpg", lengths=[10, 20])
    d_eval = episodes("ddpg", lengths=[5], env_steps=[30], phase="eval")
    c_cand = episodes("cmaes", lengths=[7, 8], candidate=0)
    c_mean = episodes("cmaes", lengths=[3], env_steps=[15], phase="eval", candidate=-1)
    df = pd.concat([d, d_eval, c_cand, c_mean], ignore_index=True)
    paper = A.select_episodes(df, "paper")
    assert sorted(paper["length"]) == [3, 10, 20]  # DDPG training + CMA-ES mean
    assert sorted(A.select_episodes(df, "train")["length"]) == [7, 8, 10, 20]
    assert sorted(A.select_episodes(df, "eval")["length"]) == [3, 5]
    with pytest.raises(A.AnalysisError):
        A.select_episodes(df, "best")


# -- statistics -----------------------------------------------------------------------------------


def test_statistics_hand_computed():
    x = np.array([1, 2, 3, 4, 5, 6, 7, 100.0])
    assert A.statistic(x, "mean") == pytest.approx(16.0)
    assert A.statistic(x, "median") == pytest.approx(4.5)
    assert A.statistic(x, "iqm") == pytest.approx(4.5)  # drop 2 at each end: mean(3, 4, 5, 6)
    assert A.statistic(np.arange(1, 11.0), "iqm") == pytest.approx(5.5)  # mean(3..8)
    with pytest.raises(A.AnalysisError):
        A.statistic(x, "mode")


def test_run_curves_step_function_and_unequal_lengths():
    # run 0: episodes end at 10 (len 10) and 30 (len 20); run 1 at 5, 15, 40 (len 5, 10, 25)
    df = pd.concat([episodes(seed=0, lengths=[10, 20]), episodes(seed=1, lengths=[5, 10, 25])], ignore_index=True)
    grid = np.array([0, 5, 10, 20, 30, 35, 40])
    c = A.run_curves(df, "length", grid=grid)
    r0 = c[c["seed"] == 0]["value"].to_numpy()
    r1 = c[c["seed"] == 1]["value"].to_numpy()
    np.testing.assert_array_equal(r0, [np.nan, np.nan, 10, 10, 20, np.nan, np.nan])  # NaN before the first episode and past 30
    np.testing.assert_array_equal(r1, [np.nan, 5, 5, 10, 10, 10, 25])
    agg = A.aggregate_curves(c, "mean", n_resamples=200, seed=1)
    np.testing.assert_array_equal(agg["n"], [0, 1, 2, 2, 2, 1, 1])
    np.testing.assert_allclose(agg["value"], [np.nan, 5, 7.5, 10, 15, 10, 25])
    assert agg["lo"].iloc[[0, 1, 5, 6]].isna().all()  # no CI from fewer than 2 runs
    two = agg[agg["n"] == 2]
    assert (two["lo"] <= two["value"]).all() and (two["value"] <= two["hi"]).all()
    assert two["lo"].iloc[1] == 10 and two["hi"].iloc[1] == 10  # both runs at 10: a degenerate interval
    assert two["lo"].iloc[0] >= 5 and two["hi"].iloc[0] <= 10


def test_aggregate_median_iqm_and_seeded_bootstrap():
    runs = [episodes(seed=s, lengths=[v], env_steps=[10]) for s, v in enumerate([1, 2, 3, 4, 5, 6, 7, 100])]
    c = A.run_curves(pd.concat(runs, ignore_index=True), "length", grid=np.array([10]))
    assert A.aggregate_curves(c, "median")["value"].iloc[0] == pytest.approx(4.5)
    assert A.aggregate_curves(c, "iqm")["value"].iloc[0] == pytest.approx(4.5)
    assert A.aggregate_curves(c, "mean")["value"].iloc[0] == pytest.approx(16.0)
    a1 = A.aggregate_curves(c, "mean", n_resamples=300, seed=7)
    a2 = A.aggregate_curves(c, "mean", n_resamples=300, seed=7)
    a3 = A.aggregate_curves(c, "mean", n_resamples=300, seed=8)
    assert a1["lo"].iloc[0] == a2["lo"].iloc[0] and a1["hi"].iloc[0] == a2["hi"].iloc[0]
    assert (a1["lo"].iloc[0], a1["hi"].iloc[0]) != (a3["lo"].iloc[0], a3["hi"].iloc[0])
    assert a1["lo"].iloc[0] < 16 < a1["hi"].iloc[0]


def test_pooled_view_sorts_cuts_and_smooths():
    # run 0 ends at 30, run 1 at 40: the pooled sequence is cut at 30
    df = pd.concat([episodes(seed=0, lengths=[10, 20]), episodes(seed=1, lengths=[5, 10, 25])], ignore_index=True)
    p = A.pooled_curve(df, "length", window=2)
    np.testing.assert_array_equal(p["env_steps"], [5, 10, 15, 30])
    np.testing.assert_array_equal(p["raw"], [5, 10, 10, 20])
    np.testing.assert_allclose(p["value"], [5, 7.5, 10, 15])  # trailing mean over 2 episodes
    assert (p["n_runs"] == 2).all()
    with pytest.raises(A.AnalysisError):
        A.pooled_curve(df, window=0)


# -- sample complexity ----------------------------------------------------------------------------


def test_stay_rule_defaults_validation_and_wording():
    rule = A.StayRule()
    assert (rule.threshold, rule.min_after, rule.stay_frac, rule.stay_window) == (200, 5, 0.5, 20)
    assert rule.need == 20 and rule == A.StayRule(200.0, 5, 0.5, 20)
    assert isinstance(A.StayRule(threshold=150).threshold, float) and isinstance(A.StayRule(min_after=3.0).min_after, int)
    with pytest.raises(dataclasses.FrozenInstanceError):
        rule.threshold = 100  # frozen: one rule, passed around, never changed
    for bad, msg in [(dict(threshold=0), "threshold must be a positive number of steps, got 0"),
                     (dict(min_after=0), "min_after must be at least 1, got 0"),
                     (dict(stay_window=0), "stay window must be at least 1 episode, got 0"),
                     (dict(stay_frac=0.0), r"stay fraction must be in \(0, 1\], got 0.0"),
                     (dict(stay_frac=1.5), r"stay fraction must be in \(0, 1\], got 1.5")]:  # fmt: skip
        with pytest.raises(A.AnalysisError, match=msg):
            A.StayRule(**bad)
    assert rule.describe() == "at least half of every 20 consecutive chosen episodes <= 200 steps, over >= 20 episodes to the end"
    assert rule.describe(short=True) == "half of every 20 episodes"
    assert rule.describe(to_end=False) == "at least half of every 20 consecutive chosen episodes <= 200 steps, over >= 20 episodes"
    strict = rule.strict()
    assert strict == A.StayRule(stay_window=1, stay_frac=1.0) and strict.need == 5
    assert strict.describe() == "every chosen episode <= 200 steps, over >= 5 episodes to the end"
    assert strict.describe(short=True) == "every episode"
    assert A.StayRule(threshold=150, stay_frac=0.75, stay_window=4).describe() == (
        "at least 75% of every 4 consecutive chosen episodes <= 150 steps, over >= 5 episodes to the end")


def test_stay_rule_gives_the_old_keyword_calls_stay_index():
    # the expected indices are what the former call form, stay_index(L, threshold, min_after, stay_frac,
    # stay_window) with these keywords, returned on this series (before StayRule replaced it)
    L = [999] * 5 + [150, 999, 120, 180, 999, 999, 130] * 4 + [100, 210, 190, 999] * 7 + [160] * 5
    cases = [(dict(), 5), (dict(stay_window=1, stay_frac=1.0), 61), (dict(min_after=4, stay_window=4, stay_frac=0.5), 5),
             (dict(min_after=1, stay_window=4, stay_frac=0.75), 59), (dict(threshold=180), None),
             (dict(threshold=200.0, min_after=30, stay_window=10, stay_frac=0.4), 5),
             (dict(threshold=150, stay_window=1, stay_frac=1.0, min_after=3), None),
             (dict(threshold=180, stay_window=1, stay_frac=1.0), 61), (dict(threshold=220, stay_window=8, stay_frac=0.7, min_after=10), 32)]  # fmt: skip
    for kw, want in cases:
        assert A.stay_index(L, A.StayRule(**kw)) == want, kw
    assert A.stay_index(L) == A.stay_index(L, A.StayRule()) == 5  # the default rule


def test_stay_index_strict_rule():
    strict = A.StayRule(threshold=200).strict()
    L = [999, 150, 999, 150, 100, 120, 90, 80]
    assert A.stay_index(L, replace(strict, min_after=5)) == 3  # from index 3 on: 5 episodes, all <= 200
    assert A.stay_index(L, replace(strict, min_after=6)) is None  # the final stretch has only 5
    assert A.stay_index([], strict) is None
    assert A.stay_index([200, 200], replace(strict, min_after=2)) == 0  # "at or under"
    assert A.stay_index([999, 100, 100, 100, 999], replace(strict, min_after=2)) is None  # the last one fails


def test_stay_index_window_rule():
    # windows of 4, at least half within 200: isolated failures do not break a stretch
    L = [999, 999, 999, 100, 999, 100, 100, 999, 100, 100, 999, 100]
    #    0    1    2    3    4    5    6    7    8    9    10   11
    # window starts 0..8; window 0 = [999, 999, 999, 100] has 1 ok < 2: bad; window 1 = [999, 999, 100, 999]: bad;
    # window 2 = [999, 100, 999, 100]: good, and so are 3..8 -> the first ok episode at or after 2 is 3
    assert A.stay_index(L, A.StayRule(min_after=4, stay_window=4, stay_frac=0.5)) == 3
    # the strict rule sees the failure at index 10 and starts after it
    assert A.stay_index(L, A.StayRule(min_after=1, stay_window=1, stay_frac=1.0)) == 11
    # two failures in a row at the end: the last window [100, 100, 999, 999] is still half within: good
    assert A.stay_index([100] * 6 + [999, 999], A.StayRule(min_after=4, stay_window=4, stay_frac=0.5)) == 0
    # three in a row: the last window [100, 999, 999, 999] has 1 of 4: no stay
    assert A.stay_index([100] * 6 + [999, 999, 999], A.StayRule(min_after=4, stay_window=4, stay_frac=0.5)) is None
    # the stretch must hold at least max(min_after, stay_window) episodes
    assert A.stay_index([100] * 5, A.StayRule(min_after=1, stay_window=6)) is None
    assert A.stay_index([100] * 6, A.StayRule(min_after=1, stay_window=6)) == 0
    # and the stay time is counted at an episode that is itself within the threshold
    assert A.stay_index([999, 100, 100, 100], A.StayRule(min_after=1, stay_window=4, stay_frac=0.75)) is None
    assert A.stay_index([999, 100, 100, 100, 100], A.StayRule(min_after=1, stay_window=4, stay_frac=0.75)) == 1


def _first_success_config(label_algo="ddpg"):
    # four runs: first success at 100, 200, 400; one never (censored at its end, 300)
    runs = [
        episodes(seed=0, lengths=[999, 100], env_steps=[50, 100], goal=[False, True]),
        episodes(seed=1, lengths=[999, 100], env_steps=[150, 200], goal=[False, True]),
        episodes(seed=2, lengths=[999, 999], env_steps=[150, 300], goal=[False, False]),
        episodes(seed=3, lengths=[999, 100], env_steps=[350, 400], goal=[False, True]),
    ]
    return pd.concat(runs, ignore_index=True)


def test_sample_complexity_censors_runs_that_never_get_there():
    sc = A.sample_complexity(_first_success_config(), stay=A.StayRule(min_after=1))
    np.testing.assert_array_equal(sc["first_success"], [100, 200, 300, 400])
    np.testing.assert_array_equal(sc["first_success_observed"], [True, True, False, True])
    assert len(sc) == 4  # the censored run is kept


def test_sample_complexity_table_kaplan_meier_hand_computed():
    sc = A.sample_complexity(_first_success_config(), stay=A.StayRule(min_after=1))
    t = A.sample_complexity_table(sc, "first_success", n_resamples=200)
    row = t.iloc[0]
    assert row["n"] == 4 and row["n_reached"] == 3
    assert row["frac_reached"] == pytest.approx(0.75)
    # KM: S(100) = 3/4, S(200) = 3/4 * 2/3 = 1/2, censored at 300, S(400) = 1/2 * 0/1 = 0
    assert row["km_final"] == pytest.approx(1.0)
    assert row["median"] == 200  # smallest t with F(t) >= 1/2
    assert row["q25"] == 100 and row["q75"] == 400
    assert row["median_lo"] <= 200 <= row["median_hi"]
    km = A.kaplan_meier(sc["first_success"], sc["first_success_observed"])
    assert km.at(99) == 0 and km.at(100) == pytest.approx(0.25) and km.at(250) == pytest.approx(0.5)


def test_km_median_not_reached_when_fewer_than_half_get_there():
    t = np.array([100.0, 500, 500, 500])
    obs = np.array([True, False, False, False])
    med, lo, hi = A.km_median_ci(t, obs, n_resamples=300, seed=0)
    assert math.isnan(med)
    assert hi == math.inf
    assert A.km_quantile(t, obs, 0.25) == 100
    # no event at all
    km = A.kaplan_meier(t, np.zeros(4, bool))
    assert km.n_events == 0 and km.at(1000) == 0.0 and math.isnan(km.quantile(0.5))


def test_probability_of_improvement_and_mann_whitney():
    x = np.array([1.0, 2.0, np.inf])
    y = np.array([2.0, np.inf, np.inf])
    # pairs: 1<2, 1<inf, 1<inf, 2=2, 2<inf, 2<inf, inf>2, inf=inf, inf=inf -> (5 + 3 * 0.5) / 9
    assert A.probability_of_improvement(x, y) == pytest.approx(6.5 / 9)
    u = stats.mannwhitneyu(x, y).statistic  # U of x: pairs where x > y, ties half
    assert A.probability_of_improvement(x, y) == pytest.approx(1 - u / 9)
    assert A.mann_whitney_p(np.full(3, np.inf), np.full(4, np.inf)) == 1.0
    assert A.mann_whitney_p([1, 2, 3, 4, 5], [6, 7, 8, 9, 10]) < 0.05


def _ending_at(run: pd.DataFrame, end: int) -> pd.DataFrame:
    """``run`` plus one episode of the other phase (not chosen by the paper view) at ``end``: the run's end."""
    extra = run.iloc[[-1]].copy()
    extra["phase"] = "eval" if run["phase"].iloc[0] == "train" else "train"
    extra["candidate"] = 0 if run["algo"].iloc[0] == "cmaes" else -1
    extra["env_steps"], extra["length"], extra["reached_goal"], extra["episode"] = end, 999, False, len(run)
    return pd.concat([run, extra], ignore_index=True)


def test_compare_configs_censored_are_worst_and_ratio_of_medians():
    fast = [episodes(seed=s, lengths=[999, 100], env_steps=[t - 100, t], goal=[False, True]) for s, t in enumerate([100, 200, 300])]
    slow = [episodes("cmaes", seed=s, lengths=[999, 100], env_steps=[t - 100, t], goal=[False, True], phase="eval")
            for s, t in enumerate([1000, 2000])]
    never = episodes("cmaes", seed=9, lengths=[999], env_steps=[150], goal=[False], phase="eval")  # censored at 150 < every time
    df = pd.concat(fast + slow + [never], ignore_index=True)
    sc = A.sample_complexity(df, stay=A.StayRule(min_after=1))
    row = A.compare_configs(sc, "first_success", common_horizon=False).iloc[0]
    assert (row["a"], row["b"]) == ("DDPG x1 5x5", "CMA-ES 5x5")
    assert row["p_a_better"] == pytest.approx(1.0)  # the censored run at 150 still counts as slower than 100..300
    # KM for CMA-ES: censored at 150 leaves 2 at risk, S(1000) = 1/2 -> median 1000
    assert row["median_a"] == 200 and row["median_b"] == 1000
    assert row["ratio"] == pytest.approx(5.0)


def test_compare_configs_common_horizon():
    # A: events at 100, 200 and one run that never gets there; every A run ends at 500.
    # B: events at 1000, 2000, one never; every B run ends at 3000 (a larger budget).
    a = [_ending_at(episodes(seed=s, lengths=[100], env_steps=[t], goal=[True]), 500) for s, t in enumerate([100, 200])]
    a += [_ending_at(episodes(seed=2, lengths=[999], env_steps=[400], goal=[False]), 500)]
    b = [_ending_at(episodes("cmaes", seed=s, lengths=[100], env_steps=[t], goal=[True], phase="eval"), 3000) for s, t in enumerate([1000, 2000])]
    b += [_ending_at(episodes("cmaes", seed=2, lengths=[999], env_steps=[2500], goal=[False], phase="eval"), 3000)]
    sc = A.sample_complexity(pd.concat(a + b, ignore_index=True), stay=A.StayRule(min_after=1))
    free = A.compare_configs(sc, "first_success", common_horizon=False).iloc[0]
    assert free["p_a_better"] == pytest.approx(6.5 / 9)  # A's censored run loses to B's 1000 and 2000
    same = A.compare_configs(sc, "first_success").iloc[0]
    assert same["horizon"] == 500
    assert same["p_a_better"] == pytest.approx(7.5 / 9)  # within 500 interactions B never got there: ties


# -- outcomes -------------------------------------------------------------------------------------


def test_outcome_labels_on_hand_made_logs():
    runs = [
        episodes(seed=0, lengths=[999, 400, 150, 120, 100]),  # stays
        episodes(seed=1, lengths=[999, 150, 120, 100, 999, 999, 999]),  # 3 in a row under 200, then lost it
        episodes(seed=2, lengths=[999, 999, 999, 999, 999], saturated=0.97, abs_action=1.0),  # pinned at +-1
        episodes(seed=3, lengths=[999, 999, 999, 999, 999], abs_action=0.01),  # does not move
        episodes(seed=4, lengths=[999, 700, 999, 650, 999]),  # reached the goal, never within 200
        episodes(seed=5, lengths=[999, 999, 999, 999, 999]),  # never
        episodes(seed=6, lengths=[999, 150, 120, 100, 999, 999], saturated=0.95),  # learned, collapsed into saturation
    ]
    df = pd.concat(runs, ignore_index=True)
    o = A.outcome_labels(df, stay=A.StayRule(min_after=3).strict())  # strict: 3 in a row
    got = dict(zip(o["seed"], o["outcome"]))
    assert got == {0: A.STAYED, 1: A.COLLAPSED, 2: A.STUCK, 3: A.STUCK, 4: A.REACHED, 5: A.NEVER, 6: A.COLLAPSED}
    # windows of 4, half within 200: every window of [999, 999, 150, 120, 999, 100, 100] is good, so it
    # stays from index 2 (strict, 3 in a row: never learned); [999, 150, 120, 100, 999, 999, 999] has a
    # good stretch from index 1 to 5, but its last window [100, 999, 999, 999] is bad: collapsed
    df2 = pd.concat([episodes(seed=0, lengths=[999, 999, 150, 120, 999, 100, 100]), runs[1]], ignore_index=True)
    o2 = A.outcome_labels(df2, stay=A.StayRule(min_after=1, stay_window=4, stay_frac=0.5))
    assert dict(zip(o2["seed"], o2["outcome"])) == {0: A.STAYED, 1: A.COLLAPSED}
    o2 = A.outcome_labels(df2, stay=A.StayRule(min_after=3).strict())
    assert dict(zip(o2["seed"], o2["outcome"])) == {0: A.REACHED, 1: A.COLLAPSED}
    counts = A.outcome_counts(o)
    assert counts.loc["DDPG x1 5x5", A.STUCK] == 2 and counts.loc["DDPG x1 5x5", A.COLLAPSED] == 2 and counts.loc["DDPG x1 5x5", "total"] == 7
    assert list(counts.columns[:-1]) == list(A.OUTCOMES)


# -- the paper's claims ---------------------------------------------------------------------------


def _stay_runs(algo, mb, size, waits, best=100, phase="train", seed0=0, step=999, tail=6, after=(), end=None):
    """Runs that stay under 200 after ``wait`` long episodes (stay time = wait * step + best), unless
    ``after`` (lengths appended after the ``tail`` good episodes) breaks it; each ends at ``end`` (default
    :data:`BUDGET`)."""
    out = []
    for i, w in enumerate(waits):
        lengths = [999] * w + [best] * tail + list(after)
        env_steps = np.cumsum([step] * w + [best] * tail + [step] * len(after))
        run = episodes(algo, seed=seed0 + i, lengths=lengths, env_steps=env_steps, phase=phase, minibatches=mb, size=size, candidate=-1)
        out.append(_ending_at(run, BUDGET if end is None else end))
    return out


BUDGET = 4_000_000  # every synthetic run ends here (equal budgets, as in a real sweep)


def claims_df(*, d1=(1, 2, 3, 4, 5), d4=(0, 0, 1, 1, 0), d20=(1, 2, 3, 4, 5), c5=(20, 30, 40, 60, 80), c20=(40, 60, 80, 100, 150),
              c_best=90, d_best=100):
    parts = []
    parts += _stay_runs("ddpg", 1, "5x5", d1, best=d_best)
    if d4 is not None:
        parts += _stay_runs("ddpg", 4, "5x5", d4, best=d_best)
    if d20 is not None:
        parts += _stay_runs("ddpg", 1, "20x10", d20, best=d_best)
    if c5 is not None:
        parts += _stay_runs("cmaes", 0, "5x5", c5, best=c_best, phase="eval", step=15000)
    if c20 is not None:
        parts += _stay_runs("cmaes", 0, "20x10", c20, best=c_best, phase="eval", step=20000)
    return pd.concat(parts, ignore_index=True)


def _evaluate(df, gen=None, memory=False, **kw) -> list:
    o = A.Options(stay=A.StayRule().strict(), **kw)  # strict rule: hand-made tails of 6 episodes
    df = A.with_labels(df)
    return S.evaluate(paper2016.STUDY, S.Evidence(A.sample_complexity(df, o.episodes, o.stay), df, o, gen, memory=memory))


def _verdicts(df, gen=None, **kw):
    t = report.claims_table(_evaluate(df, gen, **kw))
    return dict(zip(t["claim"], t["verdict"])), t


def _findings(df, gen=None, **kw) -> dict:
    """Each claim's Finding (verdict, why, numbers) by claim id."""
    return {r.claim.id: r.finding for r in _evaluate(df, gen, **kw)}


def test_claims_follow_the_data():
    df = claims_df(c_best=95, d_best=100)
    v, t = _verdicts(df)
    f = _findings(df)
    # DDPG stays at 1,099..5,095 interactions, CMA-ES at 300k..1.2M: PoI = 1, p = 2/252 = 0.008 (exact
    # Mann-Whitney, no ties); KM IQR (q75 - q25: the 4th run minus the 2nd) 1,998 vs 900,095 - 450,095 = 450,000
    assert v[1] == S.SUPPORTED
    n1 = f[1].numbers
    assert n1["poi"] == 1.0 and n1["p"] == pytest.approx(2 / 252, rel=1e-9)
    assert (n1["iqr_a"], n1["iqr_b"]) == (1998, 450_000) and not n1["iqr_a_lower"] and not n1["iqr_b_lower"]
    assert "MWU p=0.008" in t.loc[t["claim"] == 1, "statistic"].iloc[0] and "KM IQR 1,998 vs 450,000" in t.loc[t["claim"] == 1, "statistic"].iloc[0]
    # x4 stays at 100, 100, 1,099, 1,099, 100 vs x1 1,099..5,095: PoI = 24/25, p = 0.018 < 0.05 (ties: the normal approximation)
    assert v[3] == S.SUPPORTED
    assert "PoI(x4<x1)=0.96" in t.loc[t["claim"] == 3, "statistic"].iloc[0]
    assert f[3].numbers["poi"] == pytest.approx(24 / 25) and f[3].numbers["p"] == pytest.approx(0.0185, abs=5e-4)
    assert set(t.columns) >= {"claim", "verdict", "statistic", "n", "explanation"}
    assert all(isinstance(s, str) and s for s in t["explanation"])
    assert "DDPG x1 5x5: 5" in t.loc[t["claim"] == 1, "n"].iloc[0]


def test_claim_verdicts_flip_with_the_data():
    # CMA-ES faster than DDPG -> claim 1 not supported
    v, _ = _verdicts(claims_df(d1=(300, 310, 320, 330, 340), c5=(1, 1, 2, 2, 3)))
    assert v[1] == S.NOT_SUPPORTED
    # x4 clearly faster (all 5 before every x1 run) -> claim 3 supported
    v, _ = _verdicts(claims_df(d4=(0, 0, 0, 0, 0), d1=(5, 6, 7, 8, 9)))
    assert v[3] == S.SUPPORTED
    # CMA-ES 20x10 clearly slower than 5x5 -> claim 5 supported (memory: known n^2)
    v, _ = _verdicts(claims_df(c5=(1, 2, 3, 4, 5), c20=(20, 30, 40, 50, 60)))
    assert v[5] == S.SUPPORTED
    # claim 2: CMA-ES's best episodes shorter in every run -> significant -> not supported; equal -> not supported
    v, t = _verdicts(claims_df(c_best=80, d_best=100))
    assert v[2] == S.NOT_SUPPORTED and "significantly" in t.loc[t["claim"] == 2, "explanation"].iloc[0]
    v, _ = _verdicts(claims_df(c_best=100, d_best=100))
    assert v[2] == S.NOT_SUPPORTED


def test_claim_2_supported_when_slightly_better_not_significantly():
    df = claims_df()
    # make the per-run best lengths overlap: CMA-ES 90..130, DDPG 100..140
    for s, (cb, db) in enumerate(zip([90, 125, 95, 130, 100], [100, 140, 105, 110, 135])):
        df.loc[(df["algo"] == "cmaes") & (df["size"] == "5x5") & (df["seed"] == s) & (df["length"] < 999), "length"] = cb
        df.loc[(df["algo"] == "ddpg") & (df["minibatches"] == 1) & (df["size"] == "5x5") & (df["seed"] == s) & (df["length"] < 999), "length"] = db
    v, t = _verdicts(df)
    assert v[2] == S.SUPPORTED, t.loc[t["claim"] == 2, "statistic"].iloc[0]


def test_claim_4_needs_no_ddpg_change_and_a_worse_cmaes_20x10():
    base = claims_df(c20=None)
    stable5 = _stay_runs("cmaes", 0, "5x5", (1, 2, 3, 4, 5), best=90, phase="eval", step=15000, tail=40)
    wobbly20 = _stay_runs("cmaes", 0, "20x10", (1, 2, 3, 4, 5), best=90, phase="eval", step=20000, tail=5, after=[999, 90] * 20)
    df = pd.concat([base[base["algo"] == "ddpg"]] + stable5 + wobbly20, ignore_index=True)
    v, t = _verdicts(df)
    assert v[4] == S.SUPPORTED, t.loc[t["claim"] == 4, "explanation"].iloc[0]
    # DDPG 20x10 much slower than 5x5 -> "changes nothing" fails
    slow20 = _stay_runs("ddpg", 1, "20x10", (50, 60, 70, 80, 90))
    df2 = pd.concat([df[~((df["algo"] == "ddpg") & (df["size"] == "20x10"))]] + slow20, ignore_index=True)
    v, t = _verdicts(df2)
    assert v[4] == S.NOT_SUPPORTED and "significantly changes DDPG" in t.loc[t["claim"] == 4, "explanation"].iloc[0]


def test_claim_1_less_variance_decides_when_ddpg_is_significantly_faster():
    """DDPG significantly faster (PoI = 1, the same p) in every case; only the spread of its runs changes.
    CMA-ES stays at 600k..660k (KM IQR 30,000)."""
    c5 = (40, 41, 42, 43, 44)
    tight, wide = _findings(claims_df(d1=(1, 2, 3, 4, 5), c5=c5))[1], _findings(claims_df(d1=(1, 2, 100, 200, 300), c5=c5))[1]
    for f in (tight, wide):
        assert f.numbers["poi"] == 1.0 and f.numbers["p"] < 0.05 and f.numbers["iqr_b"] == 30_000 and not f.numbers["iqr_b_lower"]
    assert tight.numbers["iqr_a"] == 1998 and (tight.verdict, tight.why) == (S.SUPPORTED, ("supported",))
    # q25 at 2,098, q75 at 200 * 999 + 100 = 199,900: the DDPG runs spread more than CMA-ES's
    assert wide.numbers["iqr_a"] == 197_802 and (wide.verdict, wide.why) == (S.NOT_SUPPORTED, ("spreads more",))
    v, t = _verdicts(claims_df(d1=(1, 2, 100, 200, 300), c5=c5))
    assert v[1] == S.NOT_SUPPORTED and "its runs do not spread less than CMA-ES's" in t.loc[t["claim"] == 1, "explanation"].iloc[0]


def test_claim_1_spread_unknown_when_an_unreached_quartile_cannot_decide():
    """CMA-ES: 3 of 5 runs stay (at 300k, 375k, 450k), 2 never do, all end at 500k: its q75 is not
    reached, so its IQR is only bounded below, by 500,000 - q25 (375,090) = 124,910.  DDPG is
    significantly faster in both cases (PoI = 1); a DDPG IQR under that bound still decides (less
    variance), one over it does not (spread unknown, not "spreads more")."""
    end = 500_000
    cmaes = _stay_runs("cmaes", 0, "5x5", (20, 25, 30), best=90, phase="eval", step=15000, end=end)
    cmaes += _stay_runs("cmaes", 0, "5x5", (20, 25), best=90, phase="eval", step=15000, seed0=3, after=[999], end=end)  # never stay

    def claim1(d1):
        ddpg = _stay_runs("ddpg", 1, "5x5", d1, end=end)
        return _findings(pd.concat(ddpg + cmaes, ignore_index=True))[1]

    tight, wide = claim1((1, 2, 3, 4, 5)), claim1((1, 2, 3, 200, 250))
    for f in (tight, wide):
        assert f.numbers["poi"] == 1.0 and f.numbers["p"] < 0.05 and f.numbers["iqr_b_lower"] and f.numbers["iqr_b"] == 124_910
    assert tight.numbers["iqr_a"] == 1998 and (tight.verdict, tight.why) == (S.SUPPORTED, ("supported",))
    assert wide.numbers["iqr_a"] == 199_900 - 2098 and not wide.numbers["iqr_a_lower"]
    assert (wide.verdict, wide.why) == (S.INCONCLUSIVE, ("spread unknown",))


def _claim4_df(c5_after, c20_after, c5=(1, 2, 3, 4, 5), c20=(1, 2, 3, 4, 5)):
    """DDPG 5x5 and 20x10 alike (no change: p = 1); CMA-ES runs that stay at ``wait * 15,000`` (5x5) and
    ``wait * 20,000`` (20x10) and go on with the lengths ``*_after``, all under 200 (so they still stay)."""
    base = claims_df(c5=None, c20=None)
    parts = _stay_runs("cmaes", 0, "5x5", c5, best=90, phase="eval", step=15000, tail=5, after=c5_after)
    parts += _stay_runs("cmaes", 0, "20x10", c20, best=90, phase="eval", step=20000, tail=5, after=c20_after)
    return pd.concat([base] + parts, ignore_index=True)


def test_claim_4_cmaes_20x10_must_be_later_and_less_stable():
    """Each condition of claim 4's CMA-ES half flips the verdict alone.  Stability: the SD of the last
    quarter of the lengths, 0 for a run that goes on at 90 steps, ~50 for one alternating 190 and 90."""
    steady, wobbly = [90] * 40, [190, 90] * 20
    # 20x10 later (PoI(5x5<20x10) = 0.66, waits 1..5 at 15k vs 20k steps each) and less stable -> supported
    f = _findings(_claim4_df(steady, wobbly))[4]
    assert (f.verdict, f.why) == (S.SUPPORTED, ("supported",)), f.why
    assert f.numbers["poi_c"] == pytest.approx(0.66) and f.numbers["poi_s"] == 1.0 and f.numbers["p_d"] == 1.0
    # the median run's last quarter: 12 of its 48 lengths, six 190s and six 90s: SD = 50 * sqrt(12 / 11)
    assert f.numbers["sd5"] == 0.0 and f.numbers["sd20"] == pytest.approx(50 * math.sqrt(12 / 11))
    # the same, but 5x5 the wobbly one: only "less stable" fails
    f = _findings(_claim4_df(wobbly, steady))[4]
    assert (f.verdict, f.why) == (S.NOT_SUPPORTED, ("cmaes not less stable",)) and f.numbers["poi_c"] == pytest.approx(0.66)
    assert f.numbers["poi_s"] == 0.0
    # as the first, but 20x10 converging first (5x5 waits 5..9): only "later" fails
    f = _findings(_claim4_df(steady, wobbly, c5=(5, 6, 7, 8, 9)))[4]
    assert (f.verdict, f.why) == (S.NOT_SUPPORTED, ("cmaes not later",)) and f.numbers["poi_c"] < 0.5 and f.numbers["poi_s"] == 1.0
    v, t = _verdicts(_claim4_df(steady, wobbly, c5=(5, 6, 7, 8, 9)))
    assert v[4] == S.NOT_SUPPORTED and t.loc[t["claim"] == 4, "explanation"].iloc[0] == "CMA-ES 20x10 does not converge later than 5x5"
    v, t = _verdicts(_claim4_df(wobbly, steady))
    assert t.loc[t["claim"] == 4, "explanation"].iloc[0] == "CMA-ES 20x10 is not less stable on the long run than 5x5"


def test_claim_5_not_later_and_not_quadratic(monkeypatch):
    # CMA-ES 20x10 converging before 5x5 -> "not later" (the reverse is supported: test_claim_verdicts_flip_with_the_data)
    f = _findings(claims_df(c5=(20, 30, 40, 50, 60), c20=(1, 2, 3, 4, 5)))[5]
    assert (f.verdict, f.why) == (S.NOT_SUPPORTED, ("not later",)) and f.numbers["poi"] < 0.5
    # measured memory: the same runs (20x10 significantly later) are supported with quadratic memory, not with linear
    later = claims_df(c5=(1, 2, 3, 4, 5), c20=(20, 30, 40, 50, 60))
    monkeypatch.setattr(paper2016, "cmaes_memory_bytes", lambda n: 8 * n * n + 10_000)
    f = _findings(later, memory=True)[5]
    assert (f.verdict, f.why, f.form) == (S.SUPPORTED, ("supported",), "measured") and f.numbers["slope"] > 1.8
    assert (f.numbers["size_lo"], f.numbers["size_hi"]) == (281, 1000)
    monkeypatch.setattr(paper2016, "cmaes_memory_bytes", lambda n: 8_000 * n)
    f = _findings(later, memory=True)[5]
    assert (f.verdict, f.why) == (S.NOT_SUPPORTED, ("not quadratic",)) and f.numbers["slope"] == pytest.approx(1.0)
    v, t = _verdicts(later, memory=True)
    assert v[5] == S.NOT_SUPPORTED and t.loc[t["claim"] == 5, "explanation"].iloc[0] == "measured memory does not grow quadratically (slope 1.00)"


def test_claims_inconclusive_when_thin_or_missing():
    v, t = _verdicts(claims_df(d4=(0, 0, 1), c20=None))
    assert v[3] == S.INCONCLUSIVE  # 3 runs < 5
    assert "3 runs" in t.loc[t["claim"] == 3, "explanation"].iloc[0]
    assert v[4] == S.INCONCLUSIVE and v[5] == S.INCONCLUSIVE  # CMA-ES 20x10 missing
    assert "CMA-ES 20x10 missing" in t.loc[t["claim"] == 5, "explanation"].iloc[0]
    assert v[1] != S.INCONCLUSIVE  # what it needs is there


def test_claim_5_memory_measurement_is_quadratic():
    small, big = paper2016.cmaes_memory_bytes(281), paper2016.cmaes_memory_bytes(1000)
    slope = math.log(big / small) / math.log(1000 / 281)
    assert 1.7 < slope < 2.3
    assert big > 8 * 1000 * 1000  # at least the covariance matrix


def _gen_table(d1=(1.0, 0.98, 0.99, 1.0, 0.97), c5=(0.5, 0.6, 0.4, 0.55, 0.7), d20=None, c20=None):
    """A per-run generalization table (as acvsdps.analysis.generalization.policy_generalization) for the runs of
    claims_df: success fractions per seed; mean_length = 999 - 900 * success (more success, fewer steps)."""
    rows = []
    for algo, mb, size, vals in (("ddpg", 1, "5x5", d1), ("cmaes", 0, "5x5", c5), ("ddpg", 1, "20x10", d20), ("cmaes", 0, "20x10", c20)):
        for seed, x in enumerate(vals or ()):
            rows.append({"algo": algo, "minibatches": mb, "size": size, "protocol": "paper", "env": "mountaincar", "cfg": f"{algo}{mb}{size}",
                         "seed": seed, "n_starts": 315, "success_frac": x, "mean_length": 999 - 900 * x})
    t = pd.DataFrame(rows)
    t.attrs["grid"] = {"n_pos": 21, "n_vel": 15}
    return t


def test_claim_6_follows_the_generalization_of_the_final_policies():
    df = claims_df()
    # DDPG reaches the goal from (nearly) every start, CMA-ES from about half: PoI = 1, p = 0.012 (two DDPG
    # runs tie at 1.0: the normal approximation, not the exact 2/252 = 0.008 of untied samples)
    v, t = _verdicts(df, gen=_gen_table())
    row = t[t["claim"] == 6].iloc[0]
    assert v[6] == S.SUPPORTED, row["explanation"]
    n6 = _findings(df, gen=_gen_table())[6].numbers
    assert n6["poi"] == 1.0 and n6["p"] == pytest.approx(0.0119, abs=5e-4) and "MWU p=0.012" in row["statistic"]
    assert "PoI(DDPG>CMA-ES)=1.00" in row["statistic"] and "315 starts (21 x 15)" in row["statistic"]
    assert "median DDPG x1 5x5 99%" in row["statistic"] and "2/5 from every start" in row["statistic"]
    # reversed: CMA-ES's policies generalise significantly better -> not supported, and it says so
    v, t = _verdicts(df, gen=_gen_table(d1=(0.5, 0.6, 0.4, 0.55, 0.7), c5=(1.0, 0.98, 0.99, 1.0, 0.97)))
    assert v[6] == S.NOT_SUPPORTED and "CMA-ES's final policies reach the goal from significantly more" in t.loc[t["claim"] == 6, "explanation"].iloc[0]
    # DDPG slightly better, overlapping: not significantly -> not supported; all equal -> not better
    v, t = _verdicts(df, gen=_gen_table(d1=(0.9, 0.7, 0.85, 0.6, 0.95), c5=(0.8, 0.65, 0.9, 0.55, 0.75)))
    assert v[6] == S.NOT_SUPPORTED and "not significantly" in t.loc[t["claim"] == 6, "explanation"].iloc[0]
    v, t = _verdicts(df, gen=_gen_table(d1=(1.0,) * 5, c5=(1.0,) * 5))
    assert v[6] == S.NOT_SUPPORTED and "do not reach the goal from more" in t.loc[t["claim"] == 6, "explanation"].iloc[0]


def test_claim_6_inconclusive_when_thin_or_not_run():
    v, t = _verdicts(claims_df(d1=(1, 2, 3)), gen=_gen_table())  # 3 DDPG runs
    assert v[6] == S.INCONCLUSIVE and "3 runs" in t.loc[t["claim"] == 6, "explanation"].iloc[0]
    v, t = _verdicts(claims_df(), gen=_gen_table(d1=(1.0, 1.0, 1.0)))  # 5 runs, only 3 with a final policy
    assert v[6] == S.INCONCLUSIVE and "only 3 DDPG x1 5x5" in t.loc[t["claim"] == 6, "explanation"].iloc[0]
    v, t = _verdicts(claims_df())  # no generalization table at all
    assert v[6] == S.INCONCLUSIVE and "not run from the start grid" in t.loc[t["claim"] == 6, "explanation"].iloc[0]
    assert v[1] == S.SUPPORTED  # the other claims do not depend on it


def test_claim_6_sensitivity_variants():
    df = claims_df(d20=None)
    sc = A.sample_complexity(df, stay=A.StayRule().strict())  # the strict rule, as _verdicts
    # DDPG seeds 3, 4 never stay: the "learned" variant leaves them out
    sc.loc[(sc["label"] == "DDPG x1 5x5") & sc["seed"].isin([3, 4]), "stay_observed"] = False
    t = S.generalization_sensitivity(paper2016.STUDY, _gen_table(), sc, A.Options(stay=A.StayRule().strict()))
    assert t["variant"].tolist() == ["claim", "steps", "learned", "20x10"]
    r = t.set_index("variant")
    assert r.loc["claim", "verdict"] == S.SUPPORTED and r.loc["claim", "poi"] == 1.0
    # mean episode length: smaller is better, and DDPG's is smaller
    assert r.loc["steps", "verdict"] == S.SUPPORTED and r.loc["steps", "median_a"] == pytest.approx(999 - 900 * 0.99)
    assert r.loc["learned", "n_a"] == 3 and r.loc["learned", "n_b"] == 5
    assert r.loc["learned", "verdict"] == S.INCONCLUSIVE and r.loc["learned", "why"] == "thin" and r.loc["learned", "poi"] == 1.0
    assert r.loc["20x10", "verdict"] == S.INCONCLUSIVE and r.loc["20x10", "why"] == "missing" and r.loc["20x10", "a"] == "DDPG x1 20x10"
    # the claim's own row is the claim's verdict
    v, _ = _verdicts(df, gen=_gen_table())
    assert v[6] == r.loc["claim", "verdict"]


# -- policies -------------------------------------------------------------------------------------


@pytest.mark.parametrize("env_name", ["mountaincar", "gymnasium"])
def test_policy_map_sees_what_the_env_observes(env_name):
    """The map goes through the env's own observation (on Gymnasium's car: rounded to float32)."""
    from acvsdps.core import controller
    from acvsdps.envs.mountaincar import make_env

    rng = np.random.default_rng(0)
    params = rng.normal(size=51)
    meta = {"config": {"hidden": [5, 5], "env": env_name, "settings": {"activation": "relu", "actor_output": "linear"}},
            "final_params": params.tolist()}
    p, v, a = A.policy_map(meta, n_pos=11, n_vel=7)
    assert a.shape == (7, 11) and p[0] == -1.4 and p[-1] == 0.6 and v[0] == -0.07 and v[-1] == 0.07
    env = make_env(env_name, 1)
    env.p[:], env.v[:] = p[3], v[2]
    want = controller.forward(params, (5, 5), env.observe(), "relu", "linear")[0]
    assert a[2, 3] == pytest.approx(want, rel=1e-12, abs=1e-14)
    if env_name == "mountaincar":
        assert a[2, 3] == pytest.approx(controller.forward(params, (5, 5), [[p[3] + 0.5, v[2] * 100 / 7]], "relu", "linear")[0], rel=1e-12)
    meta["final_params"] = params[:-1].tolist()
    with pytest.raises(A.AnalysisError, match="needs 51"):
        A.policy_map(meta)


@pytest.mark.parametrize("later", [None, "tanh", "relu"])
def test_a_runs_policy_has_its_later_layers_activation(later):
    """A run's ``later_activation`` (issue 32: SB3's relu in every hidden layer) is the policy the analysis draws;
    a run logged before the setting existed has the paper's tanh there."""
    from acvsdps.core import controller

    params = np.random.default_rng(2).normal(size=controller.n_params((4, 6, 3)))
    settings = {"activation": "relu", "actor_output": "tanh", **({"later_activation": later} if later else {})}
    meta = {"config": {"hidden": [4, 6, 3], "env": "mountaincar", "settings": settings}, "final_params": params.tolist()}
    p, v, a = A.policy_map(meta, n_pos=5, n_vel=3)
    obs = np.array([[p[1] + 0.5, v[2] * 100 / 7]])  # the paper's car observes (p + 0.5, 100 v / 7)
    want = controller.forward(params, (4, 6, 3), obs, "relu", "tanh", later=later or "tanh")[0]
    other = controller.forward(params, (4, 6, 3), obs, "relu", "tanh", later="tanh" if later == "relu" else "relu")[0]
    assert a[2, 1] == pytest.approx(want, rel=1e-12) and abs(want - other) > 1e-3


def _bang_bang_params():
    """A 5x5 controller that outputs ~sign(v) (+1 at v = 0), which reaches the goal (spec §1)."""
    W1 = np.zeros((5, 2))
    W1[0] = [0, 50]
    W1[1] = [0, -50]
    b1 = np.zeros(5)
    W2 = np.zeros((5, 5))
    W2[0, 0], W2[0, 1] = 1, -1
    b2 = np.zeros(5)
    b2[0] = 0.1
    W3 = np.zeros((1, 5))
    W3[0, 0] = 100
    b3 = np.zeros(1)
    return np.concatenate([W1.ravel(), b1, W2.ravel(), b2, W3.ravel(), b3])


def test_policy_trajectory_from_the_start_state():
    meta = {"config": {"hidden": [5, 5], "env": "mountaincar", "settings": {"activation": "relu", "actor_output": "tanh"}},
            "final_params": _bang_bang_params().tolist(), "seed": 0}
    t = A.policy_trajectory(meta)
    assert (t["p"].iloc[0], t["v"].iloc[0]) == (-0.5, 0.0)
    assert t.attrs["reached_goal"] and t["p"].iloc[-1] >= 0.45
    assert t.attrs["length"] < 200 and t.attrs["length"] == len(t) - 1
    still = dict(meta, final_params=np.zeros(51).tolist())  # a = tanh(0) = 0: never gets there
    t0 = A.policy_trajectory(still)
    assert not t0.attrs["reached_goal"] and t0.attrs["length"] == 999


def test_representative_seed_is_the_median_run():
    sc = pd.DataFrame({"label": "X", "seed": [0, 1, 2, 3, 4], "stay": [500.0, 100, 300, 900, 200],
                       "stay_observed": [True, True, True, False, True]})
    # sorted: 100 (1), 200 (4), 300 (2), 500 (0), inf (3) -> index 2 -> seed 2
    assert A.representative_seed(sc, "X") == 2
    assert A.representative_seed(sc, "X", seed=3) == 3
    assert A.representative_seed(sc, "X", seed=7) is None
    assert A.representative_seed(sc, "Y") is None
    # ties among censored runs are broken by the time to first success, not by seed
    sc2 = pd.DataFrame({"label": "X", "seed": [0, 1, 2], "stay": [900.0, 900, 100], "stay_observed": [False, False, True],
                        "first_success": [800.0, 50, 10], "first_success_observed": [True, True, True]})
    assert A.representative_seed(sc2, "X") == 1  # sorted: 2 (stays at 100), 1 (censored, first success 50), 0


def test_representative_seed_among_the_runs_that_learned():
    """Fig. 1 shows what an algorithm learns: with fewer than half the runs learning, the median of all
    runs is a run that did not; ``learned_only`` takes the median of those that did."""
    sc = pd.DataFrame({"label": "X", "seed": [0, 1, 2, 3, 4], "n_episodes": 10, "stay": [900.0, 100, 900, 300, 900],
                       "stay_observed": [False, True, False, True, False], "first_success": [5.0, 1, 7, 2, 6],
                       "first_success_observed": True})
    assert A.representative_seed(sc, "X") == 0  # sorted: 1, 3, then the censored 0 (5), 4 (6), 2 (7): index 2
    assert A.representative_seed(sc, "X", learned_only=True) == 1  # among 1 (100), 3 (300): index 0
    assert A.learned_runs(sc, "X") == (2, 5) and A.learned_runs(sc, "X", "first_success") == (5, 5)
    none = sc.assign(stay_observed=False)
    assert A.representative_seed(none, "X", learned_only=True) == A.representative_seed(none, "X") == 0  # none learned: all runs
    assert A.learned_runs(none, "X") == (0, 5)
    assert A.representative_seed(sc, "X", seed=2, learned_only=True) == 2  # a chosen seed is shown as chosen


def test_wall_time_counts_a_job_once():
    metas = [
        {"config": {"algo": "ddpg", "minibatches": 1, "size": "5x5"}, "seed": s, "complete": True, "status": "complete",
         "config_id": "c", "started_at": "t0", "wall_time_s": w} for s, w in enumerate([10.0, 12.0, 11.0])
    ] + [{"config": {"algo": "ddpg", "minibatches": 1, "size": "5x5"}, "seed": 3, "complete": True, "status": "complete",
          "config_id": "c", "started_at": "t1", "wall_time_s": 5.0}]
    w = A.wall_time_table(metas)
    assert w.loc[0, "wall_time_s"] == pytest.approx(17.0) and w.loc[0, "jobs"] == 2 and w.loc[0, "runs"] == 4


def test_one_formatter_of_counts():
    """Claims, tables and the report print an unbounded value the same way (issue 8: it was "inf" in
    one place and "unbounded" in another)."""
    from acvsdps.analysis import format_count

    assert format_count(12345.4) == "12,345" and format_count(float("inf")) == "unbounded"
    assert format_count(float("nan")) == "not reached" and format_count(None) == "not reached" and format_count(None, none="-") == "-"


def test_the_fast_km_quantile_is_scipys_kaplan_meier_bit_for_bit():
    """km_quantile (the bootstraps' hot path) computes the KM estimate without scipy's confidence band: on random
    samples with ties, censoring of every share and NaNs, its F and its quantiles equal kaplan_meier's exactly."""
    from acvsdps.analysis.complexity import kaplan_meier, km_cdf, km_quantile

    rng = np.random.default_rng(0)
    for k in range(600):
        n = int(rng.integers(1, 25))
        t = rng.integers(1, 8, n).astype(float) * 1000.0 if k % 2 else rng.exponential(1000, n).round(int(rng.integers(0, 3)))
        obs = rng.random(n) < [0.0, 0.3, 0.7, 1.0][k % 4]
        if k % 5 == 0:
            t[rng.integers(0, n)] = np.nan
        km = kaplan_meier(t, obs)
        for q in (0.25, 0.5, 0.75):
            np.testing.assert_array_equal(km_quantile(t, obs, q), km.quantile(q))
        if km.n_events:
            x, F = km_cdf(t[~np.isnan(t)], obs[~np.isnan(t)])
            np.testing.assert_array_equal(x, km.t)
            np.testing.assert_array_equal(F, km.F)
