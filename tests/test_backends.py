"""The backend contract, run over every backend: exact interaction counts on a fake environment,
the budget boundary, evaluation episodes not counted, determinism, batching invariance, silence."""

from __future__ import annotations

import os

import numpy as np
import pytest
import torch
from twins import assert_same_to_rounding

from acvsdps.algos.cmaes.backend import CMAES, make_es
from acvsdps.config import make_spec
from acvsdps.core import rng as rngs
from acvsdps.core.registry import BACKENDS, get_backend
from acvsdps.envs.mountaincar import MountainCar
from acvsdps.numerics.engines import NumbaPolicy, episodes, make_policy
from acvsdps.numerics.nets import Controller
from acvsdps.numerics.rollout import rollout
from acvsdps.testing import FixedLengthEnv


def run(spec, env_factory=None):
    be = get_backend(spec.algo)(spec, env_factory)
    recs, fin = [], {}
    for ev in be.run():
        recs += ev.records
        for f in ev.finished:
            fin[f.seed] = f
    return recs, fin


def fixed(length, goal=True):
    return lambda n: FixedLengthEnv(n, length=length, goal=goal)


def test_registry_lists_both_backends():
    assert {"ddpg", "cmaes"} <= set(BACKENDS)  # (tests/test_registry.py registers a toy beside them)
    assert BACKENDS["ddpg"] == "acvsdps.algos.ddpg.backend:DDPG" and BACKENDS["cmaes"] == "acvsdps.algos.cmaes.backend:CMAES"
    with pytest.raises(ValueError):
        get_backend("ppo")


@pytest.mark.parametrize("goal", [True, False])
def test_ddpg_counts_every_transition_once_and_stops_at_the_first_boundary_after_budget(goal):
    spec = make_spec("ddpg", seeds="0-1", budget=235, minibatches=4, eval_every=25)
    recs, fin = run(spec, fixed(10, goal))
    for seed in (0, 1):
        tr = [r for r in recs if r["seed"] == seed and r["phase"] == "train"]
        ev = [r for r in recs if r["seed"] == seed and r["phase"] == "eval"]
        assert [r["env_steps"] for r in tr] == list(range(10, 241, 10))  # ends at 240, the first boundary >= 235
        assert sum(r["length"] for r in tr) == tr[-1]["env_steps"] == fin[seed].env_steps == 240
        assert all(r["reached_goal"] == goal for r in tr)
        # updates start once the buffer holds more than 100 samples, 4 per step
        assert [r["updates"] for r in tr] == [4 * max(0, s - 100) for s in range(10, 241, 10)]
        # evaluations every 25 interactions, logged with the count at that time, never counted
        assert [r["env_steps"] for r in ev] == [25, 50, 75, 100, 125, 150, 175, 200, 225]
        assert all(r["length"] == 10 for r in ev)
        assert [r["episode"] for r in tr] == list(range(24))


def test_ddpg_budget_exactly_on_a_boundary():
    recs, fin = run(make_spec("ddpg", seeds="0", budget=30), fixed(10))
    assert [r["env_steps"] for r in recs] == [10, 20, 30] and fin[0].env_steps == 30


def test_cmaes_counts_candidates_sequentially_and_never_counts_the_mean():
    spec = make_spec("cmaes", seeds="0-1", budget=400)
    recs, fin = run(spec, fixed(10))
    lam = 15
    for seed in (0, 1):
        tr = [r for r in recs if r["seed"] == seed and r["phase"] == "train"]
        ev = [r for r in recs if r["seed"] == seed and r["phase"] == "eval"]
        # 150 interactions per generation; stops at the first generation boundary >= 400: 3 generations
        assert [r["env_steps"] for r in tr] == list(range(10, 451, 10))
        assert [(r["generation"], r["candidate"]) for r in tr] == [(g, k) for g in range(3) for k in range(lam)]
        assert [r["env_steps"] for r in ev] == [150, 300, 450] and all(r["candidate"] == -1 for r in ev)
        assert fin[seed].env_steps == 450 and fin[seed].extra["generations"] == 3


def test_cmaes_generation_limit_without_budget():
    recs, fin = run(make_spec("cmaes", seeds="0", generations=2), fixed(7))
    assert fin[0].env_steps == 2 * 15 * 7 and fin[0].extra["generations"] == 2



@pytest.mark.parametrize(
    "algo,kw",
    [
        ("ddpg", dict(budget=2500, minibatches=2, eval_every=1000)),
        ("ddpg", dict(budget=1500, protocol="original", env="gymnasium", size="20x10")),
        # DDPG's torch engine: the same to rounding beside others (GEMM updates), tests/test_batching.py and test_contract.py
        ("cmaes", dict(generations=3)),
        ("cmaes", dict(generations=2, protocol="original", env="gymnasium")),
        ("cmaes", dict(generations=2, engine="torch")),
    ],
)
def test_a_seed_does_the_same_alone_or_beside_others(algo, kw):
    """Batching must never change what a seed does: exact equality, records and final parameters."""
    together, fin_t = run(make_spec(algo, seeds="0-3", **kw))
    alone, fin_a = run(make_spec(algo, seeds="2", **kw))
    strip = lambda rs: [{k: v for k, v in r.items() if k != "wall_time_s"} for r in rs]
    assert strip([r for r in together if r["seed"] == 2]) == strip(alone)
    assert np.array_equal(fin_t[2].final_params, fin_a[2].final_params)
    # and the seeds really differ from each other
    assert not np.array_equal(fin_t[0].final_params, fin_t[1].final_params)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device here: the GPU path is tested where one is present")
@pytest.mark.parametrize("algo,kw", [("ddpg", dict(budget=1500, minibatches=2)), ("cmaes", dict(generations=2))])
def test_gpu_torch_engine_runs_and_stays_batching_invariant(algo, kw):
    """--engine torch --device cuda (for hundreds of learners): exact counts, and a seed alone == beside others."""
    together, fin_t = run(make_spec(algo, seeds="0-3", engine="torch", device="cuda", **kw))
    alone, fin_a = run(make_spec(algo, seeds="2", engine="torch", device="cuda", **kw))
    strip = lambda rs: [{k: v for k, v in r.items() if k != "wall_time_s"} for r in rs]
    assert strip([r for r in together if r["seed"] == 2]) == strip(alone)
    cpu, _ = run(make_spec(algo, seeds="2", engine="torch", **kw))
    assert [r["env_steps"] for r in cpu][:5] == [r["env_steps"] for r in alone][:5]


@pytest.mark.parametrize("algo,kw,env", [("ddpg", dict(budget=300, minibatches=2), fixed(50)), ("cmaes", dict(generations=2), None)])
def test_engines_agree_where_rounding_cannot_diverge(algo, kw, env):
    """Both engines run the same algorithm.  Before DDPG's first update (step 101) the actor is the
    initial one, so its first two 50-step episodes agree to float32 rounding; so does CMA-ES's first
    generation (same pycma samples, policies equal to float32 rounding).  Later the engines' different
    rounding makes the runs drift apart, as two float32 implementations do."""
    numba_recs, _ = run(make_spec(algo, seeds="1", engine="numba", **kw), env)
    torch_recs, _ = run(make_spec(algo, seeds="1", engine="torch", **kw), env)
    first = lambda rs: [r for r in rs if r["phase"] == "train"][: 2 if algo == "ddpg" else 15]
    assert len(first(numba_recs)) == len(first(torch_recs)) > 1
    for a, b in zip(first(numba_recs), first(torch_recs)):
        assert (a["length"], a["env_steps"], a["updates"]) == (b["length"], b["env_steps"], b["updates"])
        assert a["episode_return"] == pytest.approx(b["episode_return"], rel=1e-6, abs=1e-6)
        assert a["action_abs_mean"] == pytest.approx(b["action_abs_mean"], rel=1e-5, abs=1e-6)
    assert [r["env_steps"] for r in numba_recs] == [r["env_steps"] for r in torch_recs]  # exact accounting in both


@pytest.mark.parametrize("engine", ["numba", "torch"])
def test_ddpg_minibatch_of_61_keeps_counts_exact_and_a_seed_the_same_alone_or_beside_others(engine):
    """``--set batch_size=61`` (not a multiple of the numba kernels' eight lanes: their leftover loops run;
    odd sums in the torch engine): the interaction and update counts stay exact, and a seed's records and
    final actor are the same alone as beside three others (the torch engine: to float32 rounding)."""
    kw = dict(budget=305, minibatches=2, batch_size=61, eval_every=100, engine=engine)
    spec = make_spec("ddpg", seeds="0-3", **kw)
    assert spec.settings.batch_size == 61
    together, fin_t = run(spec, fixed(10))
    for seed in range(4):
        tr = [r for r in together if r["seed"] == seed and r["phase"] == "train"]
        ev = [r for r in together if r["seed"] == seed and r["phase"] == "eval"]
        assert [r["env_steps"] for r in tr] == list(range(10, 311, 10))  # ends at 310, the first boundary >= 305
        assert sum(r["length"] for r in tr) == fin_t[seed].env_steps == 310
        assert [r["updates"] for r in tr] == [2 * max(0, s - 100) for s in range(10, 311, 10)]
        assert fin_t[seed].extra["updates"] == 2 * 210
        assert [r["env_steps"] for r in ev] == [100, 200, 300]
    alone, fin_a = run(spec.with_seeds([2]), fixed(10))
    strip = lambda rs: [{k: v for k, v in r.items() if k != "wall_time_s"} for r in rs]  # noqa: E731
    if engine == "numba":
        assert strip([r for r in together if r["seed"] == 2]) == strip(alone)
        assert np.array_equal(fin_t[2].final_params, fin_a[2].final_params)
    else:  # the torch engine's GEMM updates: the same to float32 rounding beside others (docs/design.md, "The torch engine")
        assert_same_to_rounding(strip([r for r in together if r["seed"] == 2]), strip(alone))
        np.testing.assert_allclose(fin_t[2].final_params, fin_a[2].final_params, rtol=1e-4, atol=1e-5)
    assert not np.array_equal(fin_t[0].final_params, fin_t[1].final_params)
    # and the minibatch size was used: 64 ends elsewhere
    _, fin_64 = run(make_spec("ddpg", seeds="2", **{**kw, "batch_size": 64}), fixed(10))
    assert not np.array_equal(fin_64[2].final_params, fin_a[2].final_params)


class RandomStartEnv(FixedLengthEnv):
    """A task with random starts: a start ``u ~ U(0, 1)`` from the run's ``env`` stream sets the episode's
    length (``3 + floor(10 u)`` transitions, ending at a goal) and costs ``u`` per transition, so the
    episodes of one candidate differ in length and return."""

    random_start = True

    def __init__(self, n):
        super().__init__(n, length=12, goal=True)
        self.start = np.zeros(self.n)

    @staticmethod
    def length_of(start):
        return 3 + np.floor(10 * np.asarray(start)).astype(np.int64)

    def start_positions(self, rng, k):
        return rng.uniform(0.0, 1.0, size=k)

    def reset(self, rows=None, positions=None):
        super().reset(rows, positions)
        self.start[slice(None) if rows is None else rows] = positions

    def _dynamics(self, a):
        super()._dynamics(a)  # moves the point
        return self.t + 1 >= self.length_of(self.start)

    def _action_cost(self, a):
        return 0.1 * (a * a) + self.start


@pytest.mark.parametrize("engine", ["numba", "torch"])
def test_cmaes_episodes_per_candidate_counted_and_averaged_for_several_seeds(engine):
    """``--set episodes_per_candidate=3``, seeds 0-2, on a task whose starts (from each seed's ``env`` stream)
    change an episode's length and return: every episode is counted, one after another in ask order;
    each candidate's logged fitness, and what pycma is told, is the mean of its three episodes'; and each
    seed does the same alone as beside the others."""
    reps, G, seeds = 3, 2, [0, 1, 2]
    spec = make_spec("cmaes", seeds="0-2", generations=G, episodes_per_candidate=reps, engine=engine)
    be = CMAES(spec, RandomStartEnv)
    lam, per = be.popsize, be.popsize * reps
    told = {seed: [] for seed in seeds}
    for seed, es in zip(seeds, be.es):
        def spy(X, fits, _tell=es.tell, _seed=seed):
            told[_seed].append(list(fits))
            return _tell(X, fits)

        es.tell = spy
    recs, fin = [], {}
    for ev in be.run():
        recs += ev.records
        fin.update({f.seed: f for f in ev.finished})
    strip = lambda rs: [{k: v for k, v in r.items() if k != "wall_time_s"} for r in rs]  # noqa: E731
    for seed in seeds:
        mine = [r for r in recs if r["seed"] == seed]
        tr = [r for r in mine if r["phase"] == "train"]
        ev = [r for r in mine if r["phase"] == "eval"]
        lengths = RandomStartEnv.length_of(rngs.generator(seed, "env").uniform(0.0, 1.0, G * per))
        assert [r["length"] for r in tr] == lengths.tolist()  # the seed's own starts, every episode run
        assert [r["env_steps"] for r in tr] == np.cumsum(lengths).tolist()  # every episode counted, in order
        assert fin[seed].env_steps == int(lengths.sum()) and fin[seed].extra["generations"] == G
        assert [r["env_steps"] for r in ev] == [int(lengths[: (g + 1) * per].sum()) for g in range(G)]  # the mean's: not counted
        assert [(r["generation"], r["candidate"], r["episode"]) for r in tr] == [
            (g, k, (g * lam + k) * reps + e) for g in range(G) for k in range(lam) for e in range(reps)
        ]
        assert len(told[seed]) == G
        for g in range(G):
            for k in range(lam):
                eps = tr[(g * lam + k) * reps : (g * lam + k + 1) * reps]
                fits = [-r["discounted_return"] for r in eps]  # the paper's fitness of each episode
                assert len(set(fits)) == reps  # the episodes differ: the mean is not any one of them
                mean = float(np.mean(fits))
                assert [r["fitness"] for r in eps] == pytest.approx([mean] * reps, rel=1e-12, abs=0)
                assert told[seed][g][k] == pytest.approx(mean, rel=1e-12, abs=0)
        alone, fin_a = run(spec.with_seeds([seed]), RandomStartEnv)
        assert strip(mine) == strip(alone)
        assert np.array_equal(fin[seed].final_params, fin_a[seed].final_params)
        assert fin[seed].extra == fin_a[seed].extra
    assert len({int(fin[s].env_steps) for s in seeds}) == len(seeds)  # the seeds' starts differ


@pytest.mark.parametrize("algo,kw", [("ddpg", dict(budget=1200)), ("cmaes", dict(generations=2))])
def test_determinism_same_seed_same_records(algo, kw):
    a, _ = run(make_spec(algo, seeds="5", **kw))
    b, _ = run(make_spec(algo, seeds="5", **kw))
    strip = lambda rs: [{k: v for k, v in r.items() if k != "wall_time_s"} for r in rs]
    assert strip(a) == strip(b)


@pytest.mark.parametrize("algo,kw", [("ddpg", dict(budget=600)), ("cmaes", dict(generations=2))])
def test_backends_are_silent_and_leave_global_state_alone(algo, kw, capfd, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    np.random.seed(123)
    np_state = np.random.get_state()[1].copy()
    torch_state = torch.get_rng_state().clone()
    run(make_spec(algo, seeds="0-1", **kw))
    out, err = capfd.readouterr()
    assert out == "" and err == ""
    assert os.listdir(tmp_path) == []  # pycma writes no outcmaes/
    assert np.array_equal(np.random.get_state()[1], np_state)
    assert torch.equal(torch.get_rng_state(), torch_state)


def test_cmaes_generation_equals_a_plain_pycma_loop():
    """One generation of the backend == pycma ask/tell with per-candidate sequential rollouts."""
    spec = make_spec("cmaes", seeds="4", generations=1)
    be = CMAES(spec)
    recs = [r for ev in be.run() for r in ev.records]
    ctrl = Controller((5, 5))
    x0 = ctrl.init_vector(rngs.torch_generator(4, "init")).double().numpy()
    es = make_es(x0, 0.5, 15, rngs.generator(4, "cmaes"))
    X = es.ask()
    fits, steps = [], 0
    for k, x in enumerate(X):  # one after another, one environment each
        ev = rollout(make_policy("numba", ctrl, np.asarray(x)[None]), MountainCar(1), None, 0.99)
        steps += int(ev["length"][0])
        fits.append(-float(ev["discounted_return"][0]))  # paper fitness: -sum_t gamma^t r_t
        assert recs[k]["env_steps"] == steps and recs[k]["fitness"] == fits[-1]
    es.tell(X, fits)
    np.testing.assert_array_equal(es.mean, be.es[0].mean)
    assert es.sigma == be.es[0].sigma


def test_cmaes_initial_mean_is_a_fresh_controller_and_fitness_variants():
    be = CMAES(make_spec("cmaes", seeds="0", generations=1))
    ctrl = Controller((5, 5))
    np.testing.assert_array_equal(be.es[0].mean, ctrl.init_vector(rngs.torch_generator(0, "init")).double().numpy())
    assert be.es[0].sigma == 0.5 and be.popsize == 15
    recs = [r for ev in be.run() for r in ev.records]
    assert all(r["fitness"] == pytest.approx(-r["discounted_return"]) for r in recs)
    be_o = CMAES(make_spec("cmaes", seeds="0", generations=1, protocol="original"))
    recs_o = [r for ev in be_o.run() for r in ev.records]
    assert all(r["fitness"] == pytest.approx(100 - r["episode_return"]) for r in recs_o)
    assert CMAES(make_spec("cmaes", size="20x10", generations=1)).popsize == 20


@pytest.mark.parametrize("engine", ["numba", "torch"])
def test_batched_rollout_equals_one_by_one(engine):
    ctrl = Controller((5, 5))
    vecs = torch.randn(6, 51).double().numpy()
    batch = episodes(make_policy(engine, ctrl, vecs), MountainCar(6), None, 0.99)
    for i in range(6):
        one = episodes(make_policy(engine, ctrl, vecs[i : i + 1]), MountainCar(1), None, 0.99)
        for k in batch:
            assert batch[k][i] == one[k][0], k


@pytest.mark.parametrize("kw", [dict(size=(5, 5)), dict(size=(20, 10), activation="softplus", output="linear")])
def test_compiled_episode_equals_the_step_by_step_loop(kw):
    """The numba engine runs whole episodes on the paper's car in compiled code: the same numbers, bit for
    bit, as the generic loop (acvsdps.numerics.rollout.rollout) stepping MountainCar with the same policy."""
    ctrl = Controller(kw["size"], kw.get("activation", "relu"), kw.get("output", "tanh"))
    # large weights reach the goal with saturated actions; small ones give unsaturated, non-round actions
    vecs = np.random.default_rng(1).normal(0, 1.0, (40, ctrl.n_params)) * np.repeat([[3.0], [0.2]], 20, axis=0)
    policy = make_policy("numba", ctrl, vecs)
    assert isinstance(policy, NumbaPolicy)
    fast = episodes(policy, MountainCar(40), np.linspace(-0.6, -0.4, 40), 0.99)
    slow = rollout(policy, MountainCar(40), np.linspace(-0.6, -0.4, 40), 0.99)
    assert fast.keys() == slow.keys()
    for k in fast:
        np.testing.assert_array_equal(fast[k], slow[k], err_msg=k)
    assert fast["reached_goal"].any() and not fast["reached_goal"].all()  # both endings exercised
    assert (fast["saturated_frac"] < 0.5).any()  # and actions away from +-1 (whose squares are exact in float32)


def test_cmaes_budget_exactly_on_a_generation_boundary():
    """150 interactions per generation; budget 300 = 2 generations exactly: stop after 2, not 3."""
    recs, fin = run(make_spec("cmaes", seeds="0-1", budget=300), fixed(10))
    for seed in (0, 1):
        tr = [r for r in recs if r["seed"] == seed and r["phase"] == "train"]
        ev = [r for r in recs if r["seed"] == seed and r["phase"] == "eval"]
        assert [r["env_steps"] for r in tr] == list(range(10, 301, 10))
        assert [r["env_steps"] for r in ev] == [150, 300]
        assert fin[seed].env_steps == 300 and fin[seed].extra["generations"] == 2


def test_cmaes_seeds_of_a_batch_stopping_at_different_generations():
    """Real mountain car: candidates' episode lengths differ per seed, so one budget is reached at different
    generations by different seeds.  The budget is put exactly on one seed's boundary; a seed that stops
    leaves the batch while the others go on, and each seed's records and results equal its run alone."""
    G = 3
    probe, _ = run(make_spec("cmaes", seeds="0-2", generations=G))
    bounds = {s: [r["env_steps"] for r in probe if r["seed"] == s and r["phase"] == "eval"] for s in (0, 1, 2)}
    assert all(len(b) == G for b in bounds.values())

    def stops(budget):
        return {s: next((g + 1 for g, c in enumerate(b) if c >= budget), None) for s, b in bounds.items()}

    # a budget on some seed's boundary before the last generation, reached by the seeds at different generations,
    # where the seed that goes on longest is not the first of the batch (the rows shift when seeds leave)
    choices = [
        c for b in bounds.values() for c in b[:-1]
        if None not in stops(c).values() and len(set(stops(c).values())) > 1 and max(stops(c).values()) > stops(c)[0]
    ]  # fmt: skip
    assert choices, bounds
    budget = choices[0]
    expect = stops(budget)
    spec = make_spec("cmaes", seeds="0-2", budget=budget, generations=10 * G)  # the budget stops them, not the limit
    together, fin = run(spec)
    strip = lambda rs: [{k: v for k, v in r.items() if k != "wall_time_s"} for r in rs]  # noqa: E731
    lam = 15
    for s in (0, 1, 2):
        mine = [r for r in together if r["seed"] == s]
        tr = [r for r in mine if r["phase"] == "train"]
        ev = [r for r in mine if r["phase"] == "eval"]
        g = expect[s]
        assert fin[s].extra["generations"] == g and len(ev) == g and len(tr) == g * lam
        assert [r["env_steps"] for r in ev] == bounds[s][:g]  # exact counts, as in the un-budgeted run
        assert fin[s].env_steps == tr[-1]["env_steps"] == sum(r["length"] for r in tr) == bounds[s][g - 1] >= budget
        assert g == 1 or bounds[s][g - 2] < budget  # the first boundary at or after the budget
        assert strip(mine) == strip([r for r in probe if r["seed"] == s and r["generation"] < g])
        alone, fin_a = run(spec.with_seeds([s]))
        assert strip(mine) == strip(alone)
        assert np.array_equal(fin[s].final_params, fin_a[s].final_params)
        assert fin[s].extra == fin_a[s].extra
    assert len(set(expect.values())) > 1 and budget in {bounds[s][expect[s] - 1] for s in expect}


def test_episode_stats_discounted_return_by_hand():
    """sum_t gamma^t r_t with t from 0, per row; a masked-out row's discount does not advance; clear restarts it."""
    from acvsdps.numerics.rollout import EpisodeStats

    st = EpisodeStats(2, gamma=0.5)
    zero = np.zeros(2)
    st.add(np.array([1.0, 10.0]), zero)
    st.add(np.array([2.0, 20.0]), zero, rows=np.array([True, False]))
    st.add(np.array([4.0, 40.0]), zero)
    assert st.disc.tolist() == [1 + 0.5 * 2 + 0.25 * 4, 10 + 0.5 * 40] == [3.0, 30.0]
    assert st.ret.tolist() == [7.0, 50.0]
    st.clear(np.array([0]))
    st.add(np.array([8.0, 80.0]), zero)
    assert st.disc.tolist() == [8.0, 30 + 0.25 * 80] and st.ret.tolist() == [8.0, 130.0]


class CountingRewardEnv(FixedLengthEnv):
    """Reward t + 1 at the episode's t-th transition (t from 0) whatever the action, +100 at the goal."""

    def _action_cost(self, a):
        return -(self.t + 1.0)


@pytest.mark.parametrize("algo", ["ddpg", "cmaes"])
def test_logged_discounted_return_by_hand(algo):
    """4-step goal episodes with rewards 1, 2, 3, 4 + 100 and gamma = 0.99, in every logged row (train and eval):
    return 110; discounted 1 + 0.99*2 + 0.9801*3 + 0.970299*104 = 106.831396 (discounting from t = 0)."""
    factory = lambda n: CountingRewardEnv(n, length=4, goal=True)  # noqa: E731
    if algo == "ddpg":
        spec = make_spec("ddpg", seeds="0-1", budget=12, eval_every=4)
    else:
        spec = make_spec("cmaes", seeds="0-1", generations=2)
    recs, _ = run(spec, factory)
    assert {r["phase"] for r in recs} == {"train", "eval"} and len(recs) >= 6
    for r in recs:
        assert r["length"] == 4 and r["reached_goal"]
        assert r["episode_return"] == 110.0
        assert r["discounted_return"] == pytest.approx(106.831396, rel=1e-13, abs=0)
        if algo == "cmaes":  # the paper's fitness is the negated discounted return
            assert r["fitness"] == -r["discounted_return"]
    if algo == "cmaes":  # the original code's fitness is 100 - sum_t r_t, undiscounted
        recs_o, _ = run(make_spec("cmaes", seeds="0", generations=1, protocol="original"), factory)
        assert all(r["fitness"] == pytest.approx(100.0 - 110.0, abs=1e-12) for r in recs_o)


def test_make_es_and_the_memory_measurement_pass_pycma_the_same_options(monkeypatch):
    """One set of pycma options (algos.pycma_strategy.pycma_options): training's make_es and claim 5's memory measurement."""
    import math

    import cma

    from acvsdps.algos.pycma_strategy import pycma_options
    from acvsdps.studies.paper2016 import cmaes_memory_bytes

    seen = []
    real = cma.CMAEvolutionStrategy

    def spy(x0, sigma0, opts):
        seen.append(dict(opts))
        return real(x0, sigma0, opts)

    monkeypatch.setattr(cma, "CMAEvolutionStrategy", spy)
    make_es(np.zeros(51), 0.5, 15, np.random.default_rng(0))
    cmaes_memory_bytes(51)  # pycma's default population for 51 parameters is 15

    def plain(d):  # nan != nan, and each randn is its own closure: compare what they are
        return {k: ("nan" if isinstance(v, float) and math.isnan(v) else v) for k, v in d.items() if k != "randn"}

    assert len(seen) == 2
    assert plain(seen[0]) == plain(seen[1]) == plain(pycma_options(15, False, None))
    assert set(seen[0]) == set(seen[1]) == set(pycma_options(15, False, None))
    assert all(opts["randn"](2, 3).shape == (2, 3) for opts in seen)
    randn = pycma_options(15, False, np.random.default_rng(5))["randn"]  # pycma's N(0, 1) is the generator's
    np.testing.assert_array_equal(randn(2, 3), np.random.default_rng(5).standard_normal((2, 3)))


@pytest.mark.parametrize("kw", [dict(size=(5, 5)), dict(size=(20, 10), activation="softplus", output="linear"), dict(size=(8, 7, 6))])
def test_the_compiled_policy_acts_as_the_torch_controller(kw):
    """The numba engine's acting kernel (policy_row, as policy_actions and the compiled rollouts run it) against the
    readable form, the torch Controller: the same actions to float32 rounding, on the paper's car's observations."""
    ctrl = Controller(kw["size"], kw.get("activation", "relu"), kw.get("output", "tanh"))
    rng = np.random.default_rng(3)
    vecs = rng.normal(0, 1.0, (16, ctrl.n_params))
    obs = np.column_stack([rng.uniform(-0.9, 0.95, 16), rng.uniform(-1, 1, 16)])
    fast, slow = make_policy("numba", ctrl, vecs)(obs), make_policy("torch", ctrl, vecs)(obs)
    assert isinstance(make_policy("numba", ctrl, vecs), NumbaPolicy)
    np.testing.assert_allclose(fast, slow, rtol=1e-5, atol=1e-6)
