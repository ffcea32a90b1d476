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


#: What marks a module that compiles kernels (a numba decorator: ``@njit``, ``numba.njit(...)``, ``@numba.jit``).
_KERNEL_MARKS = (b"njit", b"numba.jit", b"nb.jit")


def _kernel_modules(package: _Path) -> list[_Path]:
    """The modules whose contents a compiled kernel depends on: those that compile kernels, and the package's
    modules they import from (numba freezes an imported constant, such as ``envs/constants.py``'s gravity, into the
    compiled code, and inlines an imported kernel).  The imports are read with a pattern, not parsed: this runs
    at every start of a process (a few milliseconds)."""
    import re

    name = _re_escape(package.name)
    imports = re.compile(rb"^[ \t]*(?:from[ \t]+(" + name + rb"(?:\.\w+)*)[ \t]+import[ \t]+(\([^)]*\)|[^\n#]*)|import[ \t]+(" + name + rb"(?:\.\w+)*))",
                         re.MULTILINE)  # fmt: skip
    files = sorted(package.rglob("*.py"))
    kernels = [f for f in files if any(m in f.read_bytes() for m in _KERNEL_MARKS)]
    root, out = package.parent, {f.resolve() for f in kernels}
    for f in kernels:
        for m in imports.finditer(f.read_bytes()):
            module = (m.group(1) or m.group(3)).decode()
            names = [module] + [f"{module}.{a.split()[0]}" for a in re.split(r"[,\s]*,[,\s]*", m.group(2).decode().strip("()\n \t")) if a.strip()] \
                if m.group(1) else [module]  # fmt: skip
            for mod in names:
                for cand in (root / (mod.replace(".", "/") + ".py"), root / mod.replace(".", "/") / "__init__.py"):
                    if cand.is_file():
                        out.add(cand.resolve())
    return sorted(out)


def _re_escape(text: str) -> bytes:
    import re

    return re.escape(text).encode()


def numba_cache_dir(package: _Path = PACKAGE) -> _Path:
    """Where this package's compiled kernels are cached: ``__pycache__/numba-<hash>`` in the package, the hash
    of the modules a kernel depends on (:func:`_kernel_modules`: their paths in the package and contents).

    Numba alone keys a cached function on its own file's timestamp only, so a function that inlines a building
    block from another module (DDPG's update inlines :mod:`acvsdps.numerics.kernels`' ``adam``, ``dense``...), or
    reads a constant of another (the car's dynamics, :mod:`acvsdps.envs.constants`), kept its old compiled code
    after that module changed, until its own file changed too: stale numbers after an update in place (seen while
    the factor ladder's settings were built).  Keyed on the contents of those modules, a change of any of them
    recompiles everything once, an edit elsewhere (the search's driver, the logs, the CLI) recompiles nothing, and
    an unchanged checkout, a copy of it or a Ray worker's shipped package reuses its cache."""
    import hashlib

    package = _Path(package).resolve()
    h = hashlib.sha1()
    for f in _kernel_modules(package):
        h.update(f.relative_to(package).as_posix().encode() + b"\0" + f.read_bytes())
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

