"""A Markdown and a self-contained HTML report of a runs folder (no torch).

``write_report(runs_dir, out_dir)`` reads every run (:func:`acvsdps.analysis.load_runs`), computes
everything once (:func:`acvsdps.report.results.compute`), draws the figures from that (:mod:`acvsdps.report.plots`)
and renders it here: ``report.md`` (figures linked from ``figures/``) and ``report.html`` (the same
content, figures embedded as base64 PNG: one file, nothing external).  Both are built from one list of
blocks, so they always say the same thing.  When the runs are a study's grid (:mod:`acvsdps.studies`)
the report tests its claims, rendering each claim's numbers with its prose templates
(:func:`claims_table`); without a study it reports the runs generically.  The blocks are written out as
Markdown and HTML by :mod:`.markup`; the tables for reading that a study's sections share are in :mod:`.tables`.
"""

from __future__ import annotations

import math
from collections import Counter
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from acvsdps import analysis as A
from acvsdps.analysis import generalization as G
from acvsdps.analysis.format import duration, interval, p_value, percent, table_count
from acvsdps.config import format_seeds
from acvsdps.report import plots
from acvsdps.report import results as R
from acvsdps.report.markup import _md_table, _render_html, _render_md  # noqa: F401  (render._md_table: the tests' name)
from acvsdps.report.output import staged_output, write_bytes
from acvsdps.report.tables import (
    _TEST_HOW,
    _ladder_blocks,
    _power_note,
    claims_table,
    compare_display,
    ladder_display,  # noqa: F401  (render.ladder_display: the tests' name)
    sc_display,
)

_n, _ci, _pct, _p, _dur = table_count, interval, percent, p_value, duration

# ---------------------------------------------------------------------------------------------------
# the report
# ---------------------------------------------------------------------------------------------------


def _warnings(res: R.Results) -> list[str]:
    o, study, w = res.options, res.study, []
    for label, n in res.runs.groupby("label").size().items():
        if n < o.min_runs:
            w.append(f"{label}: only {n} run(s) (fewer than {o.min_runs}); its statistics are thin and claims that need it are inconclusive")
    if study is not None:
        for c in study.grid:
            lab, want = A.resolve(res.configs, c, o.protocol, o.env)
            if lab is None:
                w.append(f"{want}: missing (a configuration of the {study.name} study's grid)")
        if o.stay.threshold != study.threshold:
            w.append(f"the claims are tested at a threshold of {o.stay.threshold:g} steps; the {study.name} study's is {study.threshold:g}")
    for m in res.metas:
        if m.get("status") == "diverged" and m.get("complete", False):
            w.append(f"{A.meta_label(m)} seed {m.get('seed')}: diverged (a NaN or inf in the learner) at interaction "
                     f"{m.get('diverged_at_env_steps', '?'):,}; its log up to there is kept, and it counts as a run that stopped there: {m.get('path')}")
            continue
        if m.get("status") != "complete" or not m.get("complete", False):
            w.append(f"{A.meta_label(m)} seed {m.get('seed')}: run did not finish (status {m.get('status', '?')}, "
                     f"{'episodes file present' if m.get('complete') else 'no episodes file'}) - left out of every table: {m.get('path')}")
    empty = res.sc[res.sc["n_episodes"] == 0]
    for label, g in empty.groupby("label"):
        w.append(f"{label}: {len(g)} run(s) have no episode of the chosen kind ({o.episodes}) and are left out of the "
                 "sample-complexity tables (DDPG logs evaluation episodes only with --eval-every)")
    for env, rule in res.success.items():
        if rule.kind == "return" and rule.threshold is None:
            w.append(f"{env}: no return threshold (its Gymnasium spec has none, and acvsdps documents none): no episode counts as a "
                     f"success; give one with --task-threshold {env}=R")
    labs = [l for l in res.configs["label"] if " [" in l]
    if labs:
        w.append("several configuration hashes share a label; they are kept apart, each tagged with the settings in which they "
                 "differ (or its cfg hash, the table's last column): " + ", ".join(sorted(labs)))
    return w


def _setup_table(res: R.Results) -> pd.DataFrame:
    runs, metas = res.runs, res.metas
    meta_by_cfg: dict[str, dict[str, Any]] = {}
    for m in metas:
        if m.get("complete"):
            meta_by_cfg.setdefault(m.get("config_id"), m)
    wall = A.wall_time_table(metas)
    rows = []
    for label in res.configs["label"]:
        r = runs[runs["label"] == label]
        cfg = r["cfg"].iloc[0]
        m = meta_by_cfg.get(cfg, {})
        c = m.get("config", {})
        s = c.get("settings", {}) or {}
        budget = budget_label(s.get("generations"), c.get("budget"))
        wrow = wall[wall["config_id"] == cfg]
        rows.append({
            "configuration": label, "algo": r["algo"].iloc[0], "protocol": r["protocol"].iloc[0], "env": r["env"].iloc[0],
            "parameters": int(r["n_params"].iloc[0]), "activations / output": network_label(s, c.get("hidden") or []),
            "budget": budget, "seeds": format_seeds([int(x) for x in r["seed"]]), "runs": len(r),
            "interactions per run": f"{r['end'].min():,}-{r['end'].max():,}" if r["end"].min() != r["end"].max() else f"{r['end'].min():,}",
            "diverged": sum(1 for m in metas if m.get("config_id") == cfg and m.get("complete") and m.get("status") == "diverged"),
            "wall time": _dur(float(wrow["wall_time_s"].sum())) if len(wrow) else "-", "cfg": cfg,
        })
    return pd.DataFrame(rows)


def budget_label(generations: int | None, budget: int | None) -> str:
    """What ends a configuration's runs: ``200 generations`` (a search), ``200,000 interactions`` (DDPG), ``200
    generations or 500,000 interactions`` (both given).  Generations at least the budget are left out: a generation
    spends at least one interaction, so the budget ends the run first (the zoo's ARS: 2,000,000 of each)."""
    if generations is not None and budget and generations >= budget:
        generations = None
    ends = ([f"{generations:,} generations"] if generations is not None else []) + ([f"{budget:,} interactions"] if budget else [])
    return " or ".join(ends) or "-"


def network_label(s: dict[str, Any], hidden: list[int]) -> str:
    """A controller's activations and output as the configuration table says them: ``relu, tanh / tanh`` (the paper's
    MLP: its first hidden layer, then the others), ``relu / tanh`` (one hidden layer), ``linear / tanh`` (``W x + b``),
    ``DMP / tanh`` (an open-loop movement primitive); SAC's squash is its tanh output."""
    kind, out = s.get("controller", "mlp"), s.get("actor_output", "tanh")
    if kind != "mlp":
        return f"{'linear' if kind == 'linear' else 'DMP'} / {out}"
    acts = s.get("activation", "relu") + (f", {s.get('later_activation', 'tanh')}" if len(hidden) > 1 else "")
    return f"{acts} / {out}"


def success_table(res: R.Results) -> pd.DataFrame:
    """Which success definition each task of the runs used (:mod:`acvsdps.analysis.success`)."""
    rows = []
    for env, rule in res.success.items():  # noqa: B007
        succeeds, ok = rule.describe(res.options.stay)
        rows.append({"task": env, "an episode succeeds when": succeeds, "it is ok for 'stays' when": ok,
                     "threshold": "-" if rule.kind == "goal" else ("none" if rule.threshold is None else f"{rule.threshold:g}"),
                     "source": rule.source})
    return pd.DataFrame(rows)


def _versions_table(metas: list[dict[str, Any]]) -> pd.DataFrame:
    vals: dict[str, Counter] = {}
    for m in metas:
        for k, v in (m.get("versions") or {}).items():
            vals.setdefault(k, Counter())[str(v)] += 1
    return pd.DataFrame([{"package": k, "version(s)": ", ".join(f"{v} ({n} runs)" if len(c) > 1 else v for v, n in c.most_common())}
                         for k, c in sorted(vals.items())])


def _sensitivity(res: R.Results) -> pd.DataFrame:
    """Verdicts of the claims under the report's rule and the alternatives :func:`acvsdps.report.results.compute`
    tested: the time to first success, and the strict stay rule (every episode within the threshold)."""
    out = pd.DataFrame({"#": [r.claim.id for r in res.claims]})
    for name, results in res.sensitivity:
        out[name] = [r.finding.verdict for r in results]
    return out


def generalization_display(t: pd.DataFrame, o: A.Options, study: Any) -> pd.DataFrame:
    """The generalization variants (:func:`acvsdps.studies.generalization_sensitivity`) of ``study``
    formatted for reading."""
    learned = o.learned_text()
    texts = {v.key: v.text or v.key for v in study.generalization}
    a_name, b_name = study.generalization_pair

    def med(x: float, column: str) -> str:
        if x is None or (isinstance(x, float) and math.isnan(x)):
            return "-"
        return _pct(x) if column == "success_frac" else f"{x:.0f} steps"

    notes = {"thin": f"fewer than {o.min_runs} policies on a side", "missing": "a configuration is missing"}
    return pd.DataFrame({
        "variant": [texts[v].format(learned=learned) for v in t["variant"]],
        f"{a_name} vs {b_name}": [f"{a} vs {b}" for a, b in zip(t["a"], t["b"])],
        "policies": ["-" if pd.isna(a) or pd.isna(b) else f"{int(a)} / {int(b)}" for a, b in zip(t["n_a"], t["n_b"])],
        "median": [f"{med(a, c)} vs {med(b, c)}" for a, b, c in zip(t["median_a"], t["median_b"], t["column"])],
        f"P({a_name} better)": ["-" if math.isnan(x) else f"{x:.2f}" for x in t["poi"].astype(float)],
        f"{A.TEST_NAMES[o.test]} p": [_p(x) for x in t["p"].astype(float)],
        "verdict": t["verdict"],
        "why inconclusive": [notes.get(w, "") for w in t["why"]],
    })


def _across_blocks(res: R.Results, infos: list | None = None) -> list[tuple]:
    """The cross-task summary (:mod:`acvsdps.analysis.across`) as report blocks; ``infos``: the drawn figures,
    of which the sample-efficiency one (kind ``aggregate``) is placed here."""
    ac, o = res.across, res.options
    B: list[tuple] = [("h2", "Across tasks")]
    B.append(("p", "Each run's score is its mean return (a Gymnasium task) or length (the paper's cars) over its last 10 chosen episodes, "
                   "normalised per task so that 0 is where the runs started (the median of their first chosen episode) and 1 is the "
                   "task's success threshold; then, as rliable: the interquartile mean (IQM) over all runs of all tasks with a "
                   f"{int(round(o.confidence * 100))}% stratified percentile bootstrap (runs resampled within each task, {o.n_resamples} "
                   "resamples), and the probability of improvement averaged over the tasks both ran. Definitions: docs/analysis.md."))
    B.append(("table", pd.DataFrame({
        "task": ac.tasks["task"], "judged by": ac.tasks["judged_by"], "start (score 0)": [f"{x:.4g}" for x in ac.tasks["start"]],
        "threshold (score 1)": [f"{x:.4g}" for x in ac.tasks["threshold"]], "runs": ac.tasks["runs"]})))
    B.append(("table", pd.DataFrame({
        "algorithm configuration": ac.groups["group"], "tasks": ac.groups["tasks"], "runs": ac.groups["runs"],
        "IQM": [f"{x:.2f}" for x in ac.groups["iqm"]], "95% CI": [f"[{a:.2f}, {b:.2f}]" for a, b in zip(ac.groups["iqm_lo"], ac.groups["iqm_hi"])],
        "median": [f"{x:.2f}" for x in ac.groups["median"]], "mean": [f"{x:.2f}" for x in ac.groups["mean"]]})))
    if len(ac.poi):
        B.append(("table", pd.DataFrame({"A": ac.poi["a"], "B": ac.poi["b"], "tasks": ac.poi["tasks"],
                                         "P(A scores higher)": [f"{x:.2f}" for x in ac.poi["poi"]]})))
    if ac.left_out:
        B.append(("ul", ac.left_out))
    B += _efficiency_blocks(res, [i for i in infos or [] if i.kind == "aggregate"])
    return B


def _efficiency_blocks(res: R.Results, infos: list) -> list[tuple]:
    """The sample-efficiency curves across tasks (:func:`acvsdps.analysis.across.iqm_curves`): text, figure, table."""
    from acvsdps.analysis.across import curve_checkpoints

    ac, o = res.across, res.options
    if ac.curves.empty:
        return []
    B: list[tuple] = [("h3", "Sample efficiency across tasks")]
    B.append(("p", "The IQM of the normalised scores against interactions, as rliable draws sample-efficiency curves: at each of "
                   f"{o.n_points} interaction counts, each run's score so far (its mean return or length over its last 10 chosen episodes "
                   "finished by then, normalised per task as above), the IQM over the runs of every task that have a score there, and a "
                   f"{int(round(o.confidence * 100))}% stratified percentile bootstrap (runs resampled within each task). A run stops at its "
                   "end, so past the shortest budget of a configuration the IQM is over fewer runs and tasks (dashed in the figure, "
                   "not drawn below half of them). The table: at each configuration's last count where all its runs have a score, and "
                   "at 1/4 and 1/2 of the smallest of those."))
    for info in infos:
        B.append(("img", info.png, f"figures/{info.png.name}", info.title, f"{info.title}. {info.caption}"))
    t = curve_checkpoints(ac.curves)
    rows = {}
    for r in t.itertuples(index=False):
        ci = f" [{r.lo:.2f}, {r.hi:.2f}]" if np.isfinite(r.lo) else ""
        rows.setdefault(r.env_steps, {"interactions": _n(r.env_steps)})[r.label] = (
            f"{r.value:.2f}{ci} ({r.n}/{r.n_runs} runs)" if np.isfinite(r.value) else f"- (0/{r.n_runs} runs)")
    B.append(("table", pd.DataFrame(list(rows.values())).fillna("-")))
    return B


def _final_blocks(res: R.Results) -> list[tuple]:
    """The final evaluation (test episodes of ``--eval-episodes``) and the published references beside it."""
    from acvsdps.analysis.evaluation import published_sources

    o, fin, pub = res.options, res.final, res.published
    if (fin is None or fin.empty) and (pub is None or pub.empty):
        return []
    conf = f"{int(round(o.confidence * 100))}% CI"
    B: list[tuple] = [("h2", "Final evaluation")]
    B.append(("p", "Each run's final score: the mean return of its last K test episodes (--eval-episodes K: noise-free, from the fixed "
                   "starts reset(seed=0) .. reset(seed=K-1), the same for every run and configuration; not counted), at the run's end. "
                   f"Per configuration: the {A.STAT_NAMES[o.stat]} of its runs' final scores, with a {conf} (percentile bootstrap over runs, "
                   f"{o.n_resamples} resamples)."))
    if fin is not None and len(fin):
        B.append(("table", pd.DataFrame({
            "configuration": fin["label"], "task": fin["env"], "runs": fin["runs"], "K": fin["tests"],
            f"final return ({A.STAT_NAMES[o.stat]})": [f"{v:.1f}" for v in fin["value"]],
            conf: [f"[{a:.1f}, {b:.1f}]" if np.isfinite(a) else "-" for a, b in zip(fin["lo"], fin["hi"])],
            "median": [f"{v:.1f}" for v in fin["median"]], "min - max": [f"{a:.1f} - {b:.1f}" for a, b in zip(fin["min"], fin["max"])]})))
    else:
        B.append(("p", "No run has test episodes: run with --eval-episodes K for a final evaluation."))
    if pub is not None and len(pub):
        B.append(("h3", "Published numbers beside these runs"))
        B.append(("table", pd.DataFrame({
            "configuration": pub["label"], "published on": pub["task"], "source": pub["source"],
            "published mean +- std": [f"{m:.1f} +- {s:.1f}" for m, s in zip(pub["mean"], pub["std"])],
            "trained for": pub["n_timesteps"], "its eval episodes": pub["eval_episodes"],
            "these runs' final return": [f"{v:.1f} {conf} [{a:.1f}, {b:.1f}] ({n} runs, K={k})" if n and np.isfinite(a) else
                                         (f"{v:.1f} ({n} run, K={k})" if n else "no test episodes (--eval-episodes K)")
                                         for v, a, b, n, k in zip(pub["value"], pub["lo"], pub["hi"], pub["runs"], pub["tests"])]})))  # fmt: skip
        srcs = published_sources()
        B.append(("ul", [f"{k}: {srcs[k]['title']} ({srcs[k]['repository']}, {srcs[k]['file']} at commit {srcs[k]['commit'][:7]}, "
                         f"{srcs[k]['date']}). Caveat: {srcs[k]['caveat']}." for k in dict.fromkeys(pub["source"])]))
        notes = ["The published networks, budgets and settings are the source's, not necessarily these runs' (--preset zoo applies "
                 "the zoo's settings with acvsdps's controller sizes; docs/algorithms.md)."]
        if (pub["task"] == "Swimmer-v3").any():
            notes.append("Swimmer-v3 rows stand beside Swimmer-v5 runs: the same model and reward under Gymnasium's newer MuJoCo bindings.")
        if (pub["env"] == "gymnasium").any():
            notes.append("MountainCarContinuous-v0 rows stand beside the gymnasium car, that task's dynamics and reward re-implemented bit for bit.")
        B.append(("p", " ".join(notes) + " (docs/deviations.md 39)"))
    return B


def write_report(runs_dir: str | Path, out_dir: str | Path = "report", skip_bad: bool = False, loaded: tuple | None = None,
                 options: A.Options | None = None, written: list[Path] | None = None, **kw: Any) -> tuple[Path, Path]:  # fmt: skip
    """Write ``out_dir/report.md`` (figures in ``out_dir/figures/``) and a self-contained
    ``out_dir/report.html``; returns both paths.  ``options`` (:class:`acvsdps.analysis.Options`) or
    its fields as keywords.  ``loaded``: what :func:`acvsdps.analysis.load_runs` returned (read once).
    Raises ConfigError for a missing or empty runs folder, a damaged log (unless ``skip_bad``: then
    it is left out and listed under Warnings), a bad option, or a failed write (a full disk, a
    read-only folder): all or nothing (:func:`acvsdps.report.output.staged_output`), so a failure leaves
    ``out_dir`` as it was.  ``written``: every file put in place is appended to it."""
    o = options if options is not None else A.Options.make(**kw)
    runs = A.load_runs(runs_dir, skip_bad) if loaded is None else loaded
    res = R.compute(runs, o)
    out_dir = Path(out_dir)
    with staged_output(out_dir, written) as stage:
        render(res, runs_dir, stage)
    return out_dir / "report.md", out_dir / "report.html"


def _decided_blocks(runs_dir: str | Path, o: A.Options) -> list[tuple]:
    """The section "Seeds added until decided", from the runs folder's ``until_decided.json`` (``sweep
    --until-decided``; :mod:`acvsdps.studies.decided`); nothing without one."""
    from acvsdps.studies import decided

    rec = decided.read_record(runs_dir)
    if rec is None:
        return []
    B: list[tuple] = [("h2", "Seeds added until decided"), ("p", decided.record_note(rec))]
    opts = rec.get("options") or {}
    if (opts.get("measure"), opts.get("episodes"), opts.get("threshold")) != (o.measure, o.episodes, o.stay.threshold):
        B.append(("p", f"Note: the sweep decided with measure {opts.get('measure')}, episodes {opts.get('episodes')}, threshold "
                       f"{opts.get('threshold')}; this report's options differ (Analysis options)."))
    B.append(("table", decided.record_table(rec)))
    need = decided.claims_needed(rec)
    if len(need):
        B.append(("h3", "Seeds each claim needed"))
        B.append(("p", "Per claim, the seeds per side its comparisons needed to be decided (the most of them). The verdicts in "
                       "'Claims of the paper' above are the fixed-n tests on every run there; the decisions here are the "
                       "sequential test's, whose error rate holds over the looks."))
        B.append(("table", need))
    B.append(("h3", "Rounds"))
    B.append(("table", pd.DataFrame([{"round": r["round"], "seeds": decided._seeds(r["seeds"]), "configurations": ", ".join(r["configurations"])}
                                     for r in rec.get("rounds") or []])))  # fmt: skip
    return B


def render(res: R.Results, runs_dir: str | Path, out_dir: Path) -> None:
    """Draw the figures of ``res`` into ``out_dir/figures`` and write ``report.md`` and ``report.html``."""
    o, study, df, metas, sc = res.options, res.study, res.episodes, res.metas, res.sc
    infos = plots.draw(res, out_dir / "figures")
    skipped = dict(df.attrs.get("skipped", {}))
    warns = [f"left out (--skip-bad): {why}" for why in skipped.values()] + _warnings(res)
    wall = A.wall_time_table(metas)
    revs = Counter(str(m.get("code_revision", "unknown")) for m in metas)

    title = f"acvsdps report - {study.title}" if study is not None else "acvsdps report - sample complexity"
    B: list[tuple] = [("h1", title)]
    B.append(("p", f"Runs folder: {runs_dir} - {res.runs.shape[0]} complete runs in "
                   f"{len(res.configs)} configurations; generated {datetime.now(timezone.utc).isoformat(timespec='seconds')}."))
    B.append(("h2", "Warnings"))
    B.append(("ul", warns, "warn"))
    if study is not None and res.ladder:
        B += _ladder_blocks(res)
    if study is not None and study.claims:
        B.append(("h2", "Claims of the paper, tested on these runs"))
        claims = claims_table(res.claims)
        B.append(("table", claims.rename(columns={"claim": "#", "text": "claim"})[["#", "claim", "verdict", "statistic", "n", "explanation",
                                                                                   "power"]]))
        B.append(("p", _power_note(o)))
        B.append(("h3", "Sensitivity of the verdicts"))
        B.append(("p", study.sensitivity_note))
        B.append(("table", _sensitivity(res)))
    if res.gen_sensitivity is not None:
        B.append(("h3", f"Claim {study.generalization_claim}: other measures and runs"))
        B.append(("p", study.generalization_note.format(n_pos=G.N_POS, n_vel=G.N_VEL, test=A.TEST_LONG[o.test])))
        B.append(("table", generalization_display(res.gen_sensitivity, o, study)))
    B += _decided_blocks(runs_dir, o)
    B.append(("h2", "Setup"))
    B.append(("table", _setup_table(res)))
    B.append(("p", f"Total wall time: {_dur(float(wall['wall_time_s'].sum()) if len(wall) else float('nan'))} "
                   "(seeds of one train job run together, so a job counts once, as its slowest seed)."))
    B.append(("p", "Code revision(s): " + ", ".join(f"{r} ({n} runs)" for r, n in revs.most_common())))
    B.append(("h3", "Success per task"))
    B.append(("table", success_table(res)))
    B.append(("h3", "Package versions"))
    B.append(("table", _versions_table(metas)))
    B.append(("h3", "Analysis options"))
    B.append(("ul", o.describe(res.by_return, list(dict.fromkeys(res.runs["algo"]))) + [f"study: {study.name} ({study.title})" if study is not None else
                                    "study: none (no study's grid among these runs, or --study none): no claims are tested"]))
    B.append(("h2", "Figures"))
    for info in infos:
        if info.kind != "aggregate":  # the sample-efficiency curves across tasks: in their section (_across_blocks)
            B.append(("img", info.png, f"figures/{info.png.name}", info.title, f"{info.title}. {info.caption}"))
    B += _final_blocks(res)
    env_of = dict(zip(res.configs["label"], res.configs["env"]))
    tasks = list(dict.fromkeys(res.configs["env"]))
    per_task = len(tasks) > 1  # one section per task: interactions on two tasks are not comparable

    def of(t: pd.DataFrame, task: str, col: str = "label") -> pd.DataFrame:
        return t[t[col].map(env_of) == task] if per_task else t

    stays = "stay successful (each task's definition: Setup)" if res.by_return else f"stay at or under {o.stay.threshold:g} steps"
    B.append(("h2", "Sample complexity"))
    for task in tasks if per_task else [None]:
        at = f"{task}: " if per_task else ""
        B.append(("h3", f"{at}Interactions until the chosen episodes {stays}"))
        B.append(("table", sc_display(of(res.tables["stay"], task))))
        B.append(("h3", f"{at}Interactions until the first success"))
        B.append(("table", sc_display(of(res.tables["first_success"], task))))
    B.append(("p", "KM: Kaplan-Meier (scipy.stats.ecdf on right-censored data). Median: smallest interaction count where the KM "
                   "estimate reaches 1/2 ('not reached' when it never does). CI: percentile bootstrap over runs (a resample whose "
                   "median is not reached counts as +infinity, so the upper end may be unbounded)."))
    B.append(("h2", "Pairwise comparisons"))
    B.append(("p", "Both configurations are censored at a common horizon (the shorter of their shortest runs), so that a larger "
                   "budget does not win by itself. P(A needs fewer) = P(T_A < T_B) + 0.5 P(T_A = T_B) over all pairs of runs, "
                   f"censored runs ranked after every observed one; {A.TEST_LONG[o.test]} p-value{_TEST_HOW[o.test]}; "
                   "median B / median A = how many times the interactions of A "
                   "that B needs ('>' when only B's median is not reached: a lower bound)." + (" Pairs of one task only." if per_task else "")))
    B.append(("p", _power_note(o)))
    for task in tasks if per_task else [None]:
        at = f"{task}: " if per_task else ""
        stay = f"{at}Time to stay successful (each task's definition: Setup)" if res.by_return else f"{at}Time to stay at or under {o.stay.threshold:g} steps"
        B.append(("h3", stay))
        B.append(("table", compare_display(of(res.comparisons["stay"], task, "a"))))
        B.append(("h3", f"{at}Time to first success"))
        B.append(("table", compare_display(of(res.comparisons["first_success"], task, "a"))))
    if res.across is not None and len(res.across.groups):
        B += _across_blocks(res, infos)
    B.append(("h2", "Run outcomes"))
    B.append(("table", res.outcome_counts.reset_index().rename(columns={"label": "configuration"})))
    k = o.stay.need
    good = o.stay.describe(to_end=False) + ("; on a Gymnasium task an episode is ok when its return reaches the task's threshold, "
                                            "and 'reached the goal' means the same" if res.by_return else "")
    B.append(("p", f"Labels (the first that applies). A good stretch: {good}, starting with an "
                   f"episode within the threshold. Learned and stayed - a good stretch reaches the run's last episode; learned then "
                   f"collapsed - otherwise, a good stretch existed earlier; stuck - otherwise (never learned), over the last {k} chosen "
                   "episodes the policy output is saturated (|a| >= 0.99) on >= 90% of steps or |a| averages <= 0.05; reached the "
                   "goal, never learned - otherwise, some episode reached the goal; never reached the goal - none did."))
    per_run = res.outcomes[["label", "seed", "outcome", "final_length", "final_saturated", "final_abs_action"]].copy()
    per_run = per_run.merge(sc[["label", "seed", "first_success", "first_success_observed", "stay", "stay_observed"]], on=["label", "seed"])
    B.append(("h3", "Per run"))
    B.append(("table", pd.DataFrame({
        "configuration": per_run["label"], "seed": per_run["seed"], "outcome": per_run["outcome"],
        "first success": [(_n(t) if ob else f"> {_n(t)} (censored)") for t, ob in zip(per_run["first_success"], per_run["first_success_observed"])],
        "stays": [(_n(t) if ob else f"> {_n(t)} (censored)") for t, ob in zip(per_run["stay"], per_run["stay_observed"])],
        "final mean length": [f"{x:.0f}" for x in per_run["final_length"]],
        "final saturated": [_pct(x) for x in per_run["final_saturated"]],
        "final mean |a|": [f"{x:.2f}" for x in per_run["final_abs_action"]],
    })))

    write_bytes(out_dir / "report.md", _render_md(B).encode("utf-8"))
    write_bytes(out_dir / "report.html", _render_html(B, title).encode("utf-8"))
