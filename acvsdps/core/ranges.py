"""The ranges of settings: one table per algorithm (beside its settings, in its folder), checked when
its settings are made; an error names the setting, its range and the value (:class:`SettingError`)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

from acvsdps.core.errors import ConfigError
from acvsdps.core.registry import setting_lead


class SettingError(ConfigError):
    """A setting of an algorithm outside its range (its table of ranges, :func:`check_ranges`): one line
    naming the setting, the range and the value, ``--minibatches must be a positive integer (...), got 0``.

    ``names``: the settings it is about, the one the rule is about first (two for a rule between two
    settings: ``buffer_keep`` and ``buffer_size``).  The CLI names the ``--set`` items that gave them, as
    typed (:meth:`typed`)."""

    def __init__(self, names: tuple[str, ...], rule: str, got: Any):
        self.names, self.rule, self.got = tuple(names), rule, got
        super().__init__(f"{setting_lead(self.names[0])} must be {rule}, got {got!r}")

    def typed(self, items: dict[str, str]) -> ConfigError:
        """This error led by the items that gave its settings (name -> the item as the user wrote it:
        ``--set NAME=VALUE``, or a settings file's ``FILE: NAME = VALUE``):
        ``--set batch_size=0: batch_size must be a positive integer (...), got 0``; itself if none did."""
        given = [item for name, item in items.items() if name in self.names]  # in the order typed
        if not given:
            return self
        return ConfigError(f"{' '.join(given)}: {self.names[0]} must be {self.rule}, got {self.got!r}")


# -- the range of every setting (issue 17) ------------------------------------------------------------------
# One row per field of an algorithm's settings (its table, beside them in its folder): a test (the value's
# type included: a bool is no integer, NaN and inf are no numbers here) and the rule as the error says it.  A field without a row is
# refused when the dataclass is made (check_ranges), so a setting added later cannot go unchecked.
Check = tuple[Callable[[Any], bool], str]


def integer(lo: int) -> Callable[[Any], bool]:
    return lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= lo


def number(lo: float = -math.inf, hi: float = math.inf, lo_open: bool = False, hi_open: bool = False) -> Callable[[Any], bool]:
    def ok(v: Any) -> bool:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            return False
        return (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)

    return ok


def one_of(*values: str) -> Callable[[Any], bool]:
    return lambda v: isinstance(v, str) and v in values


def flag(v: Any) -> bool:
    return isinstance(v, bool)


def pair(item: Callable[[Any], bool], ordered: bool = False) -> Callable[[Any], bool]:
    """A tuple of two values that pass ``item`` (``ordered``: the first below the second)."""
    return lambda v: isinstance(v, tuple) and len(v) == 2 and all(map(item, v)) and (not ordered or v[0] < v[1])


def sizes(item: Callable[[Any], bool]) -> Callable[[Any], bool]:
    """A tuple of one or more values that pass ``item`` (a network's hidden sizes)."""
    return lambda v: isinstance(v, tuple) and len(v) >= 1 and all(map(item, v))


ACTIVATION: Check = (one_of("relu", "softplus"), "relu or softplus (hidden layer 1's activation)")
OUTPUT: Check = (one_of("tanh", "linear"), "tanh or linear (the controller's output)")
LATER_ACTIVATION: Check = (one_of("tanh", "relu", "softplus"), "tanh, relu or softplus (the activation of the hidden layers after the first)")
GAMMA: Check = (number(0, 1), "a number in [0, 1] (the discount factor)")


def check_ranges(settings: Any, ranges: dict[str, Check]) -> None:
    """Refuse (:class:`SettingError`, one line) the first field of ``settings`` outside its range."""
    for f in dataclasses.fields(settings):
        if f.name not in ranges:
            raise TypeError(f"{type(settings).__name__}.{f.name} has no range: add one to its algorithm's table of ranges")
        ok, rule = ranges[f.name]
        value = getattr(settings, f.name)
        if not ok(value):
            raise SettingError((f.name,), rule, value)
