"""Drive a backend over a batch of seeds: write each run's logs atomically, show progress, resume.

The runner owns everything with side effects (files, terminal output); backends stay silent.
"""

from __future__ import annotations

import os
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table

from . import logs
from .backends import EnvFactory, get_backend
from .config import ConfigError, TrainSpec


@dataclass
class RunSummary:
    seed: int
    path: str
    status: str  # complete | skipped (already complete) | interrupted
    env_steps: int = 0
    train_episodes: int = 0
    first_goal_env_steps: int | None = None
    recent_success: float = float("nan")
    last_length: float = float("nan")
    wall_time_s: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)


def ensure_writable(out: str | Path) -> Path:
    """Create ``out`` if needed and check that files can be written there; one-line ConfigError if not."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"output folder {str(out)!r} is not a directory")
    probe = out
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        raise ConfigError(f"cannot create output folder {str(out)!r}: {str(probe)!r} is not a directory")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise ConfigError(f"output folder {str(out)!r} is not writable")
    try:
        out.mkdir(parents=True, exist_ok=True)
        test = out / f".acvsdps-write-test-{os.getpid()}"
        test.write_bytes(b"")
        test.unlink()
    except OSError as e:
        raise ConfigError(f"output folder {str(out)!r} is not writable: {e.strerror or e}") from None
    return out


def _provenance() -> dict[str, Any]:
    """Versions, code revision and command line, read once when a job starts (the code that runs)."""
    return {"versions": logs.versions(), "code_revision": logs.code_revision(), "command": logs.command_line()}


def _meta(spec: TrainSpec, seed: int, status: str, started: str, t0: float, prov: dict[str, Any]) -> dict[str, Any]:
    return {
        "status": status,
        "seed": seed,
        "seeds_in_job": list(spec.seeds),
        "config": spec.config_dict(),
        "config_id": spec.config_id(),
        "engine": spec.engine,
        "device": spec.device,
        **prov,
        "started_at": started,
        "ended_at": logs.now_iso(),
        "wall_time_s": time.perf_counter() - t0,
        "final_params_layout": "flat, nn.Linear layout: W1[h1,2], b1[h1], W2[h2,h1], b2[h2], W3[1,h2], b3[1]",
    }


def train(
    spec: TrainSpec,
    out: str | Path = "runs",
    quiet: bool = False,
    console: Console | None = None,
    env_factory: EnvFactory | None = None,
    threads: int = 1,
    overwrite: bool = False,
    on_progress: Callable[[float, int], None] | None = None,
) -> list[RunSummary]:
    """Run ``spec`` (all its seeds together) and write one run folder per seed under ``out``.

    Seeds whose run is already complete are skipped (unless ``overwrite``), so re-running a command
    finishes only what is missing.  Returns one :class:`RunSummary` per seed.
    ``on_progress(fraction, interactions)`` is called as the job advances (used by ``sweep``).
    """
    import torch

    from .config import check_memory
    from .engines import check_device

    check_device(spec.device)
    check_memory(spec)  # before anything is allocated or written
    out = ensure_writable(out)
    console = console or Console(stderr=True, quiet=quiet)
    torch.set_num_threads(max(1, threads))
    summaries: dict[int, RunSummary] = {}
    todo = []
    for seed in spec.seeds:
        path = logs.run_dir(out, spec, seed)
        if logs.is_complete(path) and not overwrite:
            meta = logs.read_meta(path) or {}
            summaries[seed] = RunSummary(seed, str(path), "skipped", env_steps=int(meta.get("env_steps", 0)))
        else:
            todo.append(seed)
    if summaries and not quiet:
        console.print(f"[dim]skipping {len(summaries)} complete run(s) already in {out}[/dim]")
    if todo:
        summaries.update(_run_batch(spec.with_seeds(todo), out, quiet, console, env_factory, on_progress))
    result = [summaries[s] for s in spec.seeds]
    if not quiet:
        console.print(summary_table(spec, result))
    return result


def _run_batch(spec: TrainSpec, out: Path, quiet: bool, console: Console, env_factory, on_progress=None) -> dict[int, RunSummary]:
    backend = get_backend(spec.algo)(spec, env_factory)
    started, t0 = logs.now_iso(), time.perf_counter()
    prov = _provenance()
    records: dict[int, list[dict]] = {s: [] for s in spec.seeds}
    recent: dict[int, deque] = {s: deque(maxlen=20) for s in spec.seeds}
    done: dict[int, RunSummary] = {}
    label = f"{spec.algo}" + (f" x{spec.minibatches}" if spec.algo == "ddpg" else "") + f" {spec.size} {spec.protocol}/{spec.env}"
    progress = Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        TextColumn("{task.percentage:>5.1f}%"),
        TextColumn("{task.fields[info]}"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=console,
        disable=quiet,
        transient=False,
    )
    task = progress.add_task(label, total=1.0, info="")
    last_draw = 0.0
    n_eps = 0
    try:
        with progress:
            for ev in backend.run():
                for r in ev.records:
                    records[r["seed"]].append(r)
                    if r["phase"] == "train":
                        recent[r["seed"]].append(r)
                        n_eps += 1
                for res in ev.finished:
                    done[res.seed] = _finish(spec, out, res, records.pop(res.seed), started, t0, prov)
                now = time.perf_counter()
                if now - last_draw > 0.25 or ev.finished:
                    last_draw = now
                    steps = sum(ev.env_steps.values()) + sum(d.env_steps for d in done.values())
                    if on_progress is not None:
                        on_progress(ev.fraction, steps)
                    if quiet:
                        continue
                    last = [d[-1] for d in recent.values() if d]
                    rets = [r["episode_return"] for r in last]
                    succ = [x["reached_goal"] for d in recent.values() for x in d]
                    info = (
                        f"{steps:,} int · {n_eps:,} ep · ret {sum(rets) / max(len(rets), 1):.1f} · "
                        f"succ {100 * sum(succ) / max(len(succ), 1):.0f}% · {steps / max(now - t0, 1e-9):,.0f} int/s"
                    )
                    progress.update(task, completed=ev.fraction, info=info)
    except KeyboardInterrupt:
        for seed in records:
            if seed not in done:
                logs.write_status(logs.run_dir(out, spec, seed), _meta(spec, seed, "interrupted", started, t0, prov))
        raise
    return done


def _finish(spec: TrainSpec, out: Path, res, recs: list[dict], started: str, t0: float, prov: dict[str, Any]) -> RunSummary:
    path = logs.run_dir(out, spec, res.seed)
    meta = _meta(spec, res.seed, "complete", started, t0, prov)
    meta.update({"env_steps": res.env_steps, "final_params": res.final_params.tolist(), **res.extra})
    logs.write_run(path, recs, meta, spec.n_params)
    train = [r for r in recs if r["phase"] == "train"]
    tail = train[-20:]
    lengths = [r["length"] for r in recs if r["phase"] == ("eval" if spec.algo == "cmaes" else "train")]
    return RunSummary(
        seed=res.seed,
        path=str(path),
        status="complete",
        env_steps=res.env_steps,
        train_episodes=len(train),
        first_goal_env_steps=res.extra.get("first_goal_env_steps"),
        recent_success=sum(r["reached_goal"] for r in tail) / max(len(tail), 1),
        last_length=float(lengths[-1]) if lengths else float("nan"),
        wall_time_s=meta["wall_time_s"],
        extra=res.extra,
    )


def summary_table(spec: TrainSpec, rows: list[RunSummary]) -> Table:
    last_what = "mean's last length" if spec.algo == "cmaes" else "last length"
    t = Table(title=f"{spec.algo} {spec.size} ({spec.n_params} params) {spec.protocol}/{spec.env}")
    for col in ("seed", "status", "interactions", "train episodes", "first goal at", "success (last 20)", last_what, "wall s"):
        t.add_column(col, justify="right")
    for r in rows:
        t.add_row(
            str(r.seed),
            r.status,
            f"{r.env_steps:,}",
            f"{r.train_episodes:,}" if r.status == "complete" else "",
            "never" if r.first_goal_env_steps is None and r.status == "complete" else (f"{r.first_goal_env_steps:,}" if r.first_goal_env_steps else ""),
            f"{100 * r.recent_success:.0f}%" if r.status == "complete" else "",
            f"{r.last_length:.0f}" if r.status == "complete" else "",
            f"{r.wall_time_s:.1f}" if r.status == "complete" else "",
        )
    return t
