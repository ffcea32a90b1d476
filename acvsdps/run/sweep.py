"""``sweep``: run each configuration's seeds of a grid (:mod:`.grid`) as one batched job,
spread the jobs over local worker processes, skip what is complete, retry what fails.

Every job is deterministic (its seeds' streams depend on the seeds alone), so the logs do not depend
on the number of workers or on the order in which jobs run.
"""

from __future__ import annotations

import dataclasses
import errno
import multiprocessing as mp
import os
import queue as queue_mod
import time
import traceback
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.live import Live
from rich.markup import escape
from rich.table import Table

from acvsdps.config import DEFAULT_CHECKPOINT_EVERY, TrainSpec
from acvsdps.core.errors import ConfigError
from acvsdps.core.registry import get as get_algorithm
from acvsdps.run.grid import Axis, expand_grid, job_labels, split_jobs  # noqa: F401  (acvsdps.run.sweep's names too)

#: A worker's write failed because the output is full (not retried; the sweep stops with one line)
DISK_FULL_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG}


@dataclass
class Job:
    spec: TrainSpec
    label: str
    state: str = "pending"  # pending | running | done | skipped | failed
    attempts: int = 0
    fraction: float = 0.0
    env_steps: int = 0
    started: float | None = None
    elapsed: float = 0.0
    error: str = ""
    note: str = ""  # what a running job waits for (another process holding some of its runs)
    transfer: dict[str, Any] = dataclasses.field(default_factory=dict)  # --executor ray: bytes to and from its tasks, attempts, node

    @property
    def eta(self) -> str:
        if self.state != "running" or not self.started or self.fraction <= 0.01:
            return ""
        el = time.time() - self.started
        return f"{el * (1 - self.fraction) / self.fraction:,.0f}s"


def _worker(spec: TrainSpec, out: str, q, key: int, checkpoint_every: float = DEFAULT_CHECKPOINT_EVERY, restart: bool = False) -> int:
    """Run one job in a worker process, reporting progress (and what it waits for) through ``q``."""
    from acvsdps.run.runner import train

    def report(frac: float, steps: int) -> None:
        q.put((key, frac, steps, ""))

    def wait_note(msg: str) -> None:
        q.put((key, 0.0, 0, msg))

    res = train(spec, out=out, quiet=True, on_progress=report, checkpoint_every=checkpoint_every, restart=restart, on_wait=wait_note)
    return sum(r.env_steps for r in res)


def _cost(spec: TrainSpec) -> float:
    """Rough relative cost of a job (its algorithm's :meth:`~acvsdps.core.registry.Algorithm.job_cost`), only to
    start the longest jobs first and to split the grid into balanced jobs; it never changes a log."""
    return get_algorithm(spec.algo).job_cost(spec)


def _missing_seeds(spec: TrainSpec, out: Path) -> list[int]:
    """The seeds of ``spec`` whose run under ``out`` is not complete, by the one rule of
    :meth:`acvsdps.run.runner.RunStore.complete` (which also removes a complete run's stale checkpoint, left by
    a process killed between writing the run and removing it, as ``train`` does)."""
    from acvsdps.run.runner import RunStore

    store = RunStore(out)
    return [s for s in spec.seeds if not store.complete(spec, s)]


def _table(jobs: list[Job], title: str = "acvsdps sweep") -> Table:
    t = Table(title=title)
    for c in ("job", "seeds", "state", "progress", "interactions (all seeds)", "elapsed", "ETA"):
        t.add_column(c, justify="right" if c not in ("job", "state") else "left")
    colours = {"done": "green", "skipped": "dim", "failed": "red", "running": "yellow", "pending": ""}
    for j in jobs:
        el = (time.time() - j.started) if j.state == "running" and j.started else j.elapsed
        t.add_row(
            escape(j.label),
            str(len(j.spec.seeds)),
            f"[{colours[j.state]}]{j.state}[/]" if colours[j.state] else j.state,
            f"{100 * j.fraction:5.1f}%",
            f"{j.env_steps:,}",
            f"{el:,.0f}s" if el else "",
            j.eta,
        )
    return t


def run_sweep(
    specs: list[TrainSpec],
    out: str | Path,
    workers: int | None = None,
    retries: int = 1,
    quiet: bool = False,
    console: Console | None = None,
    checkpoint_every: float = DEFAULT_CHECKPOINT_EVERY,
    restart: bool = False,
    executor: str = "local",
    address: str | None = None,
    inject_failure: str | None = None,
) -> list[Job]:
    """Run every job (configuration); returns the jobs with their final state.

    Each job checkpoints its unfinished runs every ``checkpoint_every`` seconds; a retried job, or the
    same sweep run again after an interruption, goes on from there.  SIGINT or SIGTERM to the sweep
    reaches every job, which checkpoints and stops.

    ``executor``: ``local`` (worker processes on this machine) or ``ray`` (one Ray task per job on the
    cluster at ``address``, or on a local Ray instance; :mod:`acvsdps.run.ray_executor`).  Both run the same
    jobs through :func:`acvsdps.run.runner.train` and write the same files; only where the jobs run differs.
    ``inject_failure`` (tests, Ray only): the first attempt of the job with this label dies, as a crashed
    worker does, right after its first checkpoint reached the driver."""
    from acvsdps.config import check_memory
    from acvsdps.run.runner import ensure_writable

    if retries < 0:
        raise ConfigError(f"--retries must be >= 0, got {retries}")
    if workers is not None and workers < 0:
        raise ConfigError(f"--workers must be >= 0, got {workers}")
    if executor not in EXECUTORS:
        raise ConfigError(f"unknown --executor {executor!r}: choose from {', '.join(EXECUTORS)}")
    if address is not None and executor != "ray":
        raise ConfigError("--address applies to --executor ray only")
    if inject_failure is not None and executor != "ray":
        raise ConfigError("inject_failure applies to the ray executor only")
    if executor == "ray":
        from acvsdps.run.ray_executor import check_reachable, require_ray

        require_ray()  # the one-line error naming the extra, before anything is written
        if address is not None:
            check_reachable(address)
    for spec in specs:
        check_memory(spec)  # each job, before anything is written (jobs run at most `workers` at a time)
    out = ensure_writable(out)
    console = console or Console(stderr=True, quiet=quiet)
    split = len({(s.algo, s.config_id()) for s in specs}) < len(specs)  # several jobs per configuration
    jobs = [Job(s, label) for s, label in zip(specs, job_labels(specs, with_seeds=split))]
    todo: list[int] = []
    for i, j in enumerate(jobs):
        missing = _missing_seeds(j.spec, out)
        if not missing:
            j.state, j.fraction = "skipped", 1.0
        else:
            j.spec = j.spec.with_seeds(missing)
            todo.append(i)
    if not todo:
        if not quiet:
            console.print(_table(jobs))
        return jobs
    if executor == "ray":
        from acvsdps.run.ray_executor import RayExecutor

        ex: Any = RayExecutor(out, workers, checkpoint_every, console, quiet, address=address,
                              inject_failure=None if inject_failure is None else [i for i in todo if jobs[i].label == inject_failure])  # fmt: skip
    else:
        ex = LocalExecutor(out, workers, len(todo), checkpoint_every)
    # nothing is compiled here: a job compiles (or loads from numba's on-disk cache) the kernels it runs when it first
    # runs them, so a DDPG sweep compiles neither TD3's update nor DDPG's unused variants' (acvsdps.algos.warm_up precompiles)
    noted: set[str] = set()
    write_failure: OSError | None = None
    with ex, Live(_table(jobs, ex.title), console=console, refresh_per_second=2, transient=False) if not quiet else _NullLive() as live:

        def submit(i: int) -> None:
            j = jobs[i]
            j.state, j.attempts, j.started = "running", j.attempts + 1, time.time()
            ex.submit(i, j.spec, restart and j.attempts == 1)

        pending = sorted(todo, key=lambda i: -_cost(jobs[i].spec))  # longest first: the grid ends sooner
        while pending and ex.free(jobs[pending[0]].spec) > 0:  # room for the next job (a GPU for a cuda job on Ray)
            submit(pending.pop(0))
        while ex.busy():
            for kind, i, value in ex.poll(0.5):
                j = jobs[i]
                if kind == "progress":
                    if j.state == "running":
                        j.fraction, j.env_steps, j.note = value[0], value[1], ""
                elif kind == "note":
                    if j.state == "running":
                        j.note = value
                elif kind == "done":
                    j.env_steps = max(j.env_steps, value)
                    j.state, j.fraction = "done", 1.0
                    j.elapsed = time.time() - (j.started or time.time())
                else:  # "error": a failed job must not stop the others
                    e = value
                    j.error = "".join(traceback.format_exception_only(type(e), e)).strip()
                    if isinstance(e, OSError) and e.errno in DISK_FULL_ERRNOS:
                        # the output cannot take more: retrying or starting other jobs would fail alike
                        j.state, j.elapsed = "failed", time.time() - (j.started or time.time())
                        write_failure = write_failure or e
                        pending.clear()
                        continue
                    if j.attempts <= retries:
                        missing = _missing_seeds(j.spec, out)
                        if missing:
                            j.spec = j.spec.with_seeds(missing)
                        pending.insert(0, i)
                        j.state = "pending"
                    else:
                        j.state = "failed"
                        j.elapsed = time.time() - (j.started or time.time())
            for j in jobs:
                if j.note and j.note not in noted:
                    noted.add(j.note)
                    if not quiet:
                        live.console.print(f"[yellow]{escape(j.label)}: {escape(j.note)}[/yellow]")
            while pending and ex.free(jobs[pending[0]].spec) > 0:
                submit(pending.pop(0))
            live.update(_table(jobs, ex.title))
        live.update(_table(jobs, ex.title))
    for i, j in enumerate(jobs):
        j.transfer = dict(ex.stats.get(i, {}))
    if not quiet and not console.is_terminal:
        console.print()  # a non-terminal Live leaves the cursor after the table
    if write_failure is not None:
        raise write_failure  # the command's one-line error (full disk, quota), exit 2; complete runs are kept
    return jobs


#: Where ``sweep`` runs its jobs (``--executor``)
EXECUTORS = ("local", "ray")


class LocalExecutor:
    """Jobs in worker processes on this machine (a process pool of fresh interpreters); each job runs
    :func:`acvsdps.run.runner.train` on the run folders itself and reports its progress through a queue."""

    title = "acvsdps sweep"

    @property
    def stats(self) -> dict[int, dict[str, Any]]:
        return {}  # nothing travels: the jobs write the run folders themselves

    def __init__(self, out: Path, workers: int | None, n_jobs: int, checkpoint_every: float):
        self.out, self.checkpoint_every = out, checkpoint_every
        self.workers = max(1, workers or os.cpu_count() or 1)
        self.n_jobs = n_jobs
        self.running: dict[Future, int] = {}

    def __enter__(self):
        ctx = _worker_context()
        self.manager = ctx.Manager()
        self.q = self.manager.Queue()
        self.pool = ProcessPoolExecutor(max_workers=min(self.workers, max(self.n_jobs, 1)), mp_context=ctx, initializer=_init_worker)
        self.signals = _StopOnSignals(self.pool).__enter__()
        return self

    def __exit__(self, exc_type, exc, tb):
        try:
            self.signals.__exit__(exc_type, exc, tb)  # an interruption: every worker gets one SIGTERM
            self.pool.__exit__(exc_type, exc, tb)  # and is waited for while it checkpoints
        finally:
            self.manager.shutdown()
        return False

    def free(self, spec: TrainSpec | None = None) -> int:
        """Idle workers: every job takes one, whatever ``spec`` (the next job, which Ray's executor reads)."""
        return self.workers - len(self.running)

    def busy(self) -> bool:
        return bool(self.running)

    def submit(self, key: int, spec: TrainSpec, restart: bool) -> None:
        self.running[self.pool.submit(_worker, spec, str(self.out), self.q, key, self.checkpoint_every, restart)] = key

    def poll(self, timeout: float) -> list[tuple[str, int, Any]]:
        """What happened since the last call (waiting up to ``timeout`` s for a job to end): progress,
        notes, then each ended job's interactions ("done") or exception ("error")."""
        done, _ = wait(list(self.running), timeout=timeout, return_when=FIRST_COMPLETED)
        events = _drain(self.q)
        for fut in done:
            key = self.running.pop(fut)
            try:
                events.append(("done", key, fut.result()))
            except Exception as e:  # noqa: BLE001 - reported as the job's failure
                events.append(("error", key, e))
        return events


def _drain(q) -> list[tuple[str, int, Any]]:
    events = []
    while True:
        try:
            i, frac, steps, note = q.get_nowait()
        except (queue_mod.Empty, EOFError, OSError):
            return events
        events.append(("note", i, note) if note else ("progress", i, (frac, steps)))


#: What a sweep's worker processes import before their first job, once per sweep (see _worker_context)
#: (not pyarrow, whose allocator starts a thread: the fork server stays one thread, as a fork needs)
WORKER_PRELOAD = ["acvsdps.algos.ddpg.backend", "acvsdps.algos.cmaes.backend", "acvsdps.numerics.kernels"]


def _worker_context():
    """Fresh interpreters for the workers, started cheaply: a ``forkserver`` (where the OS has one)
    imports torch, pycma, numba and acvsdps once, and every worker is forked from it - a clean process
    that has run no job, no torch thread and drawn nothing from an RNG, like a spawned one, without
    paying the imports (about 3 s of CPU) in each worker.  ``spawn`` elsewhere."""
    if "forkserver" not in mp.get_all_start_methods():
        return mp.get_context("spawn")
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(WORKER_PRELOAD)
    return ctx


def _init_worker() -> None:
    """In each worker: SIGINT (a terminal's Ctrl-C reaches the whole process group) is left to the
    sweep, which sends every worker one SIGTERM; the worker checkpoints its job and stops."""
    import signal

    from acvsdps.run import runner

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    runner.STOP_SIGNALS = (signal.SIGTERM,)


class _StopOnSignals:
    """In the sweep's process: SIGTERM stops the sweep as SIGINT does (KeyboardInterrupt), and either
    one is passed on to every worker as one SIGTERM, then the sweep waits for them to checkpoint."""

    def __init__(self, pool):
        self.pool = pool
        self.old = None

    def __enter__(self):
        import signal
        import threading

        from acvsdps.run.runner import Interrupted

        def handler(signum, frame):
            raise Interrupted(signum)

        if threading.current_thread() is threading.main_thread():
            self.old = signal.signal(signal.SIGTERM, handler)
        return self

    def __exit__(self, exc_type, exc, tb):
        import signal

        if exc_type is not None and issubclass(exc_type, KeyboardInterrupt) and self.pool is not None:
            for proc in list(getattr(self.pool, "_processes", {}).values()):
                try:
                    os.kill(proc.pid, signal.SIGTERM)
                except (OSError, AttributeError):
                    pass
        if self.old is not None:
            signal.signal(signal.SIGTERM, self.old)
        return False


class _NullLive:
    def __enter__(self):
        return self

    def __exit__(self, *a):
        return False

    def update(self, *a, **k):
        pass
