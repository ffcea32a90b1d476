"""What the torch engine guarantees alone and batched (``docs/design.md``, "The torch engine"), and the fixed-order
sums that its acting and CMA-ES's candidates use.

The torch engine's updates are batched matrix products (BLAS's or cuBLAS's GEMM: ``torch.baddbmm``), whose blocking
the library picks by the whole tensor's shape, the CPU, the thread count and the device: a learner batched with
others is guaranteed the same as alone to float32 rounding, not bit for bit (it was bit for bit on the machine these
tests were written on, torch 2.13's CPU kernels; on an AVX2 CPU an earlier ``bmm`` rounded ``[L, 5, 64] x [L, 64, 5]``
differently for L = 4 and L = 1).  The same run again on the same machine, device and thread count is the same bit
for bit.  Acting (:class:`acvsdps.numerics.engines.TorchPolicy`) stays fixed-order sums, the same alone or batched.
The numba engine is bit for bit the same alone or batched on any CPU (``tests/test_contract.py``).
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
from twins import assert_close_array

from acvsdps.algos.ddpg.engines import TorchDDPG
from acvsdps.algos.ddpg.settings import ddpg_settings
from acvsdps.numerics.engines import TorchPolicy, row_width
from acvsdps.numerics.nets import Controller, Critic, contract, fixed_sum, flatten, views

BATCHES = (1, 2, 3, 4, 5, 8, 17, 64)


def _reference_fixed_sum(v: np.ndarray) -> np.float32:
    """The documented order of :func:`fixed_sum`, one float32 scalar at a time."""
    terms = [np.float32(t) for t in v]
    aside = []
    while len(terms) > 1:
        h = len(terms) // 2
        if len(terms) % 2:
            aside.append(terms[2 * h])
        terms = [np.float32(terms[k] + terms[k + h]) for k in range(h)]
    t = terms[0]
    for a in reversed(aside):
        t = np.float32(t + a)
    return t


@pytest.mark.parametrize("n", [1, 2, 3, 5, 7, 8, 13, 20, 61, 64, 100])
def test_fixed_sum_adds_in_its_documented_order(n):
    rng = np.random.default_rng(n)
    # terms of very different magnitudes, so that another order rounds differently
    x = (rng.standard_normal((6, n)) * 10.0 ** rng.integers(-4, 5, (6, n))).astype(np.float32)
    got = fixed_sum(torch.from_numpy(x), 1).numpy()
    want = np.array([_reference_fixed_sum(row) for row in x], dtype=np.float32)
    assert np.array_equal(got, want)
    # the same numbers whichever dimension is summed, and whatever lies beside the summed rows
    t = torch.from_numpy(x)
    assert torch.equal(fixed_sum(t.T.contiguous(), 0), fixed_sum(t, 1))
    assert torch.equal(fixed_sum(t[None, :, :, None].expand(3, 6, n, 4), 2)[1, :, 2], fixed_sum(t, 1))
    assert fixed_sum(t, 1, keepdim=True).shape == (6, 1)


def test_fixed_sum_differs_from_a_plain_sum_somewhere():
    """The check above can fail: the order matters for these terms (torch's own sum rounds otherwise)."""
    rng = np.random.default_rng(0)
    x = torch.from_numpy((rng.standard_normal((200, 61)) * 10.0 ** rng.integers(-4, 5, (200, 61))).astype(np.float32))
    seq = torch.zeros(200)
    for k in range(61):
        seq = seq + x[:, k]
    assert not torch.equal(fixed_sum(x, 1), seq)


def test_contract_is_a_matrix_product_and_each_row_is_its_own():
    rng = np.random.default_rng(1)
    x = torch.from_numpy(rng.standard_normal((17, 9, 20)).astype(np.float32))
    W = torch.from_numpy(rng.standard_normal((17, 20, 10)).astype(np.float32))
    z = contract(x, W)
    assert torch.allclose(z, torch.bmm(x.double(), W.double()).float(), rtol=1e-5, atol=1e-5)
    for L in BATCHES[:-1]:
        assert torch.equal(contract(x[:L], W[:L]), z[:L])
    assert torch.equal(contract(x[5:6], W[5:6]), z[5:6])


def _engine(L, hidden, ds, da, N, protocol, threads=None):
    st = ddpg_settings(protocol, batch_size=N)
    actor = Controller(hidden, st.activation, st.actor_output, ds, da)
    critic = Critic(st.critic_hidden, st.activation, ds, da)
    gens = [torch.Generator().manual_seed(1000 + i) for i in range(64)]
    at, ct = flatten(actor.init(gens)), flatten(critic.init(gens))
    return st, actor, critic, at, ct


CASES = [
    ((5, 5), 2, 1, 64, "paper"),
    ((20, 10), 2, 1, 64, "paper"),
    ((20, 10), 2, 1, 7, "original"),
    ((5, 5), 3, 2, 61, "paper"),
    ((3, 4), 4, 3, 1, "original"),
]


DEVICES = ["cpu", pytest.param("cuda", marks=pytest.mark.skipif(not torch.cuda.is_available(), reason="torch sees no CUDA device"))]


def _run(L, case, rows_from=0, device="cpu"):
    hidden, ds, da, N, protocol = case
    st, actor, critic, at, ct = _engine(L, hidden, ds, da, N, protocol)
    rng = np.random.default_rng(7)
    cap = 300
    rows = rng.standard_normal((64, cap, row_width(actor))).astype(np.float32)
    rows[..., -1] = rng.random((64, cap)) < 0.1  # goal flags
    idx = rng.integers(0, cap, (64, 4 * N))
    sel = slice(rows_from, rows_from + L)
    e = TorchDDPG(st, actor, critic, at[sel], ct[sel], cap, device)
    e.buffer.copy_(torch.from_numpy(rows[sel]))
    for _ in range(3):
        e.update(idx[sel], 4)
    obs = rng.standard_normal((64, ds))[sel]
    return {k: v.detach().cpu().clone() for k, v in e.state_arrays().items()}, e.act(obs), e.steps


def _close(a: torch.Tensor, b: torch.Tensor, name: str) -> None:
    """A learner alone and batched, after 12 updates: float32 rounding apart (:func:`twins.assert_close_array`)."""
    assert_close_array(b, a, name)


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c[0][0]}x{c[0][1]}-obs{c[1]}-act{c[2]}-N{c[3]}-{c[4]}")
def test_a_torch_learner_alone_and_batched_agree_to_rounding_and_acts_the_same(case, device):
    """Every learner's networks and Adam moments after 12 updates equal its own run alone to float32 rounding, for
    batches of 1 to 64 learners; acting from the same parameters is the same bit for bit (fixed-order sums)."""
    full, act_full, steps = _run(64, case, device=device)
    assert steps == 12
    for L in BATCHES:
        part, _, _ = _run(L, case, device=device)
        for k, v in part.items():
            _close(v, full[k][:L], f"{k}, {L} learners")
    for j in (5, 40, 63):  # a learner in the middle or at the end of the batch, alone
        alone, _, _ = _run(1, case, rows_from=j, device=device)
        for k, v in alone.items():
            _close(v[0], full[k][j], f"{k}, learner {j} alone")
    c = _engine(64, *case)[1]
    rng = np.random.default_rng(5)
    theta, obs = full["actor_theta"], rng.standard_normal((64, case[1]))
    act = TorchPolicy(c, views(theta.to(device), c.shapes))(obs)
    for L in (1, 17):
        assert np.array_equal(TorchPolicy(c, views(theta[:L].to(device), c.shapes))(obs[:L]), act[:L])


@pytest.mark.parametrize("device", DEVICES)
def test_a_torch_run_again_is_the_same_bit_for_bit(device):
    """Same machine, device and thread count: the same learners, the same updates give the same bits."""
    first, act1, _ = _run(17, CASES[3], device=device)
    again, act2, _ = _run(17, CASES[3], device=device)
    assert all(torch.equal(first[k], again[k]) for k in first) and np.array_equal(act1, act2)


def test_torch_updates_at_one_and_two_threads_agree_to_rounding():
    before = torch.get_num_threads()
    try:
        torch.set_num_threads(1)
        one, _, _ = _run(17, CASES[1])
        torch.set_num_threads(2)
        two, _, _ = _run(17, CASES[1])
    finally:
        torch.set_num_threads(before)
    for k in one:
        _close(two[k], one[k], k)


def test_torch_policy_acts_the_same_alone_or_batched():
    """CMA-ES's candidates (hundreds of rows at a time) act through the same batched controller."""
    c = Controller((20, 10), "softplus", "linear", 3, 2)
    rng = np.random.default_rng(3)
    vecs = rng.standard_normal((200, c.n_params)).astype(np.float32)
    obs = rng.standard_normal((200, 3))
    full = TorchPolicy(c, c.from_vectors(vecs))(obs)
    for L in (1, 3, 20, 77):
        assert np.array_equal(TorchPolicy(c, c.from_vectors(vecs[:L]))(obs[:L]), full[:L])
    assert np.array_equal(TorchPolicy(c, c.from_vectors(vecs[150:151]))(obs[150:151])[0], full[150])
