"""Writing a command's outputs: each file atomically, and a whole output folder all or nothing
(:func:`staged_output`), so that a failed write (a full disk, a read-only folder) leaves it as it was."""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from acvsdps.core.errors import ConfigError


def write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (:func:`acvsdps.run.logs.atomic_write_bytes`)."""
    from acvsdps.run.logs import atomic_write_bytes

    atomic_write_bytes(Path(path), data)


@contextlib.contextmanager
def staged_output(out_dir: str | Path, written: list[Path] | None = None) -> Iterator[Path]:
    """Write a command's outputs all or nothing: yields a hidden staging folder inside ``out_dir``;
    when the block ends, every file written there is renamed into place (renames within one file
    system need no space), and the staging folder is removed whatever happens.  ``written``: the
    paths renamed into place are appended to it.

    A failed write (a full disk, a read-only folder) or any error in the block leaves ``out_dir`` as
    it was: no partial file replaces a good one, and no earlier figure is replaced by a new one while
    others stay old.  (Only a rename failing after every target was checked, say the folder made
    read-only meanwhile, could leave some files new.)  An OSError becomes a one-line
    :class:`ConfigError` naming the file in ``out_dir`` it was meant for."""
    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        stage = Path(tempfile.mkdtemp(prefix=".acvsdps-staging-", dir=out_dir))
    except OSError as e:
        raise ConfigError(f"cannot write into output folder {str(out_dir)!r}: {e.strerror or e}") from None
    renamed = 0
    try:
        yield stage
        moves = [(src, out_dir / src.relative_to(stage)) for src in sorted(stage.rglob("*")) if src.is_file()]
        for _, dst in moves:  # check every target before the first rename: a failure here changes nothing
            if dst.is_dir():
                raise ConfigError(f"cannot write {str(dst)!r}: a folder of that name is in the way (nothing in {str(out_dir)!r} was changed)")
            dst.parent.mkdir(parents=True, exist_ok=True)
        for src, dst in moves:
            os.replace(src, dst)
            renamed += 1
            if written is not None:
                written.append(dst)
    except OSError as e:
        name = str(e.filename) if e.filename else str(out_dir)
        if name.startswith(str(stage)):
            name = str(out_dir / Path(name).relative_to(stage))
        code = f" [{errno.errorcode[e.errno]}]" if e.errno in errno.errorcode else ""
        what = f"{renamed} file(s) in {str(out_dir)!r} were already replaced" if renamed else f"nothing in {str(out_dir)!r} was changed"
        raise ConfigError(f"cannot write {name!r}: {e.strerror or e}{code} ({what})") from None
    finally:
        shutil.rmtree(stage, ignore_errors=True)
