"""The direct searches' other controllers (issues 19 and 20): ``--controller linear`` (``out(W x + b)``, ARS's
policy class) and ``--controller dmp`` (an open-loop Dynamic Movement Primitive, Ijspeert et al. 2013), each
against a plain reference written here; their parameter counts, names and refusals; the analysis and Fig. 1
with them.  (The family contract with them - exact counts, alone or batched, resume - is in test_contract.py.)
"""

from __future__ import annotations

import json
import math

import numpy as np
import point_env  # noqa: F401  (registers gym:AcvsdpsPoint-v0: 3 observations, 2 actions)
import pytest
import torch
from typer.testing import CliRunner

from acvsdps.cli import app
from acvsdps.config import make_spec
from acvsdps.core import controller as C
from acvsdps.core.errors import ConfigError
from acvsdps.core.ranges import SettingError
from acvsdps.envs.mountaincar import MountainCar
from acvsdps.numerics import kernels as K
from acvsdps.numerics.engines import make_policy
from acvsdps.numerics.nets import FlatController
from acvsdps.numerics.rollout import rollout


def test_the_numpy_tanh_is_the_engines_tanh_bit_for_bit():
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.standard_normal(20_000) * 4, [0.0, 1e-5, -1e-5, 3e-4, 4e-4, -4e-4, 7.9, 8.0, -8.0, 1e4]]).astype(np.float32)
    np.testing.assert_array_equal(C.tanh32(x), K.tanh32_array(x))
    assert np.abs(C.tanh32(x).astype(np.float64) - np.tanh(x.astype(np.float64))).max() < 5e-7  # (float32)


@pytest.mark.parametrize("n_in,n_out", [(2, 1), (8, 2)])
def test_the_linear_controller_is_torch_nn_linear_with_its_squashing(n_in, n_out):
    """The flat vector in nn.Linear's layout (W [n_out, n_in] row-major, then b), the output squashed by tanh
    or left linear, batched over controllers and observations."""
    rng = np.random.default_rng(1)
    L, N = 3, 5
    P = C.linear_n_params(n_in, n_out)
    assert P == n_out * (n_in + 1)
    vecs, obs = rng.standard_normal((L, P)), rng.standard_normal((L, N, n_in))
    for output, squash in (("tanh", torch.tanh), ("linear", lambda y: y)):
        got = C.linear_forward(vecs, obs, output, n_in, n_out)
        for i in range(L):
            lin = torch.nn.Linear(n_in, n_out).double()
            torch.nn.utils.vector_to_parameters(torch.from_numpy(vecs[i]), lin.parameters())
            want = squash(lin(torch.from_numpy(obs[i]))).detach().numpy()
            np.testing.assert_allclose(got[i], want[:, 0] if n_out == 1 else want, rtol=0, atol=3e-7)
    # the engines act with it: a batch of episodes on the car through make_policy is the function, row by row
    c = FlatController("linear", n_in=2, n_out=1)
    pol = make_policy("numba", c, vecs[:, :3])
    o = rng.standard_normal((L, 2))
    np.testing.assert_array_equal(pol(o), C.linear_forward(vecs[:, :3], o[:, None, :])[:, 0])


def _dmp_reference(w, g, steps, length):
    """Ijspeert et al. (2013) eq. 1-4 for one action, tau = the movement's ``steps``, one explicit Euler step of
    1 / steps per environment step, written out with scalars: x' = -alpha_x x; z' = alpha_z (beta_z (g - y) - z)
    + G alpha_z beta_z x sum psi_i w_i / sum psi_i; y' = z; psi_i = exp(-h_i (x - c_i)^2)."""
    az, bz = 25.0, 25.0 / 4.0
    ax = math.log(100.0)  # x falls from 1 to 0.01 over the movement
    gain = 10.0
    K_ = len(w)
    c = [math.exp(-ax * i / (K_ - 1)) for i in range(K_)]
    h = [1.0 / (c[i + 1] - c[i]) ** 2 for i in range(K_ - 1)]
    h.append(h[-1])
    y = z = 0.0
    x = 1.0
    dt = 1.0 / steps
    out = []
    for _ in range(length):
        out.append(y)
        psi = [math.exp(-h[i] * (x - c[i]) ** 2) for i in range(K_)]
        f = x * sum(p * wi for p, wi in zip(psi, w)) / sum(psi)
        dz = az * (bz * (g - y) - z) + gain * az * bz * f
        y, z, x = y + dt * z, z + dt * dz, x - dt * ax * x
    return np.array(out)


def test_the_dmp_is_ijspeerts_system_integrated_step_by_step():
    rng = np.random.default_rng(2)
    K_, steps, length = 6, 50, 120
    vecs = rng.standard_normal((4, 2 * (K_ + 1)))  # four DMPs of two actions each
    got = C.dmp_trajectory(vecs, K_, steps, length, n_out=2)  # linear output: the DMP's own y
    assert got.shape == (4, length, 2)
    for i in range(4):
        for j in range(2):
            p = vecs[i, j * (K_ + 1) : (j + 1) * (K_ + 1)]  # per action: K weights, then the goal
            np.testing.assert_allclose(got[i, :, j], _dmp_reference(p[:K_], p[K_], steps, length), rtol=1e-12, atol=1e-12)
    # squashed by tanh as the actions are sent: the engines' tanh of the same outputs
    np.testing.assert_array_equal(C.dmp_trajectory(vecs, K_, steps, length, n_out=2, output="tanh"), C.tanh32(got).astype(np.float64))


def test_the_dmp_settles_on_its_goal_without_overshoot_and_its_weights_shape_the_movement():
    K_, steps = 10, 100
    goal_only = np.r_[np.zeros(K_), 0.6]
    y = C.dmp_trajectory(goal_only, K_, steps, 400)[:, 0]
    assert y[0] == 0.0 and abs(y[-1] - 0.6) < 1e-6  # the attractor
    assert np.all(np.diff(y) >= -1e-15) and y.max() <= 0.6 + 1e-12  # critically damped: no overshoot
    # a negative early weight swings the output below 0 before it settles on the goal; weights of about 1 move it by about 1
    w = np.r_[-1.0, -1.0, -1.0, np.zeros(K_ - 3), 0.6]
    y2 = C.dmp_trajectory(w, K_, steps, 400)[:, 0]
    assert y2.min() < -0.5 and abs(y2[-1] - 0.6) < 1e-3
    c, h = C.dmp_basis(K_)
    assert c[0] == 1.0 and abs(c[-1] - 0.01) < 1e-12 and np.all(np.diff(c) < 0) and np.all(h > 0)


def test_a_dmp_policy_is_open_loop_and_a_fresh_one_restarts_the_movement():
    c = FlatController("dmp", basis=4, steps=30)
    vecs = np.random.default_rng(3).standard_normal((2, 5))
    a, b = make_policy("numba", c, vecs), make_policy("numba", c, vecs)
    obs1, obs2 = np.zeros((2, 2)), np.ones((2, 2)) * 5
    first = [a(obs1) for _ in range(40)]
    second = [b(obs2) for _ in range(40)]  # other observations: the same actions
    np.testing.assert_array_equal(np.array(first), np.array(second))
    np.testing.assert_array_equal(np.array(first).T, C.dmp_trajectory(vecs, 4, 30, 40, output="tanh")[:, :, 0])
    # a real episode on the paper's car: the actions it sent are the trajectory's
    env = MountainCar(2)
    r = rollout(make_policy("numba", c, vecs), env, np.array([-0.5, -0.5]), 0.99)
    assert (r["length"] == 999).all()  # (random small DMPs do not reach the goal)


def test_counts_names_and_refusals():
    assert make_spec("cmaes", controller="dmp").n_params == 11 and make_spec("cmaes", controller="dmp").size == "dmp10"
    assert make_spec("cmaes", controller="dmp", basis=5).n_params == 6
    assert make_spec("cmaes", controller="linear").n_params == 3 and make_spec("cmaes", controller="linear").size == "linear"
    assert make_spec("ars", env="gym:AcvsdpsPoint-v0", controller="linear").n_params == 8  # 3 observations, 2 actions
    assert make_spec("cmaes", env="gym:AcvsdpsPoint-v0", controller="dmp").n_params == 22
    # the MLP's configurations keep their hashes: the new settings are left out of it at their neutral values
    base = make_spec("cmaes")
    assert base.config_id() == make_spec("cmaes", controller="mlp", basis=10, dmp_steps=200).config_id()
    assert make_spec("cmaes", controller="dmp").config_id() != make_spec("cmaes", controller="dmp", basis=5).config_id() != base.config_id()
    with pytest.raises(SettingError, match="controller"):
        make_spec("cmaes", controller="rbf")
    with pytest.raises(ConfigError, match="--controller applies to"):
        make_spec("ddpg", controller="dmp")
    with pytest.raises(ConfigError, match="--size 20x10.*--controller dmp has none"):
        make_spec("cmaes", size="20x10", controller="dmp")
    with pytest.raises(SettingError, match="v1 or v1t with controller dmp"):
        make_spec("ars", controller="dmp", version="v2t", top=1)
    make_spec("ars", controller="dmp", version="v1")  # (V1 reads no state statistics)


def test_train_plot_and_report_with_a_dmp_and_a_linear_controller(tmp_path):
    """From the command line: the logs' size partition and parameter count, Fig. 1's panel of an open-loop
    controller (its trajectory; no map over the states), the report's configurations."""
    runner = CliRunner()
    out = tmp_path / "runs"
    for kind in (["--controller", "dmp", "--basis", "6"], ["--controller", "linear"]):
        r = runner.invoke(app, ["train", "--algo", "cmaes", *kind, "--seeds", "0", "--generations", "4", "--out", str(out), "--quiet"])
        assert r.exit_code == 0, r.output
    (meta_path,) = out.glob("algo=cmaes/minibatches=0/size=dmp6/*/*/*/seed=0/_run.json")
    meta = json.loads(meta_path.read_text())
    assert meta["config"]["n_params"] == 7 and len(meta["final_params"]) == 7
    assert list(out.glob("algo=cmaes/minibatches=0/size=linear/*/*/*/seed=0/_run.json"))
    from acvsdps.analysis import policy_view

    meta["path"] = str(meta_path)
    view = policy_view(meta, n_pos=21, n_vel=11)
    assert view.action is None  # open-loop: no map
    t = view.trajectory
    want = C.dmp_trajectory(np.asarray(meta["final_params"]), 6, 200, len(t) - 1, output="tanh")[:, 0]
    np.testing.assert_array_equal(t["action"].to_numpy()[:-1], want)
    r = runner.invoke(app, ["report", str(out), "--out", str(tmp_path / "rep")])
    assert r.exit_code == 0, r.output
    text = (tmp_path / "rep" / "report.md").read_text()
    assert "CMA-ES dmp6" in text and "CMA-ES linear" in text
    lines = text.splitlines()
    assert any(l.startswith("| CMA-ES dmp6 |") and "| DMP / tanh |" in l for l in lines)  # the configurations: no hidden layers to show
    assert any(l.startswith("| CMA-ES linear |") and "| linear / tanh |" in l for l in lines) and "activations / output" in text
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from acvsdps.report.plots import plot_policy

    fig, ax = plt.subplots()
    plot_policy(meta, ax=ax, view=view)
    assert ax.collections and not ax.images  # the trajectory's coloured points, no image of a map
    plt.close(fig)
