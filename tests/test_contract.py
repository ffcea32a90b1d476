"""The backend contract, parametrised over the registry (issue 18): every algorithm of the two families
(:mod:`acvsdps.algos`) registered here - DDPG, CMA-ES and the two toy plug-ins of tests/ (an off-policy
algorithm with hard target updates, a random-search strategy), each one module outside the package - on
each engine:

- exact counts on :class:`~acvsdps.testing.FixedLengthEnv` and the budget's boundary (an off-policy run ends
  at the first episode boundary at or after it, a search at the first generation boundary);
- noise-free evaluations logged and never counted, and so are the test episodes of ``eval_episodes``
  (K per evaluation point, from the fixed starts; the toys have no such setting: a plug-in need not);
- determinism, and a seed bit-identical alone or beside others (the off-policy family's torch engine, whose updates
  are batched matrix products: the same to float32 rounding beside others, its counts exact, and bit-identical
  again; ``docs/design.md``, "The torch engine");
- silence (a backend prints nothing);
- a checkpoint taken between two events, written to a file, read back and restored into a fresh backend
  goes on to exactly the uninterrupted run.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
import toy_offpolicy  # (registers toy_offpolicy)
import toy_strategy  # (registers toy_strategy)
from twins import assert_same_state, assert_same_to_rounding, fill, twins

from acvsdps.algos.offpolicy import OffPolicy
from acvsdps.algos.search import Search
from acvsdps.config import ENGINES, make_spec
from acvsdps.core import registry as algorithms
from acvsdps.core.errors import ConfigError
from acvsdps.core.protocols import Backend, Checkpointable
from acvsdps.core.registry import get_backend
from acvsdps.run import checkpoint
from acvsdps.testing import FixedLengthEnv


def _family(name: str) -> str | None:
    cls = get_backend(name)
    return "offpolicy" if issubclass(cls, OffPolicy) else "search" if issubclass(cls, Search) else None


#: Every registered algorithm of a family (a raw backend such as tests/toy_algorithm.py keeps its own tests).
ALGOS = [n for n in algorithms.names() if _family(n) is not None]
CASES = [(a, e) for a in ALGOS for e in ENGINES if e in algorithms.get(a).engines]
#: The direct searches' other controllers (issues 19, 20: ``--controller linear``, ``--controller dmp``), on a
#: few of them: the controller is the family's, so one algorithm per kind and ARS's state normalisation.
CONTROLLER_CASES = [("cmaes", "numba", "dmp"), ("cem", "torch", "dmp"), ("sepcmaes", "numba", "linear"), ("ars", "numba", "linear")]
#: The factor ladder's off-policy settings (issue 20) on DDPG, both engines: plain SGD, the updates every third
#: interaction, a FIFO buffer that wraps within the run (M = 50 of 240 interactions; the checkpoint at 130, mid-cycle).
LADDER = {"optimizer": "sgd", "train_freq": 3, "replay": "fifo", "buffer_size": 50, "buffer_keep": 0}
LADDER_CASES = [("ddpg", "numba", "ladder"), ("ddpg", "torch", "ladder"), ("ddpg", "numba", "cem"), ("ddpg", "numba", "bn"),
                ("cmaes", "numba", "critic"), ("cmaes", "numba", "critic_random")]
#: The critic rung's CMA-ES (critic_runs): after the first generation only this many candidates are run.
CRITIC_RUNS = 2
ALL_CASES = [(a, e, "mlp") for a, e in CASES] + CONTROLLER_CASES + LADDER_CASES
#: The toys are registered only while this file's tests run: they share setting names with DDPG and CMA-ES
#: (``minibatches``, ``generations``), and other files' messages name the algorithms that have a setting.
TOYS = (toy_offpolicy.TOY_OFFPOLICY, toy_strategy.TOY_STRATEGY)
for _toy in TOYS:
    algorithms.unregister(_toy.name)


@pytest.fixture(autouse=True, scope="module")
def _toys_registered():
    for toy in TOYS:
        algorithms.register(toy)
    yield
    for toy in TOYS:
        algorithms.unregister(toy.name)
LENGTH = 10  # FixedLengthEnv's episodes
TESTS = 2  # test episodes per evaluation point (eval_episodes), for the algorithms that have the setting


def _tests(algo: str) -> int:
    return TESTS if "eval_episodes" in {f.name for f in dataclasses.fields(algorithms.get(algo).settings)} else 0


def test_the_registry_holds_both_families_and_the_toys():
    assert {"ddpg", "toy_offpolicy"} <= {a for a in ALGOS if _family(a) == "offpolicy"}
    assert {"cmaes", "toy_strategy"} <= {a for a in ALGOS if _family(a) == "search"}
    assert ("toy_offpolicy", "numba") in CASES and ("toy_offpolicy", "torch") in CASES  # both its engines run the contract


def test_an_engine_an_algorithm_lacks_is_refused():
    """A plug-in may have one engine only (its entry's ``engines``): the other is refused in one line."""
    algorithms.unregister("toy_offpolicy")
    algorithms.register(dataclasses.replace(toy_offpolicy.TOY_OFFPOLICY, engines=("torch",)))
    try:
        with pytest.raises(ConfigError, match="ToyOffPolicy has no numba engine: choose torch"):
            make_spec("toy_offpolicy", engine="numba")
    finally:
        algorithms.unregister("toy_offpolicy")
        algorithms.register(toy_offpolicy.TOY_OFFPOLICY)


def test_the_toys_numba_kernel_equals_its_autograd_update():
    """The plug-in's two forms of one update (its kernel composed of the blocks, its torch engine's autograd ``train()``)
    on the same replay rows and streams: after each step's 2 updates every array of the learners' state agrees to float32
    rounding; the hard copies of the targets happen after updates 3 and 6 only."""
    fast, readable = agents = twins(toy_offpolicy.HardTargetDDPG, "toy_offpolicy", seeds="0-2", budget=1000, minibatches=2, target_every=3)
    fill(agents)
    for step in range(3):
        for agent in agents:
            agent.train_step()
        assert fast.updates == readable.updates == 2 * (step + 1)
        assert_same_state(fast, readable)
        copied = [torch.equal(a.actor_target, a.actor_theta) and torch.equal(a.critic_target, a.critic_theta) for a in agents]
        assert copied == [step == 2] * 2  # after update 4 the networks moved on from the copy at 3; at 6 they were copied


@pytest.mark.parametrize("algo", ALGOS)
def test_a_familys_backend_follows_the_checkpointable_protocol(algo):
    """acvsdps.core.protocols: the runner's protocol, what a family's backend gives it (run, and to resume:
    checkpoint, group_key, restore), checked on the class."""
    cls = get_backend(algo)
    assert issubclass(cls, Backend) and issubclass(cls, Checkpointable)


def _spec(algo: str, engine: str, seeds: str, popsize: int | None = None, controller: str = "mlp"):
    tests = {"eval_episodes": TESTS} if _tests(algo) else {}
    if controller == "ladder":  # not a controller: the off-policy settings of LADDER
        tests.update(LADDER)
    elif controller == "cem":  # nor this: DDPG's actor improved by CEM on its critic (actor_update=cem)
        tests.update(actor_update="cem", actor_popsize=4, minibatches=2)
    elif controller == "bn":  # nor this: DDPG with batch normalization (batch_norm=true), its state checkpointed with the rest
        tests.update(batch_norm=True, minibatches=2)
    elif controller == "critic":  # nor this: CMA-ES ranked by a critic (critic_runs), its critics and replays checkpointed with the rest
        tests.update(critic_runs=CRITIC_RUNS)
    elif controller == "critic_random":  # its control: the same pre-selection in a random order (ranker=random), its stream checkpointed
        tests.update(critic_runs=CRITIC_RUNS, ranker="random")
    elif controller != "mlp":
        tests.update(controller=controller, basis=3, dmp_steps=7, **({"version": "v2"} if algo == "ars" else {}))
    if _family(algo) == "offpolicy":
        return make_spec(algo, seeds=seeds, budget=235, engine=engine, eval_every=50, **tests)
    sizes = _generation_sizes(controller, popsize or 1)
    if tests:  # the mean's tests once two generations' interactions are counted, and at the end
        tests["eval_every"] = LENGTH * (sizes[0] + sizes[1])
    budget = LENGTH * (sizes[0] + sizes[1] + sizes[2] // 2)  # 2.5 generations
    return make_spec(algo, seeds=seeds, budget=budget, engine=engine, generations=50, **tests)


def _generation_sizes(controller: str, popsize: int) -> list[int]:
    """The episodes of a search's first three generations: all its candidates, or with a critic ranking all of them
    first, then ``critic_runs``."""
    return [popsize, CRITIC_RUNS, CRITIC_RUNS] if controller in ("critic", "critic_random") else [popsize] * 3


def _backend(spec):
    return get_backend(spec.algo)(spec, lambda n: FixedLengthEnv(n, length=LENGTH))


def _run(be, events: int | None = None, count: bool = False):
    recs, fin, n = [], {}, 0
    for ev in be.run():
        n += 1
        recs += ev.records
        for f in ev.finished:
            fin[f.seed] = f
        if events is not None and n == events:
            break
    return (recs, fin, n) if count else (recs, fin)


def _plain(recs):
    return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in recs]


def _popsize(algo: str, engine: str, controller: str = "mlp") -> int | None:
    if _family(algo) != "search":
        return None
    plain = controller in ("mlp", "critic", "critic_random")  # (the critic ranking searches the paper's network)
    return _backend(make_spec(algo, seeds="0", engine=engine, **({} if plain else {"controller": controller, "basis": 3}))).popsize


@pytest.mark.parametrize("algo,engine,controller", ALL_CASES)
def test_counts_are_exact_and_the_run_ends_at_the_first_boundary_after_the_budget(algo, engine, controller, capfd):
    lam = _popsize(algo, engine, controller)
    spec = _spec(algo, engine, "0-1", lam, controller)
    recs, fin = _run(_backend(spec))
    assert capfd.readouterr() == ("", "")  # silent
    assert sorted(fin) == [0, 1]
    for seed in (0, 1):
        tr = [r for r in recs if r["seed"] == seed and r["phase"] == "train"]
        ev = [r for r in recs if r["seed"] == seed and r["phase"] == "eval"]
        te = [r for r in recs if r["seed"] == seed and r["phase"] == "test"]
        assert all(r["length"] == LENGTH for r in tr + ev + te)
        K = _tests(algo)
        assert [r["candidate"] for r in te] == list(range(K)) * (len(te) // max(K, 1))  # K per point, in the starts' order
        # every counted episode once, in order: the counts are the running sum of the lengths
        assert [r["env_steps"] for r in tr] == list(range(LENGTH, LENGTH * len(tr) + 1, LENGTH))
        assert fin[seed].env_steps == tr[-1]["env_steps"] and fin[seed].status == "complete"
        if _family(algo) == "offpolicy":
            assert fin[seed].env_steps == 240  # the first episode boundary at or after 235
            assert [r["env_steps"] for r in ev] == [50, 100, 150, 200]  # evaluations: logged, never counted
            assert [r["env_steps"] for r in te] == [x for x in (50, 100, 150, 200, 240) for _ in range(K)]  # tests too, and at the end
        else:
            sizes = _generation_sizes(controller, lam)
            ends = [LENGTH * int(n) for n in np.cumsum(sizes)]
            assert fin[seed].env_steps == ends[2]  # the first generation boundary at or after 2.5 generations
            assert [r["generation"] for r in tr] == [g for g in range(3) for _ in range(sizes[g])]
            assert [r["episode"] for r in tr] == list(range(len(tr)))
            for g in range(3):  # every candidate once (with a critic ranking, those it picked), in the strategy's order
                cands = [r["candidate"] for r in tr if r["generation"] == g]
                assert cands == sorted(set(cands)) and set(cands) <= set(range(lam)) and len(cands) == sizes[g]
            assert [r["env_steps"] for r in ev] == ends and all(r["candidate"] == -1 for r in ev)
            assert [r["env_steps"] for r in te] == [x for x in ends[1:] for _ in range(K)]  # at eval_every and at the end
        assert len(fin[seed].final_params) == spec.n_params and np.isfinite(fin[seed].final_params).all()


@pytest.mark.parametrize("algo,engine,controller", ALL_CASES)
def test_a_seed_does_the_same_alone_beside_others_and_again(algo, engine, controller):
    lam = _popsize(algo, engine, controller)
    together, fin_t = _run(_backend(_spec(algo, engine, "0-2", lam, controller)))
    alone, fin_a = _run(_backend(_spec(algo, engine, "2", lam, controller)))
    again, fin_g = _run(_backend(_spec(algo, engine, "2", lam, controller)))
    mine = _plain([r for r in together if r["seed"] == 2])
    assert len(mine) > 0 and _plain(alone) == _plain(again)
    np.testing.assert_array_equal(fin_a[2].final_params, fin_g[2].final_params)
    if engine == "torch" and _family(algo) == "offpolicy":  # GEMM updates: beside others the same to rounding
        assert_same_to_rounding(mine, _plain(alone))
        np.testing.assert_allclose(fin_t[2].final_params, fin_a[2].final_params, rtol=1e-4, atol=1e-5)
    else:
        assert mine == _plain(alone)
        np.testing.assert_array_equal(fin_t[2].final_params, fin_a[2].final_params)
    assert fin_t[2].env_steps == fin_a[2].env_steps and fin_t[2].extra.keys() == fin_a[2].extra.keys()
    # the other seeds did something else (the check can fail: seeds are not all alike)
    assert _plain([r for r in together if r["seed"] == 0]) != mine


@pytest.mark.parametrize("algo,engine,controller", ALL_CASES)
def test_a_checkpoint_through_a_file_resumes_to_the_uninterrupted_run(algo, engine, controller, tmp_path):
    lam = _popsize(algo, engine, controller)
    spec = _spec(algo, engine, "0-1", lam, controller)
    full, fin_full, n_events = _run(_backend(spec), count=True)
    first = _backend(spec)
    stop_after = n_events // 2 + 1  # in the middle: an off-policy run has been learning for a while (step 130 of 240)
    before, fin_before = _run(first, events=stop_after)
    assert not fin_before  # stopped in the middle
    states = first.checkpoint()
    assert sorted(states) == [0, 1]
    read = []
    for seed in (0, 1):  # through the real file format
        meta, arrays = states[seed]
        checkpoint.save(tmp_path / f"seed={seed}", meta, arrays)
        read.append(checkpoint.read(checkpoint.path_of(tmp_path / f"seed={seed}")))
    second = _backend(spec)
    second.restore(read)
    after, fin_after = _run(second)
    assert _plain(before + after) == _plain(full)
    assert sorted(fin_after) == [0, 1]
    for seed in (0, 1):
        np.testing.assert_array_equal(fin_after[seed].final_params, fin_full[seed].final_params)
        assert fin_after[seed].env_steps == fin_full[seed].env_steps


def test_the_registry_and_the_analysis_import_no_numerics():
    """The algorithms' entries and settings are plain data: naming, validating and reading configurations
    (the CLI's start, plot, report) imports neither torch nor numba nor pycma (each costs seconds)."""
    import subprocess
    import sys

    code = ("import sys\nfrom acvsdps.core import registry as algorithms\nfrom acvsdps.config import make_spec\nimport acvsdps.analysis\n"
            "specs = [make_spec(n) for n in algorithms.names()]\n"
            "print(len(specs), [m for m in ('torch', 'numba', 'cma') if m in sys.modules])")  # fmt: skip
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f"{len(algorithms.BUILTIN)} []", proc.stdout  # every built-in algorithm, no numerics


@pytest.mark.parametrize("algo, draw, per", [("ddpg", None, 0), ("td3", "noise", 1), ("sac", "eps", 2)])
def test_a_kernels_draws_and_indices_of_the_wrong_shape_are_refused_before_it_runs(algo, draw, per):
    """A numba kernel reads its arrays unchecked: the family's update checks the minibatch indices and each draw
    (``[L, n_updates * per * N * act_dim]``) first, so a short draw is an error, not numbers read past its end, and
    the learners' state is left as it was.  The right shapes run.  DDPG takes no draw: its indices are checked, and a
    draw given to it is refused."""
    agent = get_backend(algo)(make_spec(algo, seeds="0-1", budget=1000, batch_size=8))
    fill([agent])
    before = {k: v.copy() for k, v in agent.engine.state_arrays().items()}
    idx = agent.sample_indices(2)  # [2, 2 * 8]
    good = agent.draws(2 * 8)
    assert sorted(good) == ([] if draw is None else [draw])
    bad = []
    if draw is not None:
        assert good[draw].shape == (2, 2 * per * 8)
        bad = [
            (dict(idx=idx, draws={draw: good[draw][:, :-1]}), f"{draw} of shape \\(2, {2 * per * 8 - 1}\\)"),
            (dict(idx=idx, draws={draw: good[draw][:1]}), f"{draw} of shape \\(1, {2 * per * 8}\\)"),
            (dict(idx=idx, draws={}), "takes the draws"),
        ]
    extra = np.zeros((2, 16))
    bad += [
        (dict(idx=idx, draws={**good, "extra": extra}), "takes the draws"),
        (dict(idx=idx[:, :15], draws=good), "minibatch indices of shape \\(2, 15\\)"),
        (dict(idx=idx[:1], draws=good), "minibatch indices of shape \\(1, 16\\)"),
        (dict(idx=idx[:, :0], draws=good), "minibatch indices of shape \\(2, 0\\)"),
    ]
    for case, message in bad:
        with pytest.raises(ValueError, match=message):
            agent.engine.update(case["idx"], 2, **case["draws"])
        assert agent.updates == 0
        for k, v in agent.engine.state_arrays().items():
            assert np.array_equal(v, before[k]), k
    agent.engine.update(idx, 2, **good)
    assert agent.updates == 2 and any(not np.array_equal(v, before[k]) for k, v in agent.engine.state_arrays().items())
