"""Issue 21 part 2: ``acvsdps sweep --until-decided`` (acvsdps.studies.decided): seeds in rounds until decided.

The runs are tiny (CMA-ES of three sizes, 1 generation) and run in this process (the sweep's ``run_sweep``
replaced by ``train`` per job: the same runs, no worker processes); the decision of one comparison is forced at
look 2 (``decided._test``), the other is the real sequential test (all censored at these budgets: "no difference"
once both sides reach the cap).  The bad combinations are in tests/test_bad_input.py's catalogue.
"""

from __future__ import annotations

import json
import types

import pytest

from acvsdps import studies
from acvsdps.analysis import Options
from acvsdps.analysis.sequential import A_BETTER, NO_DIFFERENCE, UNDECIDED, Sequential
from acvsdps.cli import main
from acvsdps.report import render
from acvsdps.run import logs, runner
from acvsdps.run import sweep as sweep_mod
from acvsdps.studies import decided as D

X1, X4, CMA = "CMA-ES 3x3", "CMA-ES 4x4", "CMA-ES 5x5"
FORCED = f"{X4} vs {X1}"  # decided "A better" at look 2 by the patched test
REAL = f"{X1} vs {CMA}"
ARGS = ["sweep", "--quiet", "--algos", "cmaes", "--sizes", "3x3,4x4,5x5", "--generations", "1",
        "--seeds", "0-1", "--until-decided", "--seeds-step", "1", "--max-seeds", "4", "--compare", f"{X4}:{X1}", "--compare", f"{X1}:{CMA}"]


@pytest.fixture
def in_process(monkeypatch):
    """The sweep's jobs trained here, one ``train`` per job (complete seeds skipped, as the sweep does); every
    job's configuration and seeds are recorded in ``calls``; ``stop_at``: the call that raises KeyboardInterrupt."""
    state = types.SimpleNamespace(calls=[], stop_at=None)

    def run_sweep(specs, out, **kw):
        state.calls.append([(s.config_id(), tuple(s.seeds)) for s in specs])
        if state.stop_at == len(state.calls):
            raise KeyboardInterrupt
        for s in specs:
            runner.train(s, out=out, quiet=True)
        return [types.SimpleNamespace(state="done") for _ in specs]

    monkeypatch.setattr(sweep_mod, "run_sweep", run_sweep)
    real = D._test

    def forced(pair, a, b, plan, horizon):
        r = real(pair, a, b, plan, horizon)
        if pair.name == FORCED and len(r.looks) >= 2:
            return Sequential(A_BETTER, 2, r.looks[:2], r.test, r.alpha, r.n_max, r.spending, r.control)
        return r

    monkeypatch.setattr(D, "_test", forced)
    return state


def _seeds_on_disk(out, label_of):
    got = {}
    for m in logs.read_run_metas(out):
        if m["complete"]:
            got.setdefault(label_of[m["config_id"]], set()).add(int(m["seed"]))
    return got


def test_the_rounds_and_the_study_comparisons_of_a_grid():
    plan = D.Plan((0, 1, 2, 3, 4), 5, 12, ())
    assert plan.round_seeds() == [(0, 1, 2, 3, 4), (5, 6, 7, 8, 9), (10, 11)] and plan.n_rounds == 3
    assert D.Plan((3, 7), 4, 2, ()).round_seeds() == [(3, 7)]
    # the paper's grid: its claims' comparisons, each with its configurations and the smaller budget as horizon
    specs = studies.sweep_grid(studies.get("paper"), "0-4")
    plan = D.make_plan(specs, range(5), 30, 5, None)
    got = {p.name: (p.a, p.b, p.value, p.budget) for p in plan.pairs}
    assert plan.study == "paper2016" and len(got) == 7
    assert got["claim 1: DDPG faster"] == ("DDPG x1 5x5", "CMA-ES 5x5", "measure", 200_000)
    assert got["claim 3: x4 faster"] == ("DDPG x4 5x5", "DDPG x1 5x5", "measure", 200_000)
    assert got["claims 4 (b), 5 (a): CMA-ES 5x5 faster"] == ("CMA-ES 5x5", "CMA-ES 20x10", "measure", None)
    # a grid that holds only some of them: those
    small = D.make_plan(sweep_mod.expand_grid("ddpg,cmaes", "5x5", "0-4"), range(5), 10, 5, None)
    assert [p.name for p in small.pairs] == ["claim 1: DDPG faster", "claim 2: CMA-ES's best episode", "claim 6: DDPG generalises more"]
    # per claim: the most seeds its comparisons needed, "the cap" when that one was not rejected at the cap
    rec = {"results": [{"name": "x", "claims": [4], "decision": A_BETTER, "seeds_at_decision": [15, 15], "expect": A_BETTER},
                       {"name": "y", "claims": [4, 5], "decision": NO_DIFFERENCE, "seeds_at_decision": [30, 30], "expect": A_BETTER},
                       {"name": "z", "claims": [6], "decision": A_BETTER, "seeds_at_decision": [10, 10], "expect": A_BETTER},
                       {"name": "w", "claims": [6], "decision": UNDECIDED, "seeds_at_decision": None, "expect": A_BETTER}]}
    need = D.claims_needed(rec).set_index("claim")
    assert need.loc[4, "seeds per side needed"] == "30 (the cap: no difference)" and need.loc[4, "as the claim says"] == "no"
    assert need.loc[5, "seeds per side needed"] == "30 (the cap: no difference)"
    assert (need.loc[6, "seeds per side needed"], need.loc[6, "as the claim says"]) == ("not decided yet", "not yet")


def test_a_decided_comparison_stops_asking_for_seeds_and_an_interrupted_sweep_resumes(tmp_path, in_process, capsys):
    out = tmp_path / "runs"
    in_process.stop_at = 2  # interrupted in round 2, before its runs
    assert main([*ARGS, "--out", str(out)]) == 130
    first = json.loads((out / D.RECORD).read_text())
    assert first["state"] == "in progress" and [r["round"] for r in first["rounds"]] == [1]
    assert all(r["decision"] == UNDECIDED and len(r["looks"]) == 1 for r in first["results"])
    in_process.stop_at, in_process.calls = None, []
    assert main([*ARGS, "--out", str(out)]) == 0  # the same command goes on
    rec = json.loads((out / D.RECORD).read_text())
    label_of = {c: lab for r in rec["results"] for c, lab in ((r["cfg_a"], r["a"]), (r["cfg_b"], r["b"]))}
    # round 1's runs were there: asked for again, none trained again (train skips them); then seeds 2 and 3
    assert [[label_of[c] for c, _ in call] for call in in_process.calls] == [[X1, X4, CMA], [X1, X4, CMA], [X1, CMA]]  # in the grid's order
    assert [r["seeds"] for r in rec["rounds"]] == [[0, 1], [2], [3]]
    assert [r["configurations"] for r in rec["rounds"]] == [[X1, X4, CMA], [X1, X4, CMA], [X1, CMA]]
    by = {r["name"]: r for r in rec["results"]}
    assert (by[FORCED]["decision"], by[FORCED]["decided_at"], by[FORCED]["seeds_at_decision"], len(by[FORCED]["looks"])) == (A_BETTER, 2, [3, 3], 2)
    # the other one went on to the cap (4 seeds a side), where not rejected is "no difference"; the sweep stopped there
    assert (by[REAL]["decision"], by[REAL]["decided_at"], by[REAL]["seeds_at_decision"]) == (NO_DIFFERENCE, 3, [4, 4])
    assert by[REAL]["looks"][-1]["information"] == 1.0 and rec["state"] == "decided"
    assert _seeds_on_disk(out, label_of) == {X4: {0, 1, 2}, X1: {0, 1, 2, 3}, CMA: {0, 1, 2, 3}}
    # the decisions are recomputable from the runs alone: decide() on the folder gives the record's
    plan = D.make_plan(sweep_mod.expand_grid("cmaes", "3x3,4x4,5x5", "0-1", generations=1),
                       (0, 1), 4, 1, [f"{X4}:{X1}", f"{X1}:{CMA}"])
    assert plan.key() == {k: rec[k] for k in plan.key()}
    again = D.decide(D.load(out, set(label_of), Options()), plan, 3)
    assert json.loads(json.dumps(again)) == rec["results"]
    # the report's section says what the record says
    blocks = render._decided_blocks(out, Options())
    table = next(b[1] for b in blocks if b[0] == "table")
    rows = {r.comparison: r for r in table.itertuples()}
    assert (rows[FORCED].decision, rows[FORCED].looks, rows[FORCED].decided) == (A_BETTER, 2, "look 2, at 3 + 3 seeds")
    assert (rows[REAL].decision, rows[REAL].decided) == (NO_DIFFERENCE, "look 3, at 4 + 4 seeds")
    assert blocks[0] == ("h2", "Seeds added until decided") and "type-I error at most 0.05 over all looks" in blocks[1][1]
    # a rerun under another plan is refused, one line, before anything is touched
    before = (out / D.RECORD).read_bytes()
    capsys.readouterr()
    in_process.calls = []
    assert main([*[a if a != "4" else "6" for a in ARGS], "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "was made under another plan (max seeds 4 there, 6 now)" in err, err
    assert in_process.calls == [] and (out / D.RECORD).read_bytes() == before


def test_family_bonferroni_tests_each_of_the_m_comparisons_at_alpha_over_m(tmp_path, in_process, capsys):
    """``--family bonferroni``: each of the 2 comparisons spends alpha / 2 over its looks (the family-wise error rate
    at most alpha); the record and the report say so; a rerun under the other family is refused."""
    out = tmp_path / "runs"
    args = [*ARGS, "--family", "bonferroni", "--out", str(out)]
    assert main(args) == 0
    rec = json.loads((out / D.RECORD).read_text())
    assert rec["family"] == "bonferroni" and rec["alpha"] == 0.05
    by = {r["name"]: r for r in rec["results"]}
    assert by[REAL]["decision"] == NO_DIFFERENCE and by[REAL]["looks"][-1]["information"] == 1.0
    assert by[REAL]["looks"][-1]["planned"] == pytest.approx(0.025)  # all of alpha / m spent by the cap: not 0.05
    assert all(lk["spent"] <= 0.025 + 1e-12 for r in rec["results"] for lk in r["looks"])
    assert "at most 0.05 over the 2 comparisons (Bonferroni: 0.025 each)" in by[REAL]["control"]
    note = D.record_note(rec)
    assert "each of the 2 comparisons at alpha / 2 = 0.025 (--family bonferroni" in note
    assert "each comparison at alpha = 0.05" not in note
    # the same runs under --family none (the default) are another plan: refused, one line, nothing touched
    before = (out / D.RECORD).read_bytes()
    capsys.readouterr()
    in_process.calls = []
    assert main([*ARGS, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and 'family "bonferroni" there, "none" now' in err, err
    assert in_process.calls == [] and (out / D.RECORD).read_bytes() == before
    # and a plan made without the flag tests at alpha, as before
    plain = D.make_plan(sweep_mod.expand_grid("cmaes", "3x3,4x4,5x5", "0-1", generations=1), (0, 1), 4, 1, [f"{X4}:{X1}", f"{X1}:{CMA}"])
    assert (plain.family, plain.level) == ("none", 0.05) and D._family_text({"alpha": 0.05, "results": [{}, {}]}).startswith("each comparison at alpha = 0.05")
