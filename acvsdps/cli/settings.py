"""``--set NAME=VALUE``: the settings a command line gives, each value typed by the setting it names
(also how a settings file's values are read, :mod:`acvsdps.cli.files`)."""

from __future__ import annotations

import contextlib
import re

from acvsdps.core.errors import ConfigError


def parse_set(items: list[str] | None, algos: list[str], several: bool = False) -> dict:
    """``--set NAME=VALUE`` options as settings by name, each VALUE read as the type of that setting's
    default in the first of ``algos`` that has it (a number, true/false, text, or a comma list for a
    tuple; :func:`setting_values`).  ``several`` (sweep): ``NAME=V1,V2,...`` is a grid axis, an
    :class:`acvsdps.run.grid.Axis` of its values (one configuration each); without it (train) several values
    are refused.  ConfigError for a malformed item or a name none of them has."""
    from acvsdps.core import registry as algorithms

    out: dict = {}
    for item in items or ():
        name, eq, text = item.partition("=")
        name = name.strip()
        if not eq or not name:
            raise ConfigError(f"malformed --set {item!r}: expected NAME=VALUE, e.g. --set sigma0=0.3")
        have = [a for a in algorithms.owners(name) if a.name in algos]
        if not have:
            raise ConfigError(f"--set {name}: not a setting of {', '.join(algos)}" + (f" (it is one of {', '.join(a.display for a in algorithms.owners(name))})" if algorithms.owners(name) else ""))
        text = text.strip()
        values = setting_values(have[0], name, text)
        if len(values) == 1:
            out[name] = values[0]
        elif not several:
            raise ConfigError(f"--set {name}={text}: {len(values)} values of {name}, but train runs one configuration: "
                              "use acvsdps sweep for one configuration per value")
        else:
            from acvsdps.run.grid import Axis

            out[name] = Axis(tuple(values), text)
    return out


#: A tuple setting's bracketed values: ``[20,10]`` or ``[20,10],[40,20]`` (spaces allowed around each).
_BRACKETED = re.compile(r"\s*\[[^\[\]]*\]\s*(?:,\s*\[[^\[\]]*\]\s*)*")


def setting_values(entry, name: str, text: str) -> list:
    """The values ``--set NAME=TEXT`` gives setting ``name`` of the algorithm ``entry``, each read as the
    type of its default (:meth:`acvsdps.core.registry.Algorithm.parse_setting`):

    - a setting that is not a tuple: ``V`` (one value) or a comma list ``V1,V2,...`` (one value each):
      ``tau=0.001,0.01``, ``terminal_mask=true,false``, ``activation=relu,softplus``, ``popsize=none,20``;
    - a tuple setting (``critic_hidden``, ``invert_bounds``, ``adam_betas``): bare ``a,b`` is ONE tuple (as
      before grids had axes), and tuples in brackets are one value each: ``[20,10]`` (one),
      ``[20,10],[40,20]`` (two).

    Refused (ConfigError, one line): an empty item (``tau=0.1,,0.2``, ``[20,10],,[40,20]``, ``[]``,
    ``[20,,10]``); brackets on a setting that is not a tuple; brackets unbalanced, nested or mixed with
    bare items (``[20,10],40``); and a bare list as long as several tuples (``critic_hidden=20,10,40,20``:
    one tuple of 4 or two of 2?  Write ``[20,10],[40,20]``, or ``[20,10,40,20]`` for one)."""
    import dataclasses

    f = {f.name: f for f in dataclasses.fields(entry.settings)}[name]
    default = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[misc]
    where = f"--set {name}={text}"
    if isinstance(default, tuple):
        if "[" in text or "]" in text:
            if not _BRACKETED.fullmatch(text):
                raise ConfigError(f"malformed {where}: a tuple setting takes one tuple bare ({name}={_tuple_text(default)}) or tuples in "
                                  f"brackets, one value each ({name}=[{_tuple_text(default)}],[...]), not both, not nested")
            parts = [[x.strip() for x in inner.split(",")] for inner in re.findall(r"\[([^\[\]]*)\]", text)]
            if any(not all(p) for p in parts):
                raise ConfigError(f"malformed {where}: empty item in a tuple (expected [a,b], e.g. [{_tuple_text(default)}])")
            return [_one(entry, name, ",".join(p), where, default, True) for p in parts]
        items = text.split(",")
        n = len(default)
        if n and len(items) > n and len(items) % n == 0:
            raise ConfigError(f"ambiguous {where}: {name} is a tuple of {n}; bare, the {len(items)} numbers would be one tuple - write "
                              f"{len(items) // n} tuples in brackets, one value each ([{'],['.join(','.join(items[i:i + n]) for i in range(0, len(items), n))}]), "
                              f"or [{text}] for one tuple of {len(items)}")
        return [entry.parse_setting(name, text)]
    if "[" in text or "]" in text:
        raise ConfigError(f"malformed {where}: brackets are for tuple settings (e.g. critic_hidden=[20,10],[40,20]); {name} takes "
                          f"one value or a comma list such as {name}=V1,V2")
    items = [x.strip() for x in text.split(",")]
    if len(items) == 1:
        return [entry.parse_setting(name, text)]
    if not all(items):
        raise ConfigError(f"malformed {where}: empty item (expected one value or a comma list such as {name}=V1,V2)")
    return [_one(entry, name, x, where, default, True) for x in items]


def _one(entry, name: str, text: str, where: str, default, several: bool):
    """One value of a --set item, named in an error by the whole item when it has several."""
    if not several:
        return entry.parse_setting(name, text)
    try:
        return entry.parse_setting(name, text)
    except ConfigError:
        shown = f"[{text}]" if isinstance(default, tuple) else text
        raise ConfigError(f"{where}: {shown} is not a value of {entry.display}'s {name} (like {default!r})") from None


def _tuple_text(t: tuple) -> str:
    return ",".join(map(str, t))


def set_items(items: list[str] | None) -> dict[str, str]:
    """``--set`` items by setting name, as typed (``--set NAME=VALUE``; the last of a name given twice)."""
    out: dict[str, str] = {}
    for item in items or ():
        name, _, text = item.partition("=")
        out[name.strip()] = f"--set {name.strip()}={text.strip()}"
    return out


@contextlib.contextmanager
def naming_set(items: list[str] | None, file_labels: dict[str, str] | None = None):
    """A setting refused by its range (:class:`acvsdps.core.ranges.SettingError`) that a ``--set`` item gave is
    named as that item: ``--set batch_size=0: batch_size must be a positive integer (...), got 0``; one that a
    settings file gave, as its entry (``my.toml: batch_size = 0: ...``)."""
    from acvsdps.core.ranges import SettingError

    try:
        yield
    except SettingError as e:
        raise e.typed({**(file_labels or {}), **set_items(items)}) from None
