"""Typed, frozen configuration: size presets, protocols and the resolved spec of one training job.

Every constant of the tool's specification (cited by section, "spec §N": ``docs/deviations.md``) lives here (or in
:mod:`acvsdps.envs.constants` for the dynamics), each with a comment pointing at its section of the spec.  A *protocol* is a named bundle of settings; every
difference between the paper text (``paper``) and the original 2016 code (``original``) is one
named field of an algorithm's settings dataclass (in its folder: :mod:`acvsdps.algos.ddpg.settings`...).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import re
from dataclasses import dataclass
from typing import Any

from acvsdps.core.controller import critic_n_params, kind_label, kind_n_params, n_params  # noqa: F401  (re-exported: the one parameter counter)
from acvsdps.core.errors import ConfigError
from acvsdps.core.registry import setting_flag
from acvsdps.envs import check_env, env_dims

#: Network-size presets (spec §2).  Any ``AxB`` string is accepted as well.
SIZE_PRESETS: dict[str, tuple[int, int]] = {"5x5": (5, 5), "20x10": (20, 10)}
#: The controller size when neither ``--size`` nor a preset gives one.
DEFAULT_SIZE = "5x5"

ENGINES = ("numba", "torch")  # acvsdps.numerics.engines: the numeric kernels (the algorithm is the same)
DEVICES = ("cpu", "cuda")

PROTOCOLS = ("paper", "original")

DEFAULT_CHECKPOINT_EVERY = 60.0  # seconds between two checkpoints of a job's unfinished runs

_SIZE_RE = re.compile(r"^\s*\d+(\s*[xX]\s*\d+)*\s*$")


def parse_size(text: str) -> tuple[int, ...]:
    """Parse ``"5x5"`` / ``"20x10"`` / any ``"AxB"``, ``"AxBxC"``... (one size per hidden layer, any number of
    layers; ``"64"``: one) into the hidden sizes ``(h1, h2, ...)``."""
    if text in SIZE_PRESETS:
        return SIZE_PRESETS[text]
    if not _SIZE_RE.match(str(text)):
        raise ConfigError(f"malformed size {text!r}: expected AxB (one positive integer per hidden layer, any number of layers), "
                          "e.g. 5x5, 20x10 or 64x64x64")
    hidden = tuple(int(x) for x in str(text).lower().replace(" ", "").split("x"))
    if min(hidden) <= 0:
        raise ConfigError(f"malformed size {text!r}: hidden layer sizes must be positive")
    return hidden


def size_name(hidden: tuple[int, ...]) -> str:
    return "x".join(str(h) for h in hidden)


#: Most seeds one command may name (far beyond any job that fits in memory: the list of seeds alone
#: would take about a GiB), so that ``--seeds 0-99999999999`` is refused before it is listed.
MAX_SEEDS = 10_000_000
#: Largest seed: seeds are logged as 64-bit integers (the ``seed=`` partition, read back as int64).
MAX_SEED = 2**63 - 1


def parse_seeds(text: str | int) -> list[int]:
    """Parse ``"0"``, ``"0-9"``, ``"0,2,5"`` or ``"0-3,7"`` into a sorted list of distinct seeds.

    Refuses (one-line :class:`ConfigError`) empty items, negative numbers, ranges that end before they
    start, seeds above :data:`MAX_SEED` and more than :data:`MAX_SEEDS` seeds (counted before listing)."""
    s = str(text).strip()
    if not s:
        raise ConfigError("malformed seeds '': expected N, A-B or a comma list such as 0-3,7")
    ranges: list[tuple[int, int]] = []
    for part in s.split(","):
        part = part.strip()
        m = re.fullmatch(r"(\d+)(?:-(\d+))?", part)
        if not m:
            raise ConfigError(f"malformed seeds {s!r}: expected N, A-B or a comma list such as 0-3,7")
        a = int(m.group(1))
        b = int(m.group(2)) if m.group(2) is not None else a
        if b < a:
            raise ConfigError(f"malformed seeds {s!r}: range {part} is empty (end before start)")
        if b > MAX_SEED:
            raise ConfigError(f"malformed seeds {s!r}: seed {b} is too large (at most 2**63 - 1 = {MAX_SEED})")
        ranges.append((a, b))
    count = sum(b - a + 1 for a, b in ranges)
    if count > MAX_SEEDS:
        raise ConfigError(
            f"too many seeds in {s!r}: {count:,}, more than the {MAX_SEEDS:,} one command may run (the list alone would "
            f"need about {count * 100 / 2**30:,.1f} GiB, each learner's arrays on top): run fewer seeds per command"
        )
    out: set[int] = set()
    for a, b in ranges:
        out.update(range(a, b + 1))
    return sorted(out)


def format_seeds(seeds: list[int]) -> str:
    """Inverse of :func:`parse_seeds` (compact ranges)."""
    seeds = sorted(seeds)
    parts: list[str] = []
    i = 0
    while i < len(seeds):
        j = i
        while j + 1 < len(seeds) and seeds[j + 1] == seeds[j] + 1:
            j += 1
        parts.append(str(seeds[i]) if i == j else f"{seeds[i]}-{seeds[j]}")
        i = j + 1
    return ",".join(parts)


@dataclass(frozen=True)
class TrainSpec:
    """One training job: one configuration, one or more seeds run together as independent learners."""

    algo: str
    """The algorithm's registry name (``ddpg``, ``cmaes``; :mod:`acvsdps.core.registry`)."""
    hidden: tuple[int, ...] = (5, 5)
    """Controller hidden sizes (h1, h2, ...: one per hidden layer)."""
    protocol: str = "paper"
    env: str = "mountaincar"
    seeds: tuple[int, ...] = (0,)
    budget: int | None = None
    """Counted interactions; the run ends at the first episode (DDPG) or generation (CMA-ES) boundary
    at or after it.  ``None``: DDPG 200k; CMA-ES no interaction limit (generations only)."""
    settings: Any = None
    """The algorithm's settings dataclass (None: its defaults, the paper's)."""
    engine: str = "numba"
    """Numeric kernels (:mod:`acvsdps.numerics.engines`): ``numba`` (compiled, CPU) or ``torch`` (CPU or GPU).
    Not part of the configuration's identity: both run the same algorithm, rounding differently."""
    device: str = "cpu"
    """``cpu`` or ``cuda`` (torch engine only)."""

    def __post_init__(self):
        if self.settings is None:
            from acvsdps.core.registry import get

            object.__setattr__(self, "settings", get(self.algo).settings())

    @property
    def controller(self) -> str:
        """The controller's kind (:data:`acvsdps.core.controller.KINDS`): a direct search's ``controller``
        setting, ``mlp`` for every other algorithm."""
        return str(getattr(self.settings, "controller", "mlp"))

    @property
    def size(self) -> str:
        """The controller's name, the logs' ``size`` partition: ``5x5`` (the MLP's hidden sizes), ``linear``, ``dmp10``."""
        return kind_label(self.controller, self.hidden, getattr(self.settings, "basis", 10))

    @property
    def n_params(self) -> int:
        """The controller's parameters on this spec's environment (its observation and action dimensions)."""
        return kind_n_params(self.controller, self.hidden, *env_dims(self.env), basis=getattr(self.settings, "basis", 10))

    @property
    def minibatches(self) -> int:
        """Updates per step (DDPG); 0 means 'not applicable' (an algorithm without that setting), as in the
        log partitions."""
        return int(getattr(self.settings, "minibatches", 0))

    def config_dict(self) -> dict[str, Any]:
        """The resolved configuration without the seeds (what identifies a configuration)."""
        return {
            "algo": self.algo,
            "size": self.size,
            "hidden": list(self.hidden),
            "n_params": self.n_params,
            "protocol": self.protocol,
            "env": self.env,
            "minibatches": self.minibatches,
            "budget": self.budget,
            "settings": _jsonable(dataclasses.asdict(self.settings)),
        }

    def config_id(self) -> str:
        """Short stable hash of :meth:`config_dict`: runs that differ in any setting never share a folder.

        A setting added later (the entry's ``id_neutral``) is left out of the hash while it has its neutral
        value, so configurations that existed before it keep their folders."""
        d = self.config_dict()
        from acvsdps.core.registry import get

        neutral = get(self.algo).id_neutral
        d["settings"] = {k: v for k, v in d["settings"].items() if not (k in neutral and v == neutral[k])}
        blob = json.dumps(d, sort_keys=True).encode()
        return hashlib.sha1(blob).hexdigest()[:10]

    def with_seeds(self, seeds: list[int] | tuple[int, ...]) -> TrainSpec:
        return dataclasses.replace(self, seeds=tuple(seeds))


def memory_estimate(spec: TrainSpec) -> int:
    """Bytes the arrays of one job of ``spec`` grow to, roughly (what scales with seeds and sizes; the
    interpreter and its libraries, about 300 MiB, come on top): the seeds times the algorithm's
    estimate per seed (:attr:`acvsdps.core.registry.Algorithm.memory`; 0 if it has none).  Used to refuse a
    job before allocating."""
    from acvsdps.core.registry import get

    per = get(spec.algo).memory
    return len(spec.seeds) * (per(spec) if per is not None else 0)


def available_memory() -> int | None:
    """Bytes of memory available for new allocations (Linux ``MemAvailable``; else physical memory)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def check_memory(spec: TrainSpec, available: int | None = None) -> None:
    """Refuse (one-line :class:`ConfigError`) a job whose arrays would not fit in the available memory."""
    need = memory_estimate(spec)
    avail = available_memory() if available is None else available
    if avail is not None and need > avail:
        what = f"{len(spec.seeds):,} seed(s) of {spec.algo} {spec.size} ({spec.n_params:,} parameters)"
        raise ConfigError(
            f"this job would need about {need / 2**30:,.1f} GiB for {what}, more than the "
            f"{avail / 2**30:,.1f} GiB available: use fewer seeds per job (sweep --seeds-per-job), a smaller size or budget"
        )


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    return x


def with_options(given: dict[str, Any], options: dict[str, Any], typed: dict[str, str] | None = None) -> dict[str, Any]:
    """The ``--set`` settings ``given`` with those an algorithm's own options gave (``--minibatches``...;
    ``None``: not given).  A setting given both ways is refused (one-line ConfigError: the option would
    silently win), naming the ``--set`` item as typed where ``typed`` has it (``--set terminal_mask=false``)."""
    out = dict(given)
    for name, value in options.items():
        if value is None:
            continue
        if name in given:
            item = (typed or {}).get(name, f"--set {name}={given[name]}")
            raise ConfigError(f"{setting_flag(name)} and {item} both give {name}: give one")
        out[name] = value
    return out


def make_spec(
    algo: str,
    size: str = DEFAULT_SIZE,
    protocol: str = "paper",
    env: str = "mountaincar",
    seeds: str | list[int] = "0",
    budget: int | None = None,
    engine: str = "numba",
    device: str = "cpu",
    **settings: Any,
) -> TrainSpec:
    """Validate user-level options and build a :class:`TrainSpec`.  Raises :class:`ConfigError`.

    ``settings``: the algorithm's settings by field name (``minibatches=4``, ``generations=50``,
    ``diagonal=True``...); ``None`` means "not given".  A name that is not a field of the algorithm's
    settings dataclass is refused, naming the algorithms it applies to."""
    from acvsdps.core.registry import displays, get, owners

    entry = get(algo)
    if protocol not in PROTOCOLS:
        raise ConfigError(f"unknown protocol {protocol!r}: choose one of {', '.join(PROTOCOLS)}")
    check_env(env)
    if entry.envs is not None and env not in entry.envs:
        raise ConfigError(f"{entry.display} does not run on {env} yet: {entry.envs_note or 'choose one of ' + ', '.join(entry.envs)}")
    if engine not in ENGINES:
        raise ConfigError(f"unknown engine {engine!r}: choose one of {', '.join(ENGINES)}")
    if engine not in entry.engines:
        raise ConfigError(f"{entry.display} has no {engine} engine: choose {', '.join(entry.engines)}")
    if device not in DEVICES:
        raise ConfigError(f"unknown device {device!r}: choose one of {', '.join(DEVICES)}")
    if device == "cuda" and engine != "torch":
        raise ConfigError("--device cuda needs --engine torch (the numba engine runs on the CPU)")
    hidden = parse_size(size)
    seed_list = parse_seeds(seeds) if not isinstance(seeds, list) else sorted(set(seeds))
    if budget is not None and budget <= 0:
        raise ConfigError(f"budget must be a positive number of interactions, got {budget}")
    given = {k: v for k, v in settings.items() if v is not None}
    fields = {f.name for f in dataclasses.fields(entry.settings)}
    for name in given:
        if name not in fields:
            who = owners(name)
            if who:
                raise ConfigError(f"{setting_flag(name)} applies to {displays(who)} only")
            raise ConfigError(f"{name}: not a setting of {entry.display} (its settings: {', '.join(sorted(fields))})")
    if entry.task_defaults is not None and protocol in entry.protocols:  # under the protocol's and the given settings
        given = {**{k: v for k, v in entry.task_defaults(env).items() if k not in entry.protocols[protocol]}, **given}
    settings_obj = entry.make_settings(protocol, given)
    kind = getattr(settings_obj, "controller", "mlp")
    if kind != "mlp" and hidden != parse_size("5x5"):
        raise ConfigError(f"--size {size}: the sizes of the mlp controller's hidden layers; --controller {kind} has none (leave --size out)")
    if budget is None:
        budget = entry.default_budget
    spec = TrainSpec(
        algo=algo, hidden=hidden, protocol=protocol, env=env, seeds=tuple(seed_list), budget=budget, settings=settings_obj,
        engine=engine, device=device,
    )  # fmt: skip
    if entry.spec_check is not None:
        entry.spec_check(spec)
    return spec
