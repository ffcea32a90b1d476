"""Per-episode Parquet logs: schema, Hive-partitioned layout, atomic writes, reading a runs folder.

Layout (one folder per run = one configuration x one seed)::

    runs/algo=ddpg/minibatches=4/size=5x5/protocol=paper/env=mountaincar/cfg=c1a2b3c4d5/seed=0/
        episodes.parquet   one row per episode (the commit point: a run is complete iff this exists)
        _run.json          resolved configuration, versions, revision, times, status, final parameters

The partition keys (``algo, minibatches, size, protocol, env, cfg, seed``) are not repeated inside the
file, so ``pandas.read_parquet("runs/")`` returns every run as one table with those columns (as
categoricals); :func:`read_runs` returns the same table with plain dtypes.  Files starting with ``_`` or
``.`` are ignored by Parquet readers, which is why the sidecar and temporary files are named so.
See ``docs/schema.md``.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.dataset as ds
import pyarrow.parquet as pq

from acvsdps import PACKAGE
from acvsdps.config import TrainSpec
from acvsdps.core.errors import ConfigError
from acvsdps.run.versions import library_version

EPISODES = "episodes.parquet"
META = "_run.json"
#: Version of the log format (the columns below, the layout, the metadata).  ``write_run`` records it as
#: ``schema_version`` in the JSON metadata (the Parquet footer's ``acvsdps`` key and ``_run.json``);
#: ``read_runs`` refuses a log of another version.  Logs of acvsdps before the field have none and
#: count as version 1 when their columns are :data:`SCHEMA` (the format did not change).
SCHEMA_VERSION = 1
PARTITIONS = ("algo", "minibatches", "size", "protocol", "env", "cfg", "seed")
PARTITION_TYPES = {"algo": str, "minibatches": int, "size": str, "protocol": str, "env": str, "cfg": str, "seed": int}

#: In-file columns, in order, with their Arrow types.  Every file has all of them (NaN where not applicable).
SCHEMA = pa.schema(
    [
        ("n_params", pa.int32()),
        ("episode", pa.int64()),
        ("phase", pa.string()),
        ("env_steps", pa.int64()),
        ("length", pa.int32()),
        ("episode_return", pa.float64()),
        ("discounted_return", pa.float64()),
        ("reached_goal", pa.bool_()),
        ("generation", pa.int32()),
        ("candidate", pa.int32()),
        ("updates", pa.int64()),
        ("wall_time_s", pa.float64()),
        ("sigma_e", pa.float64()),
        ("fitness", pa.float64()),
        ("sigma", pa.float64()),
        ("action_abs_mean", pa.float64()),
        ("saturated_frac", pa.float64()),
    ]
)


def run_dir(out: str | Path, spec: TrainSpec, seed: int) -> Path:
    """The folder of one run (configuration x seed)."""
    return (
        Path(out)
        / f"algo={spec.algo}"
        / f"minibatches={spec.minibatches}"
        / f"size={spec.size}"
        / f"protocol={spec.protocol}"
        / f"env={spec.env}"
        / f"cfg={spec.config_id()}"
        / f"seed={seed}"
    )


def is_complete(path: Path) -> bool:
    return (Path(path) / EPISODES).is_file()


def read_meta(path: Path) -> dict[str, Any] | None:
    try:
        return json.loads((Path(path) / META).read_text())
    except (OSError, ValueError):
        return None


def write_temporary(path: Path, data: bytes) -> Path:
    """``data`` in a hidden temporary file beside ``path``, on disk (fsync); removed again if the write
    fails (a full disk), so a failed write leaves nothing behind."""
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
    except OSError as e:
        tmp.unlink(missing_ok=True)
        raise OSError(e.errno, e.strerror, str(path)) from None  # name the file the user knows
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return tmp


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (a temporary ``.``-file beside it, fsync, rename): a failed
    write (a full disk) never leaves a partial file in place of a good one, nor a temporary file; an
    OSError names ``path``.  The one atomic writer of logs, checkpoints, figures and reports."""
    tmp = write_temporary(path, data)
    try:
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def records_table(records: list[dict[str, Any]], n_params: int) -> pa.Table:
    """Records (dicts from a backend) -> an Arrow table with exactly :data:`SCHEMA`."""
    df = pd.DataFrame.from_records(records)
    df["n_params"] = n_params
    cols = {}
    for f in SCHEMA:
        if f.name in df:
            col = df[f.name]
        else:
            col = pd.Series(np.nan, index=df.index)
        cols[f.name] = pa.array(col.to_numpy(), type=f.type, from_pandas=True)
    return pa.table(cols, schema=SCHEMA)


def write_run(path: Path, records: list[dict[str, Any]], meta: dict[str, Any], n_params: int) -> None:
    """Write one complete run atomically: both files to temporary files first (so a full disk leaves
    what was there as it was), then the sidecar and, last, the Parquet file (the commit point) by rename."""
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    records = sorted(records, key=lambda r: (r["env_steps"], r["phase"] != "train", r["phase"], r["episode"]))  # eval before test
    table = records_table(records, n_params)
    meta = {**meta, "schema_version": SCHEMA_VERSION}
    blob = json.dumps(meta, sort_keys=True, default=_json_default)
    table = table.replace_schema_metadata({b"acvsdps": blob.encode()})
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    tmp_meta = write_temporary(path / META, blob.encode())
    try:
        tmp_log = write_temporary(path / EPISODES, sink.getvalue().to_pybytes())
    except BaseException:
        tmp_meta.unlink(missing_ok=True)
        raise
    os.replace(tmp_meta, path / META)
    os.replace(tmp_log, path / EPISODES)


def write_status(path: Path, meta: dict[str, Any]) -> None:
    """Record an incomplete run's status (e.g. interrupted) without any episodes file."""
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    (path / EPISODES).unlink(missing_ok=True)
    atomic_write_bytes(path / META, json.dumps(meta, sort_keys=True, default=_json_default).encode())


def _json_default(x: Any) -> Any:
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.floating,)):
        return float(x)
    if isinstance(x, (np.bool_,)):
        return bool(x)
    raise TypeError(f"not JSON serialisable: {type(x)}")


class RunsError(ConfigError):
    """A runs folder that cannot be read (a damaged, foreign or misplaced file, or one of another schema
    version); one line naming the file, exit code 2."""


_SKIP_HINT = " (--skip-bad leaves such runs out and lists them)"


def _version_problem(version: Any) -> str | None:
    if version == SCHEMA_VERSION and type(version) is int:
        return None
    return f"schema version {version!r}, this acvsdps reads version {SCHEMA_VERSION} only" + (
        " (written by a newer acvsdps?)" if isinstance(version, int) and version > SCHEMA_VERSION else ""
    )


def _own_partitions(meta: dict[str, Any]) -> dict[str, Any]:
    """A log's own partition values (:data:`PARTITIONS`), from the ``acvsdps`` metadata of its Parquet footer."""
    config = meta.get("config") if isinstance(meta.get("config"), dict) else {}
    return {"cfg": meta.get("config_id"), "seed": meta.get("seed"), **{k: config.get(k) for k in ("algo", "minibatches", "size", "protocol", "env")}}


def _read_partial(f: Path, base: Path) -> pd.DataFrame:
    """The log ``f`` whose folders under ``base`` lack some of the partition levels (``report runs/algo=ddpg``,
    a run folder copied alone): the levels its path has, the others from its footer (its own configuration
    and seed, which :func:`_damage` has checked against the levels present)."""
    values = _own_partitions(json.loads(pq.read_schema(f).metadata[b"acvsdps"]))
    for part in f.parent.relative_to(base).parts:
        k, eq, v = part.partition("=")
        if eq and k in values:
            values[k] = v
    df = pq.read_table(f).to_pandas()
    for k in PARTITIONS:
        df[k] = None if values[k] is None else str(values[k])  # none in the footer either: missing, as the reader gives it
    return df


def _damage(f: Path, base: Path) -> str | None:
    """Why the log ``f`` cannot be read as one of this acvsdps's runs, as ``"<what> <file>: <why>"``,
    or None.  Checks, from the Parquet footer alone (no row is read): the footer is readable (else
    *damaged log*); it carries acvsdps's metadata (else *foreign file*, e.g. a table of someone
    else's saved under our name); its schema version is :data:`SCHEMA_VERSION` (none: version 1);
    its columns and types are :data:`SCHEMA`; and the folder it lies in (``algo=``, ..., ``cfg=``,
    ``seed=``) is its own configuration and seed: a run copied or moved into another configuration's
    folder would otherwise be pooled with runs of a different configuration under one label."""
    try:
        schema = pq.read_schema(f)
    except (OSError, pa.ArrowException) as e:
        return f"damaged log {f}: {' '.join(str(e).split())[:200]}"
    raw = (schema.metadata or {}).get(b"acvsdps")
    if raw is None:
        return f"foreign file {f}: not an acvsdps log (no 'acvsdps' metadata in its Parquet footer)"
    try:
        meta = json.loads(raw)
    except ValueError:
        meta = None
    if not isinstance(meta, dict):
        return f"damaged log {f}: the 'acvsdps' metadata in its Parquet footer is not a JSON object"
    version = meta.get("schema_version", 1)
    why = _version_problem(version)
    if why is not None:
        return f"log of another schema version {f}: {why}"
    have = {x.name: x.type for x in schema}
    want = {x.name: x.type for x in SCHEMA}
    diff = [f"missing {', '.join(k for k in want if k not in have)}"] if set(want) - set(have) else []
    diff += [f"unexpected {', '.join(k for k in have if k not in want)}"] if set(have) - set(want) else []
    diff += [f"{k} is {have[k]}, not {t}" for k, t in want.items() if k in have and have[k] != t]
    if diff:
        old = "" if "schema_version" in meta else " (no schema version: read as version 1)"
        return f"foreign file {f}: its columns are not those of acvsdps schema version {SCHEMA_VERSION}{old}: {'; '.join(diff)}"
    own = _own_partitions(meta)
    try:
        rel = f.parent.relative_to(base).parts
    except ValueError:
        rel = ()
    for part in rel:
        k, eq, v = part.partition("=")
        if eq and k in own and own[k] is not None and str(own[k]) != v:
            if k == "cfg":
                return (f"misplaced run {f}: it is a run of configuration {own[k]} but lies under cfg={v}, "
                        f"so runs of two configurations ({own[k]} and {v}) would be pooled under one label")
            return f"misplaced run {f}: its metadata says {k}={own[k]} but it lies under {k}={v}"
    return None


def read_runs(path: str | Path, skip_bad: bool = False) -> pd.DataFrame:
    """Every complete run under ``path`` as one tidy table (partition columns with plain dtypes).

    A log that cannot be read as one of ours (damaged, foreign, of another schema version, or lying
    in another configuration's folder: :func:`_damage`), or whose ``_run.json`` beside it is
    damaged (:func:`_checked_meta`), raises :class:`RunsError` naming the file; with ``skip_bad`` the
    run is left out instead, and listed in ``df.attrs["skipped"]`` as ``{file: "<what> <file>: <why>"}``.
    """
    path = Path(path)
    files, skipped = [], {}
    for f in sorted(path.rglob(EPISODES)):
        why = _damage(f, path)
        f_bad = f
        if why is None and (f.parent / META).exists():
            why = _checked_meta(f.parent / META)[1]
            f_bad = f.parent / META
        if why is None:
            files.append(f)
        elif skip_bad:
            skipped[str(f_bad)] = why
        else:  # one line naming the file, not a reader's traceback
            raise RunsError(why + _SKIP_HINT)
    if not files:
        df = pd.DataFrame(columns=list(PARTITIONS) + SCHEMA.names)
        df.attrs["skipped"] = skipped
        return df
    # partition values are read as strings (an all-digit config id must not become an integer), then typed;
    # a log whose path lacks some levels (a folder below the runs' root) takes them from its footer
    full, partial = [], []
    for f in files:
        (full if set(PARTITIONS) <= {p.partition("=")[0] for p in f.parent.relative_to(path).parts} else partial).append(f)
    frames = []
    if full:
        part = ds.partitioning(pa.schema([(k, pa.string()) for k in PARTITIONS]), flavor="hive")
        dataset = ds.dataset([str(f) for f in full], format="parquet", partitioning=part, partition_base_dir=str(path))
        frames.append(dataset.to_table().to_pandas())
    frames += [_read_partial(f, path) for f in partial]
    df = frames[0] if len(frames) == 1 else pd.concat(frames, ignore_index=True)
    for k, typ in PARTITION_TYPES.items():
        if k in df:
            df[k] = df[k].astype(int) if typ is int else df[k].astype(str)
    front = [k for k in PARTITIONS if k in df]
    df = df[front + [c for c in df.columns if c not in front]]
    df.attrs["skipped"] = skipped
    return df


def _checked_meta(m: Path) -> tuple[dict[str, Any] | None, str | None]:
    """The ``_run.json`` ``m`` and None, or None and why it cannot be read (``"<what> <file>: <why>"``):
    not valid JSON (truncated, say), not an acvsdps run's metadata, or of another schema version
    (none: version 1)."""
    try:
        meta = json.loads(m.read_text())
    except OSError as e:
        return None, f"unreadable metadata {m}: {e.strerror or e}"
    except ValueError as e:  # invalid JSON, e.g. truncated, or not UTF-8
        return None, f"damaged metadata {m}: not valid JSON ({' '.join(str(e).split())[:120]})"
    if not isinstance(meta, dict) or not isinstance(meta.get("config"), dict):
        return None, f"foreign file {m}: not an acvsdps run's metadata (no 'config' object)"
    why = _version_problem(meta.get("schema_version", 1))
    if why is not None:
        return None, f"metadata of another schema version {m}: {why}"
    return meta, None


def read_run_metas(path: str | Path, skip_bad: bool = False, skipped: dict[str, str] | None = None) -> list[dict[str, Any]]:
    """The ``_run.json`` of every run folder under ``path`` (complete or not), with its folder.

    A damaged, foreign or other-version ``_run.json`` (:func:`_checked_meta`) raises
    :class:`RunsError` naming it; with ``skip_bad`` it is left out, and added to ``skipped``
    (``{file: "<what> <file>: <why>"}``) when given."""
    out = []
    for m in sorted(Path(path).rglob(META)):
        meta, why = _checked_meta(m)
        if meta is None:
            if not skip_bad:
                raise RunsError(f"{why}{_SKIP_HINT}")
            if skipped is not None:
                skipped[str(m)] = str(why)
            continue
        meta["path"] = str(m.parent)
        meta["complete"] = is_complete(m.parent)
        out.append(meta)
    return out


# -- provenance --------------------------------------------------------------------------------------
def versions() -> dict[str, str]:
    import numba
    import torch

    from acvsdps import __version__

    return {
        "acvsdps": __version__,
        "python": platform.python_version(),
        "torch": torch.__version__,
        "numpy": np.__version__,
        "cma": library_version("cma"),
        "numba": numba.__version__,
        "pandas": pd.__version__,
        "pyarrow": pa.__version__,
        "platform": platform.platform(),
    }


#: The folder that holds the acvsdps package: a clone's root, where git is asked.
CHECKOUT = PACKAGE.parent

#: What ``+dirty`` watches (:func:`code_revision`): the code that runs and its dependencies, not the docs,
#: results or tests of the checkout (regenerating ``docs/results`` in place must not mark its own runs).
CODE_PATHS = ("acvsdps", "pyproject.toml")


def code_revision(root: Path | None = None) -> str:
    """The commit of the package's checkout, with ``+dirty`` if its code (:data:`CODE_PATHS`) differs
    from that commit; ``unknown`` outside a git checkout."""
    root = CHECKOUT if root is None else Path(root)
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=5)
        if rev.returncode != 0:
            return "unknown"
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", *CODE_PATHS], cwd=root, capture_output=True,
                               text=True, timeout=5)
        return rev.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def now_iso() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def command_line() -> str:
    return " ".join(sys.argv)
