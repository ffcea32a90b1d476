"""The plot functions, one Axes each: curves, the pooled view, a policy's actions, Kaplan-Meier curves,
run outcomes and the factor ladder.  Each takes ``ax=None`` (a new figure is made) and returns the Axes;
:mod:`.plots` lays them out into figures and writes those."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import matplotlib.patheffects as pe
import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg  # every figure draws on an Agg canvas: no display, no pyplot state
from matplotlib.colors import Normalize
from matplotlib.figure import Figure

from acvsdps import analysis as A
from acvsdps.analysis.walltime import X_COLUMNS, X_LABELS


def _new_ax(ax: Axes | None, figsize=(6.4, 4.2)) -> Axes:
    if ax is not None:
        return ax
    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig.add_subplot(1, 1, 1)


def _fmt_steps(x: float, _pos=None) -> str:
    if x == 0:
        return "0"
    if abs(x) >= 1e6:
        return f"{x / 1e6:g}M"
    if abs(x) >= 1e3:
        return f"{x / 1e3:g}k"
    return f"{x:g}"


def _style_x(ax: Axes, log_x: bool, x_axis: str = "interactions") -> None:
    """The x axis of a curve or Kaplan-Meier panel: ``x_axis`` (:data:`acvsdps.analysis.options.X_AXES`) named on its label."""
    from matplotlib.ticker import FuncFormatter

    if log_x:
        ax.set_xscale("log")
    ax.xaxis.set_major_formatter(FuncFormatter(_fmt_steps))
    ax.set_xlabel(X_LABELS[x_axis] + (", log scale" if log_x else ""))
    ax.grid(True, alpha=0.25, which="major")


# ---------------------------------------------------------------------------------------------------
# plot functions (one Axes each)
# ---------------------------------------------------------------------------------------------------


def plot_curves(
    agg: pd.DataFrame,
    labels: Sequence[str] | None = None,
    ax: Axes | None = None,
    curves: pd.DataFrame | None = None,
    log_x: bool = False,
    min_frac: float = 0.5,
    ylabel: str = "time per episode (steps)",
    colors: Mapping[str, str] | None = None,
    x_axis: str = "interactions",
) -> Axes:
    """Aggregate curves (:func:`acvsdps.analysis.aggregate_curves`) with their CI band, one colour per
    configuration: solid with its band where all of a configuration's runs have data, dashed (no band)
    where only some do but at least ``min_frac`` of them.  With
    ``curves`` (:func:`~acvsdps.analysis.run_curves`), each run is drawn faintly underneath.  ``x_axis``:
    what the grid is (:data:`acvsdps.analysis.walltime.X_COLUMNS`), named on the axis."""
    x = X_COLUMNS[x_axis]
    ax = _new_ax(ax)
    labels = list(labels) if labels is not None else list(dict.fromkeys(agg["label"]))
    for label in labels:
        a = agg[agg["label"] == label]
        if a.empty:
            continue
        color = _color(colors, label)
        n_runs = int(a["n_runs"].iloc[0])
        if curves is not None:
            c = curves[curves["label"] == label]
            for _, g in c.groupby("seed"):
                ax.step(g[x], g["value"], where="post", color=color, alpha=0.18, lw=0.6, zorder=1)
        full = a["n"] == n_runs
        some = a["n"] >= max(1, math.ceil(min_frac * n_runs))
        # dashed where only some of the runs have data (before the last run's first episode, past the
        # shortest run's end), solid with its band where all n do
        ax.step(a[x], a["value"].where(some), where="post", color=color, lw=1.1, ls=(0, (3, 2)), zorder=3)
        ax.fill_between(a[x], a["lo"].where(full), a["hi"].where(full), color=color, alpha=0.22, lw=0, step="post", zorder=2)
        ax.step(a[x], a["value"].where(full), where="post", color=color, lw=1.8, label=f"{label} (n={n_runs})", zorder=4)
    _style_x(ax, log_x, x_axis)
    ax.set_ylabel(ylabel)
    if labels:
        ax.legend(fontsize=8, loc="best")
    return ax


def plot_pooled(
    pooled: pd.DataFrame, labels: Sequence[str] | None = None, ax: Axes | None = None, log_x: bool = False,
    ylabel: str = "time per episode (steps)", show_raw: bool = True, colors: Mapping[str, str] | None = None,
    x_axis: str = "interactions",
) -> Axes:
    """The original code's pooled, smoothed view (:func:`acvsdps.analysis.pooled_curve`); the pooled
    raw episodes as faint dots when ``show_raw``."""
    ax = _new_ax(ax)
    x = X_COLUMNS[x_axis]
    labels = list(labels) if labels is not None else list(dict.fromkeys(pooled["label"]))
    for label in labels:
        p = pooled[pooled["label"] == label]
        if p.empty:
            continue
        color = _color(colors, label)
        if show_raw:
            ax.scatter(p[x], p["raw"], s=5, color=color, alpha=0.3, lw=0, zorder=1, rasterized=True)
        ax.plot(p[x], p["value"], color=color, lw=1.6, label=f"{label} (pooled n={int(p['n_runs'].iloc[0])})", zorder=3)
    _style_x(ax, log_x, x_axis)
    ax.set_ylabel(ylabel)
    if labels:
        ax.legend(fontsize=8, loc="best")
    return ax


def plot_policy(
    meta: dict[str, Any], ax: Axes | None = None, title: str | None = None, which: str = "final",
    colorbar: bool = True, n_pos: int = 201, n_vel: int = 141, starts: bool = True, view: A.PolicyView | None = None,
) -> Axes:
    """Fig. 1 panel: a run's policy as the action over the (position, velocity) plane (diverging colour
    scale, -1 blue .. +1 red; outputs beyond +-1 saturate the colour), with the noise-free trajectory
    from the start state (-0.5, 0) drawn on top; an open-loop controller (a DMP), which has no such map,
    by its trajectory alone, each state coloured by the action sent there.  ``starts`` (final policy only): the policy is also run
    from every start of claim 6's grid (:func:`acvsdps.analysis.generalization.policy_on_grid`) and the starts
    from which it does not reach the goal are marked.  ``view``: what :func:`acvsdps.analysis.policy_view`
    computed of ``meta`` (:func:`acvsdps.report.results.compute` does, for the figures); computed here if not given."""
    ax = _new_ax(ax, figsize=(5.5, 4.2))
    view = view or A.policy_view(meta, which=which, n_pos=n_pos, n_vel=n_vel, starts=starts)
    p, v, a = view.p, view.v, view.action
    traj = view.trajectory
    norm = Normalize(vmin=-1.0, vmax=1.0)
    if a is not None:
        im = ax.imshow(a, origin="lower", extent=(p[0], p[-1], v[0], v[-1]), aspect="auto", cmap="RdBu_r", norm=norm, interpolation="nearest")
        ax.plot(traj["p"], traj["v"], color="black", lw=1.3, path_effects=[pe.Stroke(linewidth=2.8, foreground="white"), pe.Normal()],
                label="trajectory from (-0.5, 0)")
    else:  # an open-loop controller (a DMP) has no map over the states: its trajectory, coloured by the action it sends there
        a = traj["action"].to_numpy()[:-1]
        ax.plot(traj["p"], traj["v"], color="0.6", lw=0.8, zorder=1)
        im = ax.scatter(traj["p"].iloc[:-1], traj["v"].iloc[:-1], c=a, cmap="RdBu_r", norm=norm, s=9, lw=0, zorder=2,
                        label="trajectory from (-0.5, 0), coloured by its action")
        ax.set_ylim(v[0], v[-1])
        ax.set_facecolor("0.96")
    ax.plot(traj["p"].iloc[0], traj["v"].iloc[0], "o", color="black", mec="white", ms=6, label="start")
    end_marker = "*" if traj.attrs["reached_goal"] else "x"
    ax.plot(traj["p"].iloc[-1], traj["v"].iloc[-1], end_marker, color="black", mec="white", ms=10,
            label="goal reached" if traj.attrs["reached_goal"] else "end (time limit)")
    reach = ""
    if view.starts is not None:
        g = view.starts
        fail = ~g["reached_goal"]
        n_fail, n_all = int(fail.sum()), int(fail.size)
        if n_fail:
            ax.plot(g["p"][fail], g["v"][fail], "x", color="black", ms=4.5, mew=1.1, label=f"grid start it fails from ({n_fail})",
                    path_effects=[pe.Stroke(linewidth=2.6, foreground="white"), pe.Normal()])
        reach = f"; goal from {n_all - n_fail} of {n_all} grid starts"
    ax.axvline(A.GOAL_POSITION, color="k", ls="--", lw=0.8)
    ax.text(A.GOAL_POSITION, v[-1], "goal ", va="top", ha="right", fontsize=8,  # left of its line, on a light box: readable on any colour
            bbox=dict(facecolor="white", alpha=0.75, lw=0, pad=0.8))
    ax.set_xlim(p[0], max(p[-1], float(traj["p"].max())))
    ax.set_xlabel("position p")
    ax.set_ylabel("velocity v")
    steps = traj.attrs["length"]
    outcome = f"goal in {steps} steps" if traj.attrs["reached_goal"] else f"no goal in {steps} steps"
    ax.set_title(title if title is not None else f"{A.meta_label(meta)}, seed {meta.get('seed')} ({outcome})", fontsize=10)
    ax.legend(fontsize=7, loc="lower left", framealpha=0.8)
    if colorbar:
        cb = ax.figure.colorbar(im, ax=ax, extend="both" if np.nanmax(np.abs(a)) > 1 else "neither")
        cb.set_label("action (acceleration)")
    ax._acvsdps_outcome = outcome + reach  # for captions
    return ax


def plot_km(
    curves: Sequence[A.KMCurve], ax: Axes | None = None, log_x: bool = False, band: bool = True,
    colors: Mapping[str, str] | None = None, x_axis: str = "interactions",
) -> Axes:
    """Kaplan-Meier curves (:func:`acvsdps.analysis.km_curves`): the estimated fraction of runs whose
    measure happened by each interaction count (step curves; ``x_axis="time"``: by each seed's
    wall-clock seconds), 95% pointwise CI band (Greenwood, log-log), censored runs as ``|`` ticks."""
    ax = _new_ax(ax)
    firsts = [float(np.min(c.km.t)) for c in curves if len(c.km.t)]
    floor = 1.0 if x_axis == "interactions" else 1e-3
    x0 = 0.0 if not log_x else max(floor, 0.5 * min(firsts)) if firsts else floor  # one start for all
    for c in curves:
        km, color = c.km, _color(colors, c.label)
        x = np.concatenate([[x0], km.t, [c.end]])
        y = np.concatenate([[0.0], km.F, [km.F[-1] if len(km.F) else 0.0]])
        ax.step(x, y, where="post", color=color, lw=1.8, label=f"{c.label} ({c.n_reached}/{c.n} reached)")
        if band and km.n_events:
            lo = np.concatenate([[0.0], np.nan_to_num(km.lo, nan=np.nan), [km.lo[-1]]])
            hi = np.concatenate([[0.0], km.hi, [km.hi[-1]]])
            ax.fill_between(x, lo, hi, step="post", color=color, alpha=0.15, lw=0)
        if len(c.censored):
            ax.plot(c.censored, c.at_censored, "|", color=color, ms=9, mew=1.4)
    _style_x(ax, log_x, x_axis)
    ax.set_ylim(-0.02, 1.02)
    ax.set_ylabel("fraction of runs (Kaplan-Meier)")
    if curves:
        ax.legend(fontsize=8, loc="best")
    return ax


def plot_outcomes(counts: pd.DataFrame, ax: Axes | None = None) -> Axes:
    """Run outcomes per configuration (:func:`acvsdps.analysis.outcome_counts`) as stacked bars."""
    ax = _new_ax(ax, figsize=(7.5, 3.6))
    colors = {A.STAYED: "#2ca02c", A.STUCK: "#9467bd", A.COLLAPSED: "#ff7f0e", A.REACHED: "#bcbd22", A.NEVER: "#7f7f7f"}
    labels = list(counts.index)
    left = np.zeros(len(labels))
    y = np.arange(len(labels))
    for o in A.OUTCOMES:
        w = counts[o].to_numpy(float) if len(labels) else np.zeros(0)
        ax.barh(y, w, left=left, color=colors[o], label=o, edgecolor="white")
        for yi, (l, wi) in enumerate(zip(left, w)):
            if wi:
                ax.text(l + wi / 2, yi, str(int(wi)), ha="center", va="center", fontsize=8, color="white")
        left += w
    ax.set_yticks(y, _outcome_ticks(counts))
    ax.invert_yaxis()
    ax.set_xlabel("runs")
    from matplotlib.transforms import offset_copy

    # under the x label (40 points below the axes whatever their height), right-aligned with the axes, so it
    # never runs off the figure's right edge
    ax.legend(fontsize=7, loc="upper right", bbox_to_anchor=(1.0, 0.0), bbox_transform=offset_copy(ax.transAxes, ax.figure, y=-40, units="points"),
              ncol=3, frameon=False)
    return ax


#: A bar chart's configuration labels wrap at this many characters (at a word: a long settings tag on a line of its own).
LABEL_WRAP = 44


def _outcome_ticks(counts: pd.DataFrame) -> list[str]:
    """The outcome chart's configuration labels, ``"LABEL (n=N)"``, wrapped at :data:`LABEL_WRAP` (at a word)."""
    import textwrap

    ticks = [f"{l} (n={int(t)})" for l, t in zip(counts.index, counts["total"])]
    return ["\n".join(textwrap.wrap(t, LABEL_WRAP, break_long_words=False, break_on_hyphens=False)) or t for t in ticks]


def _color(colors: Mapping[str, str] | None, label: str) -> str:
    return (colors or {}).get(label) or A.config_color(label)


def _short_steps(x: float) -> str:
    """An interaction count in three significant digits: ``199``, ``1.96k``, ``43.9k``, ``1.2M``."""
    if abs(x) >= 1e6:
        return f"{x / 1e6:.3g}M"
    return f"{x / 1e3:.3g}k" if abs(x) >= 1e3 else f"{x:.0f}"


def plot_ladder(lad: Any, ax: Axes | None = None, colors: Mapping[str, str] | None = None, labels: bool = True) -> Axes:
    """A factor ladder on one measure (:class:`acvsdps.analysis.ladder.Ladder`): one row per rung, bottom rung at
    the bottom; a dot at its KM median with its bootstrap CI as a bar, on a log axis of interactions; a median not
    reached as an open triangle at the rung's largest time (the median lies beyond it), a CI unbounded above as an
    arrow at the axes' right edge; the endpoints as stars, a dotted line at each one's median."""
    ax = _new_ax(ax, figsize=(6.0, 4.4))
    t = lad.rows.reset_index(drop=True)
    vals = np.concatenate([t[c].to_numpy(float) for c in ("median", "median_lo", "median_hi", "largest")]) if len(t) else np.zeros(0)
    finite = vals[np.isfinite(vals) & (vals > 0)]
    lo_x, hi_x = (float(finite.min()) / 2.5, float(finite.max()) * 2.5) if len(finite) else (1.0, 1e6)
    ax.set_xscale("log")
    ax.set_xlim(lo_x, hi_x)
    for y, r in t.iterrows():
        if not isinstance(r["label"], str) or pd.isna(r["n"]):
            ax.text(lo_x * 1.15, y, "no runs", va="center", ha="left", fontsize=8, color="gray")
            continue
        color = _color(colors, r["label"])
        med, lo, hi, largest = (float(r[c]) for c in ("median", "median_lo", "median_hi", "largest"))
        if np.isfinite(lo):
            right = hi if np.isfinite(hi) else hi_x
            ax.plot([lo, right], [y, y], color=color, lw=2.2, alpha=0.55, solid_capstyle="butt", zorder=2)
            if not np.isfinite(hi):
                ax.annotate("", xy=(hi_x, y), xytext=(hi_x / 1.6, y), arrowprops=dict(arrowstyle="->", color=color, lw=1.4), zorder=3)
            else:
                ax.plot([hi, hi], [y - 0.15, y + 0.15], color=color, lw=1.2, zorder=2)
            ax.plot([lo, lo], [y - 0.15, y + 0.15], color=color, lw=1.2, zorder=2)
        marker = "*" if r["endpoint"] else "o"
        if np.isfinite(med):
            ax.plot(med, y, marker, color=color, ms=13 if r["endpoint"] else 7, mec="black", mew=0.6, zorder=4)
            ax.annotate(_short_steps(med), (med, y), xytext=(0, 6), textcoords="offset points", ha="center", va="bottom", fontsize=7)
        else:  # not reached: the median lies beyond the largest time
            ax.plot(largest, y, ">", color="white", mec=color, mew=1.6, ms=8, zorder=4)
            ax.annotate(f"> {_short_steps(largest)}", (largest, y), xytext=(0, 6), textcoords="offset points", ha="center", va="bottom", fontsize=7)
        if r["endpoint"] and np.isfinite(med):
            ax.axvline(med, color=color, ls=":", lw=1.0, zorder=1)
    ax.set_yticks(range(len(t)))
    if labels:
        names = [f"{n} (n={int(k)})" if not pd.isna(k) else f"{n} (no runs)" for n, k in zip(t["rung"], t["n"])]
        ax.set_yticklabels(names, fontsize=8)
        for tick, e in zip(ax.get_yticklabels(), t["endpoint"]):
            if e:
                tick.set_fontweight("bold")
    else:
        ax.set_yticklabels([])
    ax.set_ylim(-0.7, len(t) - 0.3)
    _style_x(ax, True)
    ax.set_xlabel("interactions with the environment (KM median, log scale)")
    ax.grid(True, axis="x", alpha=0.25, which="both")
    return ax
