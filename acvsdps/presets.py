"""Named settings presets (``--preset NAME``; issue 19, part 4): published hyperparameters, shipped as data with
their source, translated into an algorithm's settings by the algorithm itself.

``zoo``: rl-baselines3-zoo's tuned hyperparameters (``acvsdps/data/zoo.toml``: the zoo's YAML entries, its
repository and commit, and Stable-Baselines3's defaults under them) for the algorithms whose registry entry
names a translation (:attr:`acvsdps.core.registry.Algorithm.presets`) and the tasks the zoo has them for.
A preset for an algorithm or a task it does not cover is a one-line refusal.  The zoo's networks come with it:
its ``net_arch`` as the actor's hidden sizes (the ``--size`` it gives, :attr:`Preset.size`) and the critic's, relu
in every hidden layer, the critic on ``concat(s, a)``.  What cannot be applied (the networks' initialisation, a
fixed ``ent_coef``, gSDE...) is stated in the preset's ``notes``, never silently changed.  Precedence: a preset's
settings < a settings file (``--config``) < ``--set`` and the shortcut options; its size applies when ``--size``
(``--sizes``) gives none, its budget (the zoo's ``n_timesteps``) when ``--budget`` gives none.  The note a command
writes (:meth:`Preset.note`) lists, after what cannot be applied, every value the command line changed.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

from acvsdps.core.errors import ConfigError

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

DATA = Path(__file__).parent / "data"
PRESETS = {"zoo": "zoo.toml"}
#: acvsdps's task -> the zoo's: Gymnasium's MountainCarContinuous-v0 (the task, and acvsdps's batched
#: re-implementation of its dynamics, ``gymnasium``), Pendulum-v1, and Swimmer (the zoo tunes Swimmer-v4;
#: acvsdps runs Swimmer-v5, the same model and reward with Gymnasium's current MuJoCo bindings).
ZOO_TASKS = {
    "gym:MountainCarContinuous-v0": "MountainCarContinuous-v0",
    "gymnasium": "MountainCarContinuous-v0",
    "gym:Pendulum-v1": "Pendulum-v1",
    "gym:Swimmer-v5": "Swimmer-v4",
    "gym:Swimmer-v4": "Swimmer-v4",
}
_META = ("file", "line", "merged_from")


@dataclass(frozen=True)
class Preset:
    """One preset for one algorithm on one task: its settings, its budget (None: none given), the actor's hidden
    sizes (``400x300``; None: the preset gives none, as a linear policy) and what it does not apply (``notes``),
    with its source."""

    name: str
    algo: str
    env: str
    settings: dict[str, Any]
    budget: int | None
    notes: tuple[str, ...]
    source: str
    size: str | None = None

    def changed(self, spec) -> list[str]:
        """What ``spec`` (made with this preset under the command line's options) has that the preset does not:
        ``gamma 0.97 (the zoo: 0.98)``, ``size 5x5 (the zoo: 400x300)``, ``budget 400 (the zoo: 20,000)``."""
        from acvsdps.config import size_name

        out = []
        if self.size is not None and size_name(spec.hidden) != self.size and spec.controller == "mlp":
            out.append(f"size {size_name(spec.hidden)} (the zoo: {self.size})")
        for k, v in self.settings.items():
            got = getattr(spec.settings, k, None)
            if _norm(got) != _norm(v):
                out.append(f"{k} {_show(got)} (the zoo: {_show(v)})")
        if self.budget is not None and spec.budget != self.budget:
            out.append(f"budget {spec.budget:,} (the zoo: {self.budget:,})" if spec.budget is not None else f"no budget (the zoo: {self.budget:,})")
        return out

    def note(self, spec=None) -> str:
        """One line for stderr: what the preset is, what it does not apply and, given the ``spec`` a command made with
        it, what the command line changed (nothing is said of what it did not change)."""
        told = list(self.notes)
        if spec is None and self.budget:
            told.append(f"budget {self.budget:,} interactions (its n_timesteps) unless --budget gives one")
        if spec is not None and (changed := self.changed(spec)):
            told.append("changed here: " + ", ".join(changed))
        said = "; ".join(told)
        return f"--preset {self.name} for {self.algo} on {self.env} ({self.source})" + (f": {said}" if said else "")


def _norm(v: Any) -> Any:
    return tuple(v) if isinstance(v, list) else v


def _show(v: Any) -> str:
    return ",".join(map(str, v)) if isinstance(v, (tuple, list)) else str(v)


@cache
def data_file(filename: str) -> dict[str, Any]:
    """A TOML data file shipped in the package (``acvsdps/data/``), read once."""
    with open(DATA / filename, "rb") as f:
        return tomllib.load(f)


def _data(name: str) -> dict[str, Any]:
    return data_file(PRESETS[name])


def preset(name: str, algo: str, env: str) -> Preset:
    """Preset ``name`` for ``algo`` on ``env``; ConfigError (one line) if there is none."""
    from acvsdps.core import registry

    if name not in PRESETS:
        raise ConfigError(f"unknown preset {name!r}: choose one of {', '.join(PRESETS)}")
    entry = registry.get(algo)
    covered = [a.display for a in (registry.get(n) for n in registry.names()) if name in a.presets]
    if name not in entry.presets:
        raise ConfigError(f"--preset {name}: rl-baselines3-zoo's hyperparameters are not there for {entry.display} (they are for {', '.join(covered)})")
    data = _data(name)
    tasks = data.get(algo, {})
    task = ZOO_TASKS.get(env)
    if task is None or task not in tasks:
        have = [e for e, t in ZOO_TASKS.items() if t in tasks]
        raise ConfigError(f"--preset {name}: rl-baselines3-zoo has no {entry.display} hyperparameters for {env} (it has them for {', '.join(have)})")
    raw = tasks[task]
    hp = {**data["defaults"][algo], **{k: v for k, v in raw.items() if k not in _META}}
    mod, fn = entry.presets[name].split(":")
    settings, budget, notes, size = getattr(importlib.import_module(mod), fn)(hp)
    src = data["source"]
    where = f"{raw['file']}:{raw['line']}" + (f", merged from {raw['merged_from']}" if "merged_from" in raw else "")
    if task != env.removeprefix("gym:"):
        notes = [f"the zoo's {task} entry", *notes]
    return Preset(name, algo, env, settings, budget, tuple(notes), f"rl-baselines3-zoo {src['commit'][:7]} {where}", size)
