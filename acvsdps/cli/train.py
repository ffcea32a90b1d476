"""The ``train`` command: one configuration on one or more seeds."""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import Any, Optional

import typer

from acvsdps.cli import common as C
from acvsdps.cli.common import CONFIG_HELP, PRESET_HELP, WRITE_ERRNOS, _algo_names, _default_budgets, _given, _preset, _preset_labels, _shortcuts, write_error
from acvsdps.cli.settings import naming_set, parse_set, set_items
from acvsdps.config import DEFAULT_CHECKPOINT_EVERY, DEFAULT_SIZE, check_memory, make_spec, with_options
from acvsdps.core.errors import ConfigError

TRAIN_EPILOG = """\b
Examples:
  acvsdps train --algo ddpg --minibatches 4 --size 5x5 --seeds 0-9 --budget 200000 --out runs/
  acvsdps train --algo cmaes --size 20x10 --seed 3 --out runs/
  acvsdps train --algo ddpg --protocol original --env gymnasium --seeds 0-3 --budget 50000
  acvsdps train --algo ddpg --env gym:Pendulum-v1 --seeds 0-9 --budget 50000
"""


@_shortcuts("train", after="budget")
def train(
    algo: str = typer.Option("ddpg", "--algo", "-a", help=f"Algorithm backend (acvsdps.core.registry): {_algo_names()}."),
    size: Optional[str] = typer.Option(None, "--size", help="Controller hidden sizes: 5x5 (51 parameters), 20x10 (281) or any AxB (AxBxC...: more layers). "
                                       "[default: 5x5; with --preset zoo the zoo's]", show_default=False),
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
        size = pre[0].size if size is None else size
    with naming_set(set_, {**_preset_labels(pre), **file.labels}):
        spec = make_spec(algo, size=DEFAULT_SIZE if size is None else size, protocol=protocol, env=env, seeds=seeds, budget=budget, engine=engine, device=device, **settings)
    C._say_presets(pre, [spec])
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


def register(app: typer.Typer) -> None:
    """Add ``train`` to a Typer app (``acvsdps.cli.app``)."""
    app.command(epilog=TRAIN_EPILOG)(train)
