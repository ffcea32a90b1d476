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


#: What marks a module that compiles kernels: a line that decorates a function with numba's jit (``@njit(...)``,
#: ``@numba.njit``, ``@nb.jit``...), not a mention of it (this module's docstrings mention it and compile nothing).
_KERNEL_MARK = rb"^[ \t]*@[ \t]*(?:numba\.|nb\.)?n?jit\b"


def _kernel_modules(package: _Path) -> list[_Path]:
    """The modules whose contents a compiled kernel depends on: those that compile kernels, and the package's
    modules they import from (numba freezes an imported constant, such as ``envs/constants.py``'s gravity, into the
    compiled code, and inlines an imported kernel).  The imports are read with a pattern, not parsed: this runs
    at every start of a process (a few milliseconds)."""
    import re

    pkg = re.escape(package.name).encode()
    imports = re.compile(rb"^[ \t]*(?:from[ \t]+(" + pkg + rb"(?:\.\w+)*)[ \t]+import[ \t]+(\([^)]*\)|[^\n#]*)|import[ \t]+(" + pkg + rb"(?:\.\w+)*))",
                         re.MULTILINE)  # fmt: skip
    texts = {f: f.read_bytes() for f in sorted(package.rglob("*.py"))}
    mark = re.compile(_KERNEL_MARK, re.MULTILINE)
    kernels = [f for f, text in texts.items() if mark.search(text)]
    root, out = package.parent, {f.resolve() for f in kernels}
    for f in kernels:
        for m in imports.finditer(texts[f]):
            module = (m.group(1) or m.group(3)).decode()
            # "from a.b import c, d as e": a.b, and a.b.c, a.b.d where those are modules
            names = [module] + [f"{module}.{n.split()[0]}" for n in m.group(2).decode().strip("()").split(",") if n.strip()] if m.group(1) else [module]
            for mod in names:
                for cand in (root / (mod.replace(".", "/") + ".py"), root / mod.replace(".", "/") / "__init__.py"):
                    if cand.is_file():
                        out.add(cand.resolve())
    return sorted(out)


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

