"""``acvsdps sweep --until-decided``: seeds in rounds until every comparison is decided (issue 21 part 2; no torch).

The plan (:class:`Plan`, fixed before the first look): the first round is the ``--seeds`` given; round ``r >= 2``
holds the next ``--seeds-step`` seeds after the largest so far, up to ``--max-seeds`` per configuration.  The
comparisons (:class:`Pair`) are the study's (:attr:`acvsdps.studies.Study.decide`: each claim's comparisons of
configurations, :class:`Comparison`) or those named with ``--compare A:B``.  After each round every comparison
still undecided is tested by the group-sequential procedure of :mod:`acvsdps.analysis.sequential` on all its
looks (one look per round: a run's look is the round of its seed), each at ``alpha`` (the error rate per
comparison, as the report's claims are each tested at alpha; ``--family none``) or at ``alpha / m`` (``--family
bonferroni``: the family-wise error rate of the ``m`` comparisons at most alpha); a decided comparison asks for no more seeds, and
the next round runs only the configurations of comparisons still undecided, both sides the same seeds.  The
sweep ends when every comparison is decided (at the cap, both sides at ``--max-seeds``, each is).

Everything is recomputed from the runs: the rounds follow from the plan, the runs are deterministic, and which
configurations a round runs follows from the decisions before it, so the same command run again (after an
interruption) skips the complete runs and reaches the same decisions.  The record (:data:`RECORD`,
``until_decided.json`` in the runs folder) is rewritten after each round; ``acvsdps report`` reads it for its
section "Seeds added until decided".  A record made under another plan is refused (changing the cap or the
comparisons after a look would void the error control).
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from acvsdps.analysis.episodes import RUN_KEYS, Config, cfg_names, cfg_settings, configs_table, resolve, with_labels
from acvsdps.analysis.options import TEST_LONG, Options
from acvsdps.analysis.sequential import A_BETTER, B_BETTER, FAMILIES, NO_DIFFERENCE, UNDECIDED, family_level, family_test
from acvsdps.core.errors import ConfigError

#: The record's file name, in the runs folder.
RECORD = "until_decided.json"
RECORD_VERSION = 1
#: What a comparison compares per run: ``measure`` (the options' sample complexity, censored at the comparison's
#: horizon; smaller better), ``best`` (the shortest episode of all the run's logged episodes, claim 2), ``stability``
#: (the SD of the last quarter of its chosen episodes' lengths, claim 4), ``generalization`` (the share of the
#: start grid from which the final policy reaches the goal, claim 6; larger better).
VALUES = ("measure", "best", "stability", "generalization")
VALUE_TEXT = {"measure": "interactions until the chosen episodes stay at or under the threshold", "best": "best episode length",
              "stability": "long-run episode-length SD", "generalization": "share of the start grid reached"}  # fmt: skip
DEFAULT_MAX_SEEDS = 30
DEFAULT_STEP = 5


@dataclass(frozen=True)
class Comparison:
    """A comparison a study's claim rests on, as data: configuration ``a`` vs ``b`` on ``value`` (:data:`VALUES`);
    ``claims``: the claims that use it; ``expect``: the decision the claim says (``A better``, or ``no difference``
    for a claim of no significant difference); ``text``: what it compares, in words."""

    key: str
    a: Config
    b: Config
    value: str = "measure"
    claims: tuple[int, ...] = ()
    expect: str = A_BETTER
    text: str = ""


@dataclass(frozen=True)
class Pair:
    """A comparison of the sweep, its configurations found: labels ``a``, ``b`` (as the report writes them for
    the sweep's grid) and configuration ids ``cfg_a``, ``cfg_b``; ``budget``: the smaller of the two
    configurations' interaction budgets (None when neither has one: the horizon is then the first look's common
    horizon, the shorter of the two configurations' shortest round-1 runs)."""

    name: str
    a: str
    b: str
    cfg_a: str
    cfg_b: str
    value: str = "measure"
    claims: tuple[int, ...] = ()
    expect: str | None = None
    text: str = ""
    budget: int | None = None


@dataclass(frozen=True)
class Plan:
    """What ``--until-decided`` does, fixed before the first look (see the module docstring)."""

    first: tuple[int, ...]
    step: int
    max_seeds: int
    pairs: tuple[Pair, ...]
    study: str | None = None
    alpha: float = 0.05
    test: str = "mann-whitney"
    spending: str = "obrien-fleming"
    permutations: int = 2000
    labels: tuple[tuple[str, str], ...] = ()
    """``(config_id, label)`` of every configuration of the grid."""
    family: str = "none"
    """``none``: each comparison at ``alpha`` (its own error rate); ``bonferroni``: each at ``alpha / m`` over the
    ``m`` comparisons (the family-wise error rate at most ``alpha``)."""

    @property
    def level(self) -> float:
        """The alpha each comparison is tested at (:func:`acvsdps.analysis.sequential.family_level`)."""
        return family_level(self.alpha, len(self.pairs), self.family)

    @property
    def n_rounds(self) -> int:
        return 1 + max(0, math.ceil((self.max_seeds - len(self.first)) / self.step))

    def round_seeds(self) -> list[tuple[int, ...]]:
        """The seeds of each round: the first round's, then ``step`` more after the largest so far (the last
        round fewer, to ``max_seeds`` in all)."""
        out, n, nxt = [tuple(self.first)], len(self.first), max(self.first) + 1
        while n < self.max_seeds:
            k = min(self.step, self.max_seeds - n)
            out.append(tuple(range(nxt, nxt + k)))
            n, nxt = n + k, nxt + k
        return out

    def key(self) -> dict[str, Any]:
        """What a record must share with this plan for a rerun to go on with it."""
        return {"first_round": list(self.first), "seeds_step": self.step, "max_seeds": self.max_seeds, "alpha": self.alpha,
                "test": self.test, "spending": self.spending, "permutations": self.permutations, "family": self.family,
                "comparisons": [[p.name, p.cfg_a, p.cfg_b, p.value] for p in self.pairs]}  # fmt: skip


# -- the plan: labels of the grid, the comparisons, validation (before any work) --------------------------------
def grid_labels(specs: Sequence[Any]) -> dict[str, str]:
    """``{config_id: label}`` of the sweep's configurations, as the report labels them (:func:`with_labels`, over
    the grid alone: runs of other configurations in the same folder may add a ``[...]`` to a shared label)."""
    metas, rows = [], []
    for s in specs:
        cid = s.config_id()
        cfg = json.loads(json.dumps(s.config_dict(), default=str))
        metas.append({"config_id": cid, "config": cfg})
        rows.append({"algo": s.algo, "minibatches": s.minibatches, "size": s.size, "protocol": s.protocol, "env": s.env, "cfg": cid, "seed": 0})
    df = with_labels(pd.DataFrame(rows).drop_duplicates("cfg"), cfg_names(metas), cfg_settings(metas))
    return dict(zip(df["cfg"], df["label"]))


def _grid_configs(specs: Sequence[Any]) -> pd.DataFrame:
    metas = [{"config_id": s.config_id(), "config": json.loads(json.dumps(s.config_dict(), default=str))} for s in specs]
    rows = [{"algo": s.algo, "minibatches": s.minibatches, "size": s.size, "protocol": s.protocol, "env": s.env, "cfg": s.config_id(), "seed": 0}
            for s in specs]  # fmt: skip
    settings = cfg_settings(metas)
    df = with_labels(pd.DataFrame(rows).drop_duplicates("cfg"), cfg_names(metas), settings)
    return configs_table(df, settings)


def _budget(spec: Any) -> int | None:
    from acvsdps.core.registry import get

    return spec.budget if spec.budget is not None else get(spec.algo).default_budget


def _pair_budget(sa: Any, sb: Any) -> int | None:
    known = [b for b in (_budget(sa), _budget(sb)) if b is not None]
    return min(known) if known else None


def make_plan(specs: Sequence[Any], seeds: Iterable[int], max_seeds: int | None, step: int | None, compare: Sequence[str] | None,
              study: Any = None, family: str | None = None) -> Plan:  # fmt: skip
    """The plan of ``sweep --until-decided`` for the grid ``specs`` (one per configuration, every seed of the first
    round): ConfigError (one line) for a bad one.  ``compare``: ``A:B`` items, A and B labels of the grid; else
    the comparisons of ``study`` (or of the registered study whose comparisons the grid holds) whose two
    configurations the grid has."""
    from acvsdps import studies

    first = tuple(sorted(set(int(s) for s in seeds)))
    family = "none" if family is None else family
    if family not in FAMILIES:
        raise ConfigError(f"unknown --family {family!r}: choose one of {', '.join(FAMILIES)}")
    max_seeds = DEFAULT_MAX_SEEDS if max_seeds is None else int(max_seeds)
    step = DEFAULT_STEP if step is None else int(step)
    if step < 1:
        raise ConfigError(f"--seeds-step must be at least 1, got {step}")
    if max_seeds < 2:
        raise ConfigError(f"--max-seeds must be at least 2 (a comparison needs 2 runs a side), got {max_seeds}")
    if max_seeds < len(first):
        raise ConfigError(f"--max-seeds {max_seeds} is smaller than the first round: --seeds gives {len(first)} seeds")
    labels = grid_labels(specs)
    by_cfg = {s.config_id(): s for s in specs}
    by_label = {lab: cid for cid, lab in labels.items()}
    pairs: list[Pair] = []
    if compare:
        for item in compare:
            a, sep, b = item.partition(":")
            a, b = a.strip(), b.strip()
            if not sep or not a or not b:
                raise ConfigError(f"malformed --compare {item!r}: give A:B, two configuration labels, e.g. 'DDPG x1 5x5:CMA-ES 5x5'")
            for lab in (a, b):
                if lab not in by_label:
                    raise ConfigError(f"--compare {item!r}: {lab!r} is not a configuration of the grid (its labels: {', '.join(labels.values())})")
            if a == b:
                raise ConfigError(f"--compare {item!r} compares a configuration with itself")
            name = f"{a} vs {b}"
            if any(p.name == name for p in pairs):
                raise ConfigError(f"--compare {item!r} is given twice")
            ca, cb = by_label[a], by_label[b]
            pairs.append(Pair(name, a, b, ca, cb, "measure", text=VALUE_TEXT["measure"], budget=_pair_budget(by_cfg[ca], by_cfg[cb])))
        chosen = None
    else:
        configs = _grid_configs(specs)
        o = Options()
        candidates = [study] if study is not None else [s for s in studies.registered() if s.decide]
        chosen, found = None, []
        for s in candidates:
            found = []
            for c in s.decide:
                la, _ = resolve(configs, c.a, o.protocol, o.env)
                lb, _ = resolve(configs, c.b, o.protocol, o.env)
                if la is not None and lb is not None:
                    found.append((c, la, lb))
            if found:
                chosen = s
                break
        if chosen is None:
            what = f"the {study.name} study names no comparison whose configurations" if study is not None else "no study's claims compare configurations that"
            raise ConfigError(f"--until-decided: {what} the grid holds: name the comparisons with --compare A:B (the grid's labels: "
                              f"{', '.join(labels.values())})")
        for c, la, lb in found:
            ca, cb = by_label[la], by_label[lb]
            pairs.append(Pair(c.key, la, lb, ca, cb, c.value, c.claims, c.expect, c.text or VALUE_TEXT[c.value], _pair_budget(by_cfg[ca], by_cfg[cb])))
    return Plan(first, step, max_seeds, tuple(pairs), chosen.name if chosen is not None else None, labels=tuple(labels.items()), family=family)


def read_record(folder: str | Path) -> dict[str, Any] | None:
    """The record of ``folder`` (:data:`RECORD`), or None when there is none; ConfigError (one line) when it is damaged."""
    p = Path(folder) / RECORD
    if not p.is_file():
        return None
    try:
        rec = json.loads(p.read_text())
    except (OSError, ValueError) as e:
        raise ConfigError(f"damaged {RECORD} {str(p)!r}: {' '.join(str(e).split())[:120]}") from None
    if not isinstance(rec, dict) or rec.get("version") != RECORD_VERSION or not isinstance(rec.get("comparisons"), list):
        raise ConfigError(f"{str(p)!r} is not an until-decided record of version {RECORD_VERSION}")
    return rec


def check_record(out: str | Path, plan: Plan) -> None:
    """Refuse (one line) to go on in ``out`` under another plan than its record's: the error control holds for a
    plan fixed before the first look."""
    rec = read_record(out)
    if rec is None:
        return
    old = {k: rec.get(k) for k in plan.key()}
    new = json.loads(json.dumps(plan.key()))
    diff = [k for k in new if old.get(k) != new[k]]
    if diff:
        shown = "; ".join(f"{k.replace('_', ' ')} {_short(old.get(k))} there, {_short(new[k])} now" for k in diff[:2])
        raise ConfigError(f"{str(Path(out) / RECORD)!r} was made under another plan ({shown}): rerun with its options "
                          "(changing the plan after a look voids the error control), or use another --out")


def _short(x: Any) -> str:
    t = json.dumps(x)
    return t if len(t) <= 60 else t[:57] + "..."


# -- the values each comparison tests ----------------------------------------------------------------------------
@dataclass
class _Data:
    sc: pd.DataFrame
    episodes: pd.DataFrame
    metas: list[dict[str, Any]]
    options: Options
    _cache: dict[str, pd.Series] = dataclasses.field(default_factory=dict)


def load(out: str | Path, cfgs: set[str], options: Options) -> _Data:
    """The runs of configurations ``cfgs`` in ``out``: labelled episodes, their sample complexity, their metas."""
    from acvsdps.analysis.complexity import sample_complexity
    from acvsdps.analysis.runs import load_runs
    from acvsdps.analysis.success import success_rules

    df, metas = load_runs(out)
    df = df[df["cfg"].astype(str).isin(cfgs)]
    metas = [m for m in metas if str(m.get("config_id")) in cfgs and m.get("complete")]
    df = with_labels(df, cfg_names(metas), cfg_settings(metas))
    sc = sample_complexity(df, options.episodes, options.stay, success_rules(df["env"].unique(), options))
    return _Data(sc[sc["n_episodes"] > 0], df, metas, options)


def _per_run(d: _Data, value: str) -> pd.Series:
    """Per run (indexed by the run keys): the value a comparison on ``value`` tests, smaller better."""
    if value in d._cache:
        return d._cache[value]
    if value == "best":
        s = d.episodes.groupby(list(RUN_KEYS))["length"].min().astype(float)
    elif value == "stability":
        from acvsdps.analysis.outcomes import stability

        s = stability(d.episodes, d.options.episodes)
    elif value == "generalization":
        from acvsdps.analysis.generalization import policy_generalization

        g = policy_generalization(d.metas)
        s = -g.set_index(list(RUN_KEYS))["success_frac"].astype(float)  # larger is better: negated
    else:
        raise ValueError(f"unknown value {value!r}")
    d._cache[value] = s
    return s


def _side(d: _Data, pair: Pair, cfg: str, look_of: dict[int, int], horizon: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    runs = d.sc[(d.sc["cfg"].astype(str) == cfg) & d.sc["seed"].isin(list(look_of))].sort_values("seed")
    looks = runs["seed"].map(look_of).to_numpy(int)
    if pair.value == "measure":
        m = d.options.measure
        return runs[m].to_numpy(float), runs[f"{m}_observed"].to_numpy(bool), looks
    v = _per_run(d, pair.value).reindex(pd.MultiIndex.from_frame(runs[list(RUN_KEYS)])).to_numpy(float)
    keep = ~np.isnan(v)
    return v[keep], np.ones(int(keep.sum()), bool), looks[keep]


def horizon_of(d: _Data, pair: Pair, first_round: Iterable[int]) -> float:
    """The pair's horizon, fixed before the first look: the smaller interaction budget, else the shorter of the two
    configurations' shortest round-1 runs (+inf for the values that are no time)."""
    if pair.value != "measure":
        return math.inf
    if pair.budget is not None:
        return float(pair.budget)
    r1 = d.sc[d.sc["cfg"].astype(str).isin([pair.cfg_a, pair.cfg_b]) & d.sc["seed"].isin(list(first_round))]
    return float(r1["end"].min()) if len(r1) else math.inf


def _test(pair: Pair, a: tuple, b: tuple, plan: Plan, horizon: float) -> Any:
    """The sequential test of one comparison on its sides (:func:`acvsdps.analysis.sequential.sequential_test`)."""
    return family_test(a, b, plan.max_seeds, len(plan.pairs), plan.family, plan.alpha, test=plan.test, spending=plan.spending,
                       permutations=plan.permutations, horizon=horizon)  # fmt: skip


def decide(d: _Data, plan: Plan, n_looks: int) -> list[dict[str, Any]]:
    """Every comparison of ``plan`` tested on the runs of rounds ``1..n_looks`` in ``d``: one dict each, as the
    record holds it."""
    rounds = plan.round_seeds()[:n_looks]
    look_of = {s: k for k, seeds in enumerate(rounds, 1) for s in seeds}
    out = []
    for pair in plan.pairs:
        h = horizon_of(d, pair, plan.first)
        a, b = _side(d, pair, pair.cfg_a, look_of, h), _side(d, pair, pair.cfg_b, look_of, h)
        r = _test(pair, a, b, plan, h)
        at = r.looks[r.decided_at - 1] if r.decided_at else None
        out.append({
            "name": pair.name, "a": pair.a, "b": pair.b, "cfg_a": pair.cfg_a, "cfg_b": pair.cfg_b, "value": pair.value, "text": pair.text,
            "claims": list(pair.claims), "expect": pair.expect, "horizon": None if math.isinf(h) else h,
            "decision": r.decision, "decided_at": r.decided_at, "seeds_at_decision": [at.n_a, at.n_b] if at else None,
            "control": r.control,
            "looks": [{"look": lk.look, "n_a": lk.n_a, "n_b": lk.n_b, "information": lk.information, "planned": lk.planned,
                       "spent": lk.spent, "threshold": _num(lk.threshold), "nominal": lk.nominal, "z": _num(lk.z), "p": _num(lk.p),
                       "crossed": lk.crossed, "permutations": lk.permutations, "exact": lk.exact} for lk in r.looks],
        })  # fmt: skip
    return out


def _num(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


# -- the loop -----------------------------------------------------------------------------------------------------
def until_decided(specs: Sequence[Any], out: str | Path, plan: Plan, run: Callable[[list[Any]], bool], command: str = "",
                  options: Options | None = None, say: Callable[[str], None] | None = None) -> dict[str, Any]:  # fmt: skip
    """Run ``plan`` on the grid ``specs`` into ``out``: each round, ``run(specs)`` (the sweep's: complete runs are
    skipped; False when a job failed: the loop stops there) on the configurations of the comparisons still
    undecided, each with every seed so far; then every comparison is tested again on all its looks and the
    record written.  Returns the record."""
    o = options or Options()
    spec_of = {s.config_id(): s for s in specs}
    cfgs = {c for p in plan.pairs for c in (p.cfg_a, p.cfg_b)}
    rounds = plan.round_seeds()
    so_far: list[int] = []
    record: dict[str, Any] = {}
    history: list[dict[str, Any]] = []
    comparisons: list[dict[str, Any]] = []
    for k, seeds in enumerate(rounds, 1):
        so_far += list(seeds)
        # the first round runs the whole grid; a later one the configurations of the comparisons still undecided
        open_ = {c for p, r in zip(plan.pairs, comparisons) if r["decision"] == UNDECIDED for c in (p.cfg_a, p.cfg_b)}
        need = [c for c in spec_of if k == 1 or c in open_]  # in the grid's order
        if not need:
            break
        history.append({"round": k, "seeds": list(seeds), "configurations": [plan_label(plan, c) for c in need]})
        if not run([spec_of[c].with_seeds(so_far) for c in need]):
            record = _record(plan, history, comparisons, "stopped: a job failed", command, o)
            _write(out, record)
            return record
        comparisons = decide(load(out, cfgs, o), plan, k)
        state = "decided" if all(r["decision"] != UNDECIDED for r in comparisons) else "in progress"
        record = _record(plan, history, comparisons, state, command, o)
        _write(out, record)
        if say is not None:
            told = ", ".join(f"{r['name']}: {r['decision']}" for r in comparisons)
            say(f"until decided: look {k} ({len(so_far)} seeds): {told}")
        if state == "decided":
            break
    return record


def plan_label(plan: Plan, cfg: str) -> str:
    """The label of configuration ``cfg`` (its id when no comparison of the plan has it)."""
    return dict(plan.labels).get(cfg, cfg)


def _record(plan: Plan, history: list, comparisons: list, state: str, command: str, o: Options) -> dict[str, Any]:
    return {"version": RECORD_VERSION, **plan.key(), "study": plan.study, "state": state, "command": command,
            "test_text": TEST_LONG[plan.test],
            "options": {"measure": o.measure, "episodes": o.episodes, "threshold": o.stay.threshold, "stay_window": o.stay.stay_window,
                        "stay_frac": o.stay.stay_frac, "min_after": o.stay.min_after},
            "rounds": history, "results": comparisons}  # fmt: skip


def _write(out: str | Path, record: dict[str, Any]) -> None:
    from acvsdps.run.logs import atomic_write_bytes

    atomic_write_bytes(Path(out) / RECORD, (json.dumps(record, indent=1) + "\n").encode())


# -- the report's section ------------------------------------------------------------------------------------------
def record_table(rec: dict[str, Any]) -> pd.DataFrame:
    """One row per comparison of a record: what, its looks, its decision, when, and whether it is what the claim says."""
    rows = []
    for r in rec.get("results") or []:
        looks = r.get("looks") or []
        last = looks[-1] if looks else {}
        if r["decision"] == UNDECIDED:
            when = f"not yet ({last.get('n_a', 0)} + {last.get('n_b', 0)} seeds so far)"
        else:
            n = r.get("seeds_at_decision") or [0, 0]
            when = f"look {r['decided_at']}, at {n[0]} + {n[1]} seeds"
        lk = looks[r["decided_at"] - 1] if r.get("decided_at") else last
        stat = (f"Z={lk['z']:.2f}, boundary {lk['threshold']:.2f}" if lk.get("z") is not None and lk.get("threshold") is not None
                else (f"Z={lk['z']:.2f}, no boundary yet" if lk.get("z") is not None else "-"))
        stat += f"; alpha spent {lk.get('spent', 0):.4f} of {lk.get('planned', 0):.4f} planned" if lk else ""
        expect = r.get("expect")
        agrees = ("-" if not expect else "not yet" if r["decision"] == UNDECIDED else "yes" if r["decision"] == expect else "no")
        hz = r.get("horizon")
        what = r.get("text", "") + (f", censored at {hz:,.0f}" if hz is not None else "")
        rows.append({"comparison": r["name"], "claims": ", ".join(str(c) for c in r.get("claims") or []) or "-", "A": r["a"], "B": r["b"],
                     "compares": what, "looks": len(looks), "decision": r["decision"], "decided": when,
                     "statistic at the decision": stat, "the claim says": expect or "-", "agrees": agrees})  # fmt: skip
    return pd.DataFrame(rows)


def claims_needed(rec: dict[str, Any]) -> pd.DataFrame:
    """Per claim of a record's comparisons: the seeds per side it needed (the most its comparisons needed to be
    decided; 'not decided' when one is not)."""
    per: dict[int, list[dict[str, Any]]] = {}
    for r in rec.get("results") or []:
        for c in r.get("claims") or []:
            per.setdefault(int(c), []).append(r)
    rows = []
    for c in sorted(per):
        rs = per[c]
        open_ = [r for r in rs if r["decision"] == UNDECIDED]
        n = max(max(r["seeds_at_decision"] or [0]) for r in rs if r["decision"] != UNDECIDED) if len(open_) < len(rs) else None
        cap = any(r["decision"] == NO_DIFFERENCE and max(r["seeds_at_decision"] or [0]) == n for r in rs)
        rows.append({"claim": c, "comparisons": "; ".join(f"{r['name']}: {r['decision']}" for r in rs),
                     "seeds per side needed": "not decided yet" if open_ else f"{n}" + (" (the cap: no difference)" if cap else ""),
                     "as the claim says": "not yet" if open_ else ("yes" if all(r["decision"] == r.get("expect") for r in rs) else "no")})
    return pd.DataFrame(rows)


def record_note(rec: dict[str, Any]) -> str:
    """What the record's plan was and what it controls, in words."""
    rounds = rec.get("rounds") or []
    first = rec.get("first_round") or []
    ctl = next((r["control"] for r in rec.get("results") or [] if r.get("control")), "")
    state = {"decided": "every comparison is decided", "in progress": "not every comparison is decided yet (an interrupted sweep: "
             "the same command goes on)"}.get(rec.get("state", ""), rec.get("state", ""))  # fmt: skip
    return (f"Seeds added in rounds until each comparison was decided (acvsdps sweep --until-decided): the first round "
            f"{len(first)} seeds ({_seeds(first)}), then {rec.get('seeds_step')} more per round to every configuration of a comparison "
            f"still undecided, at most {rec.get('max_seeds')} per configuration; {len(rounds)} round(s) run, {state}. "
            f"After each round every undecided comparison was tested on all its looks (one per round); a decided comparison "
            f"asks for no more seeds, and its decision is final. Error control: {ctl}; {_family_text(rec)}. 'A better': A needs fewer interactions (or has the "
            f"better value); 'no difference': not rejected with both sides at the cap. Sample complexity: the options' "
            f"{(rec.get('options') or {}).get('measure', 'stay')} measure, censored at each comparison's horizon, fixed before the "
            f"first look (the smaller interaction budget, else the shorter of the two configurations' shortest round-1 runs). "
            f"The record: {RECORD} in the runs folder.")


def _family_text(rec: dict[str, Any]) -> str:
    """How the comparisons share alpha, in words (a record before ``--family`` says ``none``)."""
    m = len(rec.get("comparisons") or rec.get("results") or [])
    if rec.get("family", "none") == "bonferroni":
        return (f"each of the {m} comparisons at alpha / {m} = {family_level(rec.get('alpha', 0.05), m, 'bonferroni'):.3g} (--family bonferroni: "
                f"the probability that any of them decides wrongly under its null is at most alpha = {rec.get('alpha')})")
    return f"each comparison at alpha = {rec.get('alpha')} (the error rate per comparison, as each claim is tested at alpha; --family none)"


def _seeds(seeds: Sequence[int]) -> str:
    s = list(seeds)
    if s and s == list(range(s[0], s[0] + len(s))):
        return f"{s[0]}-{s[-1]}" if len(s) > 1 else str(s[0])
    return ",".join(map(str, s))


__all__ = ["A_BETTER", "B_BETTER", "NO_DIFFERENCE", "UNDECIDED", "Comparison", "Pair", "Plan", "RECORD", "check_record", "claims_needed",
           "decide", "grid_labels", "load", "make_plan", "read_record", "record_note", "record_table", "until_decided"]
