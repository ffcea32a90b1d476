"""Figures drawn from :class:`acvsdps.report.results.Results` (what :func:`acvsdps.report.results.compute` computed):
a study's figures (the paper's Figs. 1-4, spec §6) or the generic ones, and the sample-complexity and
outcome figures.  Nothing here computes a statistic; the figures a study lists are
:class:`acvsdps.studies.FigureSpec` data.

matplotlib only, through ``matplotlib.figure.Figure`` and the Agg canvas (no ``pyplot`` global state,
no torch).  The plot functions (one Axes each, :mod:`.charts`, importable from here too) take ``ax=None``
(a new figure is made) and return the Axes; figure functions write a PNG and a PDF (through
:mod:`.output`) and say, on the figure, how many runs each curve has and what the band is.  A
configuration has the same colour in every figure (:func:`acvsdps.analysis.config_color`).  A figure
whose configurations are partly missing still draws what exists and says what is missing.
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg  # every figure draws on an Agg canvas: no display, no pyplot state
from matplotlib.figure import Figure

from acvsdps import analysis as A
from acvsdps.analysis import generalization as G
from acvsdps.report import results as R
from acvsdps.report.charts import _color, _outcome_ticks, _style_x, plot_curves, plot_km, plot_ladder, plot_outcomes, plot_policy, plot_pooled
from acvsdps.report.output import staged_output, write_bytes

# ---------------------------------------------------------------------------------------------------
# figures (PNG + PDF)
# ---------------------------------------------------------------------------------------------------


@dataclass
class FigureInfo:
    """A written figure: short name, title, caption (what is drawn, n, the band, what is missing)."""

    name: str
    title: str
    caption: str
    paths: list[Path] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)
    kind: str = ""
    """The figure's kind (:class:`acvsdps.studies.FigureSpec`)."""

    @property
    def png(self) -> Path:
        return next(p for p in self.paths if p.suffix == ".png")


def _save(fig: Figure, out_dir: Path, name: str) -> list[Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    engine = fig.get_layout_engine()
    try:
        for ext in ("png", "pdf"):
            path = out_dir / f"{name}.{ext}"
            buf = io.BytesIO()
            fig.savefig(buf, format=ext, dpi=130 if ext == "png" else None, metadata=None if ext == "png" else {"Creator": "acvsdps"})
            write_bytes(path, buf.getvalue())
            paths.append(path)
            fig.set_layout_engine("none")  # laid out once: the PDF takes the PNG's layout (it is in figure coordinates)
    finally:
        fig.set_layout_engine(engine)
    return paths


def _figure(ncols: int, width: float = 6.0, height: float = 4.4) -> tuple[Figure, list[Axes]]:
    fig = Figure(figsize=(width * ncols, height), layout="constrained")
    FigureCanvasAgg(fig)
    axes = [fig.add_subplot(1, ncols, i + 1) for i in range(ncols)]
    return fig, axes


def _band_text(o: A.Options) -> str:
    if o.view == "pooled":
        return (f"pooled view (original code): all chosen episodes of all runs merged, sorted by interactions, cut at the "
                f"shortest run, trailing sliding mean over {o.window} episodes; no band")
    return (f"line: {A.STAT_NAMES[o.stat]} over runs; band: {int(round(o.confidence * 100))}% percentile-bootstrap CI "
            f"({o.n_resamples} resamples of runs); solid where all n runs have data, dashed where only >= {int(o.min_frac * 100)}% do"
            + ("; faint: single runs" if o.show_runs else ""))


def _algos(res: R.Results) -> list[str]:
    """The algorithms of the results' runs, in the configurations' order (whose episodes a caption names)."""
    return list(dict.fromkeys(res.runs["algo"])) if "algo" in res.runs else []


def _footer(fig: Figure, lines: list[str]) -> None:
    """The figure's own caption under the axes, wrapped to the figure's width."""
    import textwrap

    width = max(60, int(fig.get_figwidth() * 15))  # characters per line at 7.5 pt (about 16.5 fit in an inch)
    wrapped = [w for line in lines for w in textwrap.wrap(line, width, subsequent_indent="  ")]
    fig.supxlabel("\n".join(wrapped), fontsize=7.5, x=0.01, ha="left", color="#333333")


#: Height of one row of a legend at 8 pt, in inches, and the rows a figure's height leaves room for above its axes;
#: a longer legend makes the figure taller by its other rows, so that it never squeezes the axes (the factor
#: ladder's 14 configurations, one per row, used to leave the axes a sliver).
LEGEND_ROW_IN, LEGEND_ROOM = 0.17, 4
#: Legend characters per inch at 8 pt (a character about 0.55 em wide)
LEGEND_CHARS_PER_IN = 72 / (8 * 0.55)


def _legends_above(fig: Figure, axes: Sequence[Axes]) -> None:
    """Move each panel's legend out of its data: above the axes, titled with the panel's title, in as
    many columns as fit the panel's width; every panel's legend gets the same number of rows (blank
    entries), so the panels of a figure stay aligned.  A legend of more than :data:`LEGEND_ROOM` rows makes the
    figure taller by the rest: the axes keep their height however many entries there are."""
    import matplotlib.patches as mpatches

    per_in = LEGEND_CHARS_PER_IN
    avail = fig.get_figwidth() / max(1, len(axes)) * per_in
    found = []
    for ax in axes:
        handles, labels = ax.get_legend_handles_labels()
        if ax.get_legend() is None or not labels:
            continue
        ncol = max(1, min(len(labels), int(avail // (max(map(len, labels)) + 6))))
        found.append((ax, handles, labels, ncol))
    rows = max((math.ceil(len(l) / c) for _, _, l, c in found), default=0)
    if rows > LEGEND_ROOM:  # more rows than the figure has room for above its axes: it grows by the rest
        fig.set_figheight(fig.get_figheight() + (rows - LEGEND_ROOM) * LEGEND_ROW_IN)
    for ax, handles, labels, ncol in found:
        blank = rows * ncol - len(labels)
        handles = list(handles) + [mpatches.Patch(visible=False)] * blank
        labels = list(labels) + [""] * blank
        title = ax.get_title()
        ax.get_legend().remove()
        ax.set_title("")
        ax.legend(handles, labels, title=title or None, title_fontsize=10, fontsize=8, loc="lower center",
                  bbox_to_anchor=(0.5, 1.0), ncol=ncol, frameon=False, borderaxespad=0.3)


def _empty_y(ax: Axes, metric: str) -> None:
    ax.set_ylim(*((0, 1000) if metric == "length" else (-110, 110)))


def _threshold_line(ax: Axes, value: float, text: str) -> None:
    ax.axhline(value, color="k", ls=":", lw=0.8)
    ax.text(ax.get_xlim()[0], value, f" {text}", ha="left", va="bottom", fontsize=7, bbox=dict(facecolor="white", alpha=0.75, lw=0, pad=0.5),
            zorder=5)


def _curves_panel(ax: Axes, panel: R.CurvePanel, o: A.Options, colors: Mapping[str, str], rules: list | None = None) -> None:
    ylabel = A.METRICS[panel.metric] if panel.episodes != "test" else "test return (mean of K episodes)"
    if panel.state == "no runs":
        ax.text(0.5, 0.5, "no runs", transform=ax.transAxes, ha="center", va="center", fontsize=12, color="gray")
        _empty_y(ax, panel.metric)
        _style_x(ax, o.log_x, o.x)
        ax.set_xticks([])
        ax.set_ylabel(ylabel)
        return
    if panel.pooled is not None:
        plot_pooled(panel.pooled, panel.labels, ax=ax, log_x=o.log_x, ylabel=ylabel, colors=colors, x_axis=o.x)
        return
    if panel.state == "no episodes":
        ax.text(0.5, 0.5, f"no episodes of the chosen kind ({panel.episodes})\nin these runs", transform=ax.transAxes,
                ha="center", va="center", fontsize=11, color="gray")
        for lab in panel.labels:
            ax.plot([], [], color=_color(colors, lab), label=f"{lab} (n={panel.n_runs[lab]})")
        ax.legend(fontsize=8, loc="best")
        ax.set_xlim(1 if o.log_x else 0, max(10, panel.xmax))
        _empty_y(ax, panel.metric)
        _style_x(ax, o.log_x, o.x)
        ax.set_ylabel(ylabel)
        return
    plot_curves(panel.agg, panel.labels, ax=ax, curves=panel.curves if o.show_runs else None, log_x=o.log_x, min_frac=o.min_frac,
                ylabel=ylabel, colors=colors, x_axis=o.x)
    v = (panel.curves if panel.curves is not None else panel.agg)["value"].to_numpy(float)
    v = v[np.isfinite(v)]
    if panel.metric == "length" and len(v) and v.min() == v.max():  # a flat line (e.g. Pendulum's fixed horizon): say so
        ax.text(0.5, 0.62, f"every episode shown lasted {v[0]:g} steps", transform=ax.transAxes,
                ha="center", va="center", fontsize=9, color="#444444")
    kinds = {r.kind for r in rules or []}
    if panel.metric == "length" and kinds <= {"goal"}:  # the paper's cars: converged = short episodes
        _threshold_line(ax, o.stay.threshold, f"threshold {o.stay.threshold:g}")
    elif panel.metric == "episode_return" and len(rules or []) == 1 and rules[0].kind == "return" and rules[0].threshold is not None:
        _threshold_line(ax, rules[0].threshold, f"success: return >= {rules[0].threshold:g}")


def _n_text(res: R.Results, labels: list[str]) -> str:
    n = res.runs["label"].value_counts()
    return ", ".join(f"{l}: n={int(n.get(l, 0))}" for l in labels)


def _missing_text(missing: list[str]) -> list[str]:
    return [f"MISSING (no runs in this folder): {', '.join(missing)}"] if missing else []


def _draw_policies(fig_data: R.FigureData, res: R.Results) -> tuple[Figure, list[str]]:
    """Fig. 1: the final policy of each configuration's representative run (:class:`acvsdps.report.results.PolicyPanel`)."""
    o = res.options
    fig, axes = _figure(len(fig_data.panels), width=5.6, height=4.6)
    for ax, panel, letter in zip(axes, fig_data.panels, "abcdefgh"):
        if panel.label is None:
            ax.text(0.5, 0.5, f"no {panel.algo_display} runs", transform=ax.transAxes, ha="center", va="center", color="gray", fontsize=12)
            ax.set_axis_off()
            continue
        if panel.view is None:
            ax.text(0.5, 0.5, f"{panel.label}: {panel.why}", transform=ax.transAxes, ha="center", va="center", color="gray")
            ax.set_axis_off()
            continue
        k, n = panel.learned
        learned = f"{k} of {n} runs learned" if k else f"none of the {n} runs learned"
        plot_policy({}, ax=ax, title=None, colorbar=(panel is fig_data.panels[-1]), view=panel.view)
        ax.set_title(f"({letter}) {panel.label}, seed {panel.seed} {panel.how}\n{learned} ({o.learned_text()}); "
                     f"{panel.name}\n{ax._acvsdps_outcome}", fontsize=9)
    fig.suptitle("Fig. 1 - final policies: action over the (position, velocity) plane, trajectory from the start state", fontsize=11)
    lines = [f"shown: {'; '.join(fig_data.shown) or 'nothing'}", f"a run learned when {o.learned_rule()}",
             "colour: action in [-1, 1] (blue: push left, red: push right), "
             "noise-free policy evaluated on a 201x141 grid of states through the env's observation scaling; "
             f"x: the starts of claim 6's {G.N_POS}x{G.N_VEL} grid from which the policy does not reach the goal within {A.MAX_STEPS} steps"]
    return fig, lines + _missing_text(fig_data.missing) + fig_data.notes


def _draw_curves(fig_data: R.FigureData, res: R.Results) -> tuple[Figure, list[str]]:
    o = res.options
    if not o.log_x and o.x == "interactions" and _spread_runs(res, [lab for p in fig_data.panels for lab in p.labels]):
        o = replace(o, log_x=True)  # budgets 100x apart (the zoo's Pendulum: 20,000 and 2,000,000): the short runs get room
    fig, axes = _figure(len(fig_data.panels))
    for ax, panel in zip(axes, fig_data.panels):
        _curves_panel(ax, panel, o, res.colors, res.success_of_labels(panel.labels))
        if panel.title:
            ax.set_title(panel.title, fontsize=10)
    fig.suptitle(fig_data.title, fontsize=11)
    lines = [_band_text(o), o.episodes_text(_algos(res))]
    if any(getattr(p, "episodes", None) == "test" for p in fig_data.panels):
        lines.append(f"test return: {A.EPISODE_DESCRIPTIONS['test']}; not counted, at each evaluation point and at each run's end")
    lines.append("n = runs per configuration: " + (_n_text(res, fig_data.present) or "none"))
    return fig, lines + _time_text(o) + _missing_text(fig_data.missing)


def _time_text(o: A.Options) -> list[str]:
    """The wall-clock axis in words (``--x time``), for a figure's caption."""
    if o.x != "time":
        return []
    return ["x: each seed's wall-clock seconds - its job's clock (wall_time_s; the seeds of a job run together) with every stretch "
            "divided among the job's seeds still running then (a job of n seeds that all run to its end: its clock / n; "
            "docs/analysis.md 'Wall-clock axis')"]


def _draw_km(fig_data: R.FigureData, res: R.Results) -> tuple[Figure, list[str]]:
    o = res.options
    fig, axes = _figure(2)
    first, stay = fig_data.panels
    log_x = o.log_x or _spread_ends(list(first) + list(stay))
    plot_km(first, ax=axes[0], log_x=log_x, colors=res.colors, x_axis=o.x)
    axes[0].set_title("(a) first success: first chosen episode that " + ("succeeds" if res.by_return else "reaches the goal"), fontsize=10)
    plot_km(stay, ax=axes[1], log_x=log_x, colors=res.colors, x_axis=o.x)
    what = "stays successful (each task's definition)" if res.by_return else f"stays at or under {o.stay.threshold:g} steps"
    axes[1].set_title(f"(b) {what} ({o.stay.describe(short=True)})", fontsize=10)
    end = "last interaction" if o.x == "interactions" else "end (its last record's time)"
    lines = [f"step: Kaplan-Meier estimate (runs that never got there are right-censored at their {end}, ticks |); "
             "band: 95% pointwise CI (Greenwood, log-log)", f"stays: from the first episode of the final stretch with {res.options.stay_words(res.by_return)}",
             o.episodes_text(_algos(res)), "n = runs per configuration: " + (_n_text(res, fig_data.present) or "none")]
    if len(first) > SHARED_LEGEND:
        _shared_km_legend(fig, axes, first, stay, fig_data.title)
        lines.append("legend: each configuration's runs that got there in (a) and in (b), of its n")
    else:
        fig.suptitle(fig_data.title, fontsize=11)
    return fig, lines + _time_text(o) + _missing_text(fig_data.missing)


#: A Kaplan-Meier figure of more configurations than this has one legend for both panels, across the figure's width
#: (each panel's own took two thirds of its height with the factor ladder's 14 rungs).
SHARED_LEGEND = 6


def _shared_km_legend(fig: Figure, axes: Sequence[Axes], first: Sequence[A.KMCurve], stay: Sequence[A.KMCurve], title: str) -> None:
    """One legend above both panels of a Kaplan-Meier figure, titled with the figure's title: each configuration once,
    with how many of its runs got there in each panel, in as many columns as fit the figure's width; the figure grows
    by its rows."""
    import matplotlib.patches as mpatches

    handles = dict(zip(*reversed(axes[0].get_legend_handles_labels())))
    stays = {c.label: c for c in stay}
    labels, lines = [], []
    for c in first:
        b = stays.get(c.label)
        labels.append(f"{c.label} (a: {c.n_reached}/{c.n}, b: {b.n_reached}/{b.n} reached)" if b is not None else f"{c.label} (a: {c.n_reached}/{c.n})")
        lines.append(handles.get(f"{c.label} ({c.n_reached}/{c.n} reached)", mpatches.Patch(visible=False)))
    for ax in axes:
        if ax.get_legend() is not None:
            ax.get_legend().remove()
    avail = fig.get_figwidth() * LEGEND_CHARS_PER_IN
    ncol = 1
    for n in range(min(len(labels), 4), 1, -1):  # the most columns whose widest entries fit (a legend fills column by column)
        rows = math.ceil(len(labels) / n)
        if sum(max(len(t) for t in labels[k : k + rows]) + 6 for k in range(0, len(labels), rows)) <= avail:
            ncol = n
            break
    rows = math.ceil(len(labels) / ncol)
    fig.set_figheight(fig.get_figheight() + rows * LEGEND_ROW_IN)
    fig.legend(lines, labels, loc="outside upper center", ncol=ncol, fontsize=8, frameon=False, title=title, title_fontsize=11)


#: A Kaplan-Meier figure whose configurations' runs end this many times apart (the latest end over the earliest)
#: is drawn on a log axis even without ``--log-x``: on a linear one the short runs' curves would be squeezed
#: into its first few per cent (the factor ladder: DDPG's 200,000 beside CMA-ES linear's 1.4 million).
SPREAD_ENDS = 5.0
#: A curve figure's x axis is logarithmic when its runs' ends differ more than this many times (``--log-x`` always).
SPREAD_CURVES = 30.0


def _spread_runs(res: R.Results, labels: Sequence[str]) -> bool:
    """Whether the runs of ``labels`` end more than :data:`SPREAD_CURVES` times apart (their last counted interactions)."""
    runs = res.runs[res.runs["label"].isin(list(labels))] if "label" in res.runs else res.runs
    ends = runs["end"].to_numpy(float) if "end" in runs else np.array([])
    ends = ends[np.isfinite(ends) & (ends > 0)]
    return bool(len(ends)) and ends.max() / ends.min() > SPREAD_CURVES


def _spread_ends(curves: Sequence[A.KMCurve]) -> bool:
    ends = [float(c.end) for c in curves if np.isfinite(c.end) and c.end > 0]
    return bool(ends) and max(ends) / min(ends) > SPREAD_ENDS


def _draw_outcomes(fig_data: R.FigureData, res: R.Results) -> tuple[Figure, list[str]]:
    (counts,) = fig_data.panels
    lines = [t.count("\n") + 1 for t in _outcome_ticks(counts)]  # rows of text per bar
    fig, axes = _figure(1, width=8.0, height=3.2 + 0.22 * max(1, sum(max(n, 1.2) for n in lines)))
    plot_outcomes(counts, ax=axes[0])
    fig.suptitle(fig_data.title, fontsize=11)
    return fig, [f"labels from the chosen episodes; learned = {res.options.stay_words(res.by_return)} (docs/analysis.md)",
                 res.options.episodes_text(_algos(res))]


def _draw_profiles(fig_data: R.FigureData, res: R.Results) -> tuple[Figure, list[str]]:
    """Across tasks: each algorithm configuration's performance profile (rliable's run-score distribution)."""
    (across,) = fig_data.panels
    fig, axes = _figure(1, width=7.0, height=4.4)
    ax = axes[0]
    for i, g in enumerate(across.groups.itertuples(index=False)):
        p = across.profiles[across.profiles["group"] == g.group]
        color = A.OTHER_COLORS[i % len(A.OTHER_COLORS)]
        ax.plot(p["tau"], p["fraction"], color=color, lw=1.8, label=f"{g.group} ({g.runs} runs, {g.tasks} tasks; IQM {g.iqm:.2f})")
        ax.fill_between(p["tau"], p["lo"], p["hi"], color=color, alpha=0.18, lw=0)
    ax.axvline(1.0, color="k", ls=":", lw=0.8)
    ax.text(1.0, 1.0, " success threshold", va="top", ha="left", fontsize=7)
    ax.set_xlabel("threshold-normalised score tau (0: where the runs started, 1: the task's success threshold)")
    ax.set_ylabel("fraction of runs with score > tau")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(True, alpha=0.25)
    ax.legend(fontsize=8, loc="best")
    fig.suptitle(fig_data.title, fontsize=11)
    o = res.options
    tasks = ", ".join(f"{t.task} ({t.runs} runs)" for t in across.tasks.itertuples(index=False))
    return fig, [f"score: a run's mean {'return or length'} over its last 10 chosen episodes, normalised per task (docs/analysis.md 'Across tasks')",
                 f"band: {int(round(o.confidence * 100))}% stratified percentile bootstrap ({o.n_resamples} resamples of runs within each task)",
                 f"tasks: {tasks}"] + across.left_out


def _draw_aggregate(fig_data: R.FigureData, res: R.Results) -> tuple[Figure, list[str]]:
    """Across tasks: each algorithm configuration's IQM of normalised scores against interactions (rliable's
    sample-efficiency curve; :func:`acvsdps.analysis.across.iqm_curves`), its stratified-bootstrap band."""
    (across,) = fig_data.panels
    o = res.options
    fig, axes = _figure(1, width=7.0, height=4.4)
    ax = axes[0]
    colors = {g: A.OTHER_COLORS[i % len(A.OTHER_COLORS)] for i, g in enumerate(across.groups["group"])}  # as the profiles figure
    plot_curves(across.curves, list(across.groups["group"]), ax=ax, log_x=o.log_x, min_frac=o.min_frac,
                ylabel="IQM of normalised scores", colors=colors)
    ax.set_ylim(top=max(ax.get_ylim()[1], 1.12))  # room for the threshold's label
    _threshold_line(ax, 1.0, "success threshold (score 1; 0: where the runs started)")
    fig.suptitle(fig_data.title, fontsize=11)
    tasks = ", ".join(f"{t.task} ({t.runs} runs)" for t in across.tasks.itertuples(index=False))
    return fig, ["score at x: a run's mean return or length over its last 10 chosen episodes finished by x, normalised per task as in "
                 "the summary (docs/analysis.md 'Across tasks'); line: IQM over the runs of every task with a score at x",
                 f"band: {int(round(o.confidence * 100))}% stratified percentile bootstrap ({o.n_resamples} resamples of runs within each task); "
                 f"solid where all n runs have data, dashed where only >= {int(o.min_frac * 100)}% do (runs stop at their end)",
                 f"tasks: {tasks}", o.episodes_text(_algos(res))] + across.left_out


def _draw_ladder(fig_data: R.FigureData, res: R.Results) -> tuple[Figure, list[str]]:
    """A study's factor ladder (:func:`plot_ladder`): (a) first success, (b) stays; rungs as rows."""
    o = res.options
    first, stay = fig_data.panels
    n = len(stay.rows)
    fig, axes = _figure(2, width=5.6, height=1.6 + 0.42 * max(n, 3))
    plot_ladder(first, ax=axes[0], colors=res.colors)
    plot_ladder(stay, ax=axes[1], colors=res.colors, labels=False)
    axes[0].set_title("(a) first success: first chosen episode that reaches the goal", fontsize=10)
    axes[1].set_title(f"(b) stays at or under {o.stay.threshold:g} steps ({o.stay.describe(short=True)})", fontsize=10)
    fig.suptitle(fig_data.title, fontsize=11)
    bottom, top = stay.endpoints
    lines = [f"rows: the rungs, from the CMA-ES side (bottom) to the DDPG side (top); bold and a star: the endpoints ({bottom}, {top}), a "
             "dotted line at each one's median",
             f"dot: Kaplan-Meier median of the rung's runs (censored at their end); bar: {int(round(o.confidence * 100))}% percentile-bootstrap CI "
             f"({o.n_resamples} resamples of runs), an arrow where it is unbounded; open triangle '> N': median not reached, it lies beyond N",
             o.episodes_text(_algos(res)), "n = runs per rung: " + (_n_text(res, fig_data.present) or "none")]
    return fig, lines + _missing_text(fig_data.missing)


_DRAW = {"policies": _draw_policies, "curves": _draw_curves, "km": _draw_km, "outcomes": _draw_outcomes, "profiles": _draw_profiles,
         "ladder": _draw_ladder, "aggregate": _draw_aggregate}


def render(fig_data: R.FigureData, res: R.Results) -> tuple[Figure, list[str]]:
    """One figure of ``res`` (:class:`acvsdps.report.results.FigureData`), drawn, with its caption lines
    (what is drawn, n, the band, what is missing) under the axes; not written anywhere."""
    fig, lines = _DRAW[fig_data.spec.kind](fig_data, res)
    if fig_data.spec.kind in ("curves", "km", "profiles", "aggregate"):
        _legends_above(fig, fig.axes)
    _footer(fig, lines)
    return fig, lines


def draw_figure(fig_data: R.FigureData, res: R.Results, out_dir: str | Path) -> FigureInfo:
    """Draw one figure of ``res`` (:func:`render`) and write it to ``out_dir`` as PNG and PDF."""
    fig, lines = render(fig_data, res)
    info = FigureInfo(fig_data.spec.name, fig_data.title, ". ".join(lines), missing=list(fig_data.missing), kind=fig_data.spec.kind)
    info.paths = _save(fig, Path(out_dir), info.name)
    return info


def draw(res: R.Results, out_dir: str | Path) -> list[FigureInfo]:
    """Every figure of ``res`` (the study's, or the generic ones), written to ``out_dir``."""
    return [draw_figure(f, res, out_dir) for f in res.figures]


def make_figures(res: R.Results, out_dir: str | Path) -> list[Path]:
    """Write every figure of ``res`` (PNG and PDF each) to ``out_dir``; returns the paths.  All or
    nothing (:func:`staged_output`): a failed write leaves ``out_dir`` as it was."""
    out_dir = Path(out_dir)
    with staged_output(out_dir) as stage:
        paths = [p for info in draw(res, stage) for p in info.paths]
    return [out_dir / p.relative_to(stage) for p in paths]
