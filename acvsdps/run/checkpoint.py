"""Checkpoints: one file per unfinished run, holding only arrays and JSON that acvsdps wrote.

A checkpoint is ``seed=N/_checkpoint.npz`` in the run's folder: a NumPy ``.npz`` archive (read with
``allow_pickle=False``, so nothing in it can run code) whose entry ``__meta__`` is UTF-8 JSON and whose
other entries are the arrays the JSON refers to.  It holds everything a seed needs to go on exactly
where it stopped - networks, optimiser moments, replay buffer, noise, random-stream states and
unread blocks, the environment, episode counters, pycma's state, and the log records not yet written -
and it is written atomically (temporary file, fsync, rename), so a kill at any moment leaves either the
previous checkpoint or the new one, never a mix.

Each checkpoint names the code and configuration that wrote it; :func:`load` refuses (one line) a
checkpoint of another configuration, engine, code fingerprint or numeric library version.

State trees
    :func:`pack` turns a tree of dicts, lists, tuples, scalars (Python and NumPy), ``None`` and arrays
    into JSON plus arrays; :func:`unpack` reverses it exactly (NumPy scalar types and array dtypes are
    kept).  (The attribute graph of a pycma optimiser is captured beside CMA-ES:
    :mod:`acvsdps.algos.cmaes.state`.)
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import time
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from acvsdps import PACKAGE
from acvsdps.core.errors import CheckpointError
from acvsdps.run.logs import write_temporary
from acvsdps.run.versions import library_version, numeric_versions  # noqa: F401  (checkpoint.numeric_versions: the runner's and tests' name)

FILE = "_checkpoint.npz"
FORMAT = 1
_META = "__meta__"


# -- identity of the code that writes a checkpoint -----------------------------------------------
_FINGERPRINT: str | None = None


def code_fingerprint() -> str:
    """SHA-256 (16 hex digits) of the package's Python sources: changes with any edit, committed or not."""
    global _FINGERPRINT
    if _FINGERPRINT is None:
        root = PACKAGE
        h = hashlib.sha256()
        for f in sorted(root.rglob("*.py")):
            h.update(str(f.relative_to(root)).encode())
            h.update(b"\0")
            h.update(f.read_bytes())
            h.update(b"\0")
        _FINGERPRINT = h.hexdigest()[:16]
    return _FINGERPRINT


def path_of(run_dir: Path) -> Path:
    return Path(run_dir) / FILE


def save(run_dir: Path, meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> Path:
    """Write ``meta`` (JSON) and ``arrays`` as the run's checkpoint, atomically."""
    path = path_of(run_dir)
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = {"format": FORMAT, "written_at": time.time(), **meta}
    # keys in their order (not sorted): a restored object graph refers back to paths met before
    blob = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    buf = io.BytesIO()
    np.savez(buf, **{_META: blob}, **arrays)
    tmp = write_temporary(path, buf.getbuffer())  # a full disk: the previous checkpoint stays, no temporary file
    pause = float(os.environ.get("ACVSDPS_TEST_CHECKPOINT_PAUSE", "0") or 0)
    if pause > 0:  # tests only: widen the window in which a kill lands during the write (before the commit)
        time.sleep(pause)
    os.replace(tmp, path)
    return path


def read(path: Path, data: bytes | None = None) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The meta and arrays of a checkpoint file (or of ``data``, that file's bytes sent from elsewhere:
    the Ray executor's workers); CheckpointError (one line naming the file) if it cannot be read."""
    try:
        with np.load(path if data is None else io.BytesIO(data), allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        meta = json.loads(bytes(arrays.pop(_META)).decode())
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as e:
        raise CheckpointError(f"damaged checkpoint {str(path)!r}: {' '.join(str(e).split())[:160]} (--restart discards it)") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        got = meta.get("format") if isinstance(meta, dict) else "?"
        raise CheckpointError(f"checkpoint {str(path)!r} has format {got}, this acvsdps reads {FORMAT} (--restart discards it)")
    return meta, arrays


def check(path: Path, meta: dict[str, Any], expect: dict[str, Any]) -> None:
    """Refuse (CheckpointError, one line) a checkpoint written by other code or for another run."""
    for key, what in (("config_id", "configuration"), ("config", "configuration"), ("seed", "seed"), ("engine", "engine"), ("device", "device")):
        if meta.get(key) != expect.get(key):
            got, want = meta.get(key), expect.get(key)
            if key == "config":
                diff = sorted(k for k in set(got or {}) | set(want or {}) if (got or {}).get(k) != (want or {}).get(k))
                got, want = "differs in " + ", ".join(diff), ""
            raise CheckpointError(
                f"checkpoint {str(path)!r} is of another {what} ({got}{' vs ' + str(want) if want != '' else ''}): "
                "run the command that wrote it, or pass --restart to discard it"
            )
    if meta.get("code_fingerprint") != expect["code_fingerprint"]:
        raise CheckpointError(
            f"checkpoint {str(path)!r} was written by other code (revision {meta.get('code_revision')}, sources {meta.get('code_fingerprint')}; "
            f"this is {expect.get('code_revision')}, {expect['code_fingerprint']}): resume with that code, or pass --restart to discard it"
        )
    if meta.get("versions") != expect["versions"]:
        got, want = meta.get("versions") or {}, expect["versions"]
        diff = ", ".join(f"{k} {got.get(k)} vs {want[k]}" for k in want if got.get(k) != want[k])
        raise CheckpointError(f"checkpoint {str(path)!r} was written with other library versions ({diff}): resume with those, or pass --restart to discard it")


def remove(run_dir: Path) -> None:
    """Delete the run's checkpoint and any temporary file a killed writer left."""
    run_dir = Path(run_dir)
    path_of(run_dir).unlink(missing_ok=True)
    for tmp in run_dir.glob(f".{FILE}.tmp*"):
        tmp.unlink(missing_ok=True)
