"""The comparison (``acvsdps bench``): acvsdps's interactions/s beside its peer's on each configuration
of the paper's grid, each side in its own single-threaded subprocess (:func:`run_bench`), the table
and the JSON."""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import statistics
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from acvsdps.bench import child  # child.run_child is read at each call: the one name to replace in tests
from acvsdps.bench.child import ChildResult
from acvsdps.bench.output import check_json_path, default_console, fmt
from acvsdps.core.errors import ConfigError

JSON_KEYS = ("name", "acvsdps_steps_per_s", "peer", "peer_steps_per_s", "ratio", "peak_rss_mib")

SB3_PEER = "SB3 DDPG"
PYCMA_PEER = "pycma + Python loop"
#: the peer of each algorithm's rows (:mod:`acvsdps.bench.peers`)
PEERS: dict[str, str] = {
    "ddpg": SB3_PEER,
    "cmaes": PYCMA_PEER,
    "td3": "SB3 TD3",
    "sac": "SB3 SAC",
    "ars": "sb3-contrib ARS",
    "sepcmaes": "pycma diagonal + Python loop",
    "cem": "NumPy CEM + Python loop",
    "openaies": "NumPy OpenAI-ES + Python loop",
}
#: The bench's only change to an algorithm's defaults, made on both sides: TD3's updates start after 100
#: samples (SB3's ``learning_starts``, DDPG's and SAC's here) instead of after its paper's 10,000 random
#: steps, which would leave acvsdps's timed runs half (full) or wholly (quick) without an update.
BENCH_SETTINGS: dict[str, dict[str, Any]] = {"td3": {"learning_starts": 100, "random_steps": 100}}


# ----------------------------------------------------------------------------------------------------
# what is measured
# ----------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class BenchConfig:
    """One row of the comparison: a configuration of the paper's grid."""

    name: str
    algo: str
    size: str
    minibatches: int  # 0 for the searches (CMA-ES, ARS, ...)
    target: float
    """The speed-up over the peer this configuration is judged on (reported, never asserted)."""


CONFIGS: tuple[BenchConfig, ...] = (
    BenchConfig("ddpg-5x5-x1", "ddpg", "5x5", 1, 40.0),
    BenchConfig("ddpg-5x5-x4", "ddpg", "5x5", 4, 40.0),
    BenchConfig("ddpg-20x10-x1", "ddpg", "20x10", 1, 40.0),
    BenchConfig("ddpg-20x10-x4", "ddpg", "20x10", 4, 40.0),
    BenchConfig("cmaes-5x5", "cmaes", "5x5", 0, 30.0),
    BenchConfig("cmaes-20x10", "cmaes", "20x10", 0, 30.0),
    # the successors (issue 19): one row each, the paper's 5x5 controller
    BenchConfig("td3-5x5-x1", "td3", "5x5", 1, 40.0),
    BenchConfig("sac-5x5-x1", "sac", "5x5", 1, 30.0),
    BenchConfig("ars-5x5", "ars", "5x5", 0, 10.0),
    BenchConfig("sepcmaes-5x5", "sepcmaes", "5x5", 0, 10.0),
    BenchConfig("cem-5x5", "cem", "5x5", 0, 10.0),
    BenchConfig("openaies-5x5", "openaies", "5x5", 0, 10.0),
)


@dataclass(frozen=True)
class Budgets:
    """How long each measurement runs."""

    ddpg_seeds: int
    """acvsdps DDPG, TD3 and SAC: seeds in one job."""
    ddpg_budget: int
    """acvsdps DDPG, TD3 and SAC: counted interactions per seed (each seed ends at the first episode end at or after it)."""
    cmaes_seeds: int
    """acvsdps CMA-ES, sep-CMA-ES, CEM, OpenAI-ES and ARS: seeds in one job."""
    cmaes_generations: int
    """acvsdps CMA-ES, sep-CMA-ES, CEM and OpenAI-ES: generations."""
    sb3_warmup: int
    """SB3: steps before the timed part (construction, ``learning_starts`` random steps, first updates)."""
    sb3_steps: tuple[int, int]
    """SB3 (DDPG, TD3, SAC): timed steps with 1 and with 4 gradient steps per environment step."""
    pycma_generations: int
    """The loop peers (pycma for CMA-ES and sep-CMA-ES, NumPy CEM and OpenAI-ES): generations timed."""
    ars_generations: int
    """acvsdps ARS: generations (2 candidates each with its default single direction)."""
    ars_steps: int
    """sb3-contrib ARS: interactions timed after one warm-up iteration (it stops at the first iteration end at or after them)."""

    def scaled(self, f: float) -> Budgets:
        """Every budget times ``f`` (at least one generation / interaction; below 0.1 also fewer seeds,
        at least 2; SB3's warm-up still past its ``learning_starts``).  For tests."""
        if f == 1.0:
            return self
        seeds = lambda k: max(2, min(k, round(k * 10 * f)))  # noqa: E731
        return dataclasses.replace(
            self,
            ddpg_seeds=seeds(self.ddpg_seeds),
            cmaes_seeds=seeds(self.cmaes_seeds),
            sb3_warmup=max(110, min(self.sb3_warmup, round(self.sb3_warmup * f))),
            ddpg_budget=max(1, round(self.ddpg_budget * f)),
            cmaes_generations=max(1, round(self.cmaes_generations * f)),
            sb3_steps=tuple(max(20, round(s * f)) for s in self.sb3_steps),  # type: ignore[arg-type]
            pycma_generations=max(1, round(self.pycma_generations * f)),
            ars_generations=max(1, round(self.ars_generations * f)),
            ars_steps=max(1, round(self.ars_steps * f)),
        )

    def describe(self, algos: set[str] | None = None) -> list[str]:
        """The budgets, one line per side; ``algos``: only the lines of these algorithms' rows (None: all)."""
        on = lambda *names: algos is None or bool(algos & set(names))  # noqa: E731
        offp = ", ".join(d for a, d in (("ddpg", "DDPG"), ("td3", "TD3"), ("sac", "SAC")) if on(a))
        search = ", ".join(d for a, d in (("cmaes", "CMA-ES"), ("sepcmaes", "sep-CMA-ES"), ("cem", "CEM"), ("openaies", "OpenAI-ES")) if on(a))
        loops = ", ".join(a for a, k in (("pycma", "cmaes"), ("pycma diagonal", "sepcmaes"), ("NumPy CEM", "cem"), ("NumPy OpenAI-ES", "openaies")) if on(k))
        lines = []
        if offp:
            lines += [
                f"acvsdps {offp}: {self.ddpg_seeds} seeds in one job, {self.ddpg_budget:,} interactions per seed "
                "(to the first episode end after it); whole train() call timed (job set-up and log writing included)",
                f"SB3 {offp}: 1 learner, {self.sb3_steps[0]:,} (x1) / {self.sb3_steps[1]:,} (x4) steps timed after a "
                f"{self.sb3_warmup}-step warm-up (construction and learning_starts excluded)",
            ]
        if search:
            lines.append(f"acvsdps {search}: {self.cmaes_seeds} seeds in one job, {self.cmaes_generations} generation(s); whole train() call timed")
        if on("ars"):
            lines += [
                f"acvsdps ARS: {self.cmaes_seeds} seeds in one job, {self.ars_generations} generation(s); whole train() call timed",
                f"sb3-contrib ARS: 1 run, {self.ars_steps:,} interactions timed (to the iteration end) after one warm-up iteration, "
                "every candidate step counted",
            ]
        if loops:
            lines.append(f"{loops}: 1 run, {self.pycma_generations} generation(s) timed (construction excluded), every candidate step counted")
        return lines


QUICK = Budgets(ddpg_seeds=10, ddpg_budget=2_000, cmaes_seeds=10, cmaes_generations=20, sb3_warmup=200, sb3_steps=(1_000, 400), pycma_generations=3,
                ars_generations=100, ars_steps=10_000)  # fmt: skip
FULL = Budgets(ddpg_seeds=10, ddpg_budget=20_000, cmaes_seeds=10, cmaes_generations=200, sb3_warmup=200, sb3_steps=(5_000, 2_000), pycma_generations=10,
               ars_generations=1_000, ars_steps=50_000)  # fmt: skip

#: seconds a comparison child may run before it is stopped and reported as failed
CHILD_TIMEOUT = {"quick": 600.0, "full": 3600.0}


def select_configs(only: str | None) -> list[BenchConfig]:
    """The configurations named in ``only`` (a comma list of names or prefixes such as ``ddpg`` or
    ``cmaes-5x5``), all of them for ``None``."""
    if only is None:
        return list(CONFIGS)
    items = [x.strip() for x in only.split(",") if x.strip()]
    if not items:
        raise ConfigError("--only is empty")
    chosen: list[BenchConfig] = []
    for it in items:
        hits = [c for c in CONFIGS if c.name == it or c.name.startswith(it + "-") or c.name.startswith(it)]
        if not hits:
            names = ", ".join(c.name for c in CONFIGS)
            raise ConfigError(f"unknown configuration {it!r} in --only: choose from {names} (or a prefix: ddpg, td3, cmaes, ddpg-5x5)")
        chosen += [c for c in hits if c not in chosen]
    return [c for c in CONFIGS if c in chosen]


#: the algorithms whose peer is Stable-Baselines3's (ARS's: sb3-contrib's, on top of it)
SB3_ALGOS = frozenset({"ddpg", "td3", "sac", "ars"})


def check_extra(configs: list[BenchConfig]) -> None:
    """Raise a one-line :class:`ConfigError` if the optional extra ``bench`` is not installed."""
    algos = {c.algo for c in configs}
    need = ["gymnasium"] + (["stable_baselines3"] if algos & SB3_ALGOS else []) + (["sb3_contrib"] if "ars" in algos else [])
    missing = [m for m in need if _find_spec(m) is None]
    if missing:
        names = ", ".join(m.replace("_", "-") for m in missing)
        raise ConfigError(f"acvsdps bench needs the optional extra 'bench' ({names} not installed): pip install 'acvsdps[bench]'")


def _find_spec(name: str):
    try:
        return importlib.util.find_spec(name)
    except (ImportError, ValueError):
        return None


def tasks(cfg: BenchConfig, b: Budgets) -> tuple[dict[str, Any], dict[str, Any]]:
    """The acvsdps task and the peer task of one configuration (JSON-able, run by :func:`child_main`)."""
    if cfg.algo == "ddpg":
        acv = {"kind": "acvsdps", "algo": "ddpg", "size": cfg.size, "minibatches": cfg.minibatches, "seeds": b.ddpg_seeds, "budget": b.ddpg_budget}
        steps = b.sb3_steps[0] if cfg.minibatches == 1 else b.sb3_steps[1]
        peer = {"kind": "sb3", "size": cfg.size, "minibatches": cfg.minibatches, "steps": steps, "warmup": b.sb3_warmup}
    elif cfg.algo == "cmaes":
        acv = {"kind": "acvsdps", "algo": "cmaes", "size": cfg.size, "seeds": b.cmaes_seeds, "generations": b.cmaes_generations}
        peer = {"kind": "pycma", "size": cfg.size, "generations": b.pycma_generations}
    else:
        return _successor_tasks(cfg, b)
    return acv, peer


def bench_spec(cfg: BenchConfig):
    """The acvsdps :class:`acvsdps.config.TrainSpec` of a successor's row (one seed): the algorithm's paper-protocol
    defaults from its registry entry, with the row's ``minibatches`` (TD3, SAC) and :data:`BENCH_SETTINGS`.
    Returns ``(overrides, spec)``: what acvsdps's side is given, and the settings both sides run."""
    from acvsdps.config import make_spec

    over = dict(BENCH_SETTINGS.get(cfg.algo, {}))
    if cfg.algo in ("td3", "sac"):
        over["minibatches"] = cfg.minibatches
    return over, make_spec(cfg.algo, size=cfg.size, **over)


def _jsonable(settings: Any) -> dict[str, Any]:
    return json.loads(json.dumps(dataclasses.asdict(settings)))


def _successor_tasks(cfg: BenchConfig, b: Budgets) -> tuple[dict[str, Any], dict[str, Any]]:
    """TD3, SAC, ARS, sep-CMA-ES, CEM and OpenAI-ES: the peer is given the settings acvsdps's side runs with
    (:func:`bench_spec`), the population resolved to the number acvsdps uses."""
    from acvsdps.algos.openaies.settings import default_openaies_popsize
    from acvsdps.algos.pycma_strategy import default_popsize

    over, spec = bench_spec(cfg)
    s, n = _jsonable(spec.settings), spec.n_params
    s.pop("generations", None)  # the peer's own budget says how long it runs
    acv: dict[str, Any] = {"kind": "acvsdps", "algo": cfg.algo, "size": cfg.size}
    if cfg.algo in ("td3", "sac"):
        acv.update(seeds=b.ddpg_seeds, budget=b.ddpg_budget)
        steps = b.sb3_steps[0] if cfg.minibatches == 1 else b.sb3_steps[1]
        peer = {"kind": f"sb3_{cfg.algo}", "size": cfg.size, "steps": steps, "warmup": b.sb3_warmup, "settings": s}
    elif cfg.algo == "ars":
        acv.update(seeds=b.cmaes_seeds, generations=b.ars_generations)
        peer = {"kind": "sb3_ars", "size": cfg.size, "steps": b.ars_steps, "settings": s}
    else:
        acv.update(seeds=b.cmaes_seeds, generations=b.cmaes_generations)
        if cfg.algo == "sepcmaes":
            keep = ("sigma0", "fitness", "gamma", "episodes_per_candidate")
            s = {"diagonal": True, "popsize": s["popsize"] or default_popsize(n), **{k: s[k] for k in keep}}
            peer = {"kind": "pycma", "size": cfg.size, "generations": b.pycma_generations, "settings": s}
        else:
            if cfg.algo == "openaies":
                s["popsize"] = s["popsize"] or default_openaies_popsize(n)
            peer = {"kind": f"{cfg.algo}_loop", "size": cfg.size, "generations": b.pycma_generations, "settings": s}
    if over:
        acv["settings"] = over
    return acv, peer



# ----------------------------------------------------------------------------------------------------
# the comparison
# ----------------------------------------------------------------------------------------------------


@dataclass
class Row:
    cfg: BenchConfig
    peer: str
    acv: list[ChildResult] = dataclasses.field(default_factory=list)
    peer_runs: list[ChildResult] = dataclasses.field(default_factory=list)

    @staticmethod
    def _rates(runs: list[ChildResult]) -> list[float]:
        return [r.result["steps"] / r.result["wall_s"] for r in runs if r.ok and r.result.get("wall_s")]

    @property
    def acv_rate(self) -> float | None:
        x = self._rates(self.acv)
        return statistics.median(x) if x else None

    @property
    def peer_rate(self) -> float | None:
        x = self._rates(self.peer_runs)
        return statistics.median(x) if x else None

    @property
    def ratio(self) -> float | None:
        a, p = self.acv_rate, self.peer_rate
        return a / p if a is not None and p else None

    @staticmethod
    def _rss(runs: list[ChildResult]) -> float | None:
        x = [r.peak_rss_mib for r in runs if r.ok]
        return max(x) if x else None

    @property
    def acv_rss(self) -> float | None:
        return self._rss(self.acv)

    @property
    def peer_rss(self) -> float | None:
        return self._rss(self.peer_runs)

    def errors(self) -> list[str]:
        return [f"{who}: {r.error}" for who, runs in (("acvsdps", self.acv), (self.peer, self.peer_runs)) for r in runs if not r.ok]

    def as_json(self) -> dict[str, Any]:
        def rnd(x: float | None, k: int = 1) -> float | None:
            return None if x is None else round(float(x), k)

        return {
            "name": self.cfg.name,
            "acvsdps_steps_per_s": rnd(self.acv_rate),
            "peer": self.peer,
            "peer_steps_per_s": rnd(self.peer_rate),
            "ratio": rnd(self.ratio, 2),
            "peak_rss_mib": rnd(self.acv_rss),
        }


def _cpu_share(r: ChildResult) -> float | None:
    res = r.result
    return res["cpu_s"] / res["wall_s"] if r.ok and res.get("wall_s") else None


def run_bench(
    quick: bool = False,
    repeat: int | None = None,
    only: str | None = None,
    budget_scale: float = 1.0,
    json_path: str | Path | None = None,
    console=None,
    log: Callable[[str], None] | None = None,
    engine: str = "numba",
) -> list[Row]:
    """Measure every selected configuration ``repeat`` times (acvsdps on ``engine`` and its peer side by side, one
    subprocess each, one after another), print the table, write ``json_path``.  Returns the rows."""
    from acvsdps.core.registry import get

    configs = select_configs(only)
    lacking = [c.name for c in configs if engine not in get(c.algo).engines]
    if lacking:
        raise ConfigError(f"--engine {engine}: {', '.join(lacking)} ha{'s' if len(lacking) == 1 else 've'} no {engine} engine (choose --only among the others)")
    repeat = (1 if quick else 3) if repeat is None else repeat
    if repeat < 1:
        raise ConfigError(f"--repeat must be at least 1, got {repeat}")
    if not budget_scale > 0:
        raise ConfigError(f"--budget-scale must be positive, got {budget_scale}")
    json_path = check_json_path(json_path)
    check_extra(configs)
    budgets = (QUICK if quick else FULL).scaled(budget_scale)
    timeout = CHILD_TIMEOUT["quick" if quick else "full"]
    log = log or (lambda s: print(s, file=sys.stderr, flush=True))
    rows = [Row(c, PEERS[c.algo]) for c in configs]
    n_total, k = 2 * repeat * len(rows), 0
    for _rep in range(repeat):
        for row in rows:
            acv_task, peer_task = tasks(row.cfg, budgets)
            acv_task["engine"] = engine
            for who, task, runs in (("acvsdps", acv_task, row.acv), (row.peer, peer_task, row.peer_runs)):
                k += 1
                r = child.run_child(task, timeout)
                runs.append(r)
                if r.ok:
                    res = r.result
                    log(
                        f"[{k}/{n_total}] {row.cfg.name:<14} {who:<28} {res['steps'] / res['wall_s']:>12,.0f} int/s  "
                        f"({res['steps']:,} int in {res['wall_s']:.1f} s, cpu/wall {res['cpu_s'] / res['wall_s']:.2f}, peak RSS {r.peak_rss_mib:,.0f} MiB)"
                    )
                else:
                    log(f"[{k}/{n_total}] {row.cfg.name:<14} {who:<28} FAILED: {r.error}")
    print_bench_table(rows, budgets, repeat, quick, console, engine)
    if json_path is not None:
        json_path.write_text(json.dumps([r.as_json() for r in rows], indent=2) + "\n")
    return rows



def print_bench_table(rows: list[Row], budgets: Budgets, repeat: int, quick: bool, console=None, engine: str = "numba") -> None:
    from rich.table import Table

    console = console or default_console()
    mode = "quick" if quick else "full"
    t = Table(
        title=f"acvsdps bench ({mode}, acvsdps's {engine} engine): interactions/s, each side one process on one core, median of {repeat}",
        caption="\n".join(budgets.describe({r.cfg.algo for r in rows})),
        caption_justify="left",
    )
    for col in ("configuration", "acvsdps int/s", "peer", "peer int/s", "ratio", "target", "acvsdps peak RSS MiB", "peer peak RSS MiB"):
        t.add_column(col, justify="left" if col in ("configuration", "peer") else "right")
    for r in rows:
        ratio = r.ratio
        met = "" if ratio is None or engine != "numba" else ("met" if ratio >= r.cfg.target else "not met")  # the targets are the numba engine's
        t.add_row(
            r.cfg.name,
            fmt(r.acv_rate),
            r.peer,
            fmt(r.peer_rate),
            fmt(ratio, ".1f") + ("x" if ratio is not None else ""),
            f">= {r.cfg.target:.0f}x {met}".strip(),
            fmt(r.acv_rss),
            fmt(r.peer_rss),
        )
    console.print(t)
    shares = [(s, who) for r in rows for who, runs in (("acvsdps", r.acv), ("peer", r.peer_runs)) for s in map(_cpu_share, runs) if s is not None]
    if shares:
        a = [s for s, w in shares if w == "acvsdps"]
        p = [s for s, w in shares if w == "peer"]
        rng = lambda x: f"{min(x):.2f}-{max(x):.2f}" if x else "-"  # noqa: E731
        console.print(f"cpu/wall of the timed parts: acvsdps {rng(a)}, peers {rng(p)} (1.00 = one core fully used; lower = waiting for a busy machine)")
    for r in rows:
        for e in r.errors():
            console.print(f"[red]{r.cfg.name}: {e}[/red]")
