"""How DDPG's cost grows with seeds per job, actor size and minibatches, for both engines.

    python -m acvsdps.bench.ddpg_scaling --out docs/performance      # scaling.json, scaling.png, a Markdown table

Each point is one DDPG job on the paper's car, run in this process on one core after a warm-up,
measured as microseconds per learner-step (wall time / (seeds x interactions per seed)): the time one
seed's interaction costs, updates included.  Budgets are short (the rate is what is measured) and start
after ``learning_starts`` so every step carries its updates.  The median of ``--repeat`` runs is kept.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from acvsdps.config import make_spec
from acvsdps.core.registry import get_backend

BUDGET = 1_200  # interactions per seed (updates from step 101 on)


def us_per_learner_step(engine: str, seeds: int, size: str, minibatches: int, repeat: int) -> float:
    spec = make_spec("ddpg", size=size, seeds=f"0-{seeds - 1}", budget=BUDGET, minibatches=minibatches, engine=engine)
    get_backend("ddpg")(make_spec("ddpg", size=size, seeds="0", budget=150, engine=engine)).run().__next__()  # warm-up
    times = []
    for _ in range(repeat):
        be = get_backend("ddpg")(spec)
        t0 = time.perf_counter()
        steps = 0
        for ev in be.run():
            steps += sum(f.env_steps for f in ev.finished)
        times.append((time.perf_counter() - t0) / steps * 1e6)
    return float(np.median(times))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/performance")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--engines", default="numba,torch")
    a = ap.parse_args()
    import torch

    torch.set_num_threads(1)
    from acvsdps.numerics import kernels

    kernels.warm_up()
    engines = a.engines.split(",")
    rows = []
    for engine in engines:
        for seeds in (1, 2, 5, 10, 20, 50):
            rows.append(dict(engine=engine, vary="seeds", seeds=seeds, size="5x5", minibatches=1, us=us_per_learner_step(engine, seeds, "5x5", 1, a.repeat)))
        for size in ("5x5", "20x10", "50x50", "100x100"):
            rows.append(dict(engine=engine, vary="size", seeds=10, size=size, minibatches=1, us=us_per_learner_step(engine, 10, size, 1, a.repeat)))
        for mb in (1, 2, 4, 8):
            rows.append(dict(engine=engine, vary="minibatches", seeds=10, size="5x5", minibatches=mb, us=us_per_learner_step(engine, 10, "5x5", mb, a.repeat)))
        print(f"{engine}: done", flush=True)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "scaling.json").write_text(json.dumps(rows, indent=1))
    plot(rows, out / "scaling.png")
    print(markdown(rows))


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from acvsdps.config import n_params, parse_size

    fig, axes = plt.subplots(1, 3, figsize=(11, 3.4), constrained_layout=True)
    for engine, style in (("numba", "o-"), ("torch", "s--")):
        r = [x for x in rows if x["engine"] == engine]
        if not r:
            continue
        s = [x for x in r if x["vary"] == "seeds"]
        axes[0].plot([x["seeds"] for x in s], [x["us"] for x in s], style, label=engine)
        z = [x for x in r if x["vary"] == "size"]
        axes[1].plot([n_params(parse_size(x["size"])) for x in z], [x["us"] for x in z], style, label=engine)
        m = [x for x in r if x["vary"] == "minibatches"]
        axes[2].plot([x["minibatches"] for x in m], [x["us"] for x in m], style, label=engine)
    axes[0].set(xscale="log", yscale="log", xlabel="seeds per job (5x5, 1 minibatch)", ylabel="µs per learner-step")
    axes[1].set(xscale="log", yscale="log", xlabel="actor parameters (10 seeds, 1 minibatch)")
    axes[2].set(xlabel="minibatches per step (10 seeds, 5x5)")
    for ax in axes:
        ax.grid(alpha=0.3, which="both")
        ax.legend()
    fig.suptitle("DDPG cost per seed and interaction, updates included (one core)")
    fig.savefig(path, dpi=130)


def markdown(rows: list[dict]) -> str:
    lines = ["| engine | seeds | actor | minibatches | µs per learner-step | learner-steps/s |", "|---|---|---|---|---|---|"]
    for x in rows:
        lines.append(f"| {x['engine']} | {x['seeds']} | {x['size']} | {x['minibatches']} | {x['us']:.1f} | {1e6 / x['us']:,.0f} |")
    return "\n".join(lines)


if __name__ == "__main__":
    main()
