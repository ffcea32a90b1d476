"""Pluggable algorithm backends.

The protocol every backend follows (no base class; see ``docs/design.md``)::

    backend = Backend(spec, env_factory)      # spec: TrainSpec with one or more seeds
    for event in backend.run():               # drives all seeds together, silently
        event.records    # list of per-episode dicts (one per finished episode, any seed)
        event.finished   # list of SeedResult for seeds whose run just ended
        event.env_steps  # {seed: counted interactions so far}
        event.fraction   # overall progress in [0, 1]

Backends that can be checkpointed also have, between two events of ``run()``::

    backend.checkpoint()          # {seed: (json-able dict, {name: array})} of every active seed
    Backend.group_key(json, arrays)   # seeds with equal keys can be resumed in one batch
    backend.restore(states)       # before run(): go on from those states (one per seed, in order)

A backend never prints, never writes files and never touches global random state: the runner
(:mod:`acvsdps.runner`) owns logging, progress bars and Parquet files.  Adding an algorithm means
adding one module with such a class and its entry in the registry (:mod:`acvsdps.algorithms`); an
algorithm of one of the two families (:mod:`acvsdps.algos`) writes only what the family leaves to it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from ..env import BatchedEnv, make_env

def __getattr__(name: str):
    if name == "BACKENDS":  # name -> "module:Class", read from the registry (acvsdps.algorithms)
        from ..algorithms import ALGORITHMS, load_builtins

        load_builtins()
        return {k: a.backend for k, a in ALGORITHMS.items()}
    raise AttributeError(name)


EnvFactory = Callable[[int], BatchedEnv]


@dataclass
class SeedResult:
    """The end of one seed's run."""

    seed: int
    env_steps: int
    """Counted interactions spent."""
    final_params: np.ndarray
    """Final controller as a flat vector (nn.Linear layout; CMA-ES: the distribution mean)."""
    extra: dict[str, Any] = field(default_factory=dict)
    """Backend-specific summary (e.g. updates, generations, best_params)."""
    status: str = "complete"
    """``complete``, or ``diverged``: a NaN or inf in the learner stopped it (``extra["diverged_at_env_steps"]``)."""


@dataclass
class Event:
    records: list[dict[str, Any]] = field(default_factory=list)
    finished: list[SeedResult] = field(default_factory=list)
    env_steps: dict[int, int] = field(default_factory=dict)
    fraction: float = 0.0


def get_backend(name: str):
    """The backend class of the algorithm registered under ``name`` (:mod:`acvsdps.algorithms`)."""
    from ..algorithms import ALGORITHMS, load_builtins

    load_builtins()
    try:
        entry = ALGORITHMS[name]
    except KeyError:
        raise ValueError(f"unknown algorithm {name!r}: choose one of {', '.join(ALGORITHMS)}") from None
    return entry.backend_class()


class EnvCache:
    """Environments for rollouts that reset every row (evaluations, candidates), by number of rows: a
    Gymnasium task's are costly to make, so they are made once per size and reused; the paper's cars are
    cheap and made afresh each time."""

    def __init__(self, env_name: str, factory: EnvFactory):
        self.reuse = str(env_name).startswith("gym:")
        self.factory = factory
        self.made: dict[int, BatchedEnv] = {}

    def get(self, n: int) -> BatchedEnv:
        if not self.reuse:
            return self.factory(n)
        if n not in self.made:
            self.made[n] = self.factory(n)
        return self.made[n]

    def clear(self) -> None:
        self.made.clear()


def default_env_factory(env_name: str) -> EnvFactory:
    return lambda n: make_env(env_name, n)
