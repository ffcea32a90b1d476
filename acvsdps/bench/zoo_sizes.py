"""Updates per second at the field's network sizes (issue 32): acvsdps's numba and torch engines beside
Stable-Baselines3, the same networks on both sides (actor and critics of the size, relu in every hidden layer, the
critics on ``concat(s, a)``), batch 256, Pendulum-v1, on a buffer filled with random rows; one thread, CPU time,
the median of ``--rounds`` rounds of N updates, the three in one process in turn (their ratio is the number on a
shared host).  Needs the bench extra (SB3).  Until these rows are part of ``acvsdps bench``::

    python -m acvsdps.bench.zoo_sizes td3:400x300:40 ddpg:400x300:40 sac:256x256:40 td3:64x64:300 sac:64x64:300
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable

for _k in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_k, "1")


def rate(step: Callable[[], None], n: int, rounds: int = 5) -> float:
    """Calls of ``step`` per CPU second: the median of ``rounds`` rounds of ``n`` calls, after at least 2 s of calls (the
    first configuration measured in a process ran up to 1.6x slower after a single warm-up call)."""
    t0 = time.process_time()
    while time.process_time() - t0 < 2.0:
        step()
    per = []
    for _ in range(rounds):
        t = time.process_time()
        for _ in range(n):
            step()
        per.append((time.process_time() - t) / n)
    return 1.0 / sorted(per)[len(per) // 2]


def acvsdps_rate(algo: str, size: str, engine: str, n: int, rounds: int = 5) -> float:
    import numpy as np

    from acvsdps.config import make_spec
    from acvsdps.core.registry import get_backend

    hidden = tuple(int(x) for x in size.split("x"))
    spec = make_spec(algo, engine=engine, env="gym:Pendulum-v1", size=size, critic_hidden=hidden, critic_action="input", later_activation="relu",
                     batch_size=256, seeds="0", budget=100_000, learning_starts=0, random_steps=0)  # fmt: skip
    agent = get_backend(algo)(spec)
    rows = np.random.default_rng(3).normal(size=(2000, 1, 2 * agent.actor.n_in + agent.n_act + 2))
    for row in rows:
        agent.store(row)
    return rate(agent.train_step, n, rounds)


def sb3_rate(algo: str, size: str, n: int, rounds: int = 5) -> float:
    import gymnasium as gym
    from stable_baselines3 import DDPG, SAC, TD3

    cls = {"ddpg": DDPG, "td3": TD3, "sac": SAC}[algo]
    model = cls("MlpPolicy", gym.make("Pendulum-v1"), policy_kwargs={"net_arch": [int(x) for x in size.split("x")]}, batch_size=256,
                learning_starts=2000, device="cpu", seed=0)  # fmt: skip
    model.learn(2000)  # fills its buffer with 2,000 transitions, no update yet
    return rate(lambda: model.train(gradient_steps=1, batch_size=256), n, rounds)


def main(argv: list[str]) -> int:
    import torch

    torch.set_num_threads(1)
    print(f"{'configuration':<16} {'numba':>9} {'torch':>9} {'SB3':>9} {'numba/SB3':>10} {'torch/SB3':>10}")
    for item in argv or ["td3:400x300:40", "ddpg:400x300:40", "sac:256x256:40", "td3:64x64:300", "sac:64x64:300"]:
        algo, size, n = item.split(":")
        nb, th, sb = acvsdps_rate(algo, size, "numba", int(n)), acvsdps_rate(algo, size, "torch", int(n)), sb3_rate(algo, size, int(n))
        print(f"{algo + ' ' + size:<16} {nb:>9.1f} {th:>9.1f} {sb:>9.1f} {nb / sb:>10.2f} {th / sb:>10.2f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
