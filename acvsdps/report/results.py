"""``compute(runs, options) -> Results``: every number of an analysis, once; then :mod:`acvsdps.report.plots`
draws from it and :mod:`acvsdps.report.render` renders it (neither computes a statistic of its own).

The layers, in rliable's order: episodes (:mod:`.episodes`) -> curves and intervals (:mod:`.curves`)
-> censored sample complexity and comparisons (:mod:`.complexity`) -> outcomes (:mod:`.outcomes`);
then the study's claims (:mod:`acvsdps.studies`), when the runs are a study's grid.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field, replace
from typing import Any

import pandas as pd

from acvsdps.analysis.across import AcrossTasks, across_tasks
from acvsdps.analysis.complexity import KMCurve, compare_configs, km_curves, sample_complexity, sample_complexity_table
from acvsdps.analysis.curves import aggregate_curves, interaction_grid, pooled_curve, run_curves
from acvsdps.analysis.episodes import (
    OTHER_COLORS,
    Config,
    cfg_names,
    cfg_settings,
    config_color,
    config_label,
    configs_table,
    ordered_labels,
    resolve,
    row_settings,
    run_table,
    select_episodes,
    with_labels,
)
from acvsdps.analysis.evaluation import final_scores, final_table, published_table
from acvsdps.analysis.ladder import Ladder, Step, factor_ladder
from acvsdps.analysis.options import MEASURES, STAT_NAMES, Options
from acvsdps.analysis.outcomes import learned_runs, outcome_counts, outcome_labels, representative_seed
from acvsdps.analysis.policies import PolicyView, policy_view
from acvsdps.analysis.runs import Runs
from acvsdps.analysis.success import Success, success_rules
from acvsdps.analysis.walltime import X_COLUMNS, with_seed_time


@dataclass
class CurvePanel:
    """One axes of a curve figure: ``state`` ``ok`` (``agg``/``curves`` or, pooled, ``pooled``),
    ``no runs`` or ``no episodes`` (runs, but none of the chosen kind)."""

    metric: str
    title: str | None
    labels: list[str]
    state: str
    n_runs: dict[str, int] = field(default_factory=dict)
    agg: pd.DataFrame | None = None
    curves: pd.DataFrame | None = None
    pooled: pd.DataFrame | None = None
    xmax: float = 0.0
    episodes: str = "paper"
    """The episode view drawn (the options' unless the panel names one: ``test``)."""


@dataclass
class PolicyPanel:
    """One panel of the policy figure: the configuration shown (``label``; None when its algorithm has
    no runs), the seed, how it was chosen, and its :class:`PolicyView` (None with ``why``)."""

    want: str
    algo_display: str
    label: str | None
    name: str = ""
    seed: int | None = None
    learned: tuple[int, int] = (0, 0)
    how: str = ""
    what: str = ""
    view: PolicyView | None = None
    why: str = ""


@dataclass
class FigureData:
    """A figure's spec (:class:`acvsdps.studies.FigureSpec`) and what it draws: ``panels``
    (:class:`CurvePanel`, :class:`PolicyPanel`, or the ``KMCurve`` lists of both measures), the labels
    it shows, the configurations it misses and notes for its caption."""

    spec: Any
    title: str
    panels: list[Any]
    present: list[str]
    missing: list[str]
    notes: list[str] = field(default_factory=list)
    shown: list[str] = field(default_factory=list)
    """The policy figure: what each panel shows, in words."""


@dataclass
class Results:
    """Every number of one analysis of a runs folder (see :func:`compute`)."""

    options: Options
    study: Any
    """The :class:`acvsdps.studies.Study` picked, or None (a generic analysis)."""
    episodes: pd.DataFrame
    """The tidy per-episode table, labelled (``attrs["skipped"]``: runs left out)."""
    metas: list[dict[str, Any]]
    configs: pd.DataFrame
    """One row per configuration (:func:`acvsdps.analysis.configs_table`) with its ``color``."""
    runs: pd.DataFrame
    """One row per run (:func:`acvsdps.analysis.run_table`)."""
    sc: pd.DataFrame
    """Per run: sample complexity (:func:`acvsdps.analysis.sample_complexity`)."""
    tables: dict[str, pd.DataFrame]
    """Per measure: the sample-complexity table."""
    comparisons: dict[str, pd.DataFrame]
    """Per measure: the pairwise comparisons."""
    outcomes: pd.DataFrame
    outcome_counts: pd.DataFrame
    km: dict[str, list[KMCurve]]
    """Per measure: the Kaplan-Meier curves."""
    figures: list[FigureData]
    gen: pd.DataFrame | None = None
    """Per run: the final policy from the start grid (studies with generalization comparisons)."""
    claims: list[Any] = field(default_factory=list)
    """:class:`acvsdps.studies.ClaimResult` per claim of the study."""
    sensitivity: list[tuple[str, list[Any]]] = field(default_factory=list)
    """The claims again under other measures: ``(name, claim results)``."""
    gen_sensitivity: pd.DataFrame | None = None
    success: dict[str, Success] = field(default_factory=dict)
    """Each environment's success definition (:mod:`acvsdps.analysis.success`)."""
    across: AcrossTasks | None = None
    """The cross-task summary (:mod:`acvsdps.analysis.across`) when the runs span two tasks or more."""
    final_scores: pd.DataFrame | None = None
    """Per run with test episodes (``--eval-episodes``): its final score (:func:`acvsdps.analysis.evaluation.final_scores`)."""
    final: pd.DataFrame | None = None
    """Per configuration: the final evaluation (:func:`acvsdps.analysis.evaluation.final_table`)."""
    published: pd.DataFrame | None = None
    """Published references beside the final evaluation (:func:`acvsdps.analysis.evaluation.published_table`)."""
    ladder: dict[str, Ladder] = field(default_factory=dict)
    """Per measure: the study's factor ladder (:func:`acvsdps.analysis.factor_ladder`), when it has one."""
    ladder_missing: list[str] = field(default_factory=list)
    """The ladder's rungs without runs (their configurations' labels)."""

    @functools.cached_property
    def colors(self) -> dict[str, str]:
        """Each configuration label's colour (made once: the configurations do not change)."""
        return dict(zip(self.configs["label"], self.configs["color"]))

    def color(self, label: str) -> str:
        return self.colors.get(label) or config_color(label)

    def success_of_labels(self, labels) -> list[Success]:
        """The distinct success definitions of the configurations ``labels``."""
        envs = self.configs.loc[self.configs["label"].isin(list(labels)), "env"]
        return list(dict.fromkeys(self.success[str(e)] for e in envs if str(e) in self.success))

    @property
    def by_return(self) -> bool:
        """Whether any configuration is on a task whose success is its return (a Gymnasium task)."""
        return any(s.kind == "return" for s in self.success.values())


def _colors(configs: pd.DataFrame, study: Any, options: Options) -> list[str]:
    """Each configuration's colour: the study's for a configuration of its grid (every configuration
    hash of it, at the options' protocol and env); for any other, the hash colour of its label
    (:func:`acvsdps.analysis.config_color`), or, if another configuration of this analysis has that
    colour already (another task, or other settings under the same label) or it is one of the study's, the
    next free one of the palette, so that no two configurations share a colour while the palette lasts."""
    at = (options.protocol, options.env)
    # the study's colours are its configurations' even where these runs lack them: no other configuration takes one
    fixed, used = [], set(study.colors.values()) if study is not None else set()
    for r in configs.itertuples(index=False):
        mine = row_settings(r)
        hit = [color for c, color in (study.colors.items() if study is not None else ())
               if c.matches(r.algo, r.minibatches, r.size, r.protocol, r.env, at, mine)]  # fmt: skip
        fixed.append(hit[0] if hit else None)
        used.update(hit[:1])
    out = []
    for r, color in zip(configs.itertuples(index=False), fixed):
        if color is None:  # from the label its columns make; two settings under one label ([cfg]) get two colours
            start = OTHER_COLORS.index(config_color(config_label(r.algo, r.minibatches, r.size, r.protocol, r.env)))
            free = [OTHER_COLORS[(start + i) % len(OTHER_COLORS)] for i in range(len(OTHER_COLORS))]
            color = next((c for c in free if c not in used), free[0])
            used.add(color)
        out.append(color)
    return out


def _curve_panel(df: pd.DataFrame, labels: list[str], metric: str, title: str | None, o: Options, episodes: str | None = None) -> CurvePanel:
    view = episodes or o.episodes
    x = X_COLUMNS[o.x]  # the x axis: env_steps, or each seed's wall-clock seconds (o.x == "time")
    sub = df[df["label"].isin(labels)]
    n_runs = {l: int(sub.loc[sub["label"] == l, "seed"].nunique()) for l in labels}
    if sub.empty:
        return CurvePanel(metric, title, labels, "no runs", n_runs, episodes=view)
    if o.view == "pooled":
        return CurvePanel(metric, title, labels, "ok", n_runs, pooled=pooled_curve(sub, metric, view, o.window, x=x), episodes=view)
    if select_episodes(sub, view).empty:
        return CurvePanel(metric, title, labels, "no episodes", n_runs, xmax=float(sub[x].max()), episodes=view)
    grid = interaction_grid(sub, n_points=o.n_points, log=o.log_x, episodes=view, x=x)
    curves = run_curves(sub, metric, view, grid=grid, x=x)
    agg = aggregate_curves(curves, o.stat, o.confidence, o.n_resamples, o.boot_seed, x=x)
    return CurvePanel(metric, title, labels, "ok", n_runs, agg=agg, curves=curves, episodes=view)


#: What a generic curve panel shows, for the figure's title: by (metric, view) - None: the options' view.
_PANEL_WORDS = {("length", None): "time per episode", ("episode_return", None): "reward per episode",
                ("episode_return", "test"): "test return (mean of the K test episodes)"}  # fmt: skip


def task_curve_spec(spec: Any, df: pd.DataFrame, o: Options) -> Any:
    """The generic curve figure ``spec`` fitted to the runs ``df`` of one task: without the time panel
    when every chosen episode lasts the same (Pendulum's 200 steps: a flat line), with a panel of the
    test return when the runs have test episodes (``--eval-episodes``); panels lettered in order."""
    from acvsdps.studies import Panel

    panels = list(spec.panels)
    sel = select_episodes(df, o.episodes)
    if len(sel) and sel["length"].nunique() == 1:
        panels = [p for p in panels if p.metric != "length"]
    if "phase" in df.columns and (df["phase"] == "test").any():
        panels.append(Panel("episode_return", None, None, episodes="test"))
    if [(p.metric, p.episodes) for p in panels] == [(p.metric, p.episodes) for p in spec.panels]:
        return spec
    words = [_PANEL_WORDS.get((p.metric, p.episodes), p.metric) for p in panels]
    panels = [replace(p, title=f"({letter}) {w}") for p, w, letter in zip(panels, words, "abcdefgh")]
    parts = [f"{w.split(' (')[0]} ({letter})" for w, letter in zip(words, "abcdefgh")]
    title = parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + " and " + parts[-1]
    return replace(spec, panels=tuple(panels), title=title[0].upper() + title[1:] + " ({view})")


def _present(configs: pd.DataFrame, wanted: tuple[Config, ...] | None, o: Options) -> tuple[list[str], list[str]]:
    if wanted is None:
        return list(configs["label"]), []
    present, missing = [], []
    for c in wanted:
        lab, want = resolve(configs, c, o.protocol, o.env)
        (present if lab else missing).append(lab or want)
    return present, missing


def _curve_figure(df: pd.DataFrame, configs: pd.DataFrame, spec: Any, o: Options) -> FigureData:
    view = "pooled view" if o.view == "pooled" else STAT_NAMES[o.stat]
    panels, present_all, missing_all = [], [], []
    for panel in spec.panels:
        present, missing = _present(configs, panel.configs, o)
        present += _present(configs, panel.optional, o)[0]  # drawn when there, never missing
        present_all += [p for p in present if p not in present_all]
        missing_all += [m for m in missing if m not in missing_all]
        panels.append(_curve_panel(df, present, panel.metric, panel.title, o, panel.episodes))
    return FigureData(spec, spec.title.format(view=view), panels, present_all, missing_all)


def policy_figure(df: pd.DataFrame, metas: list[dict[str, Any]], configs: pd.DataFrame, sc: pd.DataFrame, spec: Any, o: Options) -> FigureData:
    """Fig. 1: for each configuration, ``o.seed`` or else the run with the median sample complexity
    among the runs that learned (``o.measure`` observed), as the paper's figure shows what each
    algorithm learns; all runs when none did."""
    from acvsdps.core.registry import find

    with_params = [m for m in metas if m.get("complete") and m.get("final_params") is not None]
    by_cfg_seed = {(m.get("config_id"), m.get("seed")): m for m in with_params}
    cfg_of = dict(zip(configs["label"], configs["cfg"]))
    panels, shown, missing, notes = [], [], [], []
    for i, c in enumerate(spec.configs):
        entry = find(c.algo)
        display = entry.display if entry is not None else c.algo
        lab, want = resolve(configs, c, o.protocol, o.env)
        if lab is None:  # another configuration of that algorithm stands in
            others = ordered_labels(configs[configs["algo"] == c.algo])
            if others:
                lab = others[0]
                notes.append(f"{want} missing: showing {lab} instead")
        panel = PolicyPanel(want, display, lab, spec.policy_names[i] if i < len(spec.policy_names) else "final policy")
        panels.append(panel)
        if lab is None:
            missing.append(want)
            continue
        panel.seed = seed = representative_seed(sc, lab, o.measure, o.seed, learned_only=True)
        meta = by_cfg_seed.get((cfg_of.get(lab), seed))
        if meta is None:
            panel.why = f"seed {o.seed} not found" if o.seed is not None else "no final parameters in _run.json"
            notes.append(f"{lab}: {panel.why}")
            continue
        k, n = panel.learned = learned_runs(sc, lab, o.measure)
        learned = f"{k} of {n} runs learned" if k else f"none of the {n} runs learned"
        if o.seed is not None:
            panel.how, panel.what = "(chosen)", f"seed {seed} (chosen; {learned})"
        elif k:
            panel.how, panel.what = "- median of the runs that learned", f"seed {seed}, the median by {o.measure_text()} of the {k} of {n} runs that learned"
        else:
            panel.how, panel.what = "- median of all runs", f"seed {seed}, the median by {o.measure_text()} of all {n} runs (none learned)"
        panel.view = policy_view(meta)
        shown.append(f"{lab} {panel.what}")
    return FigureData(spec, spec.title, panels, [p.label for p in panels if p.label], missing, notes, shown)


def _generalization_configs(study: Any, configs: pd.DataFrame, o: Options) -> set[str]:
    """The configuration hashes whose final policies the study's generalization comparisons use."""
    out = set()
    for c in study.policy_configs():
        lab, _ = resolve(configs, c, o.protocol, o.env)
        if lab is not None:
            out.update(configs.loc[configs["label"] == lab, "cfg"].astype(str))
    return out


def _over_time(spec: Any) -> Any:
    """A curve or Kaplan-Meier figure's spec drawn over wall-clock time: ``<name>_time``, its title saying so."""
    title = spec.title.replace(", over interactions", "")
    return replace(spec, name=f"{spec.name}_time", title=f"{title} - over wall-clock seconds per seed")


def compute(runs: Runs | tuple, options: Options | None = None, claims: bool = True) -> Results:
    """Every number of the analysis of ``runs`` (what :func:`acvsdps.analysis.load_runs` returned) under
    ``options``: the configurations and their colours, sample complexity per run, its tables and
    pairwise comparisons per measure, outcomes, every figure's data (the study's figures, or the generic
    ones), and - with ``claims`` and a study - the study's claims, their sensitivity to the measure and
    the generalization comparisons."""
    from acvsdps import studies as S
    from acvsdps.analysis.generalization import policy_generalization

    o = options or Options()
    df, metas = runs
    skipped = dict(df.attrs.get("skipped", {}))
    settings = cfg_settings(metas)
    df = with_labels(df, cfg_names(metas), settings)
    if o.x == "time":  # the figures' wall-clock axis: each seed's share of its job's clock (acvsdps.analysis.walltime)
        df = with_seed_time(df, metas)
    df.attrs["skipped"] = skipped
    configs = configs_table(df, settings)
    study = S.pick(configs, o)
    configs["color"] = _colors(configs, study, o) if len(configs) else []
    success = success_rules(configs["env"], o) if len(configs) else {}
    sc = sample_complexity(df, o.episodes, o.stay, success)
    kw = dict(confidence=o.confidence, n_resamples=o.n_resamples, seed=o.boot_seed)
    outcomes = outcome_labels(df, o.episodes, o.stay, success=success)
    km_labels = ordered_labels(sc[sc["n_episodes"] > 0])
    res = Results(
        options=o, study=study, episodes=df, metas=metas, configs=configs, runs=run_table(df), sc=sc,
        tables={m: sample_complexity_table(sc, m, **kw) for m in ("stay", "first_success")},
        comparisons={m: compare_configs(sc, m, test=o.test, alpha=o.alpha, n_resamples=o.n_resamples, seed=o.boot_seed)
                     for m in ("stay", "first_success")},
        outcomes=outcomes, outcome_counts=outcome_counts(outcomes), km={m: km_curves(sc, m, km_labels) for m in MEASURES}, figures=[],
        success=success,
    )
    if study is not None and study.ladder:
        steps = []
        for r in study.ladder:
            lab, want = resolve(configs, r.config, o.protocol, o.env)
            steps.append(Step(r.name, lab, r.endpoint))
            if lab is None:
                res.ladder_missing.append(want)
        res.ladder = {m: factor_ladder(sc, steps, m, **kw, test=o.test) for m in MEASURES}
    envs = list(dict.fromkeys(configs["env"])) if len(configs) else []
    if len(envs) > 1:
        res.across = across_tasks(df, o, success)
    res.final_scores = final_scores(df)
    res.final = final_table(res.final_scores, o.stat, o.confidence, o.n_resamples, o.boot_seed)
    res.published = published_table(configs, res.final)
    # (figure spec, the tasks it is drawn for one by one, or None: once, over its configurations)
    generic_tasks = envs if study is None and len(envs) > 1 else None  # one task per figure: returns on one scale
    specs = [(f, generic_tasks if f.kind == "curves" else None) for f in (study.figures if study is not None else S.GENERIC_FIGURES)]
    others = [e for e in envs if e != o.env] if study is not None else []
    if others:  # tasks outside the study's: their own curve figures, and the summary across tasks
        specs += [(f, others if f.kind == "curves" else None) for f in S.GENERIC_FIGURES if f.kind in ("curves", "profiles", "aggregate")]
    km_figure = res.km
    if o.x == "time":  # the curve and Kaplan-Meier figures over each seed's wall-clock seconds; their files say so
        sc_time = sample_complexity(df, o.episodes, o.stay, success, x=X_COLUMNS["time"])
        km_figure = {m: km_curves(sc_time, m, km_labels) for m in MEASURES}
        specs = [(_over_time(f), tasks) if f.kind in ("curves", "km") else (f, tasks) for f, tasks in specs]
    for spec, tasks in specs:
        if spec.kind == "curves" and tasks:
            for e in tasks:
                slug = "".join(ch if ch.isalnum() else "_" for ch in e).strip("_")
                on_task = configs[configs["env"] == e]
                fitted = task_curve_spec(spec, df[df["label"].isin(on_task["label"])], o)
                one = replace(fitted, name=f"{spec.name}_{slug}", title=f"{fitted.title} - {e}")
                res.figures.append(_curve_figure(df, on_task, one, o))
        elif spec.kind == "curves":
            generic = study is None or spec in S.GENERIC_FIGURES
            res.figures.append(_curve_figure(df, configs, task_curve_spec(spec, df, o) if generic else spec, o))
        elif spec.kind == "policies":
            res.figures.append(policy_figure(df, metas, configs, sc, spec, o))
        elif spec.kind == "km":
            present, missing = _present(configs, spec.configs or None, o)
            res.figures.append(FigureData(spec, spec.title, [km_figure["first_success"], km_figure["stay"]], km_labels, missing))
        elif spec.kind == "ladder":
            if res.ladder:
                present = [x for x in res.ladder["stay"].rows["label"] if isinstance(x, str)]
                res.figures.append(FigureData(spec, spec.title, [res.ladder["first_success"], res.ladder["stay"]], present, list(res.ladder_missing)))
        elif spec.kind in ("profiles", "aggregate"):
            if res.across is not None and len(res.across.groups):
                res.figures.append(FigureData(spec, spec.title, [res.across], list(res.across.groups["group"]), []))
        elif spec.kind == "outcomes":
            res.figures.append(FigureData(spec, spec.title, [res.outcome_counts], list(res.outcome_counts.index), []))
        else:
            raise ValueError(f"unknown figure kind {spec.kind!r} in {spec.name}")
    if claims and study is not None:
        if study.generalization:
            res.gen = policy_generalization(metas, configs=_generalization_configs(study, configs, o))
        res.claims = S.evaluate(study, S.Evidence(sc, df, o, res.gen, settings=settings))
        res.sensitivity = [("as above", res.claims)]
        if o.measure != "first_success":
            first = S.Evidence(sc, df, o.replace(measure="first_success"), res.gen, memory=False, settings=settings, power=False)
            res.sensitivity.append(("first success", S.evaluate(study, first)))
        if o.stay.stay_window != 1:
            strict = o.replace(stay=o.stay.strict(), measure="stay")
            res.sensitivity.append((f"strict stay (every episode <= {o.stay.threshold:g})",
                                    S.evaluate(study, S.Evidence(sample_complexity(df, o.episodes, strict.stay, success), df, strict, res.gen,
                                                                 memory=False, settings=settings, power=False))))
        if study.generalization:
            res.gen_sensitivity = S.generalization_sensitivity(study, res.gen, sc, o, settings)
    return res
