"""The Ray executor's cost beside the local one, on this machine (``make bench-ray``; docs/distributed.md).

Runs one grid with ``sweep``'s local executor and with ``--executor ray`` (a local Ray instance started
and stopped by each sweep, as the command does), alternately, ``--repeat`` times each, into fresh
folders; reports the median wall time of each, their ratio, what travelled per job with Ray, and
whether the two executors' logs are identical (every logged number and ``_run.json`` field but the
clock's).

    python -m acvsdps.bench.executors [--seeds 0-1] [--repeat 3] [--budget-scale 1.0] [--checkpoint-every 20] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path


def _sweep(executor: str, out: Path, args) -> tuple[float, list]:
    from acvsdps.algos.cmaes.settings import DEFAULT_CMAES_GENERATIONS
    from acvsdps.algos.ddpg.settings import DEFAULT_DDPG_BUDGET
    from acvsdps.run.grid import expand_grid
    from acvsdps.run.sweep import run_sweep

    budget = int(DEFAULT_DDPG_BUDGET * args.budget_scale)
    gens = max(1, int(DEFAULT_CMAES_GENERATIONS * args.budget_scale))
    specs = expand_grid(algos="ddpg,cmaes", minibatches="1,4", sizes="5x5,20x10", seeds=args.seeds, budget_ddpg=budget, generations=gens)
    t0 = time.perf_counter()
    jobs = run_sweep(specs, out, workers=args.workers, executor=executor, quiet=True, checkpoint_every=args.checkpoint_every)
    wall = time.perf_counter() - t0
    failed = [j.label for j in jobs if j.state != "done"]
    if failed:
        raise SystemExit(f"acvsdps.bench.executors: jobs did not finish with --executor {executor}: {', '.join(failed)}")
    return wall, jobs


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m acvsdps.bench.executors", description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", default="0-1", help="seeds of every configuration of the paper's grid (default 0-1)")
    p.add_argument("--repeat", type=int, default=3, help="sweeps per executor; the median is reported (default 3)")
    p.add_argument("--budget-scale", type=float, default=1.0, help="multiply the paper's budgets (DDPG 200,000, CMA-ES 200 generations)")
    p.add_argument("--workers", type=int, default=2, help="worker processes, and the local Ray instance's CPUs (default 2)")
    p.add_argument("--checkpoint-every", type=float, default=20.0, help="seconds between checkpoints, both executors "
                   "(default 20: a few per job, so checkpoints travel)")
    p.add_argument("--json", default=None, help="also write the results here")
    args = p.parse_args(argv)
    from acvsdps.run.ray_executor import require_ray
    from acvsdps.testing import logged_results

    require_ray()
    walls: dict[str, list[float]] = {"local": [], "ray": []}
    transfer: list = []
    identical = True
    with tempfile.TemporaryDirectory(prefix="acvsdps-bench-executors-") as tmp:
        for r in range(args.repeat):
            outs = {}
            for executor in ("local", "ray") if r % 2 == 0 else ("ray", "local"):  # alternate: drift hits both alike
                outs[executor] = Path(tmp) / f"{executor}-{r}"
                wall, jobs = _sweep(executor, outs[executor], args)
                walls[executor].append(wall)
                if executor == "ray":
                    transfer = [{"job": j.label, "seeds": len(j.spec.seeds), **j.transfer} for j in jobs]
                print(f"repeat {r + 1}: {executor:5s} {wall:7.1f} s", flush=True)
            a, b = logged_results(outs["local"]), logged_results(outs["ray"])
            identical = identical and a[0].equals(b[0]) and a[1] == b[1]
    med = {k: statistics.median(v) for k, v in walls.items()}
    res = {
        "grid": f"paper grid (DDPG x1/x4, CMA-ES; 5x5, 20x10), seeds {args.seeds}, budgets x{args.budget_scale:g}",
        "workers": args.workers,
        "checkpoint_every_s": args.checkpoint_every,
        "repeat": args.repeat,
        "wall_s": walls,
        "median_wall_s": med,
        "ray_over_local": med["ray"] / med["local"],
        "ray_minus_local_s": med["ray"] - med["local"],
        "logs_identical": identical,
        "transfer_per_job": transfer,
    }
    print(f"\nmedian wall: local {med['local']:.1f} s, ray {med['ray']:.1f} s: ray/local {res['ray_over_local']:.3f} ({res['ray_minus_local_s']:+.1f} s)")
    print(f"logs identical between the executors: {identical}")
    print(f"\n{'job':<16}{'seeds':>6}{'to task':>12}{'from task':>12}{'runs':>12}{'largest ckpt':>14}")
    for t in transfer:
        print(f"{t['job']:<16}{t['seeds']:>6}{t.get('to_task_bytes', 0) / 1e3:>10.1f}kB{t.get('from_task_bytes', 0) / 1e3:>10.1f}kB"
              f"{t.get('run_bytes', 0) / 1e3:>10.1f}kB{t.get('checkpoint_bytes', 0) / 1e3:>12.1f}kB")  # fmt: skip
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=1))
    return 0 if identical else 1


if __name__ == "__main__":
    raise SystemExit(main())
