"""The ``acvsdps`` command line: parse, validate, delegate.  Each command builds a spec and calls one function."""

from __future__ import annotations

import contextlib
import errno
import inspect
import os
import re
import sys
from pathlib import Path
from typing import Any, Optional

import typer

from acvsdps.config import DEFAULT_CHECKPOINT_EVERY, check_memory, make_spec, with_options
from acvsdps.core import registry
from acvsdps.core.errors import ConfigError

app = typer.Typer(
    name="acvsdps",
    help="Sample-complexity benchmark: DDPG vs CMA-ES on continuous mountain car (de Froissard de Broissia & Sigaud, 2016).",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)



# -- the algorithms' shortcut options, generated ------------------------------------------------------------
def _entries_loaded() -> None:
    """The registry, plug-ins included; a plug-in that does not import leaves the built-ins (the command
    that uses the registry says why, in one line)."""
    try:
        registry.load_plugins()
    except ConfigError:
        registry.load_builtins()


def _algo_names() -> str:
    """``ddpg or cmaes``: the registered algorithms, for ``--algo``'s help."""
    _entries_loaded()
    n = list(registry.ALGORITHMS)
    return " or ".join(n) if len(n) < 3 else ", ".join(n[:-1]) + " or " + n[-1]


def _default_budgets(notes: bool = True) -> str:
    """``DDPG 200000; CMA-ES none, 200 generations``: each algorithm's default budget, for ``--budget``'s help."""
    _entries_loaded()
    return "; ".join(f"{a.display} {a.default_budget if a.default_budget is not None else 'none'}{a.budget_note if notes else ''}"
                     for a in registry.ALGORITHMS.values())  # fmt: skip


def _shortcuts(command: str, after: str):
    """Give ``command`` (``train`` or ``sweep``) the shortcut options the registered algorithms declare
    (:class:`acvsdps.core.registry.Flag`: ``--minibatches``, ``--generations``, ``--cma-diagonal``...), after its
    parameter ``after``; ``sweep`` also ``--budget-<algo>`` for those that declare it.  The command receives
    them in ``**shortcuts`` by setting name (``budget_<algo>`` for the budgets); see :func:`_given`."""

    def add(fn):
        _entries_loaded()
        sig = inspect.signature(fn)
        params = [p for p in sig.parameters.values() if p.kind is not inspect.Parameter.VAR_KEYWORD]
        taken = {p.name for p in params}
        extra = []

        def param(name: str, annotation: Any, option: Any) -> None:
            if name in taken:
                raise ValueError(f"an algorithm's shortcut {name!r} clashes with an option of {command}")
            taken.add(name)
            extra.append(inspect.Parameter(name, inspect.Parameter.POSITIONAL_OR_KEYWORD, default=option, annotation=annotation))

        if command == "sweep":
            for a in registry.ALGORITHMS.values():
                if a.budget_flag:
                    param(f"budget_{a.name}", Optional[int], typer.Option(None, f"--budget-{a.name}", help=f"Same as --budget {a.name}=N."))
        for flag, owners in registry.flags(command, load=False):  # loaded above, a broken plug-in left out
            decls = [flag.option, *([flag.short] if flag.short else [])]
            text = registry.flag_help(flag, owners, command)
            if flag.kind == "switch":
                _SWITCHES.add(flag.setting)
                param(flag.setting, bool, typer.Option(False, *decls, help=text))
            elif flag.kind == "bool":
                param(flag.setting, Optional[bool], typer.Option(None, *decls, help=text))
            elif command == "sweep" and any(flag.setting in a.grid_settings for a in owners):
                param(flag.setting, Optional[str], typer.Option(None, *decls, help=text))  # a comma list: a grid axis
            else:
                param(flag.setting, Optional[str] if flag.kind == "str" else Optional[int], typer.Option(None, *decls, help=text))
        i = [p.name for p in params].index(after) + 1
        fn.__signature__ = sig.replace(parameters=[*params[:i], *extra, *params[i:]])
        return fn

    return add


#: The shortcuts that are switches (``--cma-diagonal``: given, True; not given, False, which means "not given").
_SWITCHES: set[str] = set()


def _given(shortcuts: dict[str, Any]) -> dict[str, Any]:
    """The shortcut options given, by setting name (a switch not given is left out, as is any option not given)."""
    return {k: v for k, v in shortcuts.items() if v is not None and not (k in _SWITCHES and v is False)}


@app.callback()
def _root() -> None:
    """acvsdps: how many interactions with the environment does a learner need?"""


PRESET_HELP = ("zoo: rl-baselines3-zoo's tuned hyperparameters for the algorithm on the task (DDPG, TD3, SAC, ARS on "
               "gym:MountainCarContinuous-v0, gym:Pendulum-v1, gym:Swimmer-v5), and its n_timesteps as the budget unless --budget gives one; "
               "what it cannot apply (the zoo's network sizes) is said on stderr. --config and --set win over it (docs/usage.md).")


def _preset(name: str | None, algos: list[str], envs: list[str]) -> list:
    """The presets of every algorithm on every task of a command (refused, one line, where there is none), each
    said on stderr with what it does not apply."""
    if name is None:
        return []
    from acvsdps.presets import preset

    out = [preset(name, a, e) for e in dict.fromkeys(envs) for a in dict.fromkeys(algos)]
    for p in out:
        print(f"acvsdps: note: {p.note()}", file=sys.stderr)
    return out


def _preset_labels(presets: list) -> dict[str, str]:
    """How a range error names a setting a preset gave (``--preset zoo (ddpg on gym:Pendulum-v1): gamma = 0.98``)."""
    return {k: f"--preset {p.name} ({p.algo} on {p.env}): {k} = {v!r}" for p in presets for k, v in p.settings.items()}


CONFIG_HELP = ("A TOML file of settings, the same names and values as --set (validated the same way): top-level keys for every algorithm "
               "of the command that has them, an [ALGO] table for one algorithm. --set and the shortcut options win over it (docs/usage.md).")

TRAIN_EPILOG = """\b
Examples:
  acvsdps train --algo ddpg --minibatches 4 --size 5x5 --seeds 0-9 --budget 200000 --out runs/
  acvsdps train --algo cmaes --size 20x10 --seed 3 --out runs/
  acvsdps train --algo ddpg --protocol original --env gymnasium --seeds 0-3 --budget 50000
  acvsdps train --algo ddpg --env gym:Pendulum-v1 --seeds 0-9 --budget 50000
"""


@app.command(epilog=TRAIN_EPILOG)
@_shortcuts("train", after="budget")
def train(
    algo: str = typer.Option("ddpg", "--algo", "-a", help=f"Algorithm backend (acvsdps.core.registry): {_algo_names()}."),
    size: str = typer.Option("5x5", "--size", help="Controller hidden sizes: 5x5 (51 parameters), 20x10 (281) or any AxB."),
    seeds: str = typer.Option("0", "--seeds", "--seed", "-s", help="Seeds run together as independent learners: N, A-B, or a list such as 0-3,7."),
    budget: Optional[int] = typer.Option(
        None,
        "--budget",
        "-b",
        help=f"Counted interactions per seed; a run ends at the first episode (DDPG) or generation (CMA-ES) boundary at or after it. [default: {_default_budgets()}]",
    ),
    protocol: str = typer.Option("paper", "--protocol", help="paper: the paper's text (default); original: the 2016 code's settings (see docs/deviations.md)."),
    env: str = typer.Option("mountaincar", "--env", help="mountaincar: the paper's task (default); gymnasium: Gymnasium's MountainCarContinuous-v0 dynamics, re-implemented and batched; gym:<ID>: any Gymnasium task with a Box action space through the gymnasium package (e.g. gym:Pendulum-v1)."),
    out: str = typer.Option("runs", "--out", "-o", help="Output folder (Hive-partitioned Parquet logs, one folder per run)."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Re-run seeds whose run is already complete in --out (default: skip them)."),
    checkpoint_every: float = typer.Option(DEFAULT_CHECKPOINT_EVERY, "--checkpoint-every", help="Seconds between checkpoints of the unfinished runs (also written on SIGINT/SIGTERM; the same command resumes from them). 0: only on SIGINT/SIGTERM."),
    restart: bool = typer.Option(False, "--restart", help="Discard the checkpoints of the runs to do and start them from interaction 0."),
    engine: str = typer.Option("numba", "--engine", help="Numeric kernels: numba (compiled, CPU; fastest here) or torch (CPU or GPU)."),
    device: str = typer.Option("cpu", "--device", help="cpu, or cuda with --engine torch (large seed batches)."),
    threads: int = typer.Option(1, "--threads", help="Torch intra-op threads (1 is fastest for these small networks)."),
    set_: Optional[list[str]] = typer.Option(None, "--set", help="Any other setting of the algorithm, NAME=VALUE (repeatable), e.g. --set sigma0=0.3, --set batch_size=32 or --set critic_hidden=20,10 (one tuple; also [20,10]) (the fields of DDPGSettings / CMAESSettings; docs/usage.md). A name that is not one of its settings is refused, and so are several values (NAME=V1,V2: a grid, for acvsdps sweep)."),
    config: Optional[str] = typer.Option(None, "--config", help=CONFIG_HELP),
    preset: Optional[str] = typer.Option(None, "--preset", help=PRESET_HELP),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar and no summary table."),
    **shortcuts: Any,
) -> None:
    """Train one configuration on one or more seeds; write one per-episode Parquet log per seed."""
    from acvsdps.cli.files import read_settings_file

    given = _given(shortcuts)
    settings = with_options(parse_set(set_, [algo], several=False), given, set_items(set_))
    file = read_settings_file(config, [algo]).without(set(settings))  # the command line wins
    settings = {**file.for_algo(algo), **settings}
    pre = _preset(preset, [algo], [env])
    if pre:
        settings = {**pre[0].settings, **settings}
        budget = pre[0].budget if budget is None else budget
    with naming_set(set_, {**_preset_labels(pre), **file.labels}):
        spec = make_spec(algo, size=size, protocol=protocol, env=env, seeds=seeds, budget=budget, engine=engine, device=device, **settings)
    if threads < 1:
        raise ConfigError(f"--threads must be at least 1, got {threads}")
    check_memory(spec)  # the runner checks it too; here a refusal comes before torch is imported (2.5 s)
    from acvsdps.run.runner import train as run_train

    before = _Before(out, spec)
    try:
        run_train(spec, out=out, quiet=quiet, threads=threads, overwrite=overwrite, checkpoint_every=checkpoint_every, restart=restart)
    except OSError as e:
        if e.errno not in WRITE_ERRNOS:
            raise
        before.clean_failed_write()
        raise write_error(e, out) from None


class _Before:
    """What of ``spec``'s run folders under ``out`` existed before ``train`` (one ``listdir``, not a
    look-up per seed), so that a failed write can be cleaned up after."""

    def __init__(self, out: str, spec) -> None:
        from acvsdps.run import logs

        self.spec = spec
        self.cfg_dir = logs.run_dir(out, spec, 0).parent  # every seed's folder is cfg_dir / "seed=N"
        self.new_parents: list[Path] = []  # folders above the seeds' that this command will create
        p = self.cfg_dir
        while not p.exists() and p != p.parent:
            self.new_parents.append(p)
            if p == Path(out):
                break
            p = p.parent
        try:
            self.seed_dirs = set(os.listdir(self.cfg_dir)) if self.cfg_dir.is_dir() else set()
        except OSError:
            self.seed_dirs = set()

    def clean_failed_write(self) -> None:
        """After a write failed (a full disk): remove this process's temporary files from the seeds' run
        folders (named ``.<file>.tmp<pid>`` by the log writer), the ``_run.json`` of an unfinished run
        in a folder this command created, and the folders it created and left empty: a failed command
        leaves no trace beside the runs already there (runs it completed before the failure are kept)."""
        from acvsdps.run import logs

        if not self.cfg_dir.is_dir():
            return
        for seed in self.spec.seeds:
            d = self.cfg_dir / f"seed={seed}"
            if not d.is_dir():
                continue
            doomed = list(d.glob(f".*.tmp{os.getpid()}"))
            if d.name not in self.seed_dirs and not logs.is_complete(d):  # made by this command, run unfinished
                doomed.append(d / logs.META)
            for f in doomed:
                with contextlib.suppress(OSError):
                    f.unlink()
            if d.name not in self.seed_dirs:
                with contextlib.suppress(OSError):
                    d.rmdir()  # only if empty
        for p in self.new_parents:  # deepest first
            with contextlib.suppress(OSError):
                p.rmdir()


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


@app.command(epilog=SWEEP_EPILOG)
@_shortcuts("sweep", after="budget")
def sweep(
    ctx: typer.Context,
    algos: str = typer.Option("ddpg,cmaes", "--algos", help="Comma list of algorithms."),
    sizes: str = typer.Option("5x5", "--sizes", help="Comma list of controller sizes, e.g. 5x5,20x10."),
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
    from acvsdps.run.sweep import expand_grid, run_sweep, split_jobs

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
    from acvsdps.run.logs import command_line
    from acvsdps.run.runner import ensure_writable
    from acvsdps.run.sweep import run_sweep, split_jobs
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
    from acvsdps.run.sweep import parse_budgets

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


BENCH_EPILOG = """\b
Examples:
  acvsdps bench --quick                      # every configuration, short budgets (about 2 minutes)
  acvsdps bench --json bench.json            # full budgets, 3 repeats, medians
  acvsdps bench --quick --only ddpg-5x5 --repeat 3
  acvsdps bench --cma-scaling --json scaling.json
"""


@app.command(epilog=BENCH_EPILOG)
def bench(
    quick: bool = typer.Option(False, "--quick", help="Short budgets: the whole comparison in about 2 minutes (at most 3). [default: full budgets, every configuration of the paper's grid]"),
    repeat: Optional[int] = typer.Option(None, "--repeat", "-r", help="Measure each side K times, report the median rate. [default: 1 with --quick, 3 otherwise]"),
    json_path: Optional[str] = typer.Option(None, "--json", help="Also write the rows as a JSON list (comparison: name, acvsdps_steps_per_s, peer, peer_steps_per_s, ratio, peak_rss_mib)."),
    only: Optional[str] = typer.Option(None, "--only", help="Comma list of configurations or prefixes: ddpg-5x5-x1, ddpg-5x5-x4, ddpg-20x10-x1, ddpg-20x10-x4, cmaes-5x5, cmaes-20x10, td3-5x5-x1, sac-5x5-x1, ars-5x5, sepcmaes-5x5, cem-5x5, openaies-5x5; or prefixes such as ddpg, cmaes, td3. [default: all]"),
    cma_scaling: bool = typer.Option(False, "--cma-scaling", help="Instead of the comparison: CMA-ES time per generation and peak memory for actors of 51 to 20k parameters, full and diagonal covariance."),
    time_limit: Optional[float] = typer.Option(None, "--time-limit", help="--cma-scaling: seconds each measurement may run before it is reported as too slow. [default: 60]"),
    mem_limit: Optional[float] = typer.Option(None, "--mem-limit-gib", help="--cma-scaling: GiB each measurement may allocate beyond its imports before it is reported as out of memory. [default: 4]"),
    budget_scale: float = typer.Option(1.0, "--budget-scale", hidden=True, help="Multiply every budget (tests)."),
    sizes: Optional[str] = typer.Option(None, "--sizes", hidden=True, help="--cma-scaling: comma list of sizes (tests)."),
    generations: Optional[int] = typer.Option(None, "--generations", help="--cma-scaling: generations per measurement (fewer when the time limit comes first). [default: 10]"),
) -> None:
    """Speed of acvsdps beside Stable-Baselines3 (DDPG) and pycma (CMA-ES): interactions/s, one core each, and peak memory."""
    from acvsdps.bench import run_bench, run_cma_scaling

    if repeat is not None and repeat < 1:
        raise ConfigError(f"--repeat must be at least 1, got {repeat}")
    if cma_scaling:
        if quick or repeat is not None or only is not None or budget_scale != 1.0:
            raise ConfigError("--quick, --repeat and --only apply to the comparison, not to --cma-scaling")
        size_list = [x.strip() for x in sizes.split(",") if x.strip()] if sizes else None
        rows = run_cma_scaling(
            sizes=size_list,
            generations=10 if generations is None else generations,
            time_limit=60.0 if time_limit is None else time_limit,
            mem_limit_gib=4.0 if mem_limit is None else mem_limit,
            json_path=json_path,
        )
        if any(r["asktell_status"].startswith("failed") or r["rollout_status"].startswith("failed") for r in rows):
            raise typer.Exit(1)
        return
    for value, name in ((time_limit, "--time-limit"), (mem_limit, "--mem-limit-gib"), (generations, "--generations"), (sizes, "--sizes")):
        if value is not None:
            raise ConfigError(f"{name} applies to --cma-scaling only, not to the comparison")
    rows = run_bench(quick=quick, repeat=repeat, only=only, budget_scale=budget_scale, json_path=json_path)
    if any(r.errors() for r in rows):
        raise typer.Exit(1)


from acvsdps.cli.analysis import register as _register_analysis  # noqa: E402  (plot, report)

_register_analysis(app)


#: errno values of a write the user can fix (a full disk or quota, a read-only or forbidden output):
#: one line naming the file and exit code 2, not a traceback.
def parse_set(items: list[str] | None, algos: list[str], several: bool = False) -> dict:
    """``--set NAME=VALUE`` options as settings by name, each VALUE read as the type of that setting's
    default in the first of ``algos`` that has it (a number, true/false, text, or a comma list for a
    tuple; :func:`setting_values`).  ``several`` (sweep): ``NAME=V1,V2,...`` is a grid axis, an
    :class:`acvsdps.run.sweep.Axis` of its values (one configuration each); without it (train) several values
    are refused.  ConfigError for a malformed item or a name none of them has."""
    from acvsdps.core import registry as algorithms

    out: dict = {}
    for item in items or ():
        name, eq, text = item.partition("=")
        name = name.strip()
        if not eq or not name:
            raise ConfigError(f"malformed --set {item!r}: expected NAME=VALUE, e.g. --set sigma0=0.3")
        have = [a for a in algorithms.owners(name) if a.name in algos]
        if not have:
            raise ConfigError(f"--set {name}: not a setting of {', '.join(algos)}" + (f" (it is one of {', '.join(a.display for a in algorithms.owners(name))})" if algorithms.owners(name) else ""))
        text = text.strip()
        values = setting_values(have[0], name, text)
        if len(values) == 1:
            out[name] = values[0]
        elif not several:
            raise ConfigError(f"--set {name}={text}: {len(values)} values of {name}, but train runs one configuration: "
                              "use acvsdps sweep for one configuration per value")
        else:
            from acvsdps.run.sweep import Axis

            out[name] = Axis(tuple(values), text)
    return out


#: A tuple setting's bracketed values: ``[20,10]`` or ``[20,10],[40,20]`` (spaces allowed around each).
_BRACKETED = re.compile(r"\s*\[[^\[\]]*\]\s*(?:,\s*\[[^\[\]]*\]\s*)*")


def setting_values(entry, name: str, text: str) -> list:
    """The values ``--set NAME=TEXT`` gives setting ``name`` of the algorithm ``entry``, each read as the
    type of its default (:meth:`acvsdps.core.registry.Algorithm.parse_setting`):

    - a setting that is not a tuple: ``V`` (one value) or a comma list ``V1,V2,...`` (one value each):
      ``tau=0.001,0.01``, ``terminal_mask=true,false``, ``activation=relu,softplus``, ``popsize=none,20``;
    - a tuple setting (``critic_hidden``, ``invert_bounds``, ``adam_betas``): bare ``a,b`` is ONE tuple (as
      before grids had axes), and tuples in brackets are one value each: ``[20,10]`` (one),
      ``[20,10],[40,20]`` (two).

    Refused (ConfigError, one line): an empty item (``tau=0.1,,0.2``, ``[20,10],,[40,20]``, ``[]``,
    ``[20,,10]``); brackets on a setting that is not a tuple; brackets unbalanced, nested or mixed with
    bare items (``[20,10],40``); and a bare list as long as several tuples (``critic_hidden=20,10,40,20``:
    one tuple of 4 or two of 2?  Write ``[20,10],[40,20]``, or ``[20,10,40,20]`` for one)."""
    import dataclasses

    f = {f.name: f for f in dataclasses.fields(entry.settings)}[name]
    default = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[misc]
    where = f"--set {name}={text}"
    if isinstance(default, tuple):
        if "[" in text or "]" in text:
            if not _BRACKETED.fullmatch(text):
                raise ConfigError(f"malformed {where}: a tuple setting takes one tuple bare ({name}={_tuple_text(default)}) or tuples in "
                                  f"brackets, one value each ({name}=[{_tuple_text(default)}],[...]), not both, not nested")
            parts = [[x.strip() for x in inner.split(",")] for inner in re.findall(r"\[([^\[\]]*)\]", text)]
            if any(not all(p) for p in parts):
                raise ConfigError(f"malformed {where}: empty item in a tuple (expected [a,b], e.g. [{_tuple_text(default)}])")
            return [_one(entry, name, ",".join(p), where, default, True) for p in parts]
        items = text.split(",")
        n = len(default)
        if n and len(items) > n and len(items) % n == 0:
            raise ConfigError(f"ambiguous {where}: {name} is a tuple of {n}; bare, the {len(items)} numbers would be one tuple - write "
                              f"{len(items) // n} tuples in brackets, one value each ([{'],['.join(','.join(items[i:i + n]) for i in range(0, len(items), n))}]), "
                              f"or [{text}] for one tuple of {len(items)}")
        return [entry.parse_setting(name, text)]
    if "[" in text or "]" in text:
        raise ConfigError(f"malformed {where}: brackets are for tuple settings (e.g. critic_hidden=[20,10],[40,20]); {name} takes "
                          f"one value or a comma list such as {name}=V1,V2")
    items = [x.strip() for x in text.split(",")]
    if len(items) == 1:
        return [entry.parse_setting(name, text)]
    if not all(items):
        raise ConfigError(f"malformed {where}: empty item (expected one value or a comma list such as {name}=V1,V2)")
    return [_one(entry, name, x, where, default, True) for x in items]


def _one(entry, name: str, text: str, where: str, default, several: bool):
    """One value of a --set item, named in an error by the whole item when it has several."""
    if not several:
        return entry.parse_setting(name, text)
    try:
        return entry.parse_setting(name, text)
    except ConfigError:
        shown = f"[{text}]" if isinstance(default, tuple) else text
        raise ConfigError(f"{where}: {shown} is not a value of {entry.display}'s {name} (like {default!r})") from None


def _tuple_text(t: tuple) -> str:
    return ",".join(map(str, t))


def set_items(items: list[str] | None) -> dict[str, str]:
    """``--set`` items by setting name, as typed (``--set NAME=VALUE``; the last of a name given twice)."""
    out: dict[str, str] = {}
    for item in items or ():
        name, _, text = item.partition("=")
        out[name.strip()] = f"--set {name.strip()}={text.strip()}"
    return out


@contextlib.contextmanager
def naming_set(items: list[str] | None, file_labels: dict[str, str] | None = None):
    """A setting refused by its range (:class:`acvsdps.core.ranges.SettingError`) that a ``--set`` item gave is
    named as that item: ``--set batch_size=0: batch_size must be a positive integer (...), got 0``; one that a
    settings file gave, as its entry (``my.toml: batch_size = 0: ...``)."""
    from acvsdps.core.ranges import SettingError

    try:
        yield
    except SettingError as e:
        raise e.typed({**(file_labels or {}), **set_items(items)}) from None


WRITE_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM, errno.EFBIG}


def write_error(e: OSError, out: str | None = None, verb: str = "write") -> ConfigError:
    """The one-line error for a failed write: the file (or, when the OS did not say which, the output
    folder) and the reason."""
    what = f"{str(e.filename)!r}" if e.filename else (f"into output folder {str(out)!r}" if out else "a file (the system did not say which)")
    return ConfigError(f"cannot {verb} {what}: {e.strerror or e} [{errno.errorcode.get(e.errno, e.errno)}]")


def main(argv: list[str] | None = None) -> int:
    """Entry point: every user error is one line on stderr and a non-zero exit."""
    cmd = typer.main.get_command(app)
    try:
        # click's own main() would turn a KeyboardInterrupt into a bare exit code 130 (and SIGTERM's
        # checkpoint-and-stop into a SIGINT): make the context and invoke it here instead
        with cmd.make_context("acvsdps", list(sys.argv[1:] if argv is None else argv)) as ctx:
            rc = cmd.invoke(ctx)
    except ConfigError as e:
        print(f"acvsdps: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:  # a full disk or a read-only output met while writing (commands map it first where they can)
        if e.errno not in WRITE_ERRNOS:
            raise
        verb = "access" if e.errno in (errno.EACCES, errno.EPERM) else "write"  # a permission error may be a read
        print(f"acvsdps: error: {write_error(e, verb=verb)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as e:
        return _interrupted(e)
    except Exception as e:  # click's exceptions (typer vendors click, so match them by shape)
        name = type(e).__name__
        if name == "Exit":
            return int(getattr(e, "exit_code", 0) or 0)
        if name == "Abort":
            print("acvsdps: aborted", file=sys.stderr)
            return 130
        if hasattr(e, "format_message") and hasattr(e, "exit_code"):
            if name == "NoArgsIsHelpError":
                print(e.format_message(), file=sys.stderr)
                return 2
            print(f"acvsdps: error: {' '.join(e.format_message().split())}", file=sys.stderr)
            return int(e.exit_code or 2)
        raise
    return rc if isinstance(rc, int) else 0


def _interrupted(e: KeyboardInterrupt) -> int:
    """Exit code 128 + the signal (130 for SIGINT, 143 for SIGTERM), with one line on what was kept."""
    signum = getattr(e, "signum", None)
    if signum is not None:  # acvsdps.run.runner.Interrupted: every unfinished run was checkpointed first
        import signal

        print(f"acvsdps: stopped by {signal.Signals(signum).name}; unfinished runs were checkpointed: the same command resumes them", file=sys.stderr)
        return 128 + signum
    print("acvsdps: interrupted; complete runs are kept, unfinished ones go on from their last checkpoint when the same command is run again", file=sys.stderr)
    return 130


def entry() -> None:
    sys.exit(main())


if __name__ == "__main__":
    entry()
