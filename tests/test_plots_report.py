"""Figures, report and the plot/report commands, from real tiny runs (the NumPy policy the figures use is
tested against acvsdps.numerics.nets and the numba engine in tests/test_nets_config.py)."""

from __future__ import annotations

import base64
import re

import pytest

from acvsdps import analysis as A
from acvsdps.config import make_spec
from acvsdps.core.errors import ConfigError
from acvsdps.report import plots
from acvsdps.report import results as R
from acvsdps.run import logs
from acvsdps.run.runner import train

FAST = dict(n_resamples=50, n_points=80)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Two DDPG x1 5x5 runs (1,500 interactions) and two CMA-ES 5x5 runs (3 generations), plus one
    interrupted run folder.  The other configurations of the paper's grid are missing on purpose."""
    out = tmp_path_factory.mktemp("runs")
    train(make_spec("ddpg", seeds="0-1", budget=1500), out=out, quiet=True)
    train(make_spec("cmaes", seeds="0-1", generations=3), out=out, quiet=True)
    spec = make_spec("cmaes", seeds="7", generations=3)
    logs.write_status(logs.run_dir(out, spec, 7), {"status": "interrupted", "seed": 7, "config": spec.config_dict(), "config_id": spec.config_id()})
    return out


def _png_ok(path):
    import matplotlib.image as mpimg

    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000, path
    img = mpimg.imread(path)
    assert img.shape[0] > 300 and img.shape[1] > 500 and float(img[..., :3].std()) > 0.05  # not blank


def test_figures_png_pdf_n_band_and_missing(runs, tmp_path):
    res = R.compute(A.load_runs(runs), A.Options(**FAST, stat="iqm", log_x=True, seed=1))
    infos = {i.name: i for i in plots.draw(res, tmp_path / "figs")}
    assert set(infos) == {"fig1_policies", "fig2_ddpg_vs_cmaes", "fig3_minibatches", "fig4_sizes", "fig5_sample_complexity", "fig6_outcomes"}
    for info in infos.values():
        assert sorted(p.suffix for p in info.paths) == [".pdf", ".png"]
        for p in info.paths:
            assert p.exists() and p.parent == tmp_path / "figs"
            if p.suffix == ".png":
                _png_ok(p)
            else:
                assert p.read_bytes()[:5] == b"%PDF-" and p.stat().st_size > 5_000
    fig2 = infos["fig2_ddpg_vs_cmaes"]
    assert "DDPG x1 5x5: n=2" in fig2.caption and "CMA-ES 5x5: n=2" in fig2.caption
    assert "IQM" in fig2.caption and "bootstrap CI" in fig2.caption
    assert fig2.missing == []
    assert infos["fig3_minibatches"].missing == ["DDPG x4 5x5"]
    assert "MISSING" in infos["fig3_minibatches"].caption
    assert set(infos["fig4_sizes"].missing) == {"DDPG x1 20x10", "CMA-ES 20x10"}
    assert "Kaplan-Meier" in infos["fig5_sample_complexity"].caption
    assert "CMA-ES 5x5 seed 1" in infos["fig1_policies"].caption and "DDPG x1 5x5 seed 1" in infos["fig1_policies"].caption


def _boxes(fig):
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    return r, fig.bbox


def test_legends_sit_above_the_data_and_the_caption_fits(runs):
    """Legends of the curve, Kaplan-Meier and profile figures used to sit inside the axes, over the curves
    (Fig. 3, Fig. 4 a, the Pendulum figure, the profiles' threshold label); each now sits above its panel's axes, under the figure's title, the
    panels' axes start at the same height, and the caption under them fits the figure's width."""
    res = R.compute(A.load_runs(runs), A.Options(**FAST, seed=1))
    checked = 0
    for f in res.figures:
        if f.spec.kind not in ("curves", "km"):
            continue
        fig, _ = plots.render(f, res)
        r, page = _boxes(fig)
        axes = [ax for ax in fig.axes if ax.get_legend() is not None]
        assert axes, f.spec.name
        for ax in axes:
            leg, box = ax.get_legend().get_window_extent(r), ax.get_window_extent(r)
            assert leg.y0 >= box.y1 - 0.5, f"{f.spec.name}: the legend overlaps the axes"
            assert leg.y1 <= fig._suptitle.get_window_extent(r).y0 + 0.5, f"{f.spec.name}: the legend overlaps the title"
            assert page.x0 <= leg.x0 and leg.x1 <= page.x1
        assert len({round(ax.get_window_extent(r).y1) for ax in fig.axes}) == 1, f"{f.spec.name}: panels not aligned"
        assert fig._supxlabel.get_window_extent(r).x1 <= page.x1, f"{f.spec.name}: the caption runs off the figure"
        checked += 1
    assert checked == 4  # figures 2-5


def test_fig1_shows_a_run_that_learned_and_says_how_many_did(runs, tmp_path):
    """Fig. 1 (b) used to show the median of all runs, a stuck one when fewer than half learn; it shows
    the median of the runs that learned, and says how many of how many did (all runs when none did)."""
    import pandas as pd

    df, metas = A.with_labels(logs.read_runs(runs)), logs.read_run_metas(runs)
    sc = A.sample_complexity(df)
    d = sc["label"] == "DDPG x1 5x5"
    sc = pd.concat([sc, sc[d].iloc[[0]].assign(seed=2)], ignore_index=True)  # a third DDPG run (no policy needed: not shown)
    d = sc["label"] == "DDPG x1 5x5"
    sc.loc[d, "stay_observed"] = sc.loc[d, "seed"] == 1  # only seed 1 learned
    sc.loc[d & (sc["seed"] == 1), "stay"] = 500.0
    sc.loc[sc["label"] == "CMA-ES 5x5", "stay_observed"] = False  # no CMA-ES run learned
    assert A.representative_seed(sc, "DDPG x1 5x5") == 0  # the old pick: the median of all three, one that did not learn
    from acvsdps.report.results import policy_figure
    from acvsdps.studies import paper2016

    spec = paper2016.FIGURES[0]
    res = R.compute((df, metas), A.Options(**FAST), claims=False)
    configs = res.configs

    def figure(o):
        data = policy_figure(df, metas, configs, sc, spec, o)  # the figure's data from this hand-made sc
        return plots.draw_figure(data, res, tmp_path)

    info = figure(A.Options(**FAST))
    assert "DDPG x1 5x5 seed 1, the median by time to stay <= 200 steps of the 1 of 3 runs that learned" in info.caption
    assert "of all 2 runs (none learned)" in info.caption and "a run learned when it stays" in info.caption
    assert "21x15 grid from which the policy does not reach the goal" in info.caption
    _png_ok(info.png)
    chosen = figure(A.Options(**FAST, seed=0))
    assert "DDPG x1 5x5 seed 0 (chosen; 1 of 3 runs learned)" in chosen.caption


def test_plot_functions_take_ax_and_return_it(runs):
    from matplotlib.figure import Figure

    df = A.with_labels(logs.read_runs(runs))
    metas = [m for m in logs.read_run_metas(runs) if m["complete"]]
    c = A.run_curves(df, "length", n_points=40)
    agg = A.aggregate_curves(c, "mean", n_resamples=20)
    ax = plots.plot_curves(agg)  # ax=None: a new figure
    assert ax.figure is not None and len(ax.get_lines()) == 4  # per configuration: dashed (some runs) + solid (all runs)
    fig = Figure()
    given = fig.add_subplot(1, 1, 1)
    assert plots.plot_curves(agg, ax=given, curves=c) is given
    assert {t.get_text() for t in given.get_legend().get_texts()} == {"DDPG x1 5x5 (n=2)", "CMA-ES 5x5 (n=2)"}
    sc = A.sample_complexity(df)
    assert plots.plot_km(A.km_curves(sc, "first_success"), ax=given) is given
    ax = plots.plot_policy(metas[0])
    assert ax.images[0].get_array().shape == (141, 201)
    assert (ax.images[0].norm.vmin, ax.images[0].norm.vmax) == (-1.0, 1.0)  # diverging, -1..1
    assert len(ax.get_lines()) >= 3  # trajectory, start, end (and the goal line)
    assert plots.plot_pooled(A.pooled_curve(df, window=3)).get_lines()
    assert plots.plot_outcomes(A.outcome_counts(A.outcome_labels(df))).patches


def _register_cli():
    from acvsdps import cli
    from acvsdps.cli.analysis import register

    if not any(c.name == "plot" for c in cli.app.registered_commands):
        register(cli.app)  # until acvsdps/cli.py calls register(app) itself
    return cli


def test_cli_bad_input_is_one_line_and_exit_2(runs, tmp_path, capsys):
    cli = _register_cli()
    empty = tmp_path / "empty"
    empty.mkdir()
    cases = [
        (["plot", str(tmp_path / "nope"), "--out", str(tmp_path / "f")], "does not exist"),
        (["report", str(empty), "--out", str(tmp_path / "r")], "no complete run"),
        (["plot", str(runs), "--stat", "mode", "--out", str(tmp_path / "f")], "unknown statistic 'mode'"),
        (["report", str(runs), "--episodes", "best", "--out", str(tmp_path / "r")], "unknown episode view"),
        (["plot", str(runs), "--view", "smooth", "--out", str(tmp_path / "f")], "unknown view"),
        (["plot", str(runs), "--window", "0", "--out", str(tmp_path / "f")], "window"),
    ]
    for argv, msg in cases:
        assert cli.main(argv) == 2, argv
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and msg in err and err.startswith("acvsdps: error:"), err
    assert not (tmp_path / "f").exists() and not (tmp_path / "r").exists()
    from acvsdps.analysis import load_runs

    with pytest.raises(ConfigError):
        load_runs(empty)


def test_report_through_the_cli(runs, tmp_path, capsys):
    """And, as plot does (test_plot_through_the_cli), the report names a figure file in its figures folder
    that it did not make (an earlier command's) and leaves it.  With ``--test log-rank`` (the default test's
    report goes through test_smoke): every table with a p-value names the test, and the note says it is liberal."""
    cli = _register_cli()
    out = tmp_path / "report"
    (out / "figures").mkdir(parents=True)
    (out / "figures" / "fig9_gone.pdf").write_bytes(b"%PDF-old")
    assert cli.main(["report", str(runs), "--out", str(out), "--resamples", "50", "--threshold", "400", "--test", "log-rank"]) == 0
    said = capsys.readouterr()
    printed = said.out.split()
    md_path, html_path = out / "report.md", out / "report.html"
    assert printed == [str(md_path), str(html_path)]
    assert "1 figure file(s)" in said.err and said.err.strip().endswith("fig9_gone.pdf")
    assert (out / "figures" / "fig9_gone.pdf").read_bytes() == b"%PDF-old"
    md = md_path.read_text()
    for section in ("## Warnings", "## Claims of the paper", "## Setup", "## Figures", "## Sample complexity", "## Pairwise comparisons", "## Run outcomes"):
        assert section in md
    # the claims table: six rows, each with a verdict; thin data (2 runs) makes every claim inconclusive
    claim_rows = [l for l in md.splitlines() if re.match(r"\| [1-6] \| [A-Z]", l)]  # the sensitivity rows start with a verdict
    assert len(claim_rows) == 6 and all("| inconclusive |" in l for l in claim_rows)
    assert "### Sensitivity of the verdicts" in md and "| first success |" in md
    assert "### Claim 6: other measures and runs" in md and "| 2 / 2 |" in md  # policies run from the grid: 2 per side
    assert "| inconclusive | a configuration is missing |" in md  # the 20x10 pair
    assert "only 2 run(s)" in md and "DDPG x4 5x5 (a configuration" not in md
    assert "DDPG x4 5x5: missing" in md and "CMA-ES 20x10: missing" in md
    assert "seed 7: run did not finish (status interrupted" in md
    assert "| DDPG x1 5x5 | 2 |" in md  # sample-complexity row: n = 2
    assert "figures/fig1_policies.png" in md and (out / "figures" / "fig1_policies.png").exists()
    assert "torch" in md and "cma" in md  # package versions
    p_headers = [l for l in md.splitlines() if l.startswith("| ") and re.search(r"\bp \|", l)]
    assert len(p_headers) >= 3 and all("| log-rank p |" in l for l in p_headers), p_headers
    assert "Mann-Whitney U p" not in md and "MWU" not in md and "effect: hazard ratio A / B" in md
    assert "two-sided log-rank p-value (each run censored at the horizon is at risk up to it; asymptotic, and liberal" in md
    html = html_path.read_text()
    imgs = re.findall(r"<img [^>]*src='([^']*)'", html)
    assert len(imgs) == 6 and all(s.startswith("data:image/png;base64,") for s in imgs)
    assert base64.b64decode(imgs[0].split(",", 1)[1])[:4] == b"\x89PNG"
    assert "inconclusive" in html and "<table>" in html
    assert not re.search(r"(src|href)=['\"](?!data:)", html)  # nothing external


def test_plot_through_the_cli(runs, tmp_path, capsys):
    """And a figure from an earlier command (other runs, another study) left in the output folder could be
    taken for a current one: plot names such files on stderr (exactly those: not the 12 it made), and
    leaves them and the other files as they were."""
    cli = _register_cli()
    out = tmp_path / "figs"
    out.mkdir()
    (out / "curves_gym_Swimmer_v5.png").write_bytes(b"old figure")
    (out / "notes.txt").write_text("mine")
    assert cli.main(["plot", str(runs), "--out", str(out), "--resamples", "20", "--view", "pooled", "--window", "3", "--seed", "1"]) == 0
    said = capsys.readouterr()
    printed = said.out.split()
    assert len(printed) == 12 and all(p.endswith((".png", ".pdf")) for p in printed)
    assert said.err.count("not made by this command") == 1
    assert f"1 figure file(s) in {str(out)!r} were not made by this command (left as they were): curves_gym_Swimmer_v5.png" in said.err
    assert (out / "curves_gym_Swimmer_v5.png").read_bytes() == b"old figure" and (out / "notes.txt").read_text() == "mine"
    _png_ok(out / "fig2_ddpg_vs_cmaes.png")


def test_options_hold_one_stay_rule():
    import dataclasses

    o = A.Options.make(threshold=150, stay_window=1)  # the CLI's loose flags become one StayRule
    assert o.stay == A.StayRule(threshold=150, stay_window=1) and not set(A.STAY_FIELDS) & {f.name for f in dataclasses.fields(o)}
    assert A.Options.make().stay == A.StayRule() and A.Options.make(**dataclasses.asdict(o) | {"stay": o.stay}).stay == o.stay
    assert A.Options.make(stay=A.StayRule().strict()).stay.stay_window == 1
    with pytest.raises(A.AnalysisError, match="not both"):
        A.Options.make(stay=A.StayRule(), threshold=150)
    with pytest.raises(A.AnalysisError, match="must be a StayRule"):
        A.Options.make(stay=200)
    with pytest.raises(A.AnalysisError, match="stay window must be at least 1 episode, got 0"):
        A.Options.make(stay_window=0)
    with pytest.raises(A.AnalysisError, match="unknown option"):
        A.Options.make(colour="red")
    with pytest.raises(A.AnalysisError, match="unknown view"):
        A.Options(view="sideways")
    with pytest.raises(dataclasses.FrozenInstanceError):
        o.stat = "iqm"  # frozen: one object, passed whole


def test_the_cli_defaults_of_the_stay_rule_are_stay_rules_defaults():
    """cli_analysis writes the defaults out (importing analysis at CLI start-up would load pandas and
    scipy); they must be StayRule's."""
    from acvsdps.analysis import StayRule
    from acvsdps.cli import analysis as cli_analysis

    rule = StayRule()
    got = {k: getattr(cli_analysis, f"_{k.upper()}").default for k in ("threshold", "min_after", "stay_window", "stay_frac")}
    assert got == {"threshold": rule.threshold, "min_after": rule.min_after, "stay_window": rule.stay_window, "stay_frac": rule.stay_frac}


def test_a_long_legend_makes_the_figure_taller_instead_of_squeezing_the_axes():
    """The factor ladder's 14 configurations, one per legend row, used to leave its Kaplan-Meier axes a sliver; the
    figure now grows by the rows past LEGEND_ROOM, and a figure whose runs end far apart gets a log axis."""
    from types import SimpleNamespace

    heights = {}
    for n in (2, 14):
        fig, axes = plots._figure(2)
        for ax in axes:
            for i in range(n):
                ax.plot([0, 1], [i, i], label=f"CMA-ES 5x5 [critic_runs={i}, ranker=critic] (10/10 reached)")
            ax.legend()
        plots._legends_above(fig, axes)
        fig.canvas.draw()
        heights[n] = axes[0].get_window_extent().height / fig.dpi
    assert heights[14] > 2.0 and abs(heights[14] - heights[2]) < 0.5, heights  # the axes keep about their height
    assert not plots._spread_ends([SimpleNamespace(end=200_000.0), SimpleNamespace(end=700_000.0)])  # the paper's grid: linear
    assert plots._spread_ends([SimpleNamespace(end=200_000.0), SimpleNamespace(end=1_400_000.0)])  # the ladder: log


def test_the_configuration_table_says_each_controllers_activations_and_what_ends_its_runs():
    """Issue 32 part 7: a linear controller or a DMP has no hidden activations to show (the table said relu / tanh for
    them), the zoo's relu MLP shows relu in every layer, and the zoo's ARS (2,000,000 generations and as many
    interactions) shows only the budget that ends its runs."""
    from acvsdps.report.render import budget_label, network_label

    assert network_label({"activation": "relu", "actor_output": "tanh"}, [5, 5]) == "relu, tanh / tanh"  # the paper's
    assert network_label({"activation": "relu", "later_activation": "relu"}, [400, 300]) == "relu, relu / tanh"  # the zoo's
    assert network_label({"activation": "softplus", "actor_output": "linear"}, [16]) == "softplus / linear"
    assert network_label({"controller": "linear", "actor_output": "linear", "activation": "relu"}, [5, 5]) == "linear / linear"
    assert network_label({"controller": "dmp", "actor_output": "tanh"}, [5, 5]) == "DMP / tanh"
    assert budget_label(200, None) == "200 generations" and budget_label(None, 200_000) == "200,000 interactions"
    assert budget_label(200, 500_000) == "200 generations or 500,000 interactions"
    assert budget_label(2_000_000, 2_000_000) == "2,000,000 interactions" and budget_label(None, None) == "-"


def test_captions_name_the_episodes_of_every_algorithm_of_the_figure():
    """Issue 32 part 7: the caption's "episodes (paper)" named only DDPG and CMA-ES whatever the figure held; it names
    each algorithm of the runs by what the view takes of its logs (its registry entry's episode kind)."""
    from acvsdps.analysis.options import Options, episodes_words

    assert episodes_words("paper", ["ddpg", "td3", "sac", "cmaes", "ars"]) == (
        "DDPG, TD3, SAC: training episodes (with exploration noise); CMA-ES, ARS: noise-free episode of the distribution mean after each generation")
    assert episodes_words("train", ["td3", "cem"]) == "TD3: training episodes (with exploration noise); CEM: candidate episodes (every counted one)"
    assert episodes_words("paper", ["not-an-algorithm"]).startswith("DDPG: training episodes")  # unknown: the generic words
    o = Options()
    assert o.episodes_text(["sac"]) == "episodes (paper): SAC: training episodes (with exploration noise)"
    assert "OpenAI-ES: noise-free episode of the distribution mean" in o.describe(algos=["openaies"])[0]
