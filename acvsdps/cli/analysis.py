"""The ``plot`` and ``report`` commands: parse, validate, delegate to :mod:`acvsdps.report.plots` / :mod:`acvsdps.report.render`.

``register(app)`` adds both commands to a Typer app (``acvsdps.cli.app``).  Every bad input (missing
or empty runs folder, unknown statistic, episode view or view) raises
:class:`acvsdps.core.errors.ConfigError` with a one-line message; the entry point prints it and exits 2.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Optional

import typer

PLOT_EPILOG = """\b
Examples:
  acvsdps plot runs/ --out figures/
  acvsdps plot runs/ --out figures/ --stat iqm --log-x
  acvsdps plot runs/ --out figures/ --view pooled --window 100
  acvsdps plot runs/ --out figures/ --episodes train --threshold 150 --seed 3
  acvsdps plot runs/ --out figures/ --x time
"""

REPORT_EPILOG = """\b
Examples:
  acvsdps report runs/ --out report/
  acvsdps report runs/ --out report/ --stat median --threshold 150
  acvsdps report runs/ --out report/ --study none
  acvsdps report runs/ --out report/ --test log-rank
"""

# Options shared by `plot` and `report` (one definition, one help text).
_EPISODES_HELP = (
    "Which episodes curves and sample complexity use: paper (DDPG training, CMA-ES mean), train (every counted episode: "
    "DDPG training, CMA-ES candidates), eval (noise-free evals: DDPG evals, CMA-ES mean); candidates/mean are aliases of train/eval."
)
_EPISODES = typer.Option("paper", "--episodes", help=_EPISODES_HELP)
_STAT = typer.Option("mean", "--stat", help="Aggregate over runs: mean, median or iqm (25% trimmed mean).")
_THRESHOLD = typer.Option(200, "--threshold", help="Episode length (steps) a run must stay at or under to count as converged.")
_MIN_AFTER = typer.Option(5, "--min-after", help="A run 'stays' only over a final stretch of at least this many chosen episodes (and at least --stay-window).")
_STAY_WINDOW = typer.Option(20, "--stay-window", help="'Stays': from then on, in every this many consecutive chosen episodes ...")
_STAY_FRAC = typer.Option(0.5, "--stay-frac", help="... at least this fraction are within the threshold (--stay-window 1: every episode, the strict rule).")
_LOG_X = typer.Option(False, "--log-x", help="Interactions on a log scale.")
_X = typer.Option("interactions", "--x", help="The x axis of the curve and sample-complexity (Kaplan-Meier) figures: interactions (counted env steps) or time (wall-clock seconds per seed: its job's clock divided among the job's seeds still running; files *_time.png). plot only: the report stays in interactions.")
_SEED = typer.Option(None, "--seed", help="Seed shown in Fig. 1 (default: the run with the median sample complexity among the runs that learned).")
_WINDOW = typer.Option(50, "--window", help="Sliding-window size (episodes) of the pooled view.")
_N_RESAMPLES = typer.Option(1000, "--resamples", help="Bootstrap resamples.")
_BOOT_SEED = typer.Option(0, "--boot-seed", help="Seed of the bootstrap generator.")
_SKIP_BAD = typer.Option(False, "--skip-bad", help="Leave out runs whose files cannot be read (a truncated or foreign log, a damaged _run.json, another schema version, a run in another configuration's folder) and list them, instead of stopping with an error.")


_TASK_THRESHOLD = typer.Option(None, "--task-threshold", help="A Gymnasium task's return threshold, TASK=RETURN (repeatable), e.g. gym:Pendulum-v1=-150: an episode succeeds when its return reaches it. Default: the task spec's reward_threshold, else a documented value (docs/deviations.md #31).")
_TEST = typer.Option("mann-whitney", "--test", help="The two-sided test of every p-value of the report (comparisons, claims, their power and the seeds they need): mann-whitney (default; censored runs ranked last), log-rank (censored times), welch (Welch's t-test on means; a censored time counts as the common horizon: restricted means). report only.")
_STUDY = typer.Option(None, "--study", help="The study whose figures and claims to show: paper2016 (alias paper: the paper's grid, Figs. 1-4 and its six claims), factors (the factor ladder: the section 'What explains DDPG's advantage?' and its figure; docs/factors.md), or none (any runs, generically). Default: the study whose grid the runs cover most, else none.")


def _options(**kw: Any):
    """The validated analysis options (:class:`acvsdps.analysis.Options`) from the shared flags, given
    by name; the stay rule's four flags become one :class:`acvsdps.analysis.StayRule`."""
    from acvsdps.analysis import Options

    return Options.make(**kw)  # validates; raises AnalysisError (a ConfigError)


def _plot(runs_dir: str, out: str, o: Any, skip_bad: bool) -> None:
    from acvsdps import analysis
    from acvsdps.report import plots
    from acvsdps.report import results as R

    runs = analysis.load_runs(runs_dir, skip_bad)
    _list_skipped(runs.episodes)
    res = R.compute(runs, o, claims=False)  # the figures need no claim
    with _output_folder(out) as out_dir:
        paths = plots.make_figures(res, out_dir)
    for p in paths:
        print(p)
    _note_older_figures(paths)


def _report(runs_dir: str, out: str, o: Any, skip_bad: bool) -> None:
    from acvsdps import analysis
    from acvsdps.report.render import write_report

    loaded = analysis.load_runs(runs_dir, skip_bad)  # read once; fail early, before creating the output folder
    _list_skipped(loaded.episodes)
    written: list[Path] = []
    with _output_folder(out):
        md, html = write_report(runs_dir, out, skip_bad=skip_bad, loaded=loaded, options=o, written=written)
    print(md)
    print(html)
    _note_older_figures(written)


def _command(app: typer.Typer, name: str, out_default: str, out_help: str, view_help: str, epilog: str, doc: str, run,
             with_x: bool = False) -> None:
    """Add the command ``name`` (plot or report) with the shared analysis flags, defined once (``--x``: only ``with_x``)."""

    def command(
        runs_dir: str = typer.Argument(..., help="Runs folder written by `acvsdps train` (Hive-partitioned Parquet logs)."),
        out: str = typer.Option(out_default, "--out", "-o", help=out_help),
        episodes: str = _EPISODES,
        stat: str = _STAT,
        threshold: float = _THRESHOLD,
        min_after: int = _MIN_AFTER,
        stay_window: int = _STAY_WINDOW,
        stay_frac: float = _STAY_FRAC,
        log_x: bool = _LOG_X,
        x: str = _X,
        seed: Optional[int] = _SEED,
        view: str = typer.Option("per-run", "--view", help=view_help),
        window: int = _WINDOW,
        n_resamples: int = _N_RESAMPLES,
        boot_seed: int = _BOOT_SEED,
        task_threshold: Optional[list[str]] = _TASK_THRESHOLD,
        study: Optional[str] = _STUDY,
        test: str = _TEST,
        skip_bad: bool = _SKIP_BAD,
    ) -> None:
        if not isinstance(x, str):  # report has no --x: the parameter keeps its (typer) default
            x = "interactions"
        if not isinstance(test, str):  # plot has no --test (it draws no p-value)
            test = "mann-whitney"
        o = _options(episodes=episodes, stat=stat, threshold=threshold, min_after=min_after, stay_frac=stay_frac, stay_window=stay_window,
                     log_x=log_x, x=x, seed=seed, view=view, window=window, n_resamples=n_resamples, boot_seed=boot_seed,
                     task_thresholds=tuple(task_threshold or ()), study=study, test=test)
        if study is not None and study != "none":
            from acvsdps.studies import get

            get(study)  # an unknown study is refused before anything is read
        run(runs_dir, out, o, skip_bad)

    command.__doc__ = doc
    import inspect

    # report: no --x (its tables are in interactions, and so are its figures); plot: no --test (no p-value)
    drop = {"test"} if with_x else {"x"}
    sig = inspect.signature(command)
    command.__signature__ = sig.replace(parameters=[p for p in sig.parameters.values() if p.name not in drop])  # type: ignore[attr-defined]
    app.command(name, epilog=epilog)(command)


def register(app: typer.Typer) -> None:
    """Add the ``plot`` and ``report`` commands to ``app``."""
    _command(app, "plot", "figures", "Folder for the figures (PNG and PDF each).",
             "per-run: curves on a common grid with bootstrap CIs; pooled: the original code's pooled, smoothed view.", PLOT_EPILOG,
             "Draw the study's figures (the paper's Figures 1-4, or generic curves) and the sample-complexity and outcome figures from a runs folder.",
             _plot, with_x=True)
    _command(app, "report", "report", "Folder for report.md, report.html and figures/.", "per-run or pooled (see `acvsdps plot --help`).",
             REPORT_EPILOG, "Write report.md and a self-contained report.html: setup, figures, sample complexity, comparisons, claims, outcomes.",
             _report)


def _note_older_figures(written: list[Path]) -> None:
    """Say on stderr which figure files (PNG, PDF) in the folders this command wrote figures into it did
    not make: figures of an earlier command (other runs, another study) that a reader could take for
    current ones.  They are left where they are: the folder may hold figures the user put there."""
    import sys

    figures = [Path(p) for p in written if Path(p).suffix in (".png", ".pdf")]
    made = {p.resolve() for p in figures}
    for folder in sorted({p.parent for p in figures}):
        older = sorted(p.name for p in folder.glob("*") if p.suffix in (".png", ".pdf") and p.is_file() and p.resolve() not in made)
        if older:
            shown = ", ".join(older[:8]) + (f" and {len(older) - 8} more" if len(older) > 8 else "")
            print(f"acvsdps: note: {len(older)} figure file(s) in {str(folder)!r} were not made by this command (left as they were): {shown}",
                  file=sys.stderr)


def _list_skipped(df) -> None:
    """With --skip-bad, say on stderr which runs were left out and why."""
    import sys

    for why in df.attrs.get("skipped", {}).values():
        print(f"acvsdps: skipped {why}", file=sys.stderr)


@contextlib.contextmanager
def _output_folder(out: str) -> Iterator[Path]:
    """The output folder, created; ConfigError (one line) if it cannot be written.  If the block fails,
    the folders this created (and left empty) are removed again: a failed command creates nothing."""
    from acvsdps.run.runner import ensure_writable

    path = Path(out)
    new = []
    p = path
    while not p.exists() and p.parent != p:
        new.append(p)
        p = p.parent
    out_dir = ensure_writable(out)
    try:
        yield out_dir
    except BaseException:
        for d in new:  # innermost first; stops at the first that is not empty
            try:
                d.rmdir()
            except OSError:
                break
        raise
