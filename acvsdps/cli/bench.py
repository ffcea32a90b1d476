"""The ``bench`` command: acvsdps's speed beside Stable-Baselines3 and pycma (:mod:`acvsdps.bench`)."""

from __future__ import annotations

from typing import Optional

import typer

from acvsdps.core.errors import ConfigError

BENCH_EPILOG = """\b
Examples:
  acvsdps bench --quick                      # every configuration, short budgets (about 2 minutes)
  acvsdps bench --json bench.json            # full budgets, 3 repeats, medians
  acvsdps bench --quick --only ddpg-5x5 --repeat 3
  acvsdps bench --quick --only ddpg,td3,sac --engine torch   # the torch engine's autograd updates
  acvsdps bench --cma-scaling --json scaling.json
"""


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
    engine: str = typer.Option("numba", "--engine", help="The comparison: the engine acvsdps runs on (numba, or torch: its autograd updates, CPU; the algorithms that have it). [default: numba]"),
) -> None:
    """Speed of acvsdps beside Stable-Baselines3 (DDPG) and pycma (CMA-ES): interactions/s, one core each, and peak memory."""
    from acvsdps.bench import run_bench, run_cma_scaling

    if repeat is not None and repeat < 1:
        raise ConfigError(f"--repeat must be at least 1, got {repeat}")
    if cma_scaling:
        if quick or repeat is not None or only is not None or budget_scale != 1.0 or engine != "numba":
            raise ConfigError("--quick, --repeat, --only and --engine apply to the comparison, not to --cma-scaling")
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
    from acvsdps.config import ENGINES

    if engine not in ENGINES:
        raise ConfigError(f"unknown engine {engine!r}: choose one of {', '.join(ENGINES)}")
    rows = run_bench(quick=quick, repeat=repeat, only=only, budget_scale=budget_scale, json_path=json_path, engine=engine)
    if any(r.errors() for r in rows):
        raise typer.Exit(1)


def register(app: typer.Typer) -> None:
    """Add ``bench`` to a Typer app (``acvsdps.cli.app``)."""
    app.command(epilog=BENCH_EPILOG)(bench)
