"""What ``train`` and ``sweep`` share: the algorithms' shortcut options (generated from the registry), the
``--preset`` and ``--config`` options' help and reading, and the one-line error of a failed write."""

from __future__ import annotations

import errno
import inspect
import sys
from typing import Any, Optional

import typer

from acvsdps.core import registry
from acvsdps.core.errors import ConfigError

# -- the algorithms' shortcut options, generated ------------------------------------------------------------


def _entries_loaded() -> None:
    """The registry, plug-ins included; a plug-in that does not import leaves the built-ins (the command
    that uses the registry says why, in one line)."""
    try:
        registry.load_plugins()
    except ConfigError:
        registry.load_builtins()


def _algo_names() -> str:
    """``ddpg or cmaes``: the registered algorithms, for ``--algo``'s help."""
    _entries_loaded()
    n = list(registry.ALGORITHMS)
    return " or ".join(n) if len(n) < 3 else ", ".join(n[:-1]) + " or " + n[-1]


def _default_budgets(notes: bool = True) -> str:
    """``DDPG 200000; CMA-ES none, 200 generations``: each algorithm's default budget, for ``--budget``'s help."""
    _entries_loaded()
    return "; ".join(f"{a.display} {a.default_budget if a.default_budget is not None else 'none'}{a.budget_note if notes else ''}"
                     for a in registry.ALGORITHMS.values())  # fmt: skip


def _shortcuts(command: str, after: str):
    """Give ``command`` (``train`` or ``sweep``) the shortcut options the registered algorithms declare
    (:class:`acvsdps.core.registry.Flag`: ``--minibatches``, ``--generations``, ``--cma-diagonal``...), after its
    parameter ``after``; ``sweep`` also ``--budget-<algo>`` for those that declare it.  The command receives
    them in ``**shortcuts`` by setting name (``budget_<algo>`` for the budgets); see :func:`_given`."""

    def add(fn):
        _entries_loaded()
        sig = inspect.signature(fn)
        params = [p for p in sig.parameters.values() if p.kind is not inspect.Parameter.VAR_KEYWORD]
        taken = {p.name for p in params}
        extra = []

        def param(name: str, annotation: Any, option: Any) -> None:
            if name in taken:
                raise ValueError(f"an algorithm's shortcut {name!r} clashes with an option of {command}")
            taken.add(name)
            extra.append(inspect.Parameter(name, inspect.Parameter.POSITIONAL_OR_KEYWORD, default=option, annotation=annotation))

        if command == "sweep":
            for a in registry.ALGORITHMS.values():
                if a.budget_flag:
                    param(f"budget_{a.name}", Optional[int], typer.Option(None, f"--budget-{a.name}", help=f"Same as --budget {a.name}=N."))
        for flag, owners in registry.flags(command, load=False):  # loaded above, a broken plug-in left out
            decls = [flag.option, *([flag.short] if flag.short else [])]
            text = registry.flag_help(flag, owners, command)
            if flag.kind == "switch":
                _SWITCHES.add(flag.setting)
                param(flag.setting, bool, typer.Option(False, *decls, help=text))
            elif flag.kind == "bool":
                param(flag.setting, Optional[bool], typer.Option(None, *decls, help=text))
            elif command == "sweep" and any(flag.setting in a.grid_settings for a in owners):
                param(flag.setting, Optional[str], typer.Option(None, *decls, help=text))  # a comma list: a grid axis
            else:
                param(flag.setting, Optional[str] if flag.kind == "str" else Optional[int], typer.Option(None, *decls, help=text))
        i = [p.name for p in params].index(after) + 1
        fn.__signature__ = sig.replace(parameters=[*params[:i], *extra, *params[i:]])
        return fn

    return add


#: The shortcuts that are switches (``--cma-diagonal``: given, True; not given, False, which means "not given").
_SWITCHES: set[str] = set()


def _given(shortcuts: dict[str, Any]) -> dict[str, Any]:
    """The shortcut options given, by setting name (a switch not given is left out, as is any option not given)."""
    return {k: v for k, v in shortcuts.items() if v is not None and not (k in _SWITCHES and v is False)}


PRESET_HELP = ("zoo: rl-baselines3-zoo's tuned configuration for the algorithm on the task (DDPG, TD3, SAC, ARS on "
               "gym:MountainCarContinuous-v0, gym:Pendulum-v1, gym:Swimmer-v5): its hyperparameters, its networks (the actor's sizes "
               "unless --size gives them, the critic's, relu, the critic on concat(s, a)) and its n_timesteps as the budget unless --budget "
               "gives one; what it cannot apply, and what the command line changed, is said on stderr. --config and --set win over it "
               "(docs/usage.md).")


def _preset(name: str | None, algos: list[str], envs: list[str]) -> list:
    """The presets of every algorithm on every task of a command (refused, one line, where there is none)."""
    if name is None:
        return []
    from acvsdps.presets import preset

    return [preset(name, a, e) for e in dict.fromkeys(envs) for a in dict.fromkeys(algos)]


def _say_presets(presets: list, specs: list) -> None:
    """Each configuration's preset on stderr (:meth:`acvsdps.presets.Preset.note`): what it does not apply and what
    the command line changed; one line per distinct note."""
    by = {(p.algo, p.env): p for p in presets}
    said = [by[s.algo, s.env].note(s) for s in specs if (s.algo, s.env) in by]
    for line in dict.fromkeys(said):
        print(f"acvsdps: note: {line}", file=sys.stderr)


def _preset_labels(presets: list) -> dict[str, str]:
    """How a range error names a setting a preset gave (``--preset zoo (ddpg on gym:Pendulum-v1): gamma = 0.98``)."""
    return {k: f"--preset {p.name} ({p.algo} on {p.env}): {k} = {v!r}" for p in presets for k, v in p.settings.items()}


CONFIG_HELP = ("A TOML file of settings, the same names and values as --set (validated the same way): top-level keys for every algorithm "
               "of the command that has them, an [ALGO] table for one algorithm. --set and the shortcut options win over it (docs/usage.md).")


#: errno values of a write the user can fix (a full disk or quota, a read-only or forbidden output):
#: one line naming the file and exit code 2, not a traceback.
WRITE_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES, errno.EPERM, errno.EFBIG}


def write_error(e: OSError, out: str | None = None, verb: str = "write") -> ConfigError:
    """The one-line error for a failed write: the file (or, when the OS did not say which, the output
    folder) and the reason."""
    what = f"{str(e.filename)!r}" if e.filename else (f"into output folder {str(out)!r}" if out else "a file (the system did not say which)")
    return ConfigError(f"cannot {verb} {what}: {e.strerror or e} [{errno.errorcode.get(e.errno, e.errno)}]")
