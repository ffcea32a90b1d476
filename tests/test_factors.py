"""The factor ladder (issue 20): configurations named by their settings, the study ``factors`` run by
``sweep --study`` on real tiny runs, the report's section "What explains DDPG's advantage?" and its figure."""

from __future__ import annotations

import dataclasses
import math
import shutil

import numpy as np
import pandas as pd
import pytest

from acvsdps import analysis as A
from acvsdps import studies as S
from acvsdps.analysis.episodes import default_settings, settings_match
from acvsdps.analysis.ladder import Step, factor_ladder, median_ratio
from acvsdps.cli import main
from acvsdps.config import make_spec
from acvsdps.report import render
from acvsdps.report import results as R
from acvsdps.run import logs
from acvsdps.run.sweep import expand_grid, job_labels
from acvsdps.studies import factors, paper2016

#: The tiny budgets of the tests' sweep (the study's own: 200,000 interactions, 200 generations).
TINY = ["--budget", "ddpg=1000", "--generations", "2"]
FAST = A.Options(n_resamples=40, n_points=20)


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """Every rung of the study on seeds 0-1 at tiny budgets: one real ``sweep --study factors``."""
    root = tmp_path_factory.mktemp("factors") / "runs"
    assert main(["sweep", "--study", "factors", "--seeds", "0-1", *TINY, "--out", str(root), "--quiet"]) == 0
    return root


@pytest.fixture(scope="module")
def computed(swept):
    return R.compute(A.load_runs(swept), FAST)


def _spec(rung, **budgets):
    """The spec a rung stands for, written out by hand (not by acvsdps.studies.sweep_grid)."""
    c = rung.config
    kw = dict(c.settings)
    if c.size == "linear" or c.size.startswith("dmp"):
        kw.update(controller="linear") if c.size == "linear" else kw.update(controller="dmp", basis=int(c.size[3:]))
    if c.algo == "ddpg":
        return make_spec("ddpg", size="5x5", minibatches=c.minibatches, budget=budgets.get("ddpg"), **kw)
    return make_spec(c.algo, size="5x5" if "controller" in kw else c.size, generations=budgets.get("generations"), **kw)


def test_sweep_study_runs_every_rung_at_its_settings_and_budget(swept):
    metas = logs.read_run_metas(swept)
    assert {m["config_id"] for m in metas} == {_spec(r, ddpg=1000, generations=2).config_id() for r in factors.RUNGS}
    assert len(metas) == 2 * len(factors.RUNGS)
    assert _spec(factors.RUNGS[0]).size == "dmp10" and {r.config.size for r in factors.RUNGS} >= {"dmp10", "linear", "5x5"}
    # at the study's own budgets: the paper's (200,000 interactions, 200 generations), one spec per rung, in rung order
    full = S.sweep_grid(factors.STUDY, "0-9")
    assert [s.config_id() for s in full] == [_spec(r).config_id() for r in factors.RUNGS]
    assert {s.budget for s in full if s.algo == "ddpg"} == {200_000} and {s.settings.generations for s in full if s.algo == "cmaes"} == {200}
    assert all(s.seeds == tuple(range(10)) for s in full)
    labels = job_labels(full)  # the live table: the DDPG x1 rungs by their settings off the defaults
    assert "ddpg x1 5x5 batch_size=1" in labels and "ddpg x1 5x5 defaults" in labels and len(set(labels)) == len(labels)
    # the endpoints are the paper's committed configurations (docs/results/runs), the same folders
    ends = [r for r in factors.RUNGS if r.endpoint]
    assert [_spec(r).config_id() for r in ends] == [make_spec("cmaes").config_id(), make_spec("ddpg").config_id()]
    # --study paper: make reproduce's grid
    paper = expand_grid("ddpg,cmaes", "5x5,20x10", "0-9", minibatches="1,4")
    assert sorted(s.config_id() for s in S.sweep_grid(S.get("paper"), "0-9")) == sorted(s.config_id() for s in paper)
    # resumable as any sweep: run again, every run is complete, nothing is redone
    before = {m["path"]: m["ended_at"] for m in logs.read_run_metas(swept)}
    assert main(["sweep", "--study", "factors", "--seeds", "0-1", *TINY, "--out", str(swept), "--quiet"]) == 0
    assert {m["path"]: m["ended_at"] for m in logs.read_run_metas(swept)} == before


def test_the_study_resolves_its_rungs_from_the_runs_and_is_picked_for_them(swept, computed):
    res = computed
    assert res.study is factors.STUDY
    labels = [A.resolve(res.configs, r.config)[0] for r in factors.RUNGS]
    assert None not in labels and len(set(labels)) == len(labels) == len(res.configs)  # each rung is one of the runs' configurations
    named = dict(zip([r.name for r in factors.RUNGS], labels))
    assert (named["CMA-ES, open-loop DMP"], named["DDPG, 4 minibatches per step"]) == ("CMA-ES dmp10", "DDPG x4 5x5")
    # the CMA-ES 5x5 rungs (the endpoint, the critic's and their controls) by the settings in which they differ
    assert (named["CMA-ES"], named["CMA-ES, wholly ranked by a critic"], named["CMA-ES, 5 of 15 run, at random"]) == (
        "CMA-ES 5x5 [critic_runs=0, ranker=critic]", "CMA-ES 5x5 [critic_runs=1, ranker=critic]", "CMA-ES 5x5 [critic_runs=5, ranker=random]")
    # configurations that share DDPG x1 5x5 are named by their settings off the defaults (the ones that differ are too many)
    assert (named["DDPG"], named["DDPG, one sample per update"]) == ("DDPG x1 5x5 [defaults]", "DDPG x1 5x5 [batch_size=1]")
    assert list(res.ladder["stay"].rows["label"]) == labels and res.ladder_missing == []
    # the paper's runs stay the paper's study (5 of its configurations; 3 of the ladder's)
    paper_like = A.configs_table(A.with_labels(_paper_runs()))
    assert S.pick(paper_like, FAST) is paper2016.STUDY
    assert S.pick(res.configs, FAST.replace(study="factors")) is factors.STUDY


def test_a_rung_with_a_non_default_setting_is_not_taken_for_the_endpoint(swept, tmp_path):
    alone = tmp_path / "alone"
    shutil.copytree(swept, alone)
    shutil.rmtree(logs.run_dir(alone, make_spec("ddpg", budget=1000), 0).parent)  # the paper's DDPG x1 gone, batch_size=1 kept
    res = R.compute(A.load_runs(alone), FAST)
    one = next(r for r in factors.RUNGS if r.name == "DDPG, one sample per update")
    got, _ = A.resolve(res.configs, one.config)
    assert got.startswith("DDPG x1 5x5") and "batch_size=1" in got  # its runs are there
    assert A.resolve(res.configs, paper2016.DDPG_X1_5) == (None, "DDPG x1 5x5")  # and are not the paper's DDPG
    assert res.ladder_missing == ["DDPG x1 5x5"] and res.ladder["stay"].gap == {}
    row = res.ladder["stay"].rows.set_index("rung").loc["DDPG"]
    assert pd.isna(row["label"]) and math.isnan(row["n"])
    # every analysis path finds configurations the same way: the warnings, the paper study's claims, the colours
    as_paper = dataclasses.replace(res, study=paper2016.STUDY)
    assert "DDPG x1 5x5: missing (a configuration of the paper2016 study's grid)" in render._warnings(as_paper)
    evidence = S.Evidence(res.sc, res.episodes, FAST, memory=False, settings=A.cfg_settings(res.metas))
    (c1,) = [c for c in S.evaluate(paper2016.STUDY, evidence) if c.claim.id == 1]
    assert c1.finding.verdict == S.INCONCLUSIVE and "DDPG x1 5x5 missing" in c1.finding.numbers["problems"]
    colors = dict(zip(res.configs["label"], R._colors(res.configs, paper2016.STUDY, FAST)))
    cmaes, _ = A.resolve(res.configs, paper2016.CMAES_5)  # beside the critic rungs' CMA-ES 5x5, named by its settings
    assert colors[got] != paper2016.COLORS[paper2016.DDPG_X1_5] and colors[cmaes] == paper2016.COLORS[paper2016.CMAES_5]
    # settings by name: a named one must have its value, every other its default (free ones at any value)
    d = default_settings("ddpg", "paper", "mountaincar")
    assert settings_match(paper2016.DDPG_X1_5, d) and not settings_match(paper2016.DDPG_X1_5, {**d, "batch_size": 1})
    assert settings_match(paper2016.DDPG_X1_5, {**d, "eval_every": 5000}) and settings_match(paper2016.DDPG_X1_5, None)
    assert not settings_match(one.config, None) and settings_match(one.config, {**d, "batch_size": 1})
    old = {k: v for k, v in d.items() if k not in ("random_steps", "clip_actions")}  # a run from before those settings existed
    assert settings_match(paper2016.DDPG_X1_5, old)


def test_the_section_takes_its_numbers_from_the_analysis(swept, computed, tmp_path):
    res, o = computed, computed.options
    sc = res.sc[res.sc["n_episodes"] > 0]
    cma_i, ddpg_i = (i for i, r in enumerate(factors.RUNGS) if r.endpoint)
    observed = 0
    for m in ("stay", "first_success"):
        lad = res.ladder[m]
        rows = lad.rows.reset_index(drop=True)
        table = res.tables[m].set_index("label")
        for i, (rung, row) in enumerate(zip(factors.RUNGS, rows.itertuples(index=False))):
            assert row.rung == rung.name
            s = sc[sc["label"] == row.label]
            med, lo, hi = A.km_median_ci(s[m].to_numpy(float), s[f"{m}_observed"].to_numpy(bool), o.confidence, o.n_resamples, o.boot_seed)
            assert np.allclose([row.median, row.median_lo, row.median_hi], [med, lo, hi], equal_nan=True)
            assert np.allclose([row.median, row.median_lo, row.median_hi], table.loc[row.label, ["median", "median_lo", "median_hi"]].astype(float),
                               equal_nan=True)  # the report's sample-complexity table says the same
            observed += int(s[f"{m}_observed"].sum())
            if i:
                below = sc[sc["label"] == rows.loc[i - 1, "label"]]
                pr = A.compare_pair(s, below, m)
                assert (row.below, row.poi_below, row.p_below, row.horizon_below) == (factors.RUNGS[i - 1].name, pr.poi, pr.p, pr.horizon)
            cma = sc[sc["label"] == rows.loc[cma_i, "label"]]
            q = median_ratio(s, cma, m, o.confidence, o.n_resamples, o.boot_seed)
            if i != cma_i:
                assert (row.ratio0_kind, row.ratio0) == (q.kind, pytest.approx(q.value, nan_ok=True))
        top, bottom = sc[sc["label"] == rows.loc[ddpg_i, "label"]], sc[sc["label"] == rows.loc[cma_i, "label"]]
        assert lad.gap["top_fewer"] == A.compare_pair(top, bottom, m).poi
    assert observed > 0  # some rung got somewhere: the numbers are not all "not reached"
    text = render._render_md(render._ladder_blocks(res))
    for m in ("stay", "first_success"):
        display = render.ladder_display(res.ladder[m], factors.STUDY)
        assert len(display) == len(factors.RUNGS)
        for line in render._md_table(display).splitlines()[2:]:
            assert line in text  # every row of both tables, as the analysis's numbers format
        for r, cell in zip(res.ladder[m].rows.itertuples(), display["KM median"]):
            assert cell == (f"not reached (> {r.largest:,.0f})" if math.isnan(r.median) else f"{r.median:,.0f}")  # a bound, not a number
    assert text.count("Which way the gap between the endpoints points") == 1


def test_median_ratio_is_a_number_or_a_bound_and_its_ci_brackets_it():
    def runs(times, observed, end=1000.0):
        return pd.DataFrame({"stay": np.asarray(times, float), "stay_observed": np.asarray(observed, bool), "end": end})

    a, b = runs([100, 200, 300, 400, 500], [True] * 5), runs([10, 20, 30, 40, 50], [True] * 5)
    r = median_ratio(a, b, n_resamples=200)
    assert (r.kind, r.value) == ("exact", 10.0) and r.lo <= 10.0 <= r.hi and r.n_defined == 200
    never = runs([1000, 1000, 900, 1000, 1000], [False] * 5)
    up, down, neither = (median_ratio(x, y, n_resamples=20) for x, y in ((never, b), (b, never), (never, never)))
    assert (up.kind, up.value, up.hi) == ("lower bound", 1000 / 30, math.inf)  # a bound: A's median lies beyond its 1,000
    assert (down.kind, down.value, down.lo) == ("upper bound", 30 / 1000, 0.0)
    assert neither.kind == "undefined" and math.isnan(neither.value) and neither.n_defined == 0
    sc = pd.concat([runs([100, 200, 300], [True] * 3).assign(label="x"), runs([10, 20, 30], [True] * 3).assign(label="y")]).assign(n_episodes=5)
    lad = factor_ladder(sc, [Step("X", "x", True), Step("missing", None), Step("Y", "y", True)], n_resamples=50)
    assert list(lad.rows["ratio1"]) == [10.0, pytest.approx(float("nan"), nan_ok=True), 1.0]
    assert lad.rows.loc[2, "below"] == "X" and lad.rows.loc[2, "poi_below"] == 1.0  # the nearest rung below with runs
    assert lad.gap["direction"] == "top" and lad.gap["ratio"].value == 10.0


def test_sweep_study_errors_are_one_line(tmp_path, capsys):
    tiny = ["--budget", "ddpg=200", "--generations", "1"]  # were a refusal broken, the sweep would still be short
    for args, says in ((["--study", "nope", *tiny], "unknown study 'nope' for sweep: choose one of paper2016 (or paper), factors"),
                       (["--study", "factors", "--algos", "ddpg", *tiny], "--study factors runs the study's own grid: --algos does not apply"),
                       (["--study", "factors", "--minibatches", "4", *tiny], "--minibatches does not apply"),
                       (["--study", "factors", "--set", "tau=0.01", *tiny], "--set does not apply"),
                       (["--study", "factors", "--budget", "td3=5"], "--budget 'td3=5': the factors study runs no td3 (it runs cmaes, ddpg)")):  # fmt: skip
        assert main(["sweep", *args, "--seeds", "0", "--out", str(tmp_path / "r"), "--quiet"]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and says in err, err
    assert not (tmp_path / "r").exists()


def test_the_report_has_the_section_and_the_ladder_figure(swept, computed, tmp_path):
    md, _ = render.write_report(swept, tmp_path / "rep", loaded=A.load_runs(swept), options=FAST)
    text = md.read_text()
    assert text.startswith("# acvsdps report - the factor ladder") and "study: factors" in text
    assert "## What explains DDPG's advantage?" in text and "Claims of the paper" not in text
    assert text.index("## What explains DDPG's advantage?") < text.index("## Setup")
    assert "![What explains DDPG's advantage? - the factor ladder" in text
    png, pdf = tmp_path / "rep" / "figures" / "factors_ladder.png", tmp_path / "rep" / "figures" / "factors_ladder.pdf"
    assert png.stat().st_size > 20_000 and pdf.stat().st_size > 5_000
    from acvsdps.report import plots

    (fig,) = [f for f in computed.figures if f.spec.kind == "ladder"]
    assert fig.present == list(computed.ladder["stay"].rows["label"]) and fig.missing == []
    drawn, _ = plots.render(fig, computed)
    ticks = [t.get_text() for t in drawn.axes[0].get_yticklabels()]
    assert ticks == [f"{r.name} (n=2)" for r in factors.RUNGS]  # one row per rung, bottom rung first


def _paper_runs() -> pd.DataFrame:
    from test_analysis import claims_df

    return claims_df()
