"""An algorithm's two forms side by side: its numba kernel (the fast form) and its torch engine's autograd update (the
readable form, written as Stable-Baselines3's ``train()``), from the same spec, the same replay rows and the same
streams; every array of the learners' state compared (networks, targets, optimiser moments, temperature).

The two are written independently (a hand-derived backward pass in fixed-order loops, and autograd over batched
matrix products), so that a mistake in either shows as a difference.  They round differently (float32, other
summation orders, the numba engine's rational tanh): they agree to about 1e-7 after one update, checked to
``rtol=1e-5, atol=1e-6`` over the few updates of a test (the moments: :func:`assert_same_state`).
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from acvsdps.config import make_spec

#: the torch engine on the GPU where one is present (the tests' ``torch-cuda`` cases)
CUDA = torch.cuda.is_available()


def twins(cls, algo: str, device: str = "cpu", **kw) -> tuple:
    """``(numba learners, torch learners)``: ``cls`` (the algorithm's backend) for ``make_spec(algo, **kw)`` on each engine."""
    return cls(make_spec(algo, engine="numba", **kw)), cls(make_spec(algo, engine="torch", device=device, **kw))


def fill(agents, filled: int = 150, seed: int = 3, squash_actions: bool = False) -> None:
    """The same ``filled`` random replay rows (some terminations) in every agent's buffers (slots ``0..filled-1``)."""
    ds, da = agents[0].actor.n_in, agents[0].n_act
    width = 2 * ds + da + 2
    data = np.random.default_rng(seed)
    L = len(agents[0].seeds)
    for _ in range(filled):
        row = data.normal(size=(L, width))
        if squash_actions:  # actions in (-1, 1), as a squashed policy sends them
            row[:, ds : ds + da] = np.tanh(row[:, ds : ds + da])
        row[:, -1] = data.random(L) < 0.2
        for agent in agents:
            agent.store(row)


def spy(agent) -> list:
    """The engine's ``update`` calls from now on, as ``(idx, n_updates, kwargs)`` (the arrays copied)."""
    seen = []
    real = agent.engine.update

    def update(idx, n_updates, *args, **kwargs):
        seen.append((np.array(idx), n_updates, {k: np.array(v) for k, v in kwargs.items() if v is not None}))
        return real(idx, n_updates, *args, **kwargs)

    agent.engine.update = update
    return seen


def _cpu(x) -> torch.Tensor:
    return x.detach().cpu() if isinstance(x, torch.Tensor) else torch.from_numpy(np.asarray(x))


def assert_same_state(fast, readable, rtol: float = 1e-5, atol: float = 1e-6) -> None:
    """Every array of the two engines' learner states (:meth:`state_arrays`: the same names) agrees, for every learner:
    the networks to ``rtol``, ``atol``; the optimiser moments to 1e-4 relative or 1e-3 of the array's largest magnitude
    (a moment near zero is the difference of float32 gradients: where a tanh saturates, ``1 - tanh(u)^2`` differs
    by the numba engine's rational tanh, deviation 27; a lost or doubled gradient differs by its whole size)."""
    a, b = fast.engine.state_arrays(), readable.engine.state_arrays()
    assert a.keys() == b.keys()
    assert fast.engine.steps == readable.engine.steps
    for name in a:
        assert_close_array(_cpu(a[name]), _cpu(b[name]), name, rtol, atol)


def assert_close_array(x: torch.Tensor, y: torch.Tensor, name: str, rtol: float = 1e-5, atol: float = 1e-6) -> None:
    """One state array ``name`` alike to float32 rounding: a network to ``rtol``, ``atol``; an optimiser moment (``m_*``,
    ``v_*``) as :func:`assert_same_state` says."""
    if name.startswith(("m_", "v_")):
        tol = dict(rtol=1e-4, atol=max(1e-8, 1e-3 * float(x.abs().max())))
    else:
        tol = dict(rtol=rtol, atol=atol)
    torch.testing.assert_close(x, y, **tol, msg=lambda m: f"{name}: {m}")


def assert_same_to_rounding(a: list[dict], b: list[dict]) -> None:
    """Records ``a`` and ``b`` alike (a seed's, batched and alone on the torch engine): the same rows and keys, every
    count and flag equal, every float within float32 rounding of a few updates (rtol 1e-4, atol 1e-5)."""
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert x.keys() == y.keys()
        for k in x:
            if isinstance(x[k], float):
                assert x[k] == pytest.approx(y[k], rel=1e-4, abs=1e-5, nan_ok=True), k
            else:
                assert x[k] == y[k], k
