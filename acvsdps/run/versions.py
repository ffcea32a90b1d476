"""The versions of the libraries a run's numbers depend on, as written in its checkpoints
(:mod:`.checkpoint`) and its logs' metadata (:func:`acvsdps.run.logs.versions`)."""

from __future__ import annotations

import numpy as np


def library_version(name: str) -> str:
    """An installed library's version, read from its distribution's metadata when it is not imported yet:
    importing pycma only for its ``__version__`` imported SciPy's stats and Matplotlib with it, 2.3 s of
    every DDPG process's start.  The same string as the module's ``__version__`` (tests/test_logs_cli.py)."""
    import importlib.metadata
    import sys

    mod = sys.modules.get(name)
    if mod is not None and hasattr(mod, "__version__"):
        return str(mod.__version__)
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:  # on the path without its metadata: ask the module
        import importlib

        return str(importlib.import_module(name).__version__)


def numeric_versions() -> dict[str, str]:
    """The versions whose change could change a run's numbers."""
    import platform

    import numba
    import torch

    return {"python": platform.python_version(), "numpy": np.__version__, "torch": torch.__version__, "numba": numba.__version__, "cma": library_version("cma")}
