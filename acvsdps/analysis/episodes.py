"""Layer 1 - episodes: configurations, their labels and order, and which episodes an analysis uses.

A *configuration* is everything but the seed (the columns :data:`CONFIG_KEYS`); a *run* is a
configuration x a seed.  A configuration's ``label`` ("DDPG x1 5x5") is for display only: it is made
from the columns (:func:`config_label`), configurations are ordered by their columns
(:func:`config_order`), a study names its configurations as column values (:class:`Config`) and finds
them by those columns (:func:`resolve`); no label is parsed back.  Two configuration hashes (``cfg``)
that would share a label get the settings in which they differ appended (``" [generations=34,
episodes_per_candidate=3]"``, :func:`cfg_names`), else their hash (``" [f0b3168644]"``), so a label
names exactly one configuration.
"""

from __future__ import annotations

import dataclasses
import json
import re
import zlib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from acvsdps.analysis.options import AnalysisError, check_episodes
from acvsdps.config import parse_size
from acvsdps.core import controller
from acvsdps.core.errors import ConfigError

#: Columns that identify a configuration (a run is a configuration x a seed).
CONFIG_KEYS = ("algo", "minibatches", "size", "protocol", "env", "cfg")
RUN_KEYS = CONFIG_KEYS + ("seed",)

#: Colours for configurations a study gives none, picked by a stable hash (crc32) of the label: matplotlib's
#: tab10 without its grey, then darker hues (a study's own colours are skipped when taken, see
#: :func:`acvsdps.report.results.compute`).
OTHER_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#bcbd22", "#17becf",
                "#393b79", "#637939", "#8c6d31", "#843c39", "#7b4173")


def config_label(algo: str, minibatches: int = 0, size: str = "5x5", protocol: str = "paper", env: str = "mountaincar",
                 settings: Mapping[str, Any] | None = None) -> str:
    """A configuration's stable label: ``"DDPG x1 5x5"``, ``"DDPG x4 20x10"``, ``"CMA-ES 5x5"``;
    ``" (original)"``, ``" (gymnasium)"`` or ``" (original, gymnasium)"`` is appended when the
    protocol is not ``paper`` or the env not ``mountaincar``.  The algorithm's part is its display name and
    its entry's ``label_settings`` (:class:`acvsdps.core.registry.Algorithm`), read from ``settings`` (the
    configuration's settings by name, from its ``_run.json``); without them, from the log partition that
    holds one (``minibatches``)."""  # fmt: skip
    base = " ".join(x for x in (*_algo_label(algo, minibatches, settings), size) if x)
    extra = _variant(protocol, env)
    return base + (f" ({extra})" if extra else "")


def _variant(protocol: str, env: str) -> str:
    return ", ".join(x for x, d in ((protocol, "paper"), (env, "mountaincar")) if x != d)


def _algo_label(algo: str, minibatches: int, settings: Mapping[str, Any] | None = None) -> tuple[str, str]:
    """The registry's display name and label settings (:mod:`acvsdps.core.registry`), each from ``settings``
    or, for ``minibatches``, from its partition column; the bare name of an unregistered algorithm."""
    from acvsdps.core.registry import find

    entry = find(str(algo))
    if entry is None:
        return str(algo), ""
    parts = []
    for name, fmt in entry.label_settings:
        if settings is not None and name in settings:
            parts.append(fmt.format(settings[name]))
        elif name == "minibatches":
            parts.append(fmt.format(int(minibatches)))
    return entry.display, " ".join(parts)


def config_color(label: str) -> str:
    """The colour of a configuration no study colours (hex), by a stable hash (crc32) of its label as
    :func:`config_label` makes it from the columns (without a ``[cfg]`` suffix: every configuration hash
    of one label shares it), so a configuration has the same colour in every figure."""
    return OTHER_COLORS[zlib.crc32(label.encode()) % len(OTHER_COLORS)]


def size_params(size: str) -> int:
    """Parameters of an ``AxB`` controller (0 for a size that does not parse): orders sizes."""
    try:
        return controller.n_params(parse_size(size))
    except ConfigError:
        return 0


def config_order(algo: str, minibatches: Any, size: str, protocol: str, env: str, label: str = "") -> tuple:
    """Order of configurations in tables and legends, from their columns: the paper's protocol and
    env first, then the other variants; within one, algorithms in registry order (DDPG, CMA-ES, then
    plug-ins), then network size (parameters), minibatches, label (the settings of configurations that
    share a base label by their values: ``[batch_size=32]`` before ``[batch_size=128]``, :func:`_label_key`)."""
    from acvsdps.core.registry import names

    order = names()
    extra = _variant(str(protocol), str(env))
    algo_i = order.index(algo) if algo in order else len(order)
    return (bool(extra), extra, algo_i, str(algo), size_params(str(size)), int(minibatches) if pd.notna(minibatches) else 0, _label_key(label))


_NUMBER = re.compile(r"(-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?)")


def _label_key(label: str) -> tuple:
    """A label's place among labels of equal columns: its base text, then its ``" [...]"`` part (the
    settings in which configurations sharing a base label differ, :func:`cfg_names`) with the numbers in it
    compared as numbers, so that a grid axis runs in the order of its values (``[tau=1e-05]``,
    ``[tau=0.001]``, ``[tau=0.01]``; ``[batch_size=32]`` before ``[batch_size=128]``)."""
    base, bracket, rest = str(label).partition(" [")
    if not bracket:
        return (base, ())
    pieces = _NUMBER.split(rest)  # text, number, text, ..., text
    return (base, tuple((pieces[i], float(pieces[i + 1])) for i in range(0, len(pieces) - 1, 2)) + ((pieces[-1],),))


def ordered_labels(frame: pd.DataFrame) -> list[str]:
    """The labels of ``frame`` (any table with ``label`` and the configuration columns ``algo,
    minibatches, size, protocol, env``), each once, in :func:`config_order`."""
    if frame is None or len(frame) == 0:
        return []
    cols = ["label", "algo", "minibatches", "size", "protocol", "env"]
    keys = frame[cols].drop_duplicates("label")
    return [r.label for r in sorted(keys.itertuples(index=False), key=lambda r: config_order(r.algo, r.minibatches, r.size, r.protocol, r.env, r.label))]


#: Longest settings text a label may carry (:func:`cfg_names`); a longer one is replaced by the hash.
MAX_CFG_NAME = 48
#: Longest text of the second way of naming (the settings off the defaults, :func:`cfg_names`).
MAX_CFG_NAME_OFF_DEFAULTS = 60


def cfg_names(metas: list[dict[str, Any]]) -> dict[str, str]:
    """For the configuration hashes (``cfg``) that share a label, the settings in which they differ, as
    ``"k=v, k=v"`` (the budget and the algorithm's settings by name, from each run's ``_run.json``), for
    :func:`with_labels`: a legend then says what tells two configurations apart.  Where one of a label's
    texts would be empty, longer than :data:`MAX_CFG_NAME` characters or not unique, each of that label's
    configurations is named instead by its settings off the algorithm's defaults (:func:`default_settings`;
    the budget when it is not the default one), ``"defaults"`` for the one that has none, as long as every
    such text is unique and at most :data:`MAX_CFG_NAME_OFF_DEFAULTS` characters (a factor ladder's DDPG rungs:
    ``defaults``, ``batch_size=1``, ``optimizer=sgd``...); else all of them keep their hashes."""
    from acvsdps.core.registry import find

    by_label: dict[str, dict[str, dict[str, Any]]] = {}
    configs: dict[str, dict[str, Any]] = {}
    for m in metas:
        c, cid = m.get("config"), m.get("config_id")
        if isinstance(c, dict) and cid:
            entry = find(str(c.get("algo")))
            neutral = _plain(dict(entry.id_neutral)) if entry is not None else {}  # a setting added later: as runs before it ran
            by_label.setdefault(meta_label(m), {})[str(cid)] = {"budget": c.get("budget"), **neutral, **(c.get("settings") or {})}
            configs[str(cid)] = c
    out: dict[str, str] = {}
    for cfgs in by_label.values():
        if len(cfgs) < 2:
            continue
        keys = sorted({k for f in cfgs.values() for k in f})
        differ = [k for k in keys if len({json.dumps(f.get(k), sort_keys=True) for f in cfgs.values()}) > 1]
        texts = {cid: ", ".join(f"{k}={_setting_text(f.get(k))}" for k in differ) for cid, f in cfgs.items()}
        ok = len(set(texts.values())) == len(texts) and all(0 < len(t) <= MAX_CFG_NAME for t in texts.values())
        if not ok:
            off = _off_defaults([configs[cid] for cid in cfgs])
            if off is not None and all(len(t) <= MAX_CFG_NAME_OFF_DEFAULTS for t in off) and len(set(off)) == len(off):
                texts, ok = dict(zip(cfgs, off)), True
        out.update({cid: t if ok else cid for cid, t in texts.items()})  # all by their settings, or all by their hashes
    return out


def _off_defaults(configs: list[Mapping[str, Any]]) -> list[str] | None:
    """Each configuration's settings (its ``_run.json``'s ``config``) that are not its algorithm's defaults at its
    protocol and env, ``"k=v, k=v"`` (the budget first when it is not the default), leaving out the ones the
    columns say (:data:`COLUMN_SETTINGS`) and those off the defaults in every one of ``configs`` alike (they tell
    none apart); ``"defaults"`` for one without any.  None when an algorithm is not registered."""
    from acvsdps.core.registry import find

    offs = []
    for config in configs:
        algo, protocol, env = str(config.get("algo")), str(config.get("protocol", "paper")), str(config.get("env", "mountaincar"))
        base, entry = default_settings(algo, protocol, env), find(algo)
        if base is None or entry is None:
            return None
        off = {"budget": _setting_text(config.get("budget"))} if config.get("budget") != entry.default_budget else {}
        off.update({k: _setting_text(v) for k, v in sorted((config.get("settings") or {}).items())
                    if k in base and k not in COLUMN_SETTINGS and _plain(v) != base[k]})  # fmt: skip
        offs.append(off)
    alike = {k for k, v in offs[0].items() if all(o.get(k) == v for o in offs[1:])}
    return [", ".join(f"{k}={v}" for k, v in o.items() if k not in alike) or "defaults" for o in offs]


def _setting_text(v: Any) -> str:
    if v is None:
        return "none"
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, (list, tuple)):
        return "x".join(map(str, v))
    return str(v).lower() if isinstance(v, bool) else str(v)


def cfg_settings(metas: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Each configuration hash's settings by name (from its runs' ``_run.json``), for :func:`with_labels`."""
    return {str(m["config_id"]): dict(m["config"].get("settings") or {}) for m in metas
            if isinstance(m.get("config"), dict) and m.get("config_id")}  # fmt: skip


def with_labels(df: pd.DataFrame, names: Mapping[str, str] | None = None, settings: Mapping[str, Mapping[str, Any]] | None = None) -> pd.DataFrame:
    """``df`` with a ``label`` column (see :func:`config_label`).  When several configuration hashes
    (``cfg``) share a label (e.g. two budgets), each gets ``" [NAME]"`` appended, ``NAME`` its entry of
    ``names`` (:func:`cfg_names`: the settings in which they differ) or else its hash, so that different
    settings are never pooled.  ``settings``: each hash's settings (:func:`cfg_settings`), which the labels
    take their algorithm's label settings from."""
    if "label" in df.columns:
        return df
    out = df.copy()
    if out.empty:
        out["label"] = pd.Series(dtype=str)
        return out
    keys = out[list(CONFIG_KEYS)].drop_duplicates()
    settings = settings or {}
    keys["label"] = [config_label(r.algo, r.minibatches, r.size, r.protocol, r.env, settings.get(str(r.cfg))) for r in keys.itertuples()]
    dup = keys.groupby("label")["cfg"].transform("nunique") > 1
    names = names or {}
    keys.loc[dup, "label"] = keys.loc[dup, "label"] + " [" + keys.loc[dup, "cfg"].astype(str).map(lambda c: names.get(c, c)) + "]"
    return out.merge(keys, on=list(CONFIG_KEYS), how="left")


def meta_label(meta: dict[str, Any]) -> str:
    """The label of a run from its ``_run.json`` (see :func:`config_label`)."""
    c = meta.get("config", {})
    return config_label(c.get("algo", "?"), c.get("minibatches", 0), c.get("size", "?"), c.get("protocol", "paper"), c.get("env", "mountaincar"),
                        c.get("settings"))  # fmt: skip


#: Settings a study's configuration matches at any value unless it names them: how long a run goes (a search's
#: ``generations``; the interaction budget is no setting) and how it is tested (``eval_every``, ``eval_episodes``:
#: episodes that are not counted), so that a short run of a configuration is still that configuration.
FREE_SETTINGS = ("generations", "eval_every", "eval_episodes")
#: Settings the configuration columns already say: ``minibatches``, and the controller's kind and basis (its ``size``:
#: ``linear``, ``dmp10``).
COLUMN_SETTINGS = ("minibatches", "controller", "basis")


@dataclass(frozen=True)
class Config:
    """A configuration as a study names it, by column values and, where it is not the algorithm's default, by
    settings: ``Config("ddpg", "5x5", minibatches=1)`` (the paper's DDPG: every setting at its default),
    ``Config("ddpg", "5x5", 1, settings=(("batch_size", 1),))`` (the same with one sample per minibatch),
    ``Config("cmaes", "dmp10")`` (the controller is in the size).  It stands for every configuration hash
    (``cfg``) with those columns at a protocol and env whose settings (its runs' ``_run.json``) are the
    algorithm's defaults at that protocol and env but for the ``settings`` named (:func:`settings_match`;
    :data:`FREE_SETTINGS` at any value): a configuration with a non-default setting is never taken for one
    that names none."""

    algo: str
    size: str
    minibatches: int = 0
    settings: tuple[tuple[str, Any], ...] = ()
    """The settings it names, ``(name, value)`` pairs (a tuple setting's value a tuple); every other one at its default."""

    def __post_init__(self) -> None:
        items = self.settings.items() if isinstance(self.settings, Mapping) else self.settings
        pairs = tuple((str(k), tuple(v) if isinstance(v, list) else v) for k, v in items)
        if len({k for k, _ in pairs}) != len(pairs):
            raise AnalysisError(f"{self.algo} {self.size}: a setting named twice in {pairs!r}")
        object.__setattr__(self, "settings", pairs)

    def label(self, protocol: str = "paper", env: str = "mountaincar") -> str:
        """Its label as the runs' would read (:func:`config_label`), its named settings appended:
        ``DDPG x1 5x5 [batch_size=1]``."""
        base = config_label(self.algo, self.minibatches, self.size, protocol, env)
        return base + (f" [{settings_text(self.settings)}]" if self.settings else "")

    def matches(self, algo: Any, minibatches: Any, size: Any, protocol: Any, env: Any, at: tuple[str, str],
                settings: Mapping[str, Any] | None = None) -> bool:  # fmt: skip
        """Whether a configuration's columns are this one's at ``at = (protocol, env)`` and its ``settings``
        (by name, from its ``_run.json``; None: not known) are this one's (:func:`settings_match`)."""
        return (str(algo) == self.algo and str(size) == self.size and int(minibatches) == self.minibatches
                and (str(protocol), str(env)) == tuple(at) and settings_match(self, settings, str(protocol), str(env)))


def settings_text(pairs: tuple[tuple[str, Any], ...]) -> str:
    """``batch_size=1, optimizer=sgd``: named settings as labels write them."""
    return ", ".join(f"{k}={_setting_text(v)}" for k, v in pairs)


def _plain(v: Any) -> Any:
    """A setting's value as ``_run.json`` holds it (tuples as lists)."""
    return json.loads(json.dumps(v))


def default_settings(algo: str, protocol: str, env: str, named: tuple[tuple[str, Any], ...] = ()) -> dict[str, Any] | None:
    """Every setting of ``algo`` at ``protocol`` and ``env`` as ``make_spec`` would make it with the ``named``
    settings and no other (the protocol's, then the task's defaults: :class:`acvsdps.core.registry.Algorithm`), as
    ``_run.json`` holds them; None when the algorithm is not registered or refuses them (a setting it does not have)."""
    from acvsdps.core.registry import find

    entry = find(algo)
    if entry is None:
        return None
    given = dict(named)
    try:
        if entry.task_defaults is not None and protocol in entry.protocols:
            given = {**{k: v for k, v in entry.task_defaults(env).items() if k not in entry.protocols[protocol]}, **given}
        made = entry.make_settings(protocol, given)
    except (ConfigError, TypeError, ValueError):
        return None
    return _plain(dataclasses.asdict(made))


def settings_match(want: Config, settings: Mapping[str, Any] | None, protocol: str = "paper", env: str = "mountaincar") -> bool:
    """Whether a configuration whose settings are ``settings`` (by name, from its runs' ``_run.json``) is ``want``:
    every setting ``want`` names has its value, and every other one its default at ``protocol`` and ``env``
    (:func:`default_settings`), except :data:`COLUMN_SETTINGS` (the columns say them) and :data:`FREE_SETTINGS`
    (any value).  A setting the runs' ``_run.json`` lacks (it was added after they ran) counts at its default; one
    this code does not know is left out.  ``settings`` None (no ``_run.json``: hand-made logs): only a configuration
    that names no setting matches, by its columns alone."""
    if settings is None:
        return not want.settings
    named = dict(want.settings)
    base = default_settings(want.algo, protocol, env)
    expected = default_settings(want.algo, protocol, env, want.settings)
    if base is None or expected is None:  # not registered here, or a setting it does not have: the named ones only
        return all(k in settings and _plain(settings[k]) == _plain(v) for k, v in named.items())
    for k, v in expected.items():
        if k in COLUMN_SETTINGS or (k in FREE_SETTINGS and k not in named):
            continue
        if _plain(settings.get(k, base[k])) != v:
            return False
    return True


def configs_table(df: pd.DataFrame, settings: Mapping[str, Mapping[str, Any]] | None = None) -> pd.DataFrame:
    """One row per configuration of a labelled table (episodes or runs): its columns, ``label``,
    ``n_runs`` (distinct seeds), ``settings`` (its settings by name as JSON text, from ``settings``: each
    configuration hash's, :func:`cfg_settings`; None where not known), in :func:`config_order`."""
    cols = [*CONFIG_KEYS, "label", "n_runs", "settings"]
    if df is None or len(df) == 0:
        return pd.DataFrame(columns=cols)
    df = with_labels(df)
    t = df.groupby([*CONFIG_KEYS, "label"], sort=False, dropna=False)["seed"].nunique().rename("n_runs").reset_index()
    known = settings or {}
    t["settings"] = [json.dumps(known[str(c)], sort_keys=True) if str(c) in known else None for c in t["cfg"]]
    order = {lab: i for i, lab in enumerate(ordered_labels(t))}
    return t.assign(_o=t["label"].map(order)).sort_values("_o").drop(columns="_o").reset_index(drop=True)[cols]


def row_settings(row: Any) -> dict[str, Any] | None:
    """A configuration's settings by name from its row of :func:`configs_table` (None where not known)."""
    text = getattr(row, "settings", None)
    return json.loads(text) if isinstance(text, str) else None


def resolve(configs: pd.DataFrame, want: Config, protocol: str = "paper", env: str = "mountaincar") -> tuple[str | None, str]:
    """The label of the configuration of ``configs`` (:func:`configs_table`) that ``want`` names at
    ``protocol``/``env``, and the label wanted; when several configuration hashes match, the one with
    the most runs (then the larger label).  ``(None, wanted)`` if none does.  A configuration is ``want``
    by its columns and, where ``configs`` has them, by its settings (:meth:`Config.matches`)."""
    wanted = want.label(protocol, env)
    if configs is None or len(configs) == 0:
        return None, wanted
    hit = [r for r in configs.itertuples(index=False)
           if want.matches(r.algo, r.minibatches, r.size, r.protocol, r.env, (protocol, env), row_settings(r))]  # fmt: skip
    if not hit:
        return None, wanted
    return max(hit, key=lambda r: (int(r.n_runs), r.label)).label, wanted


# ---------------------------------------------------------------------------------------------------
# which episodes an analysis uses
# ---------------------------------------------------------------------------------------------------


def _episode_kind(algo: str, episodes: str) -> str:
    """What view ``episodes`` takes of ``algo``'s logs (its registry entry's
    :meth:`~acvsdps.core.registry.Algorithm.episode_kind`; an unregistered algorithm: its training episodes,
    or every evaluation episode for ``eval`` and ``mean``)."""
    from acvsdps.core.registry import find

    entry = find(algo)
    if entry is not None:
        return entry.episode_kind(episodes)
    if episodes == "test":
        return "test"
    return "eval" if episodes in ("eval", "mean") else "train"


#: The columns an evaluation point averages over its test episodes (``reached_goal``: all of them).
MEAN_COLUMNS = ("length", "episode_return", "discounted_return", "fitness", "action_abs_mean", "saturated_frac")


def evaluation_points(rows: pd.DataFrame) -> pd.DataFrame:
    """The ``phase=test`` rows of ``rows`` collapsed to one row per run and evaluation point (the same
    ``env_steps``): the first row's columns, :data:`MEAN_COLUMNS` averaged over its test episodes,
    ``reached_goal`` true when every one reached the goal, ``tests`` the number of episodes and
    ``return_std`` the standard deviation of their returns (ddof 0)."""
    t = rows[rows["phase"] == "test"] if "phase" in rows.columns else rows.iloc[:0]
    if t.empty:
        out = t.copy()
        out["tests"] = pd.Series(dtype=np.int64)
        out["return_std"] = pd.Series(dtype=float)
        return out
    keys = [k for k in RUN_KEYS if k in t.columns] + ["env_steps"]
    t = t.sort_values(keys + ["episode"], kind="stable")
    code = t.groupby(keys, sort=False, observed=True, dropna=False).ngroup().to_numpy()
    start = np.flatnonzero(np.r_[True, code[1:] != code[:-1]])
    n = np.diff(np.r_[start, len(t)])
    out = t.iloc[start].copy()
    for c in MEAN_COLUMNS:
        if c in t.columns:
            out[c] = np.add.reduceat(t[c].to_numpy(dtype=float), start) / n
    ret = t["episode_return"].to_numpy(dtype=float)
    mean = np.repeat(np.add.reduceat(ret, start) / n, n)
    out["return_std"] = np.sqrt(np.add.reduceat((ret - mean) ** 2, start) / n)
    out["reached_goal"] = np.logical_and.reduceat(t["reached_goal"].to_numpy(dtype=bool), start)
    out["tests"] = n
    return out


def select_episodes(df: pd.DataFrame, episodes: str = "paper") -> pd.DataFrame:
    """The episodes a curve or a sample-complexity measure uses (see :data:`EPISODE_VIEWS`): for each
    algorithm, what its registry entry says the view takes of its logs; ``test``: one row per evaluation
    point (:func:`evaluation_points`)."""
    check_episodes(episodes)
    if episodes == "test":
        return evaluation_points(df)
    masks = []
    for algo in df["algo"].unique() if len(df) else ():
        a = df["algo"] == algo
        kind = _episode_kind(str(algo), episodes)
        if kind in ("train", "candidates"):
            masks.append(a & (df["phase"] == "train"))
        elif kind == "eval":
            masks.append(a & (df["phase"] == "eval"))
        elif kind == "mean":
            masks.append(a & (df["phase"] == "eval") & (df["candidate"] == -1))
    mask = np.logical_or.reduce(masks) if masks else np.zeros(len(df), bool)
    return df[mask]


def run_table(df: pd.DataFrame, x: str = "env_steps") -> pd.DataFrame:
    """One row per run: configuration keys, ``label``, ``seed``, ``n_params`` and ``end`` (the run's
    final counted interaction count = the largest ``env_steps`` of any of its episodes; with ``x``
    another column, its largest value: :mod:`acvsdps.analysis.walltime`'s seconds)."""
    df = with_labels(df)
    if df.empty:
        return pd.DataFrame(columns=list(RUN_KEYS) + ["label", "n_params", "end"])
    g = df.groupby(list(RUN_KEYS) + ["label"], sort=False)
    out = g.agg(n_params=("n_params", "first"), end=(x, "max")).reset_index()
    return sort_runs(out)


def sort_runs(t: pd.DataFrame) -> pd.DataFrame:
    """Rows of runs in configuration order (:func:`config_order`), then by seed."""
    if t.empty:
        return t.reset_index(drop=True)
    order = {lab: i for i, lab in enumerate(ordered_labels(t))}
    return t.assign(_o=t["label"].map(order)).sort_values(["_o", "seed"]).drop(columns="_o").reset_index(drop=True)


def ordered_episodes(g: pd.DataFrame) -> pd.DataFrame:
    """A run's episodes in the order they finished (by counted interactions, then episode index)."""
    return g.sort_values(["env_steps", "episode"], kind="stable")


def chosen_by_run(df: pd.DataFrame, episodes: str = "paper", x: str = "env_steps") -> Iterator[tuple[Any, pd.DataFrame | None]]:
    """Per run, in :func:`run_table` order: ``(its row of the run table, its chosen episodes in the order
    they finished)``, None for a run with no chosen episode; the row's ``end`` is the largest ``x``."""
    df = with_labels(df)
    sel = select_episodes(df, episodes)
    by_run = {k: ordered_episodes(g) for k, g in sel.groupby(list(RUN_KEYS), sort=False)}
    for r in run_table(df, x).itertuples(index=False):
        g = by_run.get(tuple(getattr(r, k) for k in RUN_KEYS))
        yield r, (g if g is not None and len(g) else None)


def meta_policy(meta: dict[str, Any], which: str = "final") -> tuple[np.ndarray, tuple[int, int], str, str, str, str]:
    """A run's policy from its metadata: ``(params, hidden, activation, output, env, later)``; ``which``: final or best;
    ``later`` the activation of the MLP's hidden layers after the first (tanh for a run logged before it existed).
    ``hidden`` describes the controller (:func:`acvsdps.core.controller.describe`: the MLP's hidden sizes,
    ``("linear",)`` or ``("dmp", K, steps)``); :func:`acvsdps.core.controller.policy` acts with it."""
    c = meta["config"]
    s = c.get("settings", {})
    params = meta.get("best_params") if which == "best" else meta.get("final_params")
    if params is None:
        raise AnalysisError(f"run {meta.get('path', '?')} has no {which}_params")
    kind = s.get("controller", "mlp")
    params, hidden = np.asarray(params, float).ravel(), controller.describe(kind, c["hidden"], s.get("basis", 10), s.get("dmp_steps", 200))
    need = controller.described_n_params(hidden)
    if params.size != need:
        name = controller.kind_label(kind, c["hidden"], s.get("basis", 10))
        raise AnalysisError(f"run {meta.get('path', '?')}: {which}_params has {params.size} entries, a {name} controller needs {need}")
    return params, hidden, s.get("activation", "relu"), s.get("actor_output", "tanh"), c.get("env", "mountaincar"), s.get("later_activation", "tanh")
