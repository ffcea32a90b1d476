"""The algorithm registry: everything the tool needs to know about an algorithm, in one entry.

An entry names the algorithm's backend class (imported only when a job runs, so analysis never imports
torch), its settings dataclass (every setting, frozen, validated in ``__post_init__``), the settings
overrides of each protocol, its display name, the settings that appear in labels, the default budget,
and which logged episodes stand for it in the paper's view.  ``make_spec``, the CLI, ``sweep``, the
runner and the logs read everything algorithm-specific from here.

Adding an algorithm: write a module with its backend (``docs/design.md``: the backend protocol, or one of
the two families of :mod:`acvsdps.algos`) and its settings dataclass, and call :func:`register` with its
:class:`Algorithm` when the module is imported.  Inside the package, it is a folder of
:mod:`acvsdps.algos` named in :data:`acvsdps.core.registry.BUILTIN`; outside it (a plug-in), name the module in
the environment variable ``ACVSDPS_PLUGINS`` (comma list) or in an ``acvsdps.algorithms`` entry point of
its distribution.  Sweep workers find a plug-in by themselves: unpickling a job's settings imports the
module that defines them, which registers it.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from acvsdps.core.errors import ConfigError


@dataclass(frozen=True)
class Flag:
    """A command-line shortcut for one setting, declared by the algorithm that has it: ``train --minibatches 4``
    is ``--set minibatches=4``.  ``train`` and ``sweep`` are generated with one option per flag declared by any
    registered algorithm (one option when several declare it), and an error about the setting names the option.

    The help texts may say ``{only}`` and ``{algo}``: the displays of the algorithms that declare the option
    (``DDPG only``, ``DDPG``; with two: ``DDPG and TD3 only``)."""

    setting: str
    """The settings field it gives."""
    option: str
    """Its spelling, ``--minibatches``, ``--cma-diagonal``, or ``--terminal-mask/--no-terminal-mask`` for an on/off pair."""
    kind: str = "int"
    """``int`` (a number), ``str`` (a word: ``--controller dmp``), ``bool`` (an on/off pair: True, False or not
    given) or ``switch`` (given: True)."""
    train: str | None = None
    """Its help in ``train``; None: ``train`` has no such option."""
    sweep: str | None = None
    """Its help in ``sweep``; None: ``sweep`` has no such option.  A grid setting's (:attr:`Algorithm.grid_settings`)
    ``sweep`` option takes a comma list, one configuration per value."""
    short: str | None = None
    """A one-letter alias, ``-m``."""

    @property
    def name(self) -> str:
        """The first spelling, what errors name: ``--terminal-mask``."""
        return self.option.split("/")[0]


@dataclass(frozen=True)
class Algorithm:
    """One registry entry."""

    name: str
    """What ``--algo`` takes, the ``algo=`` partition of the logs and the backend's name."""
    display: str
    """How reports and figures name it (``DDPG``, ``CMA-ES``)."""
    backend: str
    """``"module:Class"`` of the backend (:mod:`acvsdps.core.protocols`), imported lazily."""
    settings: type
    """The frozen dataclass of all its settings; CLI options and ``--set`` may set exactly its fields."""
    protocols: Mapping[str, Mapping[str, Any]] = field(default_factory=lambda: {"paper": {}})
    """Settings overrides per protocol (``paper``: the dataclass's defaults)."""
    default_budget: int | None = None
    """Counted interactions per seed when none is given (None: the settings decide when a run ends)."""
    label_settings: tuple[tuple[str, str], ...] = ()
    """Settings shown in a configuration's label, with their format: DDPG ``(("minibatches", "x{}"),)``."""
    grid_settings: tuple[str, ...] = ()
    """Settings ``sweep`` may give several values of, to make one configuration each (DDPG: minibatches)."""
    paper_phase: str = "train"
    """The logged phase that stands for the algorithm in the paper's view and in ``train``'s summary:
    ``train`` (DDPG's training episodes) or ``eval`` (CMA-ES's noise-free episode of its mean)."""
    episodes: Mapping[str, str] | None = None
    """Which of its logged episodes each episode view of the analysis uses (``paper``, ``train``, ``eval``,
    ``candidates``, ``mean`` -> ``train``, ``eval``, ``candidates`` or ``mean``: training episodes, every
    evaluation episode, candidate episodes, the mean's evaluation; None: ``paper`` is its ``paper_phase``,
    the others by their names)."""
    memory: Callable[[Any], int] | None = None
    """Bytes one seed's arrays grow to for a spec (to refuse a job that would not fit before allocating)."""
    spec_check: Callable[[Any], None] | None = None
    """Rules between its settings and the rest of a spec (the controller's size, the engine), raising
    :class:`acvsdps.core.errors.ConfigError` (one line) when :func:`acvsdps.config.make_spec` makes a spec that
    breaks one: checked before anything runs.  None: it has none."""
    cost: Callable[[Any], float] | None = None
    """A job's rough relative cost for a spec (sweep starts the longest first and balances split jobs by it;
    it never changes a log).  None: by its budget."""
    id_neutral: Mapping[str, Any] = field(default_factory=dict)
    """Settings added after runs were published, with the value that leaves a configuration's hash
    (:meth:`acvsdps.config.TrainSpec.config_id`, the ``cfg=`` folder) as it was before the setting existed."""
    warm_up: str | None = None
    """``"module:function"`` compiling (or loading from numba's on-disk cache) its numba kernels ahead of a run, called
    with the algorithm's name if it takes an argument (the off-policy family's :func:`acvsdps.algos.offpolicy.warm_up`
    serves any of its algorithms),
    by :func:`acvsdps.algos.warm_up` (``make compile``, before the test suite) only: a run compiles the kernels it runs
    when it first runs them; None: it has none."""
    engines: tuple[str, ...] = ("numba", "torch")
    """The engines (:data:`acvsdps.config.ENGINES`) it has; ``--engine`` another is refused."""
    flags: tuple[Flag, ...] = ()
    """Its command-line shortcuts (:class:`Flag`), e.g. DDPG's ``--minibatches``; every other setting is
    reachable by ``--set NAME=VALUE``."""
    budget_flag: bool = False
    """``sweep`` has ``--budget-<name> N`` for it (the same as ``--budget <name>=N``)."""
    budget_note: str = ""
    """Said after its default budget in the help of ``--budget``: CMA-ES ``, 200 generations``."""
    envs: tuple[str, ...] | None = None
    """The environments it runs on (None: any, Gymnasium tasks included)."""
    envs_note: str = ""
    """Why it runs on those only (the one-line error for another)."""
    task_defaults: Callable[[str], Mapping[str, Any]] | None = None
    """Defaults that depend on the task (``env`` -> settings), under the protocol's and the user's: CMA-ES
    ranks by the task's return on ``gym:`` tasks and by the paper's discounted fitness on its cars."""
    presets: Mapping[str, str] = field(default_factory=dict)
    """Named settings presets it has (``--preset NAME``; :mod:`acvsdps.presets`): preset name ->
    ``"module:function"`` translating that preset's published hyperparameters into its settings."""

    def make_settings(self, protocol: str, overrides: Mapping[str, Any]) -> Any:
        """Its settings under ``protocol`` with ``overrides`` (field name -> value); ConfigError for an
        unknown protocol, a name that is not one of its settings, or a value its dataclass refuses."""
        if protocol not in self.protocols:
            raise ConfigError(f"unknown protocol {protocol!r} for {self.display}: choose one of {', '.join(self.protocols)}")
        fields = {f.name for f in dataclasses.fields(self.settings)}
        unknown = sorted(set(overrides) - fields)
        if unknown:
            raise ConfigError(f"{', '.join(unknown)}: not a setting of {self.display} (its settings: {', '.join(sorted(fields))})")
        return self.settings(**{**self.protocols[protocol], **overrides})

    def parse_setting(self, name: str, text: str) -> Any:
        """``text`` as a value of setting ``name`` (the type of its default): ``4``, ``0.3``, ``true``,
        ``relu``, ``-1.2,1.2`` (a tuple); ConfigError if it is not one."""
        f = {f.name: f for f in dataclasses.fields(self.settings)}.get(name)
        if f is None:
            raise ConfigError(f"{name}: not a setting of {self.display}")
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[misc]
        try:
            if isinstance(default, bool):
                low = text.lower()
                if low not in ("true", "false", "1", "0", "yes", "no", "on", "off"):
                    raise ValueError(text)
                return low in ("true", "1", "yes", "on")
            if isinstance(default, int):
                return int(text)
            if isinstance(default, float):
                return float(text)
            if isinstance(default, tuple):
                return tuple(type(default[0])(x) for x in text.split(","))
            if default is None:  # e.g. popsize: None means "pycma's default"; else a number
                return None if text.lower() == "none" else int(text)
            return text
        except ValueError:
            raise ConfigError(f"--set {name}={text}: not a value of {self.display}'s {name} (like {default!r})") from None

    def backend_class(self) -> type:
        mod, cls = self.backend.split(":")
        return getattr(importlib.import_module(mod), cls)

    def episode_kind(self, view: str) -> str:
        """What the analysis's episode view ``view`` takes of its logs: ``train``, ``eval``, ``candidates``, ``mean``
        or ``test`` (every algorithm's ``phase=test`` rows)."""
        if view == "test":
            return "test"
        if self.episodes is not None and view in self.episodes:
            return self.episodes[view]
        if view == "paper":
            return self.paper_phase
        return "eval" if view in ("eval", "mean") else "train"

    def job_cost(self, spec: Any) -> float:
        """:attr:`cost`, or the budget's (another algorithm): only to order and balance a sweep's jobs."""
        if self.cost is not None:
            return float(self.cost(spec))
        return (spec.budget or 100_000) * len(spec.seeds) * 10.0

    def compile_kernels(self) -> None:
        """Call :attr:`warm_up` (nothing if it has none)."""
        if self.warm_up is not None:
            mod, name = self.warm_up.split(":")
            fn = getattr(importlib.import_module(mod), name)
            fn(self.name) if inspect.signature(fn).parameters else fn()

    def label(self, settings: Any) -> str:
        """The label's settings part, e.g. ``"x4"`` (empty when it has none)."""
        return " ".join(fmt.format(getattr(settings, name)) for name, fmt in self.label_settings)


#: name -> entry.  Order: as listed in help texts.
ALGORITHMS: dict[str, Algorithm] = {}


def register(algo: Algorithm) -> Algorithm:
    """Add (or replace) an algorithm; returns it."""
    if not algo.name.isidentifier() or algo.name != algo.name.lower():
        raise ValueError(f"algorithm name {algo.name!r}: lower-case letters, digits and _ only")
    ALGORITHMS[algo.name] = algo
    # the built-ins first, in their order, whatever was imported first; then the others as registered
    rank = {m.rsplit(".", 1)[1]: i for i, m in enumerate(BUILTIN)}
    ordered = sorted(ALGORITHMS.items(), key=lambda kv: rank.get(kv[0], len(rank)))
    ALGORITHMS.clear()
    ALGORITHMS.update(ordered)
    return algo


def unregister(name: str) -> None:
    ALGORITHMS.pop(name, None)


#: The built-in algorithms' entry modules, folders of :mod:`acvsdps.algos`, imported by name on first use
#: (help texts list them in this order).  Imported by name, not statically: the registry sits below the algorithms.
BUILTIN = (
    "acvsdps.algos.ddpg",
    "acvsdps.algos.cmaes",
    "acvsdps.algos.td3",
    "acvsdps.algos.sac",
    "acvsdps.algos.sepcmaes",
    "acvsdps.algos.cem",
    "acvsdps.algos.ars",
    "acvsdps.algos.openaies",
)  # fmt: skip

_PLUGINS_LOADED = False
_PLUGIN_ERROR: ConfigError | None = None
_BUILTINS_LOADED = False


def load_builtins() -> None:
    """Import the built-in algorithms' entry modules (:data:`acvsdps.core.registry.BUILTIN`, light: no torch), once."""
    global _BUILTINS_LOADED
    if _BUILTINS_LOADED:
        return
    _BUILTINS_LOADED = True
    for mod in BUILTIN:
        importlib.import_module(mod)


def load_plugins() -> None:
    """Import the built-in algorithms, then the plug-in modules named by ``ACVSDPS_PLUGINS`` and the
    ``acvsdps.algorithms`` entry points (once); each registers its algorithm when imported.  A module that
    cannot be imported is a ConfigError."""
    global _PLUGINS_LOADED, _PLUGIN_ERROR
    load_builtins()
    if _PLUGINS_LOADED:
        if _PLUGIN_ERROR is not None:
            raise _PLUGIN_ERROR  # every later use says it again (the command line's start may have swallowed it)
        return
    _PLUGINS_LOADED = True
    import os

    mods = [m.strip() for m in os.environ.get("ACVSDPS_PLUGINS", "").split(",") if m.strip()]
    for mod in mods:
        try:
            importlib.import_module(mod)
        except ImportError as e:
            _PLUGIN_ERROR = ConfigError(f"ACVSDPS_PLUGINS: cannot import {mod!r}: {e}")
            raise _PLUGIN_ERROR from None
    try:
        from importlib.metadata import entry_points

        for ep in entry_points(group="acvsdps.algorithms"):
            ep.load()
    except Exception as e:  # noqa: BLE001 - a broken plug-in must not hide the built-in algorithms
        _PLUGIN_ERROR = ConfigError(f"an acvsdps.algorithms entry point failed to load: {e}")
        raise _PLUGIN_ERROR from None


def get(name: str) -> Algorithm:
    """The entry of ``name``; ConfigError (one line) listing the known ones if there is none."""
    load_builtins()
    if name not in ALGORITHMS:
        load_plugins()
    try:
        return ALGORITHMS[name]
    except KeyError:
        raise ConfigError(f"unknown algorithm {name!r}: choose one of {', '.join(ALGORITHMS)}") from None


def find(name: str) -> Algorithm | None:
    """The entry of ``name`` (after loading the plug-ins), or None: for reading logs of any algorithm."""
    load_builtins()
    if name not in ALGORITHMS:
        load_plugins()
    return ALGORITHMS.get(name)


def names() -> tuple[str, ...]:
    load_plugins()
    return tuple(ALGORITHMS)


def owners(setting: str) -> list[Algorithm]:
    """The algorithms that have a setting of this name."""
    load_plugins()
    return [a for a in ALGORITHMS.values() if setting in {f.name for f in dataclasses.fields(a.settings)}]


def get_backend(name: str):
    """The backend class of the algorithm registered under ``name`` (:mod:`acvsdps.core.registry`)."""
    load_builtins()
    try:
        entry = ALGORITHMS[name]
    except KeyError:
        raise ValueError(f"unknown algorithm {name!r}: choose one of {', '.join(ALGORITHMS)}") from None
    return entry.backend_class()


def flags(command: str, load: bool = True) -> list[tuple[Flag, list[Algorithm]]]:
    """The shortcut options of ``command`` (``train`` or ``sweep``) that the registered algorithms declare,
    each once (by its spelling) with the algorithms that declare it, in the registry's order.  ``load``:
    import the plug-ins first (:func:`load_plugins`; else the algorithms registered so far)."""
    if load:
        load_plugins()
    out: dict[str, tuple[Flag, list[Algorithm]]] = {}
    for a in ALGORITHMS.values():
        for f in a.flags:
            if getattr(f, command) is None:
                continue
            if f.option in out:
                first = out[f.option][0]
                if first.setting != f.setting or first.kind != f.kind:
                    raise ValueError(f"{a.name} declares {f.option} for {f.setting} ({f.kind}), another algorithm for {first.setting} ({first.kind})")
                out[f.option][1].append(a)
            else:
                out[f.option] = (f, [a])
    return list(out.values())


def displays(algos: list[Algorithm]) -> str:
    """The algorithms' display names as a phrase: ``DDPG``, ``DDPG and TD3``, ``DDPG, TD3 and SAC``."""
    names_ = [a.display for a in algos]
    return " and ".join(names_) if len(names_) < 3 else ", ".join(names_[:-1]) + " and " + names_[-1]


_DEFAULT = re.compile(r"\s*\[default: (.*)\]\s*$")


def flag_help(flag: Flag, owners_: list[Algorithm], command: str) -> str:
    """The help text of ``flag`` in ``command``, its ``{only}`` and ``{algo}`` said for ``owners_``; where the
    owners' own texts give different defaults, each is said with the algorithms it is theirs
    (``[default: 200 for CMA-ES, CEM; 1000 for ARS]``)."""
    algo = displays(owners_)
    text = str(getattr(flag, command)).format(only=f"{algo} only", algo=algo)
    defaults: dict[str, list[str]] = {}
    for a in owners_:
        own = next((f for f in a.flags if f.option == flag.option and getattr(f, command) is not None), None)
        m = _DEFAULT.search(str(getattr(own, command))) if own is not None else None
        if m:
            defaults.setdefault(m.group(1), []).append(a.display)
    if len(defaults) > 1:
        said = "; ".join(f"{d} for {', '.join(who)}" for d, who in defaults.items())
        text = _DEFAULT.sub("", text) + f" [default: {said}]"
    return text


def declared_flag(setting: str) -> Flag | None:
    """The shortcut option a registered algorithm declares for ``setting`` (the first), or None."""
    load_builtins()
    for a in ALGORITHMS.values():
        for f in a.flags:
            if f.setting == setting:
                return f
    return None


def setting_flag(name: str) -> str:
    """How a command line names setting ``name``: its declared option (``--cma-diagonal``), else
    ``--`` and its name with dashes."""
    f = declared_flag(name)
    return f.name if f is not None else "--" + name.replace("_", "-")


def setting_lead(name: str) -> str:
    """How an error about setting ``name`` starts: its declared option (``--minibatches``), else its name
    (``batch_size``: given by ``--set``)."""
    f = declared_flag(name)
    return f.name if f is not None else name


def __getattr__(name: str):
    if name == "BACKENDS":  # name -> "module:Class" of every registered algorithm
        load_builtins()
        return {k: a.backend for k, a in ALGORITHMS.items()}
    raise AttributeError(name)
