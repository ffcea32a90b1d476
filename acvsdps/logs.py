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

from .config import ConfigError, TrainSpec

EPISODES = "episodes.parquet"
META = "_run.json"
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


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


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
    """Write one complete run atomically: the sidecar first, then the Parquet file by rename."""
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    records = sorted(records, key=lambda r: (r["env_steps"], r["phase"] != "train", r["episode"]))
    table = records_table(records, n_params)
    blob = json.dumps(meta, sort_keys=True, default=_json_default)
    table = table.replace_schema_metadata({b"acvsdps": blob.encode()})
    _atomic_write_bytes(path / META, blob.encode())
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    _atomic_write_bytes(path / EPISODES, sink.getvalue().to_pybytes())


def write_status(path: Path, meta: dict[str, Any]) -> None:
    """Record an incomplete run's status (e.g. interrupted) without any episodes file."""
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    (path / EPISODES).unlink(missing_ok=True)
    _atomic_write_bytes(path / META, json.dumps(meta, sort_keys=True, default=_json_default).encode())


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
    """A runs folder that cannot be read (a damaged file); one line naming the file, exit code 2."""


def _damage(f: Path) -> str | None:
    """Why the Parquet footer of ``f`` cannot be read (truncated by a full disk or an interrupted copy,
    or not Parquet at all), or None if it can."""
    try:
        pq.read_schema(f)
    except (OSError, pa.ArrowException) as e:
        return " ".join(str(e).split())[:200]
    return None


def read_runs(path: str | Path, skip_bad: bool = False) -> pd.DataFrame:
    """Every complete run under ``path`` as one tidy table (partition columns with plain dtypes).

    A damaged log raises :class:`RunsError` naming it; with ``skip_bad`` it is left out instead, and
    listed in ``df.attrs["skipped"]`` as ``{file: reason}``.
    """
    path = Path(path)
    files, skipped = [], {}
    for f in sorted(path.rglob(EPISODES)):
        why = _damage(f)
        if why is None:
            files.append(f)
        elif skip_bad:
            skipped[str(f)] = why
        else:  # one line naming the file, not a reader's traceback
            raise RunsError(f"damaged log {str(f)!r}: {why} (--skip-bad leaves such runs out and lists them)")
    if not files:
        df = pd.DataFrame(columns=list(PARTITIONS) + SCHEMA.names)
        df.attrs["skipped"] = skipped
        return df
    # partition values are read as strings (an all-digit config id must not become an integer), then typed
    part = ds.partitioning(pa.schema([(k, pa.string()) for k in PARTITIONS]), flavor="hive")
    dataset = ds.dataset([str(f) for f in files], format="parquet", partitioning=part, partition_base_dir=str(path))
    df = dataset.to_table().to_pandas()
    for k, typ in PARTITION_TYPES.items():
        if k in df:
            df[k] = df[k].astype(int) if typ is int else df[k].astype(str)
    front = [k for k in PARTITIONS if k in df]
    df = df[front + [c for c in df.columns if c not in front]]
    df.attrs["skipped"] = skipped
    return df


def read_run_metas(path: str | Path) -> list[dict[str, Any]]:
    """The ``_run.json`` of every run folder under ``path`` (complete or not), with its folder."""
    out = []
    for m in sorted(Path(path).rglob(META)):
        meta = read_meta(m.parent)
        if meta is not None:
            meta["path"] = str(m.parent)
            meta["complete"] = is_complete(m.parent)
            out.append(meta)
    return out


# -- provenance --------------------------------------------------------------------------------------
def versions() -> dict[str, str]:
    import cma
    import numba
    import torch

    from . import __version__

    return {
        "acvsdps": __version__,
        "python": platform.python_version(),
        "torch": torch.__version__,
        "numpy": np.__version__,
        "cma": cma.__version__,
        "numba": numba.__version__,
        "pandas": pd.__version__,
        "pyarrow": pa.__version__,
        "platform": platform.platform(),
    }


def code_revision() -> str:
    """``git describe``-like revision of the package's checkout (``+dirty`` if modified), or ``unknown``."""
    root = Path(__file__).resolve().parent.parent
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=5)
        if rev.returncode != 0:
            return "unknown"
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root, capture_output=True, text=True, timeout=5)
        return rev.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def now_iso() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def command_line() -> str:
    return " ".join(sys.argv)
