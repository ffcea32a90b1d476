"""acvsdps: how many interactions does a learner need?  DDPG vs CMA-ES on continuous mountain car."""

import os as _os
from pathlib import Path as _Path

# One BLAS/OpenMP thread per process (unless the user set otherwise): parallelism comes from batching
# seeds and from worker processes.  A multithreaded BLAS on pycma's small eigendecompositions
# oversubscribes the cores beside other jobs and ran CMA-ES 20x10 about ten times slower (measured).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_var, "1")

__version__ = "0.1.0"

#: The folder of this acvsdps package (what a process imported: a checkout's, an install's or a copy shipped to a Ray task).
PACKAGE = _Path(__file__).resolve().parent


def numba_cache_dir(package: _Path = PACKAGE) -> _Path:
    """Where this package's compiled kernels are cached: ``__pycache__/numba-<hash>`` in the package, the hash
    of every module of the package that mentions numba (their paths and contents).

    Numba alone keys a cached function on its own file's timestamp only, so a function that inlines a building
    block from another module (DDPG's update inlines :mod:`acvsdps.numerics.kernels`' ``adam``, ``dense``...)
    kept its old compiled code after that module changed, until its own file changed too: stale numbers after an
    update in place (seen while the factor ladder's settings were built).  Keyed on the contents of every kernel
    module, a change anywhere recompiles everything once, and an unchanged checkout, a copy of it or a Ray
    worker's shipped package reuses its cache."""
    import hashlib

    h = hashlib.sha1()
    for f in sorted(package.rglob("*.py")):
        text = f.read_bytes()
        if b"numba" in text:
            h.update(f.relative_to(package).as_posix().encode() + b"\0" + text)
    return package / "__pycache__" / f"numba-{h.hexdigest()[:12]}"


def _set_numba_cache() -> None:
    """``NUMBA_CACHE_DIR`` = :func:`numba_cache_dir`, unless the user set it or the package is not writable
    (then numba's own default, beside each module)."""
    if "NUMBA_CACHE_DIR" in _os.environ:
        return
    d = numba_cache_dir()
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError:
        return
    _os.environ["NUMBA_CACHE_DIR"] = str(d)


_set_numba_cache()

