"""A Markdown and a self-contained HTML report of a runs folder (no torch).

``write_report(runs_dir, out_dir)`` reads every run (:func:`acvsdps.logs.read_runs`, ``_run.json``
sidecars), draws the figures (:mod:`acvsdps.plots`), computes the tables (:mod:`acvsdps.analysis`) and
writes ``report.md`` (figures linked from ``figures/``) and ``report.html`` (the same content, figures
embedded as base64 PNG: one file, nothing external).  Both are built from one list of blocks, so they
always say the same thing.
"""

from __future__ import annotations

import base64
import html
import math
from collections import Counter
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import pandas as pd

from . import analysis as A
from . import generalization as G
from . import logs
from . import plots
from .config import ConfigError, format_seeds

#: Fewer runs than this in a configuration is flagged as thin (and makes a claim inconclusive).
MIN_RUNS = 5


def load_runs(runs_dir: str | Path, skip_bad: bool = False) -> tuple[pd.DataFrame, list[dict[str, Any]]]:
    """The episodes table and the run metas of ``runs_dir``; ConfigError (one line) if the folder is
    missing, not a folder, holds no complete run, or holds a file that cannot be read as one of our
    runs (:func:`acvsdps.logs.read_runs`: damaged, foreign, of another schema version, misplaced; a
    damaged ``_run.json``), unless ``skip_bad``: then those runs are left out, and listed in
    ``df.attrs["skipped"]`` as ``{file: "<what> <file>: <why>"}``."""
    p = Path(runs_dir)
    if not p.exists():
        raise ConfigError(f"runs folder {str(p)!r} does not exist")
    if not p.is_dir():
        raise ConfigError(f"runs folder {str(p)!r} is not a directory")
    df = logs.read_runs(p, skip_bad)
    skipped = dict(df.attrs["skipped"])
    metas = logs.read_run_metas(p, skip_bad, skipped)
    bad_runs = {Path(f).parent for f in skipped}
    metas = [m for m in metas if Path(m["path"]) not in bad_runs]
    df.attrs["skipped"] = skipped
    if df.empty:
        extra = [f"{len(metas)} unfinished run(s)"] if metas else []
        extra += [f"{len(skipped)} left out (--skip-bad)"] if skipped else []
        others = [f for f in p.rglob("*") if f.is_file() and not f.name.startswith((".", "_"))]
        if others and not metas and not skipped:
            extra.append(f"{len(others)} other file(s), none an acvsdps log ({logs.EPISODES}), e.g. {str(others[0])!r}")
        extra_text = f" ({'; '.join(extra)})" if extra else ""
        raise ConfigError(f"runs folder {str(p)!r} holds no complete run{extra_text}: train some first (acvsdps train --out {p})")
    return df, metas


# ---------------------------------------------------------------------------------------------------
# blocks -> Markdown / HTML
# ---------------------------------------------------------------------------------------------------


def _md_cell(x: Any) -> str:
    return str(x).replace("|", "\\|").replace("\n", " ")


def _md_table(t: pd.DataFrame) -> str:
    cols = [str(c) for c in t.columns]
    lines = ["| " + " | ".join(_md_cell(c) for c in cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    for row in t.itertuples(index=False):
        lines.append("| " + " | ".join(_md_cell(v) for v in row) + " |")
    return "\n".join(lines)


def _html_table(t: pd.DataFrame) -> str:
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in t.columns)
    body = []
    for row in t.itertuples(index=False):
        cells = []
        for v in row:
            s = html.escape(str(v))
            cls = {"supported": "ok", "not supported": "bad", "inconclusive": "unk"}.get(str(v))
            cells.append(f'<td class="{cls}">{s}</td>' if cls else f"<td>{s}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def _render_md(blocks: list[tuple]) -> str:
    out = []
    for b in blocks:
        kind = b[0]
        if kind == "h1":
            out.append(f"# {b[1]}")
        elif kind == "h2":
            out.append(f"## {b[1]}")
        elif kind == "h3":
            out.append(f"### {b[1]}")
        elif kind == "p":
            out.append(b[1])
        elif kind == "ul":
            out.append("\n".join(f"- {x}" for x in b[1]) if b[1] else "- none")
        elif kind == "table":
            out.append(_md_table(b[1]) if len(b[1]) else "_(empty)_")
        elif kind == "img":
            _, path, rel, title, caption = b
            out.append(f"![{title}]({rel})\n\n*{caption}*  \nPDF: [{Path(rel).with_suffix('.pdf').as_posix()}]({Path(rel).with_suffix('.pdf').as_posix()})")
    return "\n\n".join(out) + "\n"


_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;color:#222;line-height:1.45}
table{border-collapse:collapse;margin:0.6em 0 1.2em;font-size:0.88em}th,td{border:1px solid #ccc;padding:3px 7px;text-align:left;vertical-align:top}
th{background:#f2f2f2}td.ok{background:#e5f5e0}td.bad{background:#fde0dd}td.unk{background:#f0f0f0}
figure{margin:1em 0 2em}figure img{max-width:100%;border:1px solid #ddd}figcaption{font-size:0.85em;color:#444}
.warn li{color:#8a4b00}code{background:#f4f4f4;padding:0 3px}
"""


def _render_html(blocks: list[tuple], title: str) -> str:
    out = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>{html.escape(title)}</title><style>{_CSS}</style></head><body>"]
    for b in blocks:
        kind = b[0]
        if kind in ("h1", "h2", "h3"):
            out.append(f"<{kind}>{html.escape(b[1])}</{kind}>")
        elif kind == "p":
            out.append(f"<p>{html.escape(b[1])}</p>")
        elif kind == "ul":
            cls = ' class="warn"' if len(b) > 2 and b[2] == "warn" else ""
            items = "".join(f"<li>{html.escape(x)}</li>" for x in b[1]) or "<li>none</li>"
            out.append(f"<ul{cls}>{items}</ul>")
        elif kind == "table":
            out.append(_html_table(b[1]) if len(b[1]) else "<p><em>(empty)</em></p>")
        elif kind == "img":
            _, path, rel, t, caption = b
            data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
            out.append(f"<figure><img alt='{html.escape(t)}' src='data:image/png;base64,{data}'>"
                       f"<figcaption>{html.escape(caption)}</figcaption></figure>")
    out.append("</body></html>")
    return "\n".join(out)


# ---------------------------------------------------------------------------------------------------
# formatting
# ---------------------------------------------------------------------------------------------------


def _n(x: Any) -> str:
    return A.format_count(x, none="-")


def _ci(lo: float, hi: float) -> str:
    if (isinstance(lo, float) and math.isnan(lo)) and (isinstance(hi, float) and math.isnan(hi)):
        return "-"
    if math.isinf(lo):
        return "[not reached in >= 97.5% of resamples]"
    return f"[{_n(lo)}, {_n(hi)}]"


def _pct(x: float) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{100 * x:.0f}%"


def _p(x: float) -> str:
    if x is None or math.isnan(x):
        return "-"
    return f"{x:.2g}" if x < 0.001 else f"{x:.3f}"


def _dur(s: float) -> str:
    if s is None or (isinstance(s, float) and math.isnan(s)):
        return "-"
    s = float(s)
    if s < 120:
        return f"{s:.1f} s"
    if s < 7200:
        return f"{s / 60:.1f} min"
    return f"{s / 3600:.2f} h"


def sc_display(table: pd.DataFrame) -> pd.DataFrame:
    """A sample-complexity table (:func:`acvsdps.analysis.sample_complexity_table`) formatted for reading."""
    return pd.DataFrame({
        "configuration": table["label"],
        "n": table["n"],
        "reached": [f"{r} ({_pct(f)})" for r, f in zip(table["n_reached"], table["frac_reached"])],
        "KM P(T <= end)": [_pct(x) for x in table["km_final"]],
        "KM median": [_n(x) for x in table["median"]],
        "95% CI (bootstrap)": [_ci(lo, hi) for lo, hi in zip(table["median_lo"], table["median_hi"])],
        "KM quartiles": [f"{_n(a)} / {_n(b)}" for a, b in zip(table["q25"], table["q75"])],
        "runs end at": [f"{_n(a)}-{_n(b)}" if a != b else _n(a) for a, b in zip(table["min_end"], table["max_end"])],
    })


def compare_display(cmp: pd.DataFrame) -> pd.DataFrame:
    """Pairwise comparisons (:func:`acvsdps.analysis.compare_configs`) formatted for reading."""
    ratio = []
    for r, lower in zip(cmp["ratio"], cmp["ratio_lower"]):
        if not math.isnan(r):
            ratio.append(f"{r:.2f}x")
        elif not math.isnan(lower):
            ratio.append(f"> {lower:.2f}x")
        else:
            ratio.append("-")
    return pd.DataFrame({
        "A": cmp["a"], "B": cmp["b"], "n A / B": [f"{a} / {b}" for a, b in zip(cmp["n_a"], cmp["n_b"])],
        "within (horizon)": [_n(x) for x in cmp["horizon"]],
        "P(A needs fewer)": [f"{x:.2f}" for x in cmp["p_a_better"]],
        "Mann-Whitney p": [_p(x) for x in cmp["mwu_p"]],
        "median A": [_n(x) for x in cmp["median_a"]], "median B": [_n(x) for x in cmp["median_b"]],
        "median B / median A": ratio,
    })


# ---------------------------------------------------------------------------------------------------
# the report
# ---------------------------------------------------------------------------------------------------


def _warnings(df: pd.DataFrame, metas: list[dict[str, Any]], sc: pd.DataFrame, o: dict[str, Any]) -> list[str]:
    w = []
    runs = A.run_table(df)
    for label, n in runs.groupby("label").size().items():
        if n < MIN_RUNS:
            w.append(f"{label}: only {n} run(s) (fewer than {MIN_RUNS}); its statistics are thin and claims that need it are inconclusive")
    present = set(runs["label"])
    for base in A.PAPER_GRID:
        lab, want = A.find_label(present, base, o["protocol"], o["env"], runs)
        if lab is None:
            w.append(f"{want}: missing (a configuration of the paper's grid)")
    for m in metas:
        if m.get("status") == "diverged" and m.get("complete", False):
            w.append(f"{A.meta_label(m)} seed {m.get('seed')}: diverged (a NaN or inf in the learner) at interaction "
                     f"{m.get('diverged_at_env_steps', '?'):,}; its log up to there is kept, and it counts as a run that stopped there: {m.get('path')}")
            continue
        if m.get("status") != "complete" or not m.get("complete", False):
            w.append(f"{A.meta_label(m)} seed {m.get('seed')}: run did not finish (status {m.get('status', '?')}, "
                     f"{'episodes file present' if m.get('complete') else 'no episodes file'}) - left out of every table: {m.get('path')}")
    empty = sc[sc["n_episodes"] == 0]
    for label, g in empty.groupby("label"):
        w.append(f"{label}: {len(g)} run(s) have no episode of the chosen kind ({o['episodes']}) and are left out of the "
                 "sample-complexity tables (DDPG logs evaluation episodes only with --eval-every)")
    labs = [l for l in present if " [" in l]
    if labs:
        w.append("several configuration hashes share a label; they are kept apart and tagged [cfg]: " + ", ".join(sorted(labs)))
    return w


def _setup_table(df: pd.DataFrame, metas: list[dict[str, Any]]) -> pd.DataFrame:
    runs = A.run_table(df)
    meta_by_cfg: dict[str, dict[str, Any]] = {}
    for m in metas:
        if m.get("complete"):
            meta_by_cfg.setdefault(m.get("config_id"), m)
    wall = A.wall_time_table(metas)
    rows = []
    for label in A.ordered_labels(runs["label"]):
        r = runs[runs["label"] == label]
        cfg = r["cfg"].iloc[0]
        m = meta_by_cfg.get(cfg, {})
        c = m.get("config", {})
        s = c.get("settings", {}) or {}
        ends = ([f"{s['generations']} generations"] if "generations" in s else []) + ([f"{c['budget']:,} interactions"] if c.get("budget") else [])
        budget = " or ".join(ends) or "-"  # CMA-ES: its generations (or a budget); DDPG: its budget
        wrow = wall[wall["config_id"] == cfg]
        rows.append({
            "configuration": label, "algo": r["algo"].iloc[0], "protocol": r["protocol"].iloc[0], "env": r["env"].iloc[0],
            "parameters": int(r["n_params"].iloc[0]), "activation / output": f"{s.get('activation', '?')} / {s.get('actor_output', '?')}",
            "budget": budget, "seeds": format_seeds([int(x) for x in r["seed"]]), "runs": len(r),
            "interactions per run": f"{r['end'].min():,}-{r['end'].max():,}" if r["end"].min() != r["end"].max() else f"{r['end'].min():,}",
            "diverged": sum(1 for m in metas if m.get("config_id") == cfg and m.get("complete") and m.get("status") == "diverged"),
            "wall time": _dur(float(wrow["wall_time_s"].sum())) if len(wrow) else "-", "cfg": cfg,
        })
    return pd.DataFrame(rows)


def _versions_table(metas: list[dict[str, Any]]) -> pd.DataFrame:
    vals: dict[str, Counter] = {}
    for m in metas:
        for k, v in (m.get("versions") or {}).items():
            vals.setdefault(k, Counter())[str(v)] += 1
    return pd.DataFrame([{"package": k, "version(s)": ", ".join(f"{v} ({n} runs)" if len(c) > 1 else v for v, n in c.most_common())}
                         for k, c in sorted(vals.items())])


def _options_text(o: dict[str, Any]) -> list[str]:
    return [
        f"episodes: {o['episodes']} - {A.EPISODE_DESCRIPTIONS[o['episodes']]}",
        f"curve statistic: {A.STAT_NAMES[o['stat']]}, {int(o['confidence'] * 100)}% percentile bootstrap over runs, "
        f"{o['n_resamples']} resamples, seed {o['boot_seed']}; view: {o['view']}" + (f" (window {o['window']} episodes)" if o["view"] == "pooled" else ""),
        f"sample complexity: first success = first chosen episode reaching the goal; stay = first episode (within the threshold) "
        f"of the final stretch with {o['stay'].describe()}; runs that never get there are right-censored at their last interaction",
        f"claims: measure {o['measure']}, significance: two-sided Mann-Whitney U p < 0.05, inconclusive below {MIN_RUNS} runs per configuration",
        "definitions: docs/analysis.md",
    ]


def _sensitivity(df: pd.DataFrame, o: dict[str, Any], claims: pd.DataFrame, gen: pd.DataFrame | None = None) -> pd.DataFrame:
    """Verdicts of the claims under the report's rule and two alternatives: the time to first success,
    and the strict stay rule (every episode within the threshold)."""
    variants = [("as above", claims)]
    if o["measure"] != "first_success":
        variants.append(("first success", A.test_claims(df, o["episodes"], o["stay"], "first_success", min_runs=MIN_RUNS,
                                                        protocol=o["protocol"], env=o["env"], memory=False, gen=gen)))
    if o["stay"].stay_window != 1:
        variants.append((f"strict stay (every episode <= {o['stay'].threshold:g})",
                         A.test_claims(df, o["episodes"], o["stay"].strict(), "stay", min_runs=MIN_RUNS,
                                       protocol=o["protocol"], env=o["env"], memory=False, gen=gen)))
    out = pd.DataFrame({"#": claims["claim"]})
    for name, t in variants:
        out[name] = t["verdict"].to_numpy()
    return out


def _generalization_configs(sc: pd.DataFrame, o: dict[str, Any]) -> set[str]:
    """The configuration hashes whose final policies claim 6 and its variants compare."""
    out = set()
    for _, *bases, _, _ in A.GEN_VARIANTS:
        for b in bases:
            lab, _ = A.find_label(sc["label"].unique(), b, o["protocol"], o["env"], sc)
            if lab is not None:
                out.update(sc.loc[sc["label"] == lab, "cfg"].astype(str))
    return out


_GEN_VARIANT_TEXT = {
    "claim": "as in the claim: share of the grid's starts from which the policy reaches the goal; every final policy",
    "steps": "mean episode length over the grid's starts (a failure counts as its 999 steps); every final policy",
    "learned": "share of the grid's starts; only the runs that learned ({learned})",
    "20x10": "share of the grid's starts; the 20x10 actors (281 parameters)",
}


def generalization_display(t: pd.DataFrame, o: dict[str, Any]) -> pd.DataFrame:
    """Claim 6's variants (:func:`acvsdps.analysis.generalization_sensitivity`) formatted for reading."""
    learned = f"stay <= {o['stay'].threshold:g} steps" if o["measure"] == "stay" else "reached the goal"

    def med(x: float, column: str) -> str:
        if x is None or (isinstance(x, float) and math.isnan(x)):
            return "-"
        return _pct(x) if column == "success_frac" else f"{x:.0f} steps"

    notes = {"thin": f"fewer than {MIN_RUNS} policies on a side", "missing": "a configuration is missing"}
    return pd.DataFrame({
        "variant": [_GEN_VARIANT_TEXT[v].format(learned=learned) for v in t["variant"]],
        "DDPG vs CMA-ES": [f"{a} vs {b}" for a, b in zip(t["a"], t["b"])],
        "policies": ["-" if pd.isna(a) or pd.isna(b) else f"{int(a)} / {int(b)}" for a, b in zip(t["n_a"], t["n_b"])],
        "median": [f"{med(a, c)} vs {med(b, c)}" for a, b, c in zip(t["median_a"], t["median_b"], t["column"])],
        "P(DDPG better)": ["-" if math.isnan(x) else f"{x:.2f}" for x in t["poi"].astype(float)],
        "Mann-Whitney p": [_p(x) for x in t["p"].astype(float)],
        "verdict": t["verdict"],
        "why inconclusive": [notes.get(w, "") for w in t["why"]],
    })


def write_report(runs_dir: str | Path, out_dir: str | Path = "report", skip_bad: bool = False, loaded: tuple | None = None,
                 **options: Any) -> tuple[Path, Path]:  # fmt: skip
    """Write ``out_dir/report.md`` (figures in ``out_dir/figures/``) and a self-contained
    ``out_dir/report.html``; returns both paths.  ``options`` as :data:`acvsdps.plots.DEFAULTS`.
    Raises ConfigError for a missing or empty runs folder, a damaged log (unless ``skip_bad``: then
    it is left out and listed under Warnings), a bad option, or a failed write (a full disk, a
    read-only folder): all or nothing (:func:`acvsdps.plots.staged_output`), so a failure leaves
    ``out_dir`` as it was."""
    o = plots.options(**options)
    df, metas = load_runs(runs_dir, skip_bad) if loaded is None else loaded  # ``loaded``: what load_runs returned (read once)
    out_dir = Path(out_dir)
    with plots.staged_output(out_dir) as stage:
        _write_report(df, metas, runs_dir, stage, o, options)
    return out_dir / "report.md", out_dir / "report.html"


def _write_report(df: pd.DataFrame, metas: list[dict[str, Any]], runs_dir: str | Path, out_dir: Path, o: dict[str, Any],
                  options: dict[str, Any]) -> None:  # fmt: skip
    skipped = dict(df.attrs.get("skipped", {}))
    df = A.with_labels(df)
    sc = A.sample_complexity(df, o["episodes"], o["stay"])
    infos = plots.build_figures(df, metas, out_dir / "figures", **options)
    kw = dict(confidence=o["confidence"], n_resamples=int(o["n_resamples"]), seed=int(o["boot_seed"]))
    t_stay = A.sample_complexity_table(sc, "stay", **kw)
    t_first = A.sample_complexity_table(sc, "first_success", **kw)
    c_stay = A.compare_configs(sc, "stay")
    c_first = A.compare_configs(sc, "first_success")
    gen = G.policy_generalization(metas, configs=_generalization_configs(sc, o))
    claims = A.test_claims(df, o["episodes"], o["stay"], o["measure"], min_runs=MIN_RUNS, protocol=o["protocol"], env=o["env"],
                           sc=sc, gen=gen)
    gen_sens = A.generalization_sensitivity(gen, sc, o["measure"], min_runs=MIN_RUNS, protocol=o["protocol"], env=o["env"])
    outcomes = A.outcome_labels(df, o["episodes"], o["stay"])
    counts = A.outcome_counts(outcomes).reset_index().rename(columns={"label": "configuration"})
    warns = [f"left out (--skip-bad): {why}" for why in skipped.values()] + _warnings(df, metas, sc, o)
    wall = A.wall_time_table(metas)
    revs = Counter(str(m.get("code_revision", "unknown")) for m in metas)

    title = "acvsdps report - DDPG vs CMA-ES sample complexity on continuous mountain car"
    B: list[tuple] = [("h1", title)]
    B.append(("p", f"Runs folder: {runs_dir} - {A.run_table(df).shape[0]} complete runs in "
                   f"{df['label'].nunique()} configurations; generated {datetime.now(timezone.utc).isoformat(timespec='seconds')}."))
    B.append(("h2", "Warnings"))
    B.append(("ul", warns, "warn"))
    B.append(("h2", "Claims of the paper, tested on these runs"))
    B.append(("table", claims.rename(columns={"claim": "#", "text": "claim"})[["#", "claim", "verdict", "statistic", "n", "explanation"]]))
    B.append(("h3", "Sensitivity of the verdicts"))
    B.append(("p", "The same tests with another measure of convergence (claims 1 and 3-5; claims 2 and 6 do not use it). "
                   "Memory is not re-measured here (claim 5 uses the covariance's n^2 size)."))
    B.append(("table", _sensitivity(df, o, claims, gen)))
    B.append(("h3", "Claim 6: other measures and runs"))
    B.append(("p", f"Every final policy (CMA-ES: the distribution mean; DDPG: the actor) is run without noise from each of the "
                   f"{G.N_POS} x {G.N_VEL} start states at the centres of equal cells over the whole plane the policy can be in "
                   "(position from the left wall to the goal, velocity over its clip range; docs/analysis.md), to the goal or the "
                   "999-step limit. Claim 6 compares the share of starts from which each policy reaches the goal; below, the same "
                   "comparison on the mean episode length over the grid, on the runs that learned only, and on the 20x10 actors. "
                   "P(DDPG better) = P(x_DDPG better than x_CMA-ES) + 0.5 P(tie) over all pairs of policies; two-sided Mann-Whitney U."))
    B.append(("table", generalization_display(gen_sens, o)))
    B.append(("h2", "Setup"))
    B.append(("table", _setup_table(df, metas)))
    B.append(("p", f"Total wall time: {_dur(float(wall['wall_time_s'].sum()) if len(wall) else float('nan'))} "
                   "(seeds of one train job run together, so a job counts once, as its slowest seed)."))
    B.append(("p", "Code revision(s): " + ", ".join(f"{r} ({n} runs)" for r, n in revs.most_common())))
    B.append(("h3", "Package versions"))
    B.append(("table", _versions_table(metas)))
    B.append(("h3", "Analysis options"))
    B.append(("ul", _options_text(o)))
    B.append(("h2", "Figures"))
    for info in infos:
        B.append(("img", info.png, f"figures/{info.png.name}", info.title, f"{info.title}. {info.caption}"))
    B.append(("h2", "Sample complexity"))
    B.append(("h3", f"Interactions until the chosen episodes stay at or under {o['stay'].threshold:g} steps"))
    B.append(("table", sc_display(t_stay)))
    B.append(("h3", "Interactions until the first success"))
    B.append(("table", sc_display(t_first)))
    B.append(("p", "KM: Kaplan-Meier (scipy.stats.ecdf on right-censored data). Median: smallest interaction count where the KM "
                   "estimate reaches 1/2 ('not reached' when it never does). CI: percentile bootstrap over runs (a resample whose "
                   "median is not reached counts as +infinity, so the upper end may be unbounded)."))
    B.append(("h2", "Pairwise comparisons"))
    B.append(("p", "Both configurations are censored at a common horizon (the shorter of their shortest runs), so that a larger "
                   "budget does not win by itself. P(A needs fewer) = P(T_A < T_B) + 0.5 P(T_A = T_B) over all pairs of runs, "
                   "censored runs ranked after every observed one; Mann-Whitney U two-sided p-value; median B / median A = how many times the interactions of A "
                   "that B needs ('>' when only B's median is not reached: a lower bound)."))
    B.append(("h3", f"Time to stay at or under {o['stay'].threshold:g} steps"))
    B.append(("table", compare_display(c_stay)))
    B.append(("h3", "Time to first success"))
    B.append(("table", compare_display(c_first)))
    B.append(("h2", "Run outcomes"))
    B.append(("table", counts))
    k = o["stay"].need
    B.append(("p", f"Labels (the first that applies). A good stretch: {o['stay'].describe(to_end=False)}, starting with an "
                   f"episode within the threshold. Learned and stayed - a good stretch reaches the run's last episode; learned then "
                   f"collapsed - otherwise, a good stretch existed earlier; stuck - otherwise (never learned), over the last {k} chosen "
                   "episodes the policy output is saturated (|a| >= 0.99) on >= 90% of steps or |a| averages <= 0.05; reached the "
                   "goal, never learned - otherwise, some episode reached the goal; never reached the goal - none did."))
    per_run = outcomes[["label", "seed", "outcome", "final_length", "final_saturated", "final_abs_action"]].copy()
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

    plots.write_bytes(out_dir / "report.md", _render_md(B).encode("utf-8"))
    plots.write_bytes(out_dir / "report.html", _render_html(B, title).encode("utf-8"))
