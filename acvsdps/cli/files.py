"""Settings files: ``--config FILE.toml`` for ``train`` and ``sweep`` (issue 19).

A settings file holds the same settings as ``--set``, by the same names, in TOML::

    # my_settings.toml
    batch_size = 32              # for every algorithm of the command that has the setting
    critic_hidden = [40, 20]     # a tuple setting: one array

    [td3]                        # for one algorithm only (its table wins over the top level)
    policy_noise = 0.1

Each value is validated exactly as the same ``--set NAME=VALUE`` would be (its type is that of the
setting's default, then its range), and an error names the file and the entry.  ``--set`` and the shortcut
options (``--minibatches``...) win over the file: a setting given both ways takes the command line's value.
One value per setting: a grid axis is ``sweep --set NAME=V1,V2``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from acvsdps.core.errors import ConfigError

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10: the same parser, as a package (a dependency there)
    import tomli as tomllib  # type: ignore[no-redef]


@dataclass
class SettingsFile:
    """A settings file read for the algorithms of one command: ``common`` (the top level, each setting for
    the algorithms that have it), ``per_algo`` (each algorithm's table) and ``labels`` (setting name ->
    how an error names the entry, ``my.toml: batch_size = 0``)."""

    path: str = ""
    common: dict[str, Any] = field(default_factory=dict)
    per_algo: dict[str, dict[str, Any]] = field(default_factory=dict)
    labels: dict[str, str] = field(default_factory=dict)
    read_for: tuple[str, ...] = ()

    def for_algo(self, algo: str) -> dict[str, Any]:
        """The settings of ``algo``: the top level's that it has, then its table's."""
        from acvsdps.core import registry

        fields = {f.name for f in dataclasses.fields(registry.get(algo).settings)}
        return {**{k: v for k, v in self.common.items() if k in fields}, **self.per_algo.get(algo, {})}

    def algos(self) -> list[str]:
        """The algorithms the file was read for (those of the command)."""
        return list(self.read_for)

    def without(self, names: set[str]) -> SettingsFile:
        """The file less the settings the command line gives (they win)."""
        return SettingsFile(
            self.path,
            {k: v for k, v in self.common.items() if k not in names},
            {a: {k: v for k, v in t.items() if k not in names} for a, t in self.per_algo.items()},
            {k: v for k, v in self.labels.items() if k not in names},
            self.read_for,
        )


def _text(value: Any) -> str | None:
    """A TOML value as the text ``--set`` would take (None: a type no setting has)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return value
    if isinstance(value, list) and value and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        return ",".join(repr(v) for v in value)
    return None


def _toml(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    return repr(value)


def read_settings_file(path: str | None, algos: list[str]) -> SettingsFile:
    """Read ``path`` (TOML) for the algorithms ``algos`` of a command.  One-line :class:`ConfigError` for a
    file that cannot be read or parsed, a table that is not one of ``algos``, a setting that none of them
    (or not that table's algorithm) has, or a value that is not one of the setting's type."""
    from acvsdps.cli.settings import setting_values
    from acvsdps.core import registry

    if path is None:
        return SettingsFile(read_for=tuple(algos))
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text())
    except FileNotFoundError:
        raise ConfigError(f"--config {path}: no such file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ConfigError(f"--config {path}: cannot read it ({getattr(e, 'strerror', None) or e})") from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"--config {path}: not valid TOML ({e})") from None
    out = SettingsFile(str(path), read_for=tuple(algos))

    def parse(where: str, name: str, value: Any, candidates: list[str]) -> Any:
        have = [registry.get(a) for a in candidates if name in {f.name for f in dataclasses.fields(registry.get(a).settings)}]
        label = f"{path}: {where}{name} = {_toml(value)}"
        if not have:
            others = [a.display for a in registry.owners(name)]
            raise ConfigError(f"{label}: not a setting of {', '.join(candidates)}" + (f" (it is one of {', '.join(others)})" if others else ""))
        text = _text(value)
        if text is None:
            raise ConfigError(f"{label}: a setting takes a number, true/false, text or an array of numbers (one tuple)")
        try:
            values = setting_values(have[0], name, text)
        except ConfigError as e:
            raise ConfigError(f"{label}: {str(e).split(': ', 1)[-1]}") from None
        if len(values) != 1:
            raise ConfigError(f"{label}: one value per setting in a settings file (a grid axis: acvsdps sweep --set {name}=V1,V2)")
        out.labels.setdefault(name, label)
        return values[0]

    names = set(registry.names())
    for key, value in data.items():
        if isinstance(value, dict):
            if key not in algos:
                known = "an algorithm of this command" if key in names else "an algorithm"
                raise ConfigError(f"--config {path}: [{key}] is not {known} (the command's: {', '.join(algos)})")
            out.per_algo[key] = {}
            for name, v in value.items():
                if isinstance(v, dict):
                    raise ConfigError(f"{path}: [{key}.{name}]: tables go one level deep, [ALGO] only")
                out.per_algo[key][name] = parse(f"[{key}] ", name, v, [key])
        else:
            out.common[key] = parse("", key, value, algos)
    return out
