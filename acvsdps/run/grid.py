"""The grid of a sweep: its configurations from the command's lists and settings (a setting of several values
is an :class:`Axis`, one configuration per value), each configuration's label as the sweep shows it, and
the split of each configuration's seeds into jobs (:mod:`.sweep` runs them)."""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass
from typing import Any

from acvsdps.config import DEFAULT_SIZE, TrainSpec, format_seeds, make_spec, parse_seeds, with_options
from acvsdps.core.errors import ConfigError
from acvsdps.core.registry import displays, flags, names, owners, setting_flag
from acvsdps.core.registry import get as get_algorithm


def _split(text: str, what: str, example: str) -> list[str]:
    """A comma list's items; an empty list or an empty item (``5x5,,``) is a one-line ConfigError."""
    raw = [x.strip() for x in str(text).split(",")]
    if not any(raw):
        raise ConfigError(f"--{what} is empty")
    if not all(raw):
        raise ConfigError(f"malformed --{what} {text!r}: empty item (expected a comma list such as {example})")
    return raw


def parse_budgets(text: str | int | None, algos: list[str]) -> dict[str, int]:
    """``--budget``: one number for every algorithm of the grid, or ``algo=N`` pairs (``ddpg=200000,cmaes=500000``)."""
    if text is None or text == "":
        return {}
    text = str(text).strip()
    if "=" not in text:
        try:
            n = int(text)
        except ValueError:
            raise ConfigError(f"malformed --budget {text!r}: a number, or algo=N pairs such as ddpg=200000,cmaes=500000") from None
        return {a: n for a in algos}
    out: dict[str, int] = {}
    for item in _split(text, "budget", "ddpg=200000,cmaes=500000"):
        name, _, value = item.partition("=")
        name = name.strip()
        if name not in names():
            raise ConfigError(f"unknown algorithm {name!r} in --budget {text!r}: choose from {', '.join(names())}")
        if name not in algos:
            raise ConfigError(f"--budget {item!r}: --algos has no {name}")
        try:
            out[name] = int(value)
        except ValueError:
            raise ConfigError(f"malformed --budget {item!r}: expected {name}=N with N a number of interactions") from None
    return out


def expand_grid(
    algos: str = "ddpg,cmaes",
    sizes: str | None = "5x5",
    seeds: str = "0",
    protocol: str = "paper",
    env: str = "mountaincar",
    engine: str = "numba",
    device: str = "cpu",
    budget: str | int | None = None,
    settings: dict[str, Any] | None = None,
    algo_settings: dict[str, dict[str, Any]] | None = None,
    preset: str | None = None,
    **shortcuts: Any,
) -> list[TrainSpec]:
    """The grid's configurations as TrainSpecs (all seeds in each).

    Settings apply to the algorithms of the grid that have them (:mod:`acvsdps.core.registry`), and giving
    one that none of them has is a ConfigError (it would be silently ignored).  An algorithm's grid
    settings (DDPG's ``minibatches``, a comma list: ``1,4``) and any setting given as an :class:`Axis`
    (``settings={"tau": Axis((0.001, 0.01))}``, from ``--set tau=0.001,0.01``) make one configuration
    per value, the cartesian product of every axis (grid settings first, then the axes in the order
    given), for each algorithm that has the setting.  ``budget``: one number or ``algo=N`` pairs;
    ``budget_<algo>=N`` (``budget_ddpg``; the algorithms whose entry has ``budget_flag``) is its older
    spelling.  ``settings`` (name -> value or :class:`Axis`, from ``--set``) and the other ``shortcuts`` (the
    settings the algorithms declare a :class:`~acvsdps.core.registry.Flag` for: ``minibatches="1,4"``,
    ``generations=50``, ``diagonal=True``; None: not given) are settings by name.  ``algo_settings``: settings of
    one algorithm each (a settings file's ``[ALGO]`` tables), under those of ``settings`` and ``shortcuts``.
    ``preset``: a named preset (:mod:`acvsdps.presets`) for each algorithm on each task, under all of those,
    its budget where ``budget`` gives none for the algorithm, its size where ``sizes`` is None (``5x5`` where it
    gives none, or without a preset)."""
    algo_list = _split(algos, "algos", "ddpg,cmaes")
    for a in algo_list:
        if a not in names():
            raise ConfigError(f"unknown algorithm {a!r} in --algos: choose from {', '.join(names())}")
    budgets = parse_budgets(budget, algo_list)
    declared = {f.setting for f, _ in flags("sweep")}
    per_algo = {f"budget_{a}": a for a in names() if get_algorithm(a).budget_flag}
    for key in shortcuts:
        if key not in declared and key not in per_algo:
            raise TypeError(f"expand_grid() got an unexpected keyword argument {key!r}")
    for key, name in per_algo.items():  # the older per-algorithm flags
        value = shortcuts.get(key)
        if value is None:
            continue
        flag = f"--budget-{name}"
        if name not in algo_list:
            raise ConfigError(f"{flag} applies to {get_algorithm(name).display} only, and --algos {algos!r} has no {name}")
        if name in budgets:
            raise ConfigError(f"{flag} and --budget both give {name}'s budget: give one")
        budgets[name] = value
    given = with_options(settings or {}, {k: v for k, v in shortcuts.items() if k in declared})
    for name in given:
        have = [a for a in owners(name) if a.name in algo_list]
        if not have:
            who = displays(owners(name)) or "no algorithm"
            missing = ", ".join(a.name for a in owners(name)) or name
            raise ConfigError(f"{setting_flag(name)} applies to {who} only, and --algos {algos!r} has no {missing}")
    size_list = None if sizes is None else _split(sizes, "sizes", "5x5,20x10")
    env_list = _split(env, "envs", "mountaincar,gym:Pendulum-v1")
    seed_list = parse_seeds(seeds)
    specs = []
    for e in dict.fromkeys(env_list):
        for a in dict.fromkeys(algo_list):
            entry = get_algorithm(a)
            mine = {k: v for k, v in given.items() if k in {f.name for f in dataclasses.fields(entry.settings)}}
            mine = {**(algo_settings or {}).get(a, {}), **mine}
            budget_a = budgets.get(a)
            sizes_a = size_list or [DEFAULT_SIZE]
            if preset is not None:
                from acvsdps.presets import preset as get_preset

                pre = get_preset(preset, a, e)
                mine = {**pre.settings, **mine}
                budget_a = pre.budget if budget_a is None else budget_a
                sizes_a = size_list or [pre.size or DEFAULT_SIZE]
            axis_names = [k for k in entry.grid_settings if k in mine] + [k for k, v in mine.items() if isinstance(v, Axis) and k not in entry.grid_settings]
            axes = [[(k, v) for v in _grid_values(k, mine.pop(k))] for k in axis_names]
            seen: set[tuple] = set()
            for size in dict.fromkeys(sizes_a):
                for combo in itertools.product(*axes):
                    job = {**mine, **dict(combo)}
                    kind = job.get("controller", "mlp")
                    if kind != "mlp":  # a linear controller or a DMP has no hidden sizes: one job, whatever --sizes says
                        size_of = "5x5"
                    else:
                        size_of = size
                    if kind != "dmp":  # --basis is the DMP's: the other controllers' jobs are one each
                        job.pop("basis", None)
                    key = (size_of, tuple(sorted((k, str(v)) for k, v in job.items())))
                    if key in seen:
                        continue
                    seen.add(key)
                    specs.append(make_spec(a, size=size_of, protocol=protocol, env=e, seeds=seed_list, budget=budget_a,
                                           engine=engine, device=device, **job))  # fmt: skip
    return specs


@dataclass(frozen=True)
class Axis:
    """Several values of one setting, a grid axis of :func:`expand_grid`: one configuration per value
    (``--set tau=0.001,0.01`` is ``Axis((0.001, 0.01), "0.001,0.01")``; a tuple-valued setting's values
    are tuples: ``Axis(((20, 10), (40, 20)))``).  ``text``: the values as typed, for error messages."""

    values: tuple
    text: str = ""

    def __post_init__(self):
        if not isinstance(self.values, tuple) or not self.values:
            raise ConfigError(f"a grid axis needs a tuple of one or more values, got {self.values!r}")

    def __str__(self) -> str:
        return self.text or ",".join(map(str, self.values))


def _grid_values(name: str, value: Any) -> list[Any]:
    """The values of a grid setting: a comma list of positive integers (``--minibatches 1,4``), an
    :class:`Axis` (its values, each once) or one value."""
    if isinstance(value, Axis):
        return list(dict.fromkeys(value.values))
    if not isinstance(value, str):
        return [value]
    if any(f.setting == name and f.kind == "str" for f, _ in flags("sweep")):  # a word setting: --controller mlp,dmp
        return list(dict.fromkeys(_split(value, name.replace("_", "-"), "mlp,dmp")))
    out = []
    for m in _split(value, name.replace("_", "-"), "1,4"):
        if not m.isdigit() or int(m) <= 0:
            raise ConfigError(f"malformed {setting_flag(name)} {value!r}: expected positive integers such as 1,4")
        out.append(int(m))
    return list(dict.fromkeys(out))


def job_label(spec: TrainSpec, with_seeds: bool = False, differ: str = "") -> str:
    """``ddpg x1 5x5``, ``cmaes 5x5 (original)``; ``differ``: what tells it from the jobs that share that
    label (:func:`job_labels`), ``ddpg x1 5x5 tau=0.01``; ``with_seeds``: its seeds after."""
    part = get_algorithm(spec.algo).label(spec.settings)
    seeds = f" seeds {format_seeds(list(spec.seeds))}" if with_seeds else ""
    variant = ", ".join(x for x, d in ((spec.protocol, "paper"), (spec.env, "mountaincar")) if x != d)
    return f"{spec.algo}{' ' + part if part else ''} {spec.size}{f' ({variant})' if variant else ''}{' ' + differ if differ else ''}{seeds}"


def job_labels(specs: list[TrainSpec], with_seeds: bool = False) -> list[str]:
    """Each job's :func:`job_label`.  Jobs of configurations that share one (two values of a ``--set``
    axis: ``ddpg x1 5x5``) get the settings in which those configurations differ, as the analysis's
    labels do (:func:`acvsdps.analysis.cfg_names`; no brackets, which the live table would read as
    markup): ``ddpg x1 5x5 tau=0.001``, ``ddpg x1 5x5 tau=0.01``; when those are more than
    :data:`MAX_JOB_DIFFER` characters, each by its settings off the defaults (those all share left out;
    ``defaults`` for none): ``ddpg x1 5x5 batch_size=1``, ``ddpg x1 5x5 defaults``.  A grid without such
    configurations keeps its labels as they were."""
    groups: dict[str, dict[str, dict[str, Any]]] = {}
    for spec in specs:
        groups.setdefault(job_label(spec), {})[spec.config_id()] = {"budget": spec.budget, **dataclasses.asdict(spec.settings)}
    differ: dict[str, str] = {}
    by_id = {spec.config_id(): spec for spec in specs}
    for cfgs in groups.values():
        if len(cfgs) < 2:
            continue
        keys = sorted({k for f in cfgs.values() for k in f})
        keys = [k for k in keys if len({repr(f.get(k)) for f in cfgs.values()}) > 1]
        texts = {cid: " ".join(f"{k}={_value_text(f.get(k))}" for k in keys) for cid, f in cfgs.items()}
        if any(len(t) > MAX_JOB_DIFFER for t in texts.values()):  # too many: each by its settings off the defaults, as the analysis
            off = {cid: _off_defaults(by_id[cid]) for cid in cfgs}
            alike = {k for k, v in next(iter(off.values())).items() if all(o.get(k) == v for o in off.values())}
            off_texts = {cid: " ".join(f"{k}={v}" for k, v in o.items() if k not in alike) or "defaults" for cid, o in off.items()}
            if len(set(off_texts.values())) == len(off_texts):
                texts = off_texts
        differ.update(texts)
    return [job_label(spec, with_seeds, differ.get(spec.config_id(), "")) for spec in specs]


#: Longest text of the settings in which jobs sharing a label differ before :func:`job_labels` names each by its
#: settings off the defaults instead (a factor ladder's DDPG rungs differ in six).
MAX_JOB_DIFFER = 48


def _off_defaults(spec: TrainSpec) -> dict[str, str]:
    """The settings of ``spec`` that are not its algorithm's defaults at its protocol and env (``make_spec``'s), as
    texts by name (the budget first when it is not the default); the ones the log partitions say left out."""
    entry = get_algorithm(spec.algo)
    base = dataclasses.asdict(make_spec(spec.algo, protocol=spec.protocol, env=spec.env).settings)
    have = dataclasses.asdict(spec.settings)
    out = {"budget": _value_text(spec.budget)} if spec.budget != entry.default_budget else {}
    out.update({k: _value_text(v) for k, v in sorted(have.items()) if k not in ("minibatches", "controller", "basis") and v != base.get(k)})
    return out


def _value_text(v: Any) -> str:
    """A setting's value in a label, as the analysis writes it (``0.001``, ``true``, ``none``, ``20x10``)."""
    if v is None:
        return "none"
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, (list, tuple)):
        return "x".join(map(str, v))
    return str(v)


def split_jobs(specs: list[TrainSpec], seeds_per_job: int) -> list[TrainSpec]:
    """Split each configuration's seeds into jobs of at most ``seeds_per_job`` seeds (0: one job each).

    A seed's results do not depend on the seeds beside it (tested), so splitting changes no log; it
    only lets more workers share a grid with few configurations.
    """
    if seeds_per_job < 0:
        raise ConfigError(f"--seeds-per-job must be >= 0, got {seeds_per_job}")
    if not seeds_per_job:
        return list(specs)
    out = []
    for spec in specs:
        seeds = list(spec.seeds)
        out += [spec.with_seeds(seeds[i : i + seeds_per_job]) for i in range(0, len(seeds), seeds_per_job)]
    return out
