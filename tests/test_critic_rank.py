"""CMA-ES ranked by a critic (issue 20, ``critic_runs``; :mod:`acvsdps.algos.critic_rank`): the critic's update is
DDPG's critic step towards the search's mean (against the torch engine's autograd critic step), the candidates'
scores are the critic's mean Q(s, mu_x(s)), the candidates run are the critic's best and are told first, the
transitions recorded are the episodes' steps, and every real interaction is stored and learned from once."""

from __future__ import annotations

import numpy as np
import torch

from acvsdps.algos.cmaes.backend import CMAES
from acvsdps.algos.critic_rank import SCORE_STATES, CriticRanking, ddpg_critic_settings
from acvsdps.algos.ddpg.engines import TorchDDPG
from acvsdps.config import make_spec
from acvsdps.envs.mountaincar import MountainCar
from acvsdps.numerics import engines
from acvsdps.numerics.nets import Controller, views

CONTROLLER = Controller((5, 5), "relu", "tanh")


def _readable_critic(rk: CriticRanking, b: int, mean: np.ndarray) -> TorchDDPG:
    """The torch engine's DDPG learner holding seed ``b``'s critic and the search's mean as its actor (DDPG's paper
    settings): its ``critic_step`` is the readable form of the ranking's critic update."""
    d = ddpg_critic_settings()
    actor = torch.from_numpy(rk._internal(np.asarray(mean)[None]).astype(np.float32))
    return TorchDDPG(d, CONTROLLER, rk.net, actor, torch.from_numpy(rk.critic[b : b + 1].copy()), capacity=1)


def _q_of(rk: CriticRanking, critic: np.ndarray, X: np.ndarray, states: torch.Tensor) -> np.ndarray:
    """mean_m Q(s_m, mu_x(s_m)) of each candidate (flat, nn.Linear layout) under the critic ``critic`` (internal
    layout): the torch engine's networks (``Controller``, ``Critic``), float32."""
    actors = CONTROLLER.from_vectors(X)
    s = states[None].expand(len(X), -1, -1)
    theta = torch.from_numpy(np.repeat(critic[None], len(X), axis=0))
    with torch.no_grad():
        q = rk.net(views(theta, rk.net.shapes), s, CONTROLLER(actors, s, "gemm"), "gemm")
    return q[:, :, 0].double().mean(1).numpy()


def _transitions(gen: torch.Generator, n: int) -> np.ndarray:
    rows = torch.randn(n, 7, generator=gen).numpy().astype(np.float32)
    rows[:, 6] = 0.0
    return rows


def test_the_critic_learns_as_ddpgs_critic_step_towards_the_searchs_mean():
    rk = CriticRanking([3, 4], CONTROLLER, 0.99, 2, 15)
    d = ddpg_critic_settings()
    b = 1
    readable = _readable_critic(rk, b, np.zeros(CONTROLLER.n_params))
    other = rk.critic[0].copy()
    g = torch.Generator().manual_seed(0)
    stored = np.zeros((0, 7), np.float32)
    for T in (5, 3):  # two generations' transitions: 5 updates, then 3 more over the grown replay
        rows = _transitions(g, T)
        mean = 0.3 * torch.randn(CONTROLLER.n_params, generator=g).double().numpy()
        twin = np.random.Generator(np.random.PCG64())
        twin.bit_generator.state = rk.rngs[b].bit_generator.state  # the minibatches the ranking will draw
        rk.learn(b, rows, mean)
        stored = np.concatenate([stored, rows])
        idx = twin.integers(0, len(stored), size=(1, T * d.batch_size))[0]
        readable.actor_target.copy_(torch.from_numpy(rk._internal(mean[None]).astype(np.float32)))
        assert d.gamma == 0.99 and not d.terminal_mask  # the search's discount; DDPG's paper critic: no terminal mask
        for k in range(T):  # DDPG's critic step, its target the mean's action at s'
            readable.critic_step(torch.from_numpy(stored[idx[k * d.batch_size : (k + 1) * d.batch_size]])[None])
        torch.testing.assert_close(torch.from_numpy(rk.critic[b]), readable.critic_theta[0], rtol=1e-5, atol=1e-6)
        torch.testing.assert_close(torch.from_numpy(rk.critic_t[b]), readable.critic_target[0], rtol=1e-5, atol=1e-6)
    assert rk.filled.tolist() == [0, 8] and rk.steps.tolist() == [0, 8]  # one update per stored transition
    np.testing.assert_array_equal(rk.buffers[b][:8], stored)
    np.testing.assert_array_equal(rk.critic[0], other)  # the other seed's critic is its own


def _ref_scores(rk: CriticRanking, twin: np.random.Generator, X: np.ndarray, filled: int) -> np.ndarray:
    """mean_m Q(s_m, mu_x(s_m)) of each candidate over the states the ranking's stream draws next (the torch engine's
    networks)."""
    states = torch.from_numpy(rk.buffers[0][twin.integers(0, filled, size=(1, SCORE_STATES))[0], :2])
    return _q_of(rk, rk.critic[0], X, states)


def test_candidates_are_scored_by_the_critics_mean_q_and_the_best_are_run_and_told_first():
    rk = CriticRanking([0], CONTROLLER, 0.99, 3, 6)
    g = torch.Generator().manual_seed(1)
    rk.learn(0, _transitions(g, 40), np.zeros(CONTROLLER.n_params))
    X = 0.5 * torch.randn(6, CONTROLLER.n_params, generator=g).double().numpy()
    twin = np.random.Generator(np.random.PCG64())
    twin.bit_generator.state = rk.rngs[0].bit_generator.state
    J = rk.scores(0, X)
    np.testing.assert_allclose(J, _ref_scores(rk, twin, X, 40), rtol=1e-5, atol=1e-7)
    J_next = _ref_scores(rk, twin, X, 40)  # choose scores on the next states of the stream
    assert len(set(np.round(J_next, 7))) == 6  # distinct scores: the order below is the critic's
    run, rest = rk.choose(0, X)
    order = np.argsort(-J_next)
    assert run.tolist() == sorted(order[:3].tolist()) and rest.tolist() == order[3:].tolist()
    real = np.array([2.0, -1.0, 0.5])
    f = rk.fitness(real, run, rest)
    np.testing.assert_array_equal(f[run], real)  # the run ones keep their real fitness
    np.testing.assert_array_equal(f[rest], [3.0, 4.0, 5.0])  # the others after the worst of them, in the critic's order
    assert sorted(np.argsort(f)[:3].tolist()) == run.tolist()


def test_recorded_transitions_are_the_episodes_steps_and_change_nothing_else():
    rng = torch.Generator().manual_seed(2)
    vecs = 0.8 * torch.randn(3, CONTROLLER.n_params, generator=rng).double().numpy()
    pos = np.array([-0.5, -0.45, -0.58])
    plain = engines.episodes(engines.make_policy("numba", CONTROLLER, vecs), MountainCar(3), pos, 0.99)
    rec = engines.episodes(engines.make_policy("numba", CONTROLLER, vecs), MountainCar(3), pos, 0.99, transitions=True)
    for k, v in plain.items():
        np.testing.assert_array_equal(rec[k], v)  # the compiled episode's numbers, bit for bit
    rows, L = rec["transitions"], rec["length"]
    assert rows.dtype == np.float32 and rows.shape == (int(L.sum()), 7)
    # episode 0, stepped by hand: the observation acted on, the action sent, the reward, the next observation, the goal
    env, policy = MountainCar(1), engines.make_policy("numba", CONTROLLER, vecs[:1])
    env.reset(None, pos[:1])
    obs = env.observe()
    for t in range(int(L[0])):
        a = policy(obs)
        obs2, r, term, _ = env.step(a)
        want = np.concatenate([obs[0], np.atleast_1d(a)[:1], r[:1], obs2[0], term[:1].astype(float)]).astype(np.float32)
        np.testing.assert_array_equal(rows[t], want)
        obs = obs2
    start = 0
    for i in range(3):  # each episode's rows: chained states, its rewards its return, the goal only at its end
        ep = rows[start : start + int(L[i])]
        np.testing.assert_array_equal(ep[1:, 0:2], ep[:-1, 4:6])
        np.testing.assert_allclose(ep[:, 3].astype(np.float64).sum(), rec["episode_return"][i], rtol=1e-5, atol=1e-4)
        assert ep[:-1, 6].sum() == 0 and bool(ep[-1, 6]) == bool(rec["reached_goal"][i])
        start += int(L[i])


def test_on_the_paper_car_every_real_interaction_is_stored_once_and_the_critics_picks_are_run():
    spec = make_spec("cmaes", seeds="0-1", generations=3, critic_runs=4)
    be = CMAES(spec)
    picks: list[tuple[int, list[int]]] = []
    choose = be.ranking.choose

    def spy(b, X):
        run, rest = choose(b, X)
        picks.append((be.seeds[b], run.tolist()))
        return run, rest

    be.ranking.choose = spy
    recs, fin = [], {}
    for ev in be.run():
        recs += ev.records
        fin.update({f.seed: f for f in ev.finished})
    for b, seed in enumerate((0, 1)):
        tr = [r for r in recs if r["seed"] == seed and r["phase"] == "train"]
        assert [r["generation"] for r in tr] == [0] * 15 + [1] * 4 + [2] * 4
        assert [r["candidate"] for r in tr if r["generation"] > 0] == [c for s, run in picks if s == seed for c in run]
        steps = sum(r["length"] for r in tr)
        assert fin[seed].env_steps == steps == tr[-1]["env_steps"]
        assert be.ranking.filled[b] == steps and be.ranking.steps[b] == steps  # every interaction stored and learned from once
    assert len(picks) == 4  # generations 1 and 2, two seeds: the first generation runs every candidate


def test_the_random_control_runs_a_random_k_of_the_candidates_and_learns_nothing():
    from acvsdps.algos.critic_rank import STREAM, RandomRanking
    from acvsdps.core import rng as rngs

    be = CMAES(make_spec("cmaes", seeds="0-1", generations=3, critic_runs=3, ranker="random"))
    assert isinstance(be.ranking, RandomRanking) and not be.ranking.learns
    recs = [r for ev in be.run() for r in ev.records if r["phase"] == "train"]
    for seed in (0, 1):
        twin = rngs.generator(seed, STREAM)
        want = [sorted(twin.permutation(15)[:3].tolist()) for _ in (1, 2)]
        got = [[r["candidate"] for r in recs if r["seed"] == seed and r["generation"] == g] for g in (1, 2)]
        assert got == want and len([r for r in recs if r["seed"] == seed and r["generation"] == 0]) == 15
