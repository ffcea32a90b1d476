"""Controllers (spec §2): the layout, the one parameter counter and the NumPy forward against torch and
numba; the protocol settings (spec §3, §4) and option parsing."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
import torch.nn as nn

from acvsdps import config as C
from acvsdps.algos.cmaes.settings import cmaes_settings
from acvsdps.algos.ddpg.settings import ddpg_settings
from acvsdps.core import controller
from acvsdps.core.rng import torch_generator
from acvsdps.numerics.nets import Controller, Critic, flatten, sigmoid, softplus, views


@pytest.mark.parametrize("size,n", [("5x5", 51), ("20x10", 281), ("3x7", 3 * 3 + 4 * 7 + 8)])
def test_parameter_counts(size, n):
    hidden = C.parse_size(size)
    assert C.n_params is controller.n_params  # one counter, re-exported by config
    assert C.n_params(hidden) == n
    assert Controller(hidden).n_params == n
    seq = nn.Sequential(nn.Linear(2, hidden[0]), nn.ReLU(), nn.Linear(*hidden), nn.Tanh(), nn.Linear(hidden[1], 1))
    assert sum(p.numel() for p in seq.parameters()) == n


@pytest.mark.parametrize("hidden", [(5, 5), (20, 10), (3, 7)])
def test_the_one_counter_and_layout_are_the_real_arrays(hidden):
    """controller.n_params / layout / critic_n_params against the arrays nn.Linear, Controller and Critic hold."""
    from acvsdps.analysis import size_params as _size_params

    n = controller.n_params(hidden)
    seq = nn.Sequential(nn.Linear(2, hidden[0]), nn.ReLU(), nn.Linear(*hidden), nn.Tanh(), nn.Linear(hidden[1], 1))
    lay = controller.layout(hidden)
    assert [name for name, _, _ in lay] == list(controller.NAMES)
    assert [shape for _, shape, _ in lay] == [tuple(p.shape) for p in seq.parameters()]
    assert [k for _, _, k in lay] == list(np.cumsum([0] + [p.numel() for p in seq.parameters()])[:-1])
    vec = nn.utils.parameters_to_vector(seq.parameters()).detach()
    assert vec.numel() == n
    for block, p in zip(controller.unpack(vec, hidden), seq.parameters()):  # torch tensors
        assert torch.equal(block, p.detach())
    for block, p in zip(controller.unpack(vec.numpy(), hidden), seq.parameters()):  # numpy arrays
        np.testing.assert_array_equal(block, p.detach().numpy())
    ctrl = Controller(hidden)
    params = ctrl.init([torch_generator(s, "init") for s in range(2)])
    assert sum(p[0].numel() for p in params) == n == ctrl.to_vectors(params).shape[1] == flatten(params).shape[1]
    assert _size_params(C.size_name(hidden)) == n  # the labels' sort key counts with the same counter
    crit = Critic(hidden)
    cp = crit.init([torch_generator(0, "init")])
    assert sum(p[0].numel() for p in cp) == controller.critic_n_params(hidden) == C.critic_n_params(hidden) == crit.n_params
    assert [tuple(p.shape[1:]) for p in cp] == crit.shapes == controller.critic_shapes(hidden)
    assert controller.critic_n_params() == 291
    with pytest.raises(ValueError, match="needs"):
        controller.unpack(np.zeros(n + 1), hidden)


@pytest.mark.parametrize("hidden, later", [((5, 5), "tanh"), ((20, 10), "tanh"), ((3, 7), "tanh"), ((5, 5), "relu"), ((4, 6, 3), "relu"),
                                           ((4, 6, 3), "softplus")])  # fmt: skip
@pytest.mark.parametrize("activation", ["relu", "softplus"])
@pytest.mark.parametrize("output", ["tanh", "linear"])
def test_numpy_forward_equals_torch_controller_and_numba_policy(hidden, later, activation, output):
    """controller.forward (float64) against the torch Controller and the numba policy (both float32):
    equal to float32 rounding, rtol 1e-4 / atol 1e-5 (the inputs and weights are O(1), pre-activations
    up to O(10), so float32 arithmetic is good to about 1e-6 relative).  ``later``: the hidden layers after
    the first (the paper's tanh; Stable-Baselines3's relu)."""
    from acvsdps.numerics.engines import make_policy

    ctrl = Controller(hidden, activation, output, later=later)
    rng = np.random.default_rng(1)
    vecs = rng.normal(scale=1.5, size=(4, ctrl.n_params)).astype(np.float32).astype(np.float64)  # exact in float32
    obs = rng.normal(scale=2.0, size=(50, 2)).astype(np.float32).astype(np.float64)
    with torch.no_grad():
        want = ctrl(ctrl.from_vectors(vecs), torch.as_tensor(np.broadcast_to(obs, (4, 50, 2)).copy(), dtype=torch.float32))[..., 0].numpy()
    numba = make_policy("numba", ctrl, np.repeat(vecs, 50, axis=0))(np.tile(obs, (4, 1))).reshape(4, 50)
    for k in range(4):
        got = controller.forward(vecs[k], hidden, obs, activation, output, later=later)
        assert got.dtype == np.float64 and got.shape == (50,)
        np.testing.assert_allclose(got, want[k], rtol=1e-4, atol=1e-5)
        np.testing.assert_allclose(got, numba[k], rtol=1e-4, atol=1e-5)
    assert not np.allclose(want[0], want[1])  # the parameters matter
    with pytest.raises(ValueError, match="needs"):
        controller.forward(vecs[0][:-1], hidden, obs)


@pytest.mark.parametrize("activation,output", [("relu", "tanh"), ("softplus", "linear")])
def test_batched_forward_equals_plain_torch_nn(activation, output):
    ctrl = Controller((20, 10), activation, output)
    gens = [torch_generator(s, "init") for s in range(4)]
    params = ctrl.init(gens)
    vecs = ctrl.to_vectors(params)
    x = torch.randn(4, 33, 2)
    out = ctrl(params, x)
    x1 = torch.randn(4, 1, 2)  # one-row path (acting)
    out1 = ctrl(params, x1)
    for b in range(4):
        seq = nn.Sequential(
            nn.Linear(2, 20),
            nn.ReLU() if activation == "relu" else nn.Softplus(),
            nn.Linear(20, 10),
            nn.Tanh(),
            nn.Linear(10, 1),
            nn.Tanh() if output == "tanh" else nn.Identity(),
        )
        nn.utils.vector_to_parameters(vecs[b], seq.parameters())  # the flat vector is nn.Linear's layout
        assert torch.equal(nn.utils.parameters_to_vector(seq.parameters()), vecs[b])
        torch.testing.assert_close(out[b], seq(x[b]), rtol=1e-5, atol=1e-6)
        torch.testing.assert_close(out1[b], seq(x1[b]), rtol=1e-5, atol=1e-6)


def test_vectors_round_trip_and_views():
    ctrl = Controller((5, 5))
    v = torch.randn(3, 51)
    assert torch.equal(ctrl.to_vectors(ctrl.from_vectors(v)), v)
    theta = flatten(ctrl.from_vectors(v))
    assert theta.shape == (3, 51)
    for a, b in zip(views(theta, ctrl.shapes), ctrl.from_vectors(v)):
        assert torch.equal(a, b)


def test_init_bounds_spec_section_2():
    ctrl = Controller((20, 10))
    v = torch.stack([ctrl.init_vector(torch_generator(s, "init")) for s in range(50)])
    W1, b1 = v[:, :40], v[:, 40:60]
    W2, b2 = v[:, 60:260], v[:, 260:270]
    W3, b3 = v[:, 270:280], v[:, 280:]
    for part, bound in ((W1, 1 / math.sqrt(2)), (b1, 1 / math.sqrt(2)), (W2, 1 / math.sqrt(20)), (b2, 1 / math.sqrt(20)), (W3, 3e-4), (b3, 3e-4)):
        assert part.abs().max() <= bound
        assert part.abs().max() > 0.9 * bound  # uniform over the whole range
    crit = Critic()
    p = crit.init([torch_generator(s, "init") for s in range(50)])
    W1c, _, W2c, Wac, _, W3c, _ = p
    assert W1c.abs().max() <= 1 / math.sqrt(2) and W2c.abs().max() <= 1 / math.sqrt(21) and Wac.abs().max() <= 1 / math.sqrt(21)
    assert W3c.abs().max() <= 3e-4
    assert [tuple(t.shape[1:]) for t in p] == [(2, 20), (1, 20), (20, 10), (1, 10), (1, 10), (10, 1), (1, 1)]


def test_activations_match_torch():
    x = torch.linspace(-30, 30, 1001)
    torch.testing.assert_close(softplus(x), nn.functional.softplus(x))
    torch.testing.assert_close(sigmoid(x), torch.sigmoid(x))


def test_ddpg_settings_paper_and_original():
    p = ddpg_settings("paper")
    assert (p.activation, p.actor_output, p.inverting_gradients) == ("relu", "tanh", False)
    assert (p.critic_lr, p.actor_lr) == (0.005, 0.01)
    assert p.adam_betas == (0.9, 0.999) and p.adam_eps == 1e-8
    assert (p.gamma, p.tau, p.batch_size) == (0.99, 0.001, 64)
    assert (p.buffer_size, p.buffer_keep, p.learning_starts) == (100_000, 20_000, 100)
    assert p.terminal_mask is False and p.critic_hidden == (20, 10) and p.critic_l2 == 0.0064
    assert (p.noise_theta, p.noise_scale) == (0.4, 0.4)
    o = ddpg_settings("original")
    assert (o.activation, o.actor_output, o.inverting_gradients, o.invert_bounds) == ("softplus", "linear", True, (-1.2, 1.2))
    assert (o.critic_lr, o.actor_lr) == (0.01, 0.005)
    assert (o.gamma, o.tau, o.batch_size, o.buffer_size, o.buffer_keep, o.terminal_mask) == (0.99, 0.001, 64, 100_000, 20_000, False)
    with pytest.raises(C.ConfigError):
        ddpg_settings("paper", nonsense=1)


def test_cmaes_settings_paper_and_original():
    p = cmaes_settings("paper")
    assert (p.sigma0, p.popsize, p.fitness, p.gamma, p.generations) == (0.5, None, "discounted", 0.99, 200)
    o = cmaes_settings("original")
    assert (o.sigma0, o.fitness, o.generations, o.activation, o.actor_output) == (0.5, "undiscounted", 200, "softplus", "linear")


def test_default_popsize():
    from acvsdps.algos.cmaes.settings import default_popsize

    assert default_popsize(51) == 15 and default_popsize(281) == 20


def test_defaults_of_make_spec():
    s = C.make_spec("ddpg")
    assert (s.size, s.n_params, s.protocol, s.env, s.seeds, s.budget, s.minibatches) == ("5x5", 51, "paper", "mountaincar", (0,), 200_000, 1)
    c = C.make_spec("cmaes", size="20x10")
    assert (c.n_params, c.budget, c.minibatches, c.settings.generations) == (281, None, 0, 200)
    assert s.config_id() != C.make_spec("ddpg", minibatches=4).config_id()
    assert s.config_id() == C.make_spec("ddpg", seeds="0-9").config_id()  # seeds do not identify a configuration


@pytest.mark.parametrize("text,seeds", [("0", [0]), ("0-3", [0, 1, 2, 3]), ("0,2,5", [0, 2, 5]), ("0-2,7", [0, 1, 2, 7]), (" 3 ", [3])])
def test_parse_seeds(text, seeds):
    assert C.parse_seeds(text) == seeds
    assert C.parse_seeds(C.format_seeds(seeds)) == seeds


@pytest.mark.parametrize("text", ["", "a", "3-1", "1-", "-2", "0..9", "1,,2"])
def test_parse_seeds_rejects(text):
    with pytest.raises(C.ConfigError):
        C.parse_seeds(text)


@pytest.mark.parametrize("text", ["5x", "x5", "0x5", "5x0", "5*5", "axb", "5xx5", "5x5x0", "x", "5x5x"])
def test_parse_size_rejects(text):
    with pytest.raises(C.ConfigError):
        C.parse_size(text)


@pytest.mark.parametrize("text,hidden", [("5", (5,)), ("64x64x64", (64, 64, 64)), ("400x300", (400, 300)), (" 8 X 6 x 4 ", (8, 6, 4))])
def test_parse_size_takes_any_number_of_hidden_layers(text, hidden):
    """One size per hidden layer (the field's networks: 64x64x64, 400x300; ARS's one layer of 16), named back as typed."""
    assert C.parse_size(text) == hidden and C.parse_size(C.size_name(hidden)) == hidden
    spec = C.make_spec("ddpg", size=text)
    assert spec.hidden == hidden and spec.n_params == C.n_params(hidden)


@pytest.mark.parametrize(
    "kw",
    [
        dict(algo="ppo"),
        dict(algo="cmaes", minibatches=4),
        dict(algo="cmaes", terminal_mask=True),
        dict(algo="ddpg", generations=5),
        dict(algo="ddpg", budget=0),
        dict(algo="ddpg", budget=-5),
        dict(algo="ddpg", minibatches=0),
        dict(algo="ddpg", protocol="tf"),
        dict(algo="ddpg", env="cartpole"),
        dict(algo="cmaes", popsize=1),
    ],
)
def test_make_spec_rejects_inconsistent_settings(kw):
    with pytest.raises(C.ConfigError):
        C.make_spec(**kw)
