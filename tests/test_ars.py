"""ARS (acvsdps/algos/ars): the strategy against the paper's Algorithm 2 written plainly here, the rollouts'
state statistics against a step-by-step loop, the fold of V2's normalisation, and the settings' refusals.

The family's contract (exact counts, budget, determinism, batching invariance, checkpoints) is
tests/test_contract.py's, parametrised over the registry (ars included, V2-t by default).
"""

from __future__ import annotations

import numpy as np
import point_env  # noqa: F401  (registers gym:AcvsdpsPoint-v0: pure Python, episodes that end at different times)
import pytest

from acvsdps.algos.ars.backend import ARS, fold
from acvsdps.config import make_spec
from acvsdps.core import controller as C
from acvsdps.core import rng as rngs
from acvsdps.core.errors import ConfigError
from acvsdps.envs import env_dims
from acvsdps.envs.mountaincar import MountainCar
from acvsdps.envs.tasks import GymTask
from acvsdps.numerics import engines
from acvsdps.numerics.nets import Controller, make_controller


# -- the paper's Algorithm 2, plainly ---------------------------------------------------------------
def _episode(ctrl, theta, mu, sd, env, start):
    """One episode of ``theta`` acting on normalised observations (x - mu) / (sd + 1e-8) (V1, ``mu`` None: raw), step by step:
    its return and the raw states it acted on."""
    policy = engines.make_policy("numba", ctrl, theta[None])
    env.reset(None, None if start is None else np.array([start]))
    obs, states, ret = env.observe(), [], 0.0
    while True:
        states.append(obs[0].copy())
        a = policy(obs if mu is None else (obs - mu) / (sd + 1e-8))  # V1: raw (NoFilter)
        obs, r, term, trunc = env.step(a)
        ret += float(r[0])
        if term[0] or trunc[0]:
            return ret, states


def _plain_ars(spec, generations):
    """Mania et al. 2018, Algorithm 2 (V1 / V2-t): N directions, antithetic pairs, the top b by max(r+, r-),
    theta += alpha / (b sigma_R) sum (r+ - r-) delta; V2: the mean and std (ddof 1) of every state the
    candidates acted on in the earlier generations (0 and 1 at first; std < 1e-7 -> inf)."""
    s, seed = spec.settings, spec.seeds[0]
    ctrl = make_controller(s.controller, spec.hidden, s.activation, s.actor_output, *env_dims(spec.env))
    rng, env_rng = rngs.generator(seed, "ars"), rngs.generator(seed, "env")
    theta = ctrl.init_vector(rngs.torch_generator(seed, "init")).double().numpy()
    N, b, nu, alpha = s.directions, s.top or s.directions, s.noise, s.step_size
    v2 = s.version.startswith("v2")
    env = GymTask(spec.env, 1) if spec.env.startswith("gym:") else MountainCar(1)
    mu, sd = np.zeros(ctrl.n_in), np.ones(ctrl.n_in)
    seen, returns = [], []
    for _ in range(generations):
        starts = env.start_positions(env_rng, 2 * N) if spec.env.startswith("gym:") else [None] * (2 * N)
        deltas = rng.standard_normal((N, len(theta)))
        r = np.zeros((N, 2))
        for k in range(N):
            for j, sign in enumerate((1.0, -1.0)):
                r[k, j], states = _episode(ctrl, theta + sign * nu * deltas[k], mu if v2 else None, sd, env, starts[2 * k + j])
                r[k, j] -= s.shift * len(states)
                seen += states
        returns.append(r.copy())
        top = sorted(range(N), key=lambda k: -max(r[k]))[:b]
        sigma = np.std(r[top])
        theta = theta + alpha / (b * sigma) * sum((r[k, 0] - r[k, 1]) * deltas[k] for k in top)
        if v2:
            mu, sd = np.mean(seen, axis=0), np.std(seen, axis=0, ddof=1)
            sd = np.where(sd < 1e-7, np.inf, sd)
    return theta, mu, sd, np.array(returns), len(seen)


def _run(spec):
    be = ARS(spec)
    recs = [r for ev in be.run() for r in ev.records]
    return be, recs


def _candidate_returns(recs, spec, generations):
    """The returns the strategy was told, from the logged candidates' fitness (100 - return)."""
    tr = [r for r in recs if r["phase"] == "train"]
    assert [(r["generation"], r["candidate"]) for r in tr] == [(g, k) for g in range(generations) for k in range(2 * spec.settings.directions)]
    return (100.0 - np.array([r["fitness"] for r in tr])).reshape(generations, -1, 2)


def test_v1_equals_the_papers_algorithm_written_plainly():
    G = 2
    spec = make_spec("ars", seeds="3", generations=G, version="v1", directions=2, noise=0.3, step_size=0.05, shift=0.01)
    be, recs = _run(spec)
    theta, _, _, returns, _ = _plain_ars(spec, G)
    np.testing.assert_allclose(_candidate_returns(recs, spec, G), returns, rtol=1e-12)
    np.testing.assert_allclose(be.strategies[0].theta, theta, rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal(be.strategies[0].mean, be.strategies[0].theta)  # V1: no normalisation, nothing folded
    assert not np.allclose(theta, be.controller.init_vector(rngs.torch_generator(3, "init")).double().numpy())  # it moved


@pytest.mark.parametrize("env,controller", [("mountaincar", "mlp"), ("gym:AcvsdpsPoint-v0", "mlp"), ("gym:AcvsdpsPoint-v0", "linear")])
def test_v2t_equals_the_papers_algorithm_written_plainly(env, controller):
    """V2-t with its state statistics from the same rollouts (the compiled car; a Gymnasium task whose
    episodes end at different times: tests/point_env.py, no extra needed).  The plain loop normalises the observations; the strategy folds the
    normalisation into the controllers (float32 rounding apart, the same candidates).  With the paper's own
    policy class too: a linear map of the normalised states (``--controller linear``)."""
    G = 2 if env == "mountaincar" else 3
    spec = make_spec("ars", env=env, seeds="1", generations=G, version="v2t", directions=4, top=2, noise=0.5, step_size=0.1, controller=controller)
    be, recs = _run(spec)
    theta, mu, sd, returns, n_states = _plain_ars(spec, G)
    st = be.strategies[0]
    assert st.stat.n == n_states == sum(r["length"] for r in recs if r["phase"] == "train")  # the candidates' states, not the mean's
    tol = 1e-6 if env == "mountaincar" else 1e-4  # the float32 roundings of the states, amplified over the point's episodes
    np.testing.assert_allclose(_candidate_returns(recs, spec, G), returns, rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(st.mu, mu, rtol=tol, atol=1e-9)
    np.testing.assert_allclose(st.sd, sd, rtol=tol)
    np.testing.assert_allclose(st.theta, theta, rtol=1e-4, atol=1e-5)
    assert np.isfinite(sd).all() and not np.allclose(sd, 1.0)  # the normalisation is not the identity
    if env != "mountaincar":
        assert len({r["length"] for r in recs if r["phase"] == "train"}) > 1  # episodes of different lengths


def test_the_step_keeps_the_top_directions_and_shifts_the_rewards():
    """The fitness the strategy ranks is the return less ``shift`` per step; with b < N only the top b
    directions by max(r+, r-) move theta (here: one of three, whose r- is the largest return)."""
    from acvsdps.algos.ars.backend import step

    deltas = np.eye(3)
    r = np.array([[1.0, 0.0], [0.5, 5.0], [2.0, -1.0]])
    out = step(np.zeros(3), deltas, r, 1, 1.0)
    np.testing.assert_allclose(out, [0.0, (0.5 - 5.0) / np.std([0.5, 5.0]), 0.0])
    spec = make_spec("ars", seeds="0", shift=0.25)
    ev = {"length": np.array([10, 999]), "episode_return": np.array([1.0, 2.0]), "discounted_return": np.zeros(2)}
    np.testing.assert_allclose(ARS(spec).fitness(ev), [100.0 - (1.0 - 2.5), 100.0 - (2.0 - 249.75)])


# -- the rollouts' state statistics -----------------------------------------------------------------
def _loop_stats(policy_rows, env_of, starts):
    """Per row: its length, the sum of the observations it acted on and of their squares, one episode
    stepped alone."""
    out = []
    for i, pol in enumerate(policy_rows):
        env = env_of()
        env.reset(None, None if starts is None else starts[i : i + 1])
        obs, s1, s2, n = env.observe(), 0.0, 0.0, 0
        while True:
            s1, s2, n = s1 + obs[0], s2 + obs[0] * obs[0], n + 1
            obs, _, term, trunc = env.step(pol(obs))
            if term[0] or trunc[0]:
                break
        out.append((n, s1, s2))
    return out


def _bang_bang(gain: float) -> np.ndarray:
    """a ~ sign(v) (reaches the paper's goal; how soon depends on the gain)."""
    W1 = np.zeros((5, 2))
    W1[0], W1[1] = [0, gain], [0, -gain]
    W2 = np.zeros((5, 5))
    W2[0, 0], W2[0, 1] = 1, -1
    b2 = np.zeros(5)
    b2[0] = 0.1
    W3 = np.zeros((1, 5))
    W3[0, 0] = 100
    return np.concatenate([W1.ravel(), np.zeros(5), W2.ravel(), b2, W3.ravel(), np.zeros(1)])


def _check_stats(ev, plain, without):
    np.testing.assert_array_equal(ev["length"], [n for n, _, _ in plain])
    np.testing.assert_array_equal(ev["obs_sum"], np.array([s for _, s, _ in plain]))  # bit for bit: the same order
    np.testing.assert_array_equal(ev["obs_sq"], np.array([q for _, _, q in plain]))
    assert set(ev) - set(without) == {"obs_sum", "obs_sq"}
    for k, v in without.items():  # asking changes nothing else
        np.testing.assert_array_equal(ev[k], v)


def test_the_cars_compiled_and_generic_rollouts_sum_the_states_acted_on():
    ctrl = Controller((5, 5))
    rng = np.random.default_rng(0)
    vecs = np.stack([_bang_bang(50.0), _bang_bang(0.05), 0.3 * rng.standard_normal(51), _bang_bang(2.0)])
    rows = [engines.make_policy("numba", ctrl, v[None]) for v in vecs]
    plain = _loop_stats(rows, lambda: MountainCar(1), None)
    assert len({n for n, _, _ in plain}) > 2  # goals at different times, and a time limit
    policy = engines.make_policy("numba", ctrl, vecs)
    without = engines.episodes(policy, MountainCar(4), None, 0.99)
    _check_stats(engines.episodes(policy, MountainCar(4), None, 0.99, obs_stats=True), plain, without)  # compiled (mc_rollout)
    generic = engines.episodes(lambda o: policy(o), MountainCar(4), None, 0.99, obs_stats=True)  # not a NumbaPolicy: rollout()
    _check_stats(generic, plain, without)


def test_a_gymnasium_tasks_rollout_sums_the_states_acted_on():
    env_id = "gym:AcvsdpsPoint-v0"
    ctrl = Controller((5, 5), n_in=3, n_out=2)
    vecs = 0.1 * np.random.default_rng(1).standard_normal((3, ctrl.n_params))
    vecs[:, -2:] = np.arctanh([0.0, 0.6])  # output biases: about the action (0, 0), scaled to the box, so each point decays to the goal in its own time
    starts = np.array([11.0, 12.0, 13.0])
    plain = _loop_stats([engines.make_policy("numba", ctrl, v[None]) for v in vecs], lambda: GymTask(env_id, 1), starts)
    assert len({n for n, _, _ in plain}) > 1
    policy = engines.make_policy("numba", ctrl, vecs)
    without = engines.episodes(policy, GymTask(env_id, 3), starts, 0.99)
    _check_stats(engines.episodes(policy, GymTask(env_id, 3), starts, 0.99, obs_stats=True), plain, without)


# -- the fold ---------------------------------------------------------------------------------------
def test_the_folded_controller_on_raw_observations_acts_as_theta_on_normalised_ones():
    rng = np.random.default_rng(2)
    hidden, d = (20, 10), 4
    theta = rng.standard_normal(C.n_params(hidden, d, 2))
    mu, sd = rng.standard_normal(d), rng.uniform(0.1, 3.0, d)
    sd[2] = np.inf  # a constant coordinate: normalised to 0
    x = 3.0 * rng.standard_normal((50, d))
    folded = fold(theta, mu, sd, d, hidden[0])
    want = C.forward(theta, hidden, (x - mu) / (sd + 1e-8), n_in=d, n_out=2)
    np.testing.assert_allclose(C.forward(folded, hidden, x, n_in=d, n_out=2), want, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(folded[hidden[0] * d :][hidden[0] :], theta[hidden[0] * d :][hidden[0] :])  # layers 2 and 3 as they were
    ctrl = Controller(hidden, n_in=d, n_out=2)  # and through the compiled policy the family rolls out
    np.testing.assert_allclose(engines.make_policy("numba", ctrl, np.repeat(folded[None], 50, 0))(x), want, atol=2e-5)


def test_a_v2_runs_final_params_are_the_folded_controller():
    spec = make_spec("ars", seeds="0", generations=2, directions=2, noise=0.3)
    be, _ = _run(spec)
    st = be.strategies[0]
    assert st.stat.n > 0 and not np.array_equal(st.mean, st.theta)
    np.testing.assert_array_equal(st.mean, fold(st.theta, st.mu, st.sd, 2, 5))


# -- settings -------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "given,message",
    [
        ({"top": 2}, "top must be at most directions (1; b of the N directions are used), got 2"),
        ({"directions": 4, "top": 5, "version": "v2t"}, "top must be at most directions (4"),
        ({"noise": 0.0}, "noise must be a finite number > 0"),
        ({"version": "v3"}, "version must be one of v1, v1t, v2, v2t"),
        ({"directions": 4, "top": 2, "version": "v1"}, "top must be none or directions (4) with version v1"),
        ({"step_size": -0.1}, "step_size must be a finite number > 0"),
        ({"directions": 0}, "directions must be a positive integer"),
        ({"shift": float("nan")}, "shift must be a finite number >= 0"),
    ],
)
def test_bad_settings_are_one_line_errors(given, message):
    with pytest.raises(ConfigError) as e:
        make_spec("ars", **given)
    assert message in str(e.value) and "\n" not in str(e.value)
