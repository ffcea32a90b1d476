"""The paper's figures (spec §6) and a sample-complexity figure, from the tables of :mod:`acvsdps.analysis`.

matplotlib only, through ``matplotlib.figure.Figure`` and the Agg canvas (no ``pyplot`` global state,
no torch).  Plot functions take ``ax=None`` (a new figure is made) and return the Axes; figure
functions write a PNG and a PDF and say, on the figure, how many runs each curve has and what the band
is.  A configuration has the same colour in every figure (:func:`acvsdps.analysis.config_color`).
A figure whose configurations are partly missing still draws what exists and says what is missing.
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import io
import math
import os
import shutil
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import matplotlib.patheffects as pe
import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg  # every figure draws on an Agg canvas: no display, no pyplot state
from matplotlib.colors import Normalize
from matplotlib.figure import Figure

from . import analysis as A
from . import generalization as G
from .config import ConfigError

VIEWS = ("per-run", "pooled")

#: Default analysis options shared by the figures, the report and the CLI.  ``stay``: the stay rule
#: (:class:`acvsdps.analysis.StayRule`); :func:`options` also takes its fields (``threshold``,
#: ``min_after``, ``stay_frac``, ``stay_window``) one by one, as the CLI gives them.
DEFAULTS: dict[str, Any] = {
    "episodes": "paper",
    "stat": "mean",
    "stay": A.StayRule(),
    "measure": "stay",
    "log_x": False,
    "seed": None,
    "view": "per-run",
    "window": 50,
    "n_resamples": 1000,
    "boot_seed": 0,
    "confidence": 0.95,
    "n_points": 300,
    "min_frac": 0.5,
    "show_runs": True,
    "protocol": "paper",
    "env": "mountaincar",
}


#: The :class:`~acvsdps.analysis.StayRule` fields :func:`options` takes one by one.
STAY_FIELDS = tuple(f.name for f in dataclasses.fields(A.StayRule))


def options(**kw: Any) -> dict[str, Any]:
    """:data:`DEFAULTS` updated with ``kw`` (unknown names and bad values raise AnalysisError).  The stay
    rule comes as ``stay`` (a StayRule) or as its fields (``threshold=150``: the default rule with
    that threshold), not both; the result holds it as ``o["stay"]`` only."""
    unknown = set(kw) - set(DEFAULTS) - set(STAY_FIELDS)
    if unknown:
        raise A.AnalysisError(f"unknown option(s): {', '.join(sorted(unknown))}")
    given = {k: v for k, v in kw.items() if v is not None or k == "seed"}
    fields = {k: given.pop(k) for k in STAY_FIELDS if k in given}
    if fields and "stay" in given:
        raise A.AnalysisError(f"give the stay rule as stay= or as {', '.join(sorted(fields))}, not both")
    o = {**DEFAULTS, **given}
    A.check_episodes(o["episodes"])
    A.check_stat(o["stat"])
    A._check_measure(o["measure"])
    if o["view"] not in VIEWS:
        raise A.AnalysisError(f"unknown view {o['view']!r}: choose one of {', '.join(VIEWS)}")
    if int(o["window"]) < 1:
        raise A.AnalysisError(f"window must be a positive number of episodes, got {o['window']}")
    if fields:
        o["stay"] = A.StayRule(**fields)  # validates (AnalysisError); unnamed fields keep their defaults
    elif not isinstance(o["stay"], A.StayRule):
        raise A.AnalysisError(f"stay must be a StayRule, got {type(o['stay']).__name__}")
    if int(o["boot_seed"]) < 0:
        raise A.AnalysisError(f"--boot-seed must be >= 0, got {o['boot_seed']}")
    return o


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


def _style_x(ax: Axes, log_x: bool) -> None:
    from matplotlib.ticker import FuncFormatter

    if log_x:
        ax.set_xscale("log")
    ax.xaxis.set_major_formatter(FuncFormatter(_fmt_steps))
    ax.set_xlabel("interactions with the environment (counted env steps)" + (", log scale" if log_x else ""))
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
) -> Axes:
    """Aggregate curves (:func:`acvsdps.analysis.aggregate_curves`) with their CI band, one colour per
    configuration: solid with its band where all of a configuration's runs have data, dashed (no band)
    where only some do but at least ``min_frac`` of them.  With
    ``curves`` (:func:`~acvsdps.analysis.run_curves`), each run is drawn faintly underneath."""
    ax = _new_ax(ax)
    labels = list(labels) if labels is not None else A.ordered_labels(agg["label"])
    for label in labels:
        a = agg[agg["label"] == label]
        if a.empty:
            continue
        color = A.config_color(label)
        n_runs = int(a["n_runs"].iloc[0])
        if curves is not None:
            c = curves[curves["label"] == label]
            for _, g in c.groupby("seed"):
                ax.step(g["env_steps"], g["value"], where="post", color=color, alpha=0.18, lw=0.6, zorder=1)
        full = a["n"] == n_runs
        some = a["n"] >= max(1, math.ceil(min_frac * n_runs))
        # dashed where only some of the runs have data (before the last run's first episode, past the
        # shortest run's end), solid with its band where all n do
        ax.step(a["env_steps"], a["value"].where(some), where="post", color=color, lw=1.1, ls=(0, (3, 2)), zorder=3)
        ax.fill_between(a["env_steps"], a["lo"].where(full), a["hi"].where(full), color=color, alpha=0.22, lw=0, step="post", zorder=2)
        ax.step(a["env_steps"], a["value"].where(full), where="post", color=color, lw=1.8, label=f"{label} (n={n_runs})", zorder=4)
    _style_x(ax, log_x)
    ax.set_ylabel(ylabel)
    if labels:
        ax.legend(fontsize=8, loc="best")
    return ax


def plot_pooled(
    pooled: pd.DataFrame, labels: Sequence[str] | None = None, ax: Axes | None = None, log_x: bool = False,
    ylabel: str = "time per episode (steps)", show_raw: bool = True,
) -> Axes:
    """The original code's pooled, smoothed view (:func:`acvsdps.analysis.pooled_curve`); the pooled
    raw episodes as faint dots when ``show_raw``."""
    ax = _new_ax(ax)
    labels = list(labels) if labels is not None else A.ordered_labels(pooled["label"])
    for label in labels:
        p = pooled[pooled["label"] == label]
        if p.empty:
            continue
        color = A.config_color(label)
        if show_raw:
            ax.scatter(p["env_steps"], p["raw"], s=5, color=color, alpha=0.3, lw=0, zorder=1, rasterized=True)
        ax.plot(p["env_steps"], p["value"], color=color, lw=1.6, label=f"{label} (pooled n={int(p['n_runs'].iloc[0])})", zorder=3)
    _style_x(ax, log_x)
    ax.set_ylabel(ylabel)
    if labels:
        ax.legend(fontsize=8, loc="best")
    return ax


def plot_policy(
    meta: dict[str, Any], ax: Axes | None = None, title: str | None = None, which: str = "final",
    colorbar: bool = True, n_pos: int = 201, n_vel: int = 141, starts: bool = True,
) -> Axes:
    """Fig. 1 panel: a run's policy as the action over the (position, velocity) plane (diverging colour
    scale, -1 blue .. +1 red; outputs beyond +-1 saturate the colour), with the noise-free trajectory
    from the start state (-0.5, 0) drawn on top.  ``starts`` (final policy only): the policy is also run
    from every start of claim 6's grid (:func:`acvsdps.generalization.policy_on_grid`) and the starts
    from which it does not reach the goal are marked."""
    ax = _new_ax(ax, figsize=(5.5, 4.2))
    p, v, a = A.policy_map(meta, n_pos=n_pos, n_vel=n_vel, which=which)
    im = ax.imshow(a, origin="lower", extent=(p[0], p[-1], v[0], v[-1]), aspect="auto", cmap="RdBu_r",
                   norm=Normalize(vmin=-1.0, vmax=1.0), interpolation="nearest")
    traj = A.policy_trajectory(meta, which=which)
    ax.plot(traj["p"], traj["v"], color="black", lw=1.3, path_effects=[pe.Stroke(linewidth=2.8, foreground="white"), pe.Normal()],
            label="trajectory from (-0.5, 0)")
    ax.plot(traj["p"].iloc[0], traj["v"].iloc[0], "o", color="black", mec="white", ms=6, label="start")
    end_marker = "*" if traj.attrs["reached_goal"] else "x"
    ax.plot(traj["p"].iloc[-1], traj["v"].iloc[-1], end_marker, color="black", mec="white", ms=10,
            label="goal reached" if traj.attrs["reached_goal"] else "end (time limit)")
    reach = ""
    if starts and which == "final":
        g = G.policy_on_grid(meta)
        fail = ~g["reached_goal"]
        n_fail, n_all = int(fail.sum()), int(fail.size)
        if n_fail:
            ax.plot(g["p"][fail], g["v"][fail], "x", color="black", ms=4.5, mew=1.1, label=f"grid start it fails from ({n_fail})",
                    path_effects=[pe.Stroke(linewidth=2.6, foreground="white"), pe.Normal()])
        reach = f"; goal from {n_all - n_fail} of {n_all} grid starts"
    ax.axvline(A.GOAL_POSITION, color="k", ls="--", lw=0.8)
    ax.text(A.GOAL_POSITION, v[-1], " goal", va="top", ha="left", fontsize=8)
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
    sc: pd.DataFrame, measure: str = "stay", labels: Sequence[str] | None = None, ax: Axes | None = None,
    log_x: bool = False, band: bool = True,
) -> Axes:
    """Kaplan-Meier estimate of the fraction of runs whose ``measure`` happened by each interaction
    count (step curves), 95% pointwise CI band (Greenwood, log-log), censored runs as ``|`` ticks."""
    ax = _new_ax(ax)
    sc = sc[sc["n_episodes"] > 0]
    labels = list(labels) if labels is not None else A.ordered_labels(sc["label"])
    shown = sc[sc["label"].isin(labels)]
    x0 = 0.0 if not log_x else max(1.0, 0.5 * float(shown[measure].min())) if len(shown) else 1.0  # one start for all
    for label in labels:
        s = sc[sc["label"] == label]
        if s.empty:
            continue
        t, obs = s[measure].to_numpy(float), s[f"{measure}_observed"].to_numpy(bool)
        km = A.kaplan_meier(t, obs)
        color = A.config_color(label)
        x = np.concatenate([[x0], km.t, [float(s["end"].max())]])
        y = np.concatenate([[0.0], km.F, [km.F[-1] if len(km.F) else 0.0]])
        ax.step(x, y, where="post", color=color, lw=1.8, label=f"{label} ({int(obs.sum())}/{len(s)} reached)")
        if band and km.n_events:
            lo = np.concatenate([[0.0], np.nan_to_num(km.lo, nan=np.nan), [km.lo[-1]]])
            hi = np.concatenate([[0.0], km.hi, [km.hi[-1]]])
            ax.fill_between(x, lo, hi, step="post", color=color, alpha=0.15, lw=0)
        cens = t[~obs]
        if len(cens):
            ax.plot(cens, [km.at(c) for c in cens], "|", color=color, ms=9, mew=1.4)
    _style_x(ax, log_x)
    ax.set_ylim(-0.02, 1.02)
    ax.set_ylabel("fraction of runs (Kaplan-Meier)")
    if labels:
        ax.legend(fontsize=8, loc="best")
    return ax


def plot_outcomes(outcomes: pd.DataFrame, ax: Axes | None = None) -> Axes:
    """Run outcomes per configuration (:func:`acvsdps.analysis.outcome_labels`) as stacked bars."""
    ax = _new_ax(ax, figsize=(7.5, 3.6))
    counts = A.outcome_counts(outcomes)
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
    ax.set_yticks(y, [f"{l} (n={int(t)})" for l, t in zip(labels, counts["total"])] if len(labels) else [])
    ax.invert_yaxis()
    ax.set_xlabel("runs")
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.22), ncol=3, frameon=False)
    return ax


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

    @property
    def png(self) -> Path:
        return next(p for p in self.paths if p.suffix == ".png")


def write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (:func:`acvsdps.logs.atomic_write_bytes`)."""
    from .logs import atomic_write_bytes

    atomic_write_bytes(Path(path), data)


def _save(fig: Figure, out_dir: Path, name: str) -> list[Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for ext in ("png", "pdf"):
        path = out_dir / f"{name}.{ext}"
        buf = io.BytesIO()
        fig.savefig(buf, format=ext, dpi=130 if ext == "png" else None, metadata=None if ext == "png" else {"Creator": "acvsdps"})
        write_bytes(path, buf.getvalue())
        paths.append(path)
    return paths


@contextlib.contextmanager
def staged_output(out_dir: str | Path) -> Iterator[Path]:
    """Write a command's outputs all or nothing: yields a hidden staging folder inside ``out_dir``;
    when the block ends, every file written there is renamed into place (renames within one file
    system need no space), and the staging folder is removed whatever happens.

    A failed write (a full disk, a read-only folder) or any error in the block leaves ``out_dir`` as
    it was: no partial file replaces a good one, and no earlier figure is replaced by a new one while
    others stay old.  (Only a rename failing after every target was checked, say the folder made
    read-only meanwhile, could leave some files new.)  An OSError becomes a one-line
    :class:`ConfigError` naming the file in ``out_dir`` it was meant for."""
    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        stage = Path(tempfile.mkdtemp(prefix=".acvsdps-staging-", dir=out_dir))
    except OSError as e:
        raise ConfigError(f"cannot write into output folder {str(out_dir)!r}: {e.strerror or e}") from None
    renamed = 0
    try:
        yield stage
        moves = [(src, out_dir / src.relative_to(stage)) for src in sorted(stage.rglob("*")) if src.is_file()]
        for _, dst in moves:  # check every target before the first rename: a failure here changes nothing
            if dst.is_dir():
                raise ConfigError(f"cannot write {str(dst)!r}: a folder of that name is in the way (nothing in {str(out_dir)!r} was changed)")
            dst.parent.mkdir(parents=True, exist_ok=True)
        for src, dst in moves:
            os.replace(src, dst)
            renamed += 1
    except OSError as e:
        name = str(e.filename) if e.filename else str(out_dir)
        if name.startswith(str(stage)):
            name = str(out_dir / Path(name).relative_to(stage))
        code = f" [{errno.errorcode[e.errno]}]" if e.errno in errno.errorcode else ""
        what = f"{renamed} file(s) in {str(out_dir)!r} were already replaced" if renamed else f"nothing in {str(out_dir)!r} was changed"
        raise ConfigError(f"cannot write {name!r}: {e.strerror or e}{code} ({what})") from None
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _figure(ncols: int, width: float = 6.0, height: float = 4.4) -> tuple[Figure, list[Axes]]:
    fig = Figure(figsize=(width * ncols, height), layout="constrained")
    FigureCanvasAgg(fig)
    axes = [fig.add_subplot(1, ncols, i + 1) for i in range(ncols)]
    return fig, axes


def _resolve(df: pd.DataFrame, bases: Sequence[str], o: dict[str, Any]) -> tuple[list[str], list[str]]:
    """Labels present in ``df`` for the wanted base labels (at the options' protocol/env), and the missing ones."""
    present, missing = [], []
    for b in bases:
        lab, want = A.find_label(df["label"].unique() if len(df) else [], b, o["protocol"], o["env"], df)
        (present if lab else missing).append(lab or want)
    return present, missing


def _band_text(o: dict[str, Any]) -> str:
    if o["view"] == "pooled":
        return (f"pooled view (original code): all chosen episodes of all runs merged, sorted by interactions, cut at the "
                f"shortest run, trailing sliding mean over {o['window']} episodes; no band")
    return (f"line: {A.STAT_NAMES[o['stat']]} over runs; band: {int(round(o['confidence'] * 100))}% percentile-bootstrap CI "
            f"({o['n_resamples']} resamples of runs); solid where all n runs have data, dashed where only >= {int(o['min_frac'] * 100)}% do"
            + ("; faint: single runs" if o["show_runs"] else ""))


def _episodes_text(o: dict[str, Any]) -> str:
    return f"episodes ({o['episodes']}): {A.EPISODE_DESCRIPTIONS[o['episodes']]}"


def _footer(fig: Figure, lines: list[str]) -> None:
    """The figure's own caption under the axes, wrapped to the figure's width."""
    import textwrap

    width = max(60, int(fig.get_figwidth() * 17))  # characters per line at 7.5 pt
    wrapped = [w for line in lines for w in textwrap.wrap(line, width, subsequent_indent="  ")]
    fig.supxlabel("\n".join(wrapped), fontsize=7.5, x=0.01, ha="left", color="#333333")


def _empty_y(ax: Axes, metric: str) -> None:
    ax.set_ylim(*((0, 1000) if metric == "length" else (-110, 110)))


def _curves_panel(ax: Axes, df: pd.DataFrame, labels: list[str], metric: str, o: dict[str, Any], ylabel: str) -> None:
    sub = df[df["label"].isin(labels)]
    if sub.empty:
        ax.text(0.5, 0.5, "no runs", transform=ax.transAxes, ha="center", va="center", fontsize=12, color="gray")
        _empty_y(ax, metric)
        _style_x(ax, o["log_x"])
        ax.set_xticks([])
        ax.set_ylabel(ylabel)
        return
    if o["view"] == "pooled":
        plot_pooled(A.pooled_curve(sub, metric, o["episodes"], int(o["window"])), labels, ax=ax, log_x=o["log_x"], ylabel=ylabel)
        return
    if A.select_episodes(sub, o["episodes"]).empty:
        ax.text(0.5, 0.5, f"no episodes of the chosen kind ({o['episodes']})\nin these runs", transform=ax.transAxes,
                ha="center", va="center", fontsize=11, color="gray")
        for lab in labels:
            ax.plot([], [], color=A.config_color(lab), label=f"{lab} (n={sub.loc[sub['label'] == lab, 'seed'].nunique()})")
        ax.legend(fontsize=8, loc="best")
        ax.set_xlim(1 if o["log_x"] else 0, max(10, float(sub["env_steps"].max())))
        _empty_y(ax, metric)
        _style_x(ax, o["log_x"])
        ax.set_ylabel(ylabel)
        return
    grid = A.interaction_grid(sub, n_points=int(o["n_points"]), log=o["log_x"], episodes=o["episodes"])
    curves = A.run_curves(sub, metric, o["episodes"], grid=grid)
    agg = A.aggregate_curves(curves, o["stat"], o["confidence"], int(o["n_resamples"]), int(o["boot_seed"]))
    plot_curves(agg, labels, ax=ax, curves=curves if o["show_runs"] else None, log_x=o["log_x"], min_frac=o["min_frac"], ylabel=ylabel)
    if metric == "length":
        ax.axhline(o["stay"].threshold, color="k", ls=":", lw=0.8)
        ax.text(ax.get_xlim()[0], o["stay"].threshold, f" threshold {o['stay'].threshold:g}", ha="left", va="bottom", fontsize=7,
                bbox=dict(facecolor="white", alpha=0.75, lw=0, pad=0.5), zorder=5)


def _n_text(df: pd.DataFrame, labels: list[str]) -> str:
    runs = A.run_table(df)
    return ", ".join(f"{l}: n={int((runs['label'] == l).sum())}" for l in labels)


def _missing_text(missing: list[str]) -> list[str]:
    return [f"MISSING (no runs in this folder): {', '.join(missing)}"] if missing else []


def figure_policies(df: pd.DataFrame, metas: list[dict[str, Any]], out_dir: Path, o: dict[str, Any], sc: pd.DataFrame) -> FigureInfo:
    """Fig. 1: final policies of CMA-ES (a) and DDPG (b): ``o['seed']``, or else the run with the median
    sample complexity among the runs that learned (``o['measure']`` observed: by default, the run stays
    at or under the threshold), as the paper's figure shows what each algorithm learns; the panel
    says how many of the runs learned (all runs when none did)."""
    fig, axes = _figure(2, width=5.6, height=4.6)
    by_label_seed = {(A.meta_label(m), m.get("seed")): m for m in metas if m.get("complete") and m.get("final_params") is not None}
    # the metas' labels have no [cfg] suffix: map each df label to its cfg
    cfg_of = df.drop_duplicates("label").set_index("label")["cfg"].to_dict() if len(df) else {}
    by_cfg_seed = {(m.get("config_id"), m.get("seed")): m for m in metas if m.get("complete") and m.get("final_params") is not None}
    shown, missing, notes = [], [], []
    for ax, base, letter in zip(axes, ("CMA-ES 5x5", "DDPG x1 5x5"), "ab"):
        present, miss = _resolve(df, [base], o)
        if not present:  # fall back to any configuration of that algorithm
            algo = "cmaes" if base.startswith("CMA") else "ddpg"
            others = A.ordered_labels(df.loc[df["algo"] == algo, "label"]) if len(df) else []
            present = others[:1]
            if present:
                notes.append(f"{miss[0]} missing: showing {present[0]} instead")
        if not present:
            missing += miss
            ax.text(0.5, 0.5, f"no {base.split()[0]} runs", transform=ax.transAxes, ha="center", va="center", color="gray", fontsize=12)
            ax.set_axis_off()
            continue
        label = present[0]
        seed = A.representative_seed(sc, label, o["measure"], o["seed"], learned_only=True)
        meta = by_cfg_seed.get((cfg_of.get(label), seed)) or by_label_seed.get((label, seed))
        if meta is None:
            why = f"seed {o['seed']} not found" if o["seed"] is not None else "no final parameters in _run.json"
            ax.text(0.5, 0.5, f"{label}: {why}", transform=ax.transAxes, ha="center", va="center", color="gray")
            ax.set_axis_off()
            notes.append(f"{label}: {why}")
            continue
        k, n = A.learned_runs(sc, label, o["measure"])
        learned = f"{k} of {n} runs learned" if k else f"none of the {n} runs learned"
        if o["seed"] is not None:
            how, what = "(chosen)", f"seed {seed} (chosen; {learned})"
        elif k:
            how, what = "- median of the runs that learned", f"seed {seed}, the median by {_measure_text(o)} of the {k} of {n} runs that learned"
        else:
            how, what = "- median of all runs", f"seed {seed}, the median by {_measure_text(o)} of all {n} runs (none learned)"
        plot_policy(meta, ax=ax, title=None, colorbar=(letter == "b"))
        ax.set_title(f"({letter}) {label}, seed {seed} {how}\n{learned} ({_learned_text(o)}); "
                     f"{'final distribution mean' if label.startswith('CMA') else 'final actor'}\n{ax._acvsdps_outcome}", fontsize=9)
        shown.append(f"{label} {what}")
    fig.suptitle("Fig. 1 - final policies: action over the (position, velocity) plane, trajectory from the start state", fontsize=11)
    lines = [f"shown: {'; '.join(shown) or 'nothing'}", f"a run learned when {_learned_rule(o)}",
             "colour: action in [-1, 1] (blue: push left, red: push right), "
             "noise-free policy evaluated on a 201x141 grid of states through the env's observation scaling; "
             f"x: the starts of claim 6's {G.N_POS}x{G.N_VEL} grid from which the policy does not reach the goal within {A.MAX_STEPS} steps"]
    lines += _missing_text(missing) + notes
    _footer(fig, lines)
    info = FigureInfo("fig1_policies", "Fig. 1 - final policies", ". ".join(lines), missing=missing)
    info.paths = _save(fig, out_dir, info.name)
    return info


def _learned_text(o: dict[str, Any]) -> str:
    """What "learned" means under the options' measure, as a verb phrase ("stay <= 200 steps")."""
    return f"stay <= {o['stay'].threshold:g} steps" if o["measure"] == "stay" else "reached the goal"


def _learned_rule(o: dict[str, Any]) -> str:
    """When a run counts as learned under the options' measure, as a clause."""
    return f"it stays: {o['stay'].describe()}" if o["measure"] == "stay" else "one of its chosen episodes reached the goal"


def _measure_text(o: dict[str, Any]) -> str:
    if o["measure"] == "stay":
        return f"time to stay <= {o['stay'].threshold:g} steps"
    return "time to first success"


def _curve_figure(df, out_dir, o, name, title, bases, metrics, panel_titles=None, groups=None) -> FigureInfo:
    groups = groups or [bases] * len(metrics)
    fig, axes = _figure(len(metrics))
    missing_all: list[str] = []
    present_all: list[str] = []
    for i, (ax, metric, bs) in enumerate(zip(axes, metrics, groups)):
        present, missing = _resolve(df, bs, o)
        for m in missing:
            if m not in missing_all:
                missing_all.append(m)
        for p in present:
            if p not in present_all:
                present_all.append(p)
        _curves_panel(ax, df, present, metric, o, A.METRICS[metric])
        if panel_titles:
            ax.set_title(panel_titles[i], fontsize=10)
    fig.suptitle(title, fontsize=11)
    lines = [_band_text(o), _episodes_text(o), "n = runs per configuration: " + (_n_text(df, present_all) or "none")]
    lines += _missing_text(missing_all)
    _footer(fig, lines)
    info = FigureInfo(name, title, ". ".join(lines), missing=missing_all)
    info.paths = _save(fig, out_dir, name)
    return info


def figure_sample_complexity(df: pd.DataFrame, out_dir: Path, o: dict[str, Any], sc: pd.DataFrame) -> FigureInfo:
    fig, axes = _figure(2)
    labels = A.ordered_labels(sc.loc[sc["n_episodes"] > 0, "label"])
    plot_km(sc, "first_success", labels, ax=axes[0], log_x=o["log_x"])
    axes[0].set_title("(a) first success: first chosen episode that reaches the goal", fontsize=10)
    plot_km(sc, "stay", labels, ax=axes[1], log_x=o["log_x"])
    axes[1].set_title(f"(b) stays at or under {o['stay'].threshold:g} steps ({o['stay'].describe(short=True)})", fontsize=10)
    present, missing = _resolve(df, A.PAPER_GRID, o)
    title = "Sample complexity - fraction of runs that got there, over interactions"
    lines = ["step: Kaplan-Meier estimate (runs that never got there are right-censored at their last interaction, ticks |); "
             "band: 95% pointwise CI (Greenwood, log-log)", f"stays: from the first episode of the final stretch with {o['stay'].describe()}",
             _episodes_text(o), "n = runs per configuration: " + (_n_text(df, labels) or "none")]
    lines += _missing_text(missing)
    fig.suptitle(title, fontsize=11)
    _footer(fig, lines)
    info = FigureInfo("fig5_sample_complexity", title, ". ".join(lines), missing=missing)
    info.paths = _save(fig, out_dir, info.name)
    return info


def figure_outcomes(df: pd.DataFrame, out_dir: Path, o: dict[str, Any]) -> FigureInfo:
    fig, axes = _figure(1, width=8.0, height=3.2 + 0.25 * max(1, df["label"].nunique() if len(df) else 1))
    outcomes = A.outcome_labels(df, o["episodes"], o["stay"])
    plot_outcomes(outcomes, ax=axes[0])
    title = "Run outcomes per configuration"
    fig.suptitle(title, fontsize=11)
    lines = [f"labels from the chosen episodes; learned = {o['stay'].describe()} (docs/analysis.md)", _episodes_text(o)]
    _footer(fig, lines)
    info = FigureInfo("fig6_outcomes", title, ". ".join(lines))
    info.paths = _save(fig, out_dir, info.name)
    return info


def build_figures(df: pd.DataFrame, metas: list[dict[str, Any]], out_dir: str | Path, **kw: Any) -> list[FigureInfo]:
    """Every figure, written to ``out_dir`` as PNG and PDF; returns what was written (see :func:`make_figures`)."""
    o = options(**kw)
    out_dir = Path(out_dir)
    df = A.with_labels(df)
    sc = A.sample_complexity(df, o["episodes"], o["stay"])
    infos = [figure_policies(df, metas, out_dir, o, sc)]
    view = "pooled view" if o["view"] == "pooled" else A.STAT_NAMES[o["stat"]]
    infos.append(_curve_figure(
        df, out_dir, o, "fig2_ddpg_vs_cmaes", f"Fig. 2 - DDPG vs CMA-ES: time (a) and reward (b) per episode ({view})",
        ["DDPG x1 5x5", "CMA-ES 5x5"], ["length", "episode_return"], ["(a) time per episode", "(b) reward per episode"]))
    infos.append(_curve_figure(
        df, out_dir, o, "fig3_minibatches", f"Fig. 3 - DDPG with 1 vs 4 minibatches per step: time per episode ({view})",
        ["DDPG x1 5x5", "DDPG x4 5x5"], ["length"]))
    infos.append(_curve_figure(
        df, out_dir, o, "fig4_sizes", f"Fig. 4 - actors of 51 (5x5) vs 281 (20x10) parameters: time per episode ({view})",
        None, ["length", "length"], ["(a) DDPG", "(b) CMA-ES"],
        groups=[["DDPG x1 5x5", "DDPG x1 20x10"] + [l for l in ("DDPG x4 5x5", "DDPG x4 20x10") if _has(df, l, o)],
                ["CMA-ES 5x5", "CMA-ES 20x10"]]))
    infos.append(figure_sample_complexity(df, out_dir, o, sc))
    infos.append(figure_outcomes(df, out_dir, o))
    return infos


def _has(df: pd.DataFrame, base: str, o: dict[str, Any]) -> bool:
    return bool(_resolve(df, [base], o)[0])


def make_figures(df: pd.DataFrame, metas: list[dict[str, Any]], out_dir: str | Path, **options: Any) -> list[Path]:
    """Write Figs. 1-4, the sample-complexity figure and the outcome figure (PNG and PDF each) to
    ``out_dir``; returns the paths.  ``options``: see :data:`DEFAULTS` (``episodes, stat, stay`` or its fields
    ``threshold, min_after, stay_frac, stay_window``, ``measure, log_x, seed, view, window, n_resamples, boot_seed, confidence,
    n_points, min_frac, show_runs, protocol, env``).  All or nothing (:func:`staged_output`): a failed
    write leaves ``out_dir`` as it was."""
    out_dir = Path(out_dir)
    with staged_output(out_dir) as stage:
        paths = [p for info in build_figures(df, metas, stage, **options) for p in info.paths]
    return [out_dir / p.relative_to(stage) for p in paths]
