"""The ``sweep`` command: a grid of configurations, a study's own grid, or seeds added until decided."""

from __future__ import annotations

import os
import sys
from typing import Any, Optional

import typer

from acvsdps.cli import common as C
from acvsdps.cli.common import CONFIG_HELP, PRESET_HELP, WRITE_ERRNOS, _default_budgets, _given, _preset, _preset_labels, _shortcuts, write_error
from acvsdps.cli.settings import naming_set, parse_set
from acvsdps.config import DEFAULT_CHECKPOINT_EVERY, check_memory
from acvsdps.core import registry
from acvsdps.core.errors import ConfigError

SWEEP_EPILOG = """\b
Examples:
  acvsdps sweep --algos ddpg,cmaes --minibatches 1,4 --sizes 5x5,20x10 --seeds 0-9 --out runs/
  acvsdps sweep --algos ddpg,cmaes --sizes 5x5 --seeds 0-2 --budget-ddpg 20000 --budget-cmaes 200000
  acvsdps sweep --algos ddpg --seeds 0-4 --set tau=0.001,0.01 --set critic_hidden=[20,10],[40,20]
  acvsdps sweep --sizes 5x5,20x10 --seeds 0-29 --seeds-per-job 5 --executor ray --address auto
  acvsdps sweep --study factors --seeds 0-9 --out runs/factors/
  acvsdps sweep --study paper --seeds 0-4 --until-decided --max-seeds 30 --seeds-per-job 5 --out runs/decided/
"""

STUDY_HELP = ("Run a study's own grid instead of one given by --algos, --sizes and the settings: factors (the factor ladder, "
              "docs/factors.md: every rung at its budget) or paper2016 (alias paper: the paper's grid, as make reproduce). "
              "--seeds, --budget (e.g. ddpg=20000) and --generations shrink it; the options that shape a grid are refused with it.")


@_shortcuts("sweep", after="budget")
def sweep(
    ctx: typer.Context,
    algos: str = typer.Option("ddpg,cmaes", "--algos", help="Comma list of algorithms."),
    sizes: Optional[str] = typer.Option(None, "--sizes", help="Comma list of controller sizes, e.g. 5x5,20x10. [default: 5x5; with --preset zoo each "
                                        "algorithm's zoo size]", show_default=False),
    seeds: str = typer.Option("0-9", "--seeds", "-s", help="Seeds of every configuration: N, A-B or a list; run together as one batched job."),
    budget: Optional[str] = typer.Option(None, "--budget", "-b", help=f"Interactions per seed: one number for every algorithm, or algo=N pairs such as ddpg=200000,cmaes=500000 (CMA-ES ends at the first generation boundary at or after it). [default: {_default_budgets(notes=False)}]"),
    protocol: str = typer.Option("paper", "--protocol", help="paper or original, for the whole grid."),
    env: str = typer.Option("mountaincar", "--envs", "--env", help="Environments of the grid, a comma list: mountaincar, gymnasium, gym:<ID> (a Gymnasium task), e.g. mountaincar,gym:Pendulum-v1."),
    out: str = typer.Option("runs", "--out", "-o", help="Output folder; runs already complete there are skipped."),
    engine: str = typer.Option("numba", "--engine", help="Numeric kernels: numba (compiled, CPU) or torch (CPU or GPU)."),
    device: str = typer.Option("cpu", "--device", help="cpu, or cuda with --engine torch."),
    workers: int = typer.Option(0, "--workers", "-j", help="Worker processes. [default: one per core]", show_default=False),
    seeds_per_job: int = typer.Option(0, "--seeds-per-job", help="Split each configuration's seeds into jobs of at most N seeds (balances few configurations over many workers; changes no result). [default: 0 = one job per configuration]", show_default=False),
    retries: int = typer.Option(1, "--retries", help="Times a failed job is retried before it is reported (it goes on from its checkpoint)."),
    checkpoint_every: float = typer.Option(DEFAULT_CHECKPOINT_EVERY, "--checkpoint-every", help="Seconds between checkpoints of each job's unfinished runs (also on SIGINT/SIGTERM); the same command resumes. 0: only on signals."),
    restart: bool = typer.Option(False, "--restart", help="Discard the checkpoints of the runs to do and start them from interaction 0."),
    set_: Optional[list[str]] = typer.Option(None, "--set", help="Any setting of the grid's algorithms, NAME=VALUE or NAME=V1,V2,... (repeatable), for every algorithm of the grid that has it: e.g. --set sigma0=0.3 --set batch_size=32. Several values are a grid axis, one configuration per value (the product with the other axes): --set tau=0.001,0.01. A tuple setting takes one tuple bare (--set critic_hidden=20,10) or one or more in brackets (--set critic_hidden=[20,10],[40,20]: two values). A name no algorithm of the grid has is refused."),
    executor: str = typer.Option("local", "--executor", help="Where the jobs run: local (worker processes on this machine) or ray (one Ray task per job, on a Ray cluster or a local Ray instance; pip install 'acvsdps[ray]'; docs/distributed.md)."),
    address: Optional[str] = typer.Option(None, "--address", help="--executor ray: the cluster to use, auto or HOST:PORT (ray start --head prints it). [default: start a local Ray instance with --workers CPUs]"),
    config: Optional[str] = typer.Option(None, "--config", help=CONFIG_HELP),
    preset: Optional[str] = typer.Option(None, "--preset", help=PRESET_HELP),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No live table."),
    study: Optional[str] = typer.Option(None, "--study", help=STUDY_HELP),
    until_decided: bool = typer.Option(False, "--until-decided", help="Run the seeds in rounds: the first round is --seeds, each later round adds --seeds-step seeds to every configuration of a comparison still undecided, until each comparison is decided by a group-sequential test whose error rate is alpha (0.05) over all the looks, or --max-seeds is reached. The comparisons: the study's claims (of --study, or of the study whose configurations the grid holds), or those of --compare. The record: until_decided.json in --out, which acvsdps report reads; the same command resumes (docs/analysis.md)."),
    max_seeds: Optional[int] = typer.Option(None, "--max-seeds", help="--until-decided: the most seeds per configuration (the cap the error spending is planned over). [default: 30]", show_default=False),
    seeds_step: Optional[int] = typer.Option(None, "--seeds-step", help="--until-decided: seeds added per round. [default: 5]", show_default=False),
    compare: Optional[list[str]] = typer.Option(None, "--compare", metavar="A:B", help="--until-decided: a comparison to decide, A:B with A and B configuration labels as the report writes them, e.g. --compare 'DDPG x1 5x5:CMA-ES 5x5' (repeatable). [default: the study's claims]", show_default=False),
    family: Optional[str] = typer.Option(None, "--family", help="--until-decided: none (each comparison's error rate at most alpha, as each claim is tested) or bonferroni (each at alpha/m: the probability that any of the m comparisons decides wrongly at most alpha; more seeds). [default: none]", show_default=False),
    **shortcuts: Any,
) -> None:
    """Run a grid of configurations (each configuration's seeds as one batched job) over worker processes or a Ray cluster."""
    from acvsdps.cli.files import read_settings_file
    from acvsdps.run.grid import expand_grid, split_jobs
    from acvsdps.run.sweep import run_sweep

    if workers < 0:
        raise ConfigError(f"--workers must be >= 0, got {workers}")
    if retries < 0:
        raise ConfigError(f"--retries must be >= 0, got {retries}")
    given = _given(shortcuts)
    if study is not None:
        specs = _study_specs(ctx, study, seeds, budget, given, engine=engine, device=device)
    else:
        algo_list = [a.strip() for a in algos.split(",") if a.strip()]
        settings = parse_set(set_, algo_list, several=True)
        file = read_settings_file(config, algo_list).without(set(settings) | set(given))  # the command line wins
        pre = _preset(preset, algo_list, [e.strip() for e in env.split(",") if e.strip()])
        with naming_set(set_, {**_preset_labels(pre), **file.labels}):
            specs = expand_grid(algos, sizes, seeds, protocol=protocol, env=env, engine=engine, device=device, budget=budget,
                                settings=settings, algo_settings={a: file.for_algo(a) for a in file.algos()} if config else None, preset=preset, **given)  # fmt: skip
        C._say_presets(pre, specs)
    if not until_decided:
        for value, flag in ((max_seeds, "--max-seeds"), (seeds_step, "--seeds-step"), (compare, "--compare"), (family, "--family")):
            if value is not None:
                raise ConfigError(f"{flag} applies to --until-decided only")
    if seeds_per_job < 0:
        raise ConfigError(f"--seeds-per-job must be >= 0, got {seeds_per_job}")
    if until_decided:
        _until_decided(specs, out, study, max_seeds, seeds_step, compare, seeds_per_job, family=family, quiet=quiet, workers=workers or None, retries=retries,
                       checkpoint_every=checkpoint_every, restart=restart, executor=executor, address=address)
        return
    try:
        jobs = run_sweep(split_jobs(specs, seeds_per_job), out, workers=workers or None, retries=retries, quiet=quiet, checkpoint_every=checkpoint_every,
                         restart=restart, executor=executor, address=address)  # fmt: skip
    except OSError as e:
        if e.errno not in WRITE_ERRNOS:
            raise
        raise write_error(e, out) from None
    _failed(jobs)


def _failed(jobs: list) -> None:
    """Each failed job in one line on stderr, then exit 1."""
    failed = [j for j in jobs if j.state == "failed"]
    if failed:
        for j in failed:
            print(f"acvsdps: job failed after {j.attempts} attempt(s): {j.label}: {j.error.splitlines()[-1] if j.error else ''}", file=sys.stderr)
        raise typer.Exit(1)


def _until_decided(specs: list, out: str, study: str | None, max_seeds: int | None, seeds_step: int | None, compare: list[str] | None,
                   seeds_per_job: int, quiet: bool, family: str | None = None, **run_kw: Any) -> None:  # fmt: skip
    """``sweep --until-decided`` (:mod:`acvsdps.studies.decided`): the plan checked (one line, before any work),
    then the rounds; each round's jobs through the sweep (complete runs skipped), failed jobs as a sweep's."""
    from acvsdps import studies
    from acvsdps.run.grid import split_jobs
    from acvsdps.run.logs import command_line
    from acvsdps.run.runner import ensure_writable
    from acvsdps.run.sweep import run_sweep
    from acvsdps.studies import decided

    plan = decided.make_plan(specs, specs[0].seeds if specs else (), max_seeds, seeds_step, compare,
                             studies.get(study) if study is not None else None, family=family)  # fmt: skip
    if len(specs) > len({s.config_id() for s in specs}):
        raise ConfigError("--until-decided: two configurations of the grid are the same")
    for s in specs:  # each job of the largest round must fit, before anything is written
        check_memory(s.with_seeds(range(plan.max_seeds)) if not seeds_per_job else s.with_seeds(range(min(seeds_per_job, plan.max_seeds))))
    decided.check_record(out, plan)
    ensure_writable(out)
    failed: list = []

    def run(round_specs: list) -> bool:
        try:
            jobs = run_sweep(split_jobs(round_specs, seeds_per_job), out, quiet=quiet, **run_kw)
        except OSError as e:
            if e.errno not in WRITE_ERRNOS:
                raise
            raise write_error(e, out) from None
        failed.extend(j for j in jobs if j.state == "failed")
        return not failed

    def say(line: str) -> None:
        if not quiet:
            print(f"acvsdps: {line}", file=sys.stderr)

    rec = decided.until_decided(specs, out, plan, run, command=command_line(), say=say)
    if failed:
        _failed(failed)
    if not quiet:
        print(f"acvsdps: until decided: {rec['state']}; the record: {os.path.join(out, decided.RECORD)}", file=sys.stderr)


#: The sweep options that shape a grid, refused beside --study (it runs the study's own): parameter -> flag.
_GRID_OPTIONS = {"algos": "--algos", "sizes": "--sizes", "protocol": "--protocol", "env": "--envs", "set_": "--set", "config": "--config",
                 "preset": "--preset"}  # fmt: skip


def _study_specs(ctx: Any, name: str, seeds: str, budget: str | None, given: dict[str, Any], **common: Any) -> list:
    """The jobs of ``sweep --study NAME`` (:func:`acvsdps.studies.sweep_grid`): the study's own grid on ``seeds``;
    ``--budget`` and ``--generations`` replace its budgets.  A study that runs nothing, or an option that shapes a
    grid beside it, is a one-line ConfigError."""
    from acvsdps import studies
    from acvsdps.run.grid import parse_budgets

    runnable = [s for s in studies.registered() if s.planned()]
    names = ", ".join(s.name + (f" (or {', '.join(s.aliases)})" if s.aliases else "") for s in runnable)
    try:
        chosen = studies.get(name)
    except ConfigError:
        raise ConfigError(f"unknown study {name!r} for sweep: choose one of {names}") from None
    if not chosen.planned():
        raise ConfigError(f"study {name!r} names nothing to run: choose one of {names}")
    for param, flag in _GRID_OPTIONS.items():
        source = ctx.get_parameter_source(param)  # typer vendors click: its ParameterSource, matched by name
        if source is not None and source.name != "DEFAULT":
            raise ConfigError(f"--study {name} runs the study's own grid: {flag} does not apply (only --seeds, --budget and --generations change it)")
    for setting in given:
        if setting != "generations" and not setting.startswith("budget_"):
            raise ConfigError(f"--study {name} runs the study's own grid: {registry.setting_flag(setting)} does not apply "
                              "(only --seeds, --budget and --generations change it)")
    algos = list(dict.fromkeys(p.config.algo for p in chosen.planned()))
    for item in (budget or "").split(","):
        algo = item.partition("=")[0].strip() if "=" in item else ""
        if algo and algo not in algos:
            raise ConfigError(f"--budget {item.strip()!r}: the {chosen.name} study runs no {algo} (it runs {', '.join(algos)})")
    budgets = parse_budgets(budget, algos)
    for setting, value in given.items():
        if setting.startswith("budget_"):
            algo = setting[len("budget_"):]
            if algo not in algos:
                raise ConfigError(f"--budget-{algo}: the {chosen.name} study runs no {algo}")
            if algo in budgets:
                raise ConfigError(f"--budget-{algo} and --budget both give {algo}'s budget: give one")
            budgets[algo] = value
    return studies.sweep_grid(chosen, seeds, budgets, given.get("generations"), **common)


def register(app: typer.Typer) -> None:
    """Add ``sweep`` to a Typer app (``acvsdps.cli.app``)."""
    app.command(epilog=SWEEP_EPILOG)(sweep)
