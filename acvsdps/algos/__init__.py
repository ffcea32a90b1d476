"""The algorithms, in two families each written once, then one folder per algorithm.

- :mod:`acvsdps.algos.offpolicy`: off-policy actor-critic (the step loop, replay, exploration noise,
  accounting, records, evaluations, divergence checks, checkpoints); DDPG (:mod:`acvsdps.algos.ddpg`).
- :mod:`acvsdps.algos.search`: ask-evaluate-tell direct policy search (the generation loop, batched
  rollouts, counting, the mean's evaluation, checkpoints) over a small strategy protocol; CMA-ES
  (:mod:`acvsdps.algos.cmaes`).

An algorithm's folder holds everything about it: its registry entry (``__init__.py``, light: no torch),
its settings and their ranges, its memory estimate and job cost, and its backend.  ``docs/design.md``:
*Adding an off-policy algorithm*, *Adding a search strategy*.
"""

from __future__ import annotations

from collections.abc import Iterable


def warm_up(names: Iterable[str] | None = None, processes: int | None = 1) -> None:
    """Compile (or load from numba's on-disk cache) kernels ahead of their first use, on tiny inputs: the shared
    ones (acting, the paper's car's steps and rollouts), then each of the algorithms ``names``' own (its entry's
    ``warm_up``; None: every registered algorithm's).  Nothing calls it on its own: a run compiles what it runs
    when it first runs it (numba's ``cache=True`` is lazy), so a DDPG run never compiles TD3's update.  It is the
    explicit way to precompile (``make compile``, which ``make test`` runs, so that the suite's processes do not
    compile the same kernels at once).

    ``processes``: that many processes at once (None: one per core), each compiling a part (the shared kernels,
    or one algorithm's: the registry's order, the shared ones last); 1: here, one part after the other."""
    import multiprocessing
    import os
    from concurrent.futures import ProcessPoolExecutor

    from acvsdps.core.registry import get
    from acvsdps.core.registry import names as registered

    parts = [n for n in (registered() if names is None else names) if get(n).warm_up is not None] + [_SHARED]
    processes = min(len(parts), max(1, processes or os.cpu_count() or 1))
    if processes == 1:
        for part in parts:
            _warm_part(part)
        return
    # fresh interpreters (spawn): a caller that has started threads (torch, pyarrow) must not be forked
    with ProcessPoolExecutor(max_workers=processes, mp_context=multiprocessing.get_context("spawn")) as pool:
        for done in [pool.submit(_warm_part, part) for part in parts]:
            done.result()


#: :func:`warm_up`'s part for the kernels every algorithm on the paper's car may run (no algorithm's name)
_SHARED = ""


def _warm_part(part: str) -> None:
    """Compile one part of :func:`warm_up`: the shared kernels (:data:`_SHARED`), or algorithm ``part``'s own."""
    if part != _SHARED:
        from acvsdps.core.registry import get

        get(part).compile_kernels()
        return
    import numpy as np

    from acvsdps.envs.dynamics import mc_step_rows
    from acvsdps.numerics import kernels

    kernels.warm_up()  # acting and the compiled rollouts
    mc_step_rows(np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1, dtype=bool))  # the car's step (envs/mountaincar.py)
