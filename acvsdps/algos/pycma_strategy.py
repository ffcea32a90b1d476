"""The pycma family of the ask-evaluate-tell strategies, shared by CMA-ES (:mod:`acvsdps.algos.cmaes`) and
sep-CMA-ES (:mod:`acvsdps.algos.sepcmaes`): pycma's options as acvsdps sets them, one seed's optimiser
(:func:`make_es`) wrapped as a :class:`acvsdps.algos.search.Strategy` (:class:`PycmaStrategy`), and the
optimiser's state captured as JSON plus arrays and written back (checkpoints: :func:`capture_object`,
:func:`restore_object`).

A family-level module (an algorithm's folder imports no other algorithm's folder).  pycma is imported
only when an optimiser is made, so that an algorithm's settings module may read :func:`default_popsize`
without it.

The state capture: only instances of classes from the ``cma`` package are captured by their attributes;
functions (the random number source) are kept from the fresh optimiser the state is written into.
"""

from __future__ import annotations

import math
import warnings
from typing import TYPE_CHECKING, Any

import numpy as np

from acvsdps.core.state import Packer, StateMismatch, unpack

if TYPE_CHECKING:
    import cma


def default_popsize(n: int) -> int:
    """pycma's default population size floor(4 + 3 ln n): 15 for 51 parameters, 20 for 281."""
    return int(4 + 3 * math.log(n))


def pycma_options(popsize: int, diagonal: bool, rng: Any) -> dict[str, Any]:
    """The options of every pycma ``CMAEvolutionStrategy`` acvsdps trains with: silent, and random only
    through ``rng`` (a ``numpy.random.Generator``: no clock, no global NumPy state).  ``diagonal``: pycma's
    separable variant (``CMA_diagonal=True``, linear memory) instead of the full covariance.  The memory
    measurement of claim 5 (:mod:`acvsdps.studies.paper2016`) makes its optimisers with them too."""
    return {
        "popsize": popsize,
        "CMA_diagonal": bool(diagonal),
        "randn": lambda *shape: rng.standard_normal(shape),
        "seed": float("nan"),  # nan: pycma does not seed (or touch) numpy's global generator
        "verbose": -9,
        "verb_log": 0,
        "verb_disp": 0,
        "maxiter": float("inf"),  # a fixed number of generations (spec §4), no pycma stop
    }


def make_es(x0: np.ndarray, sigma0: float, popsize: int, rng: np.random.Generator, diagonal: bool = False) -> cma.CMAEvolutionStrategy:
    """A silent pycma instance whose randomness comes from ``rng`` alone (no clock, no global numpy RNG),
    with :func:`pycma_options` (the options the memory measurement uses as well).

    ``diagonal``: pycma's separable variant (``CMA_diagonal=True``, linear memory) instead of the full covariance."""
    import cma

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return cma.CMAEvolutionStrategy(x0, sigma0, pycma_options(popsize, diagonal, rng))


class PycmaStrategy:
    """One seed's pycma optimiser as a :class:`acvsdps.algos.search.Strategy`."""

    def __init__(self, es: cma.CMAEvolutionStrategy, popsize: int):
        self.es, self.popsize = es, popsize
        self._asked: list | None = None

    def ask(self) -> np.ndarray:
        self._asked = self.es.ask()  # told back as pycma returned them
        return np.asarray(self._asked)

    def tell(self, candidates: np.ndarray, fitness: np.ndarray) -> None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            self.es.tell(self._asked, np.asarray(fitness).tolist())
        self._asked = None

    @property
    def mean(self) -> np.ndarray:
        return self.es.mean

    @property
    def sigma(self) -> float:
        return self.es.sigma

    def state(self, arrays: dict[str, np.ndarray], prefix: str):
        return capture_object(self.es, arrays, prefix=prefix)

    def load_state(self, state, arrays: dict[str, np.ndarray]) -> None:
        restore_object(self.es, state, arrays)


# -- pycma's optimiser as JSON plus arrays (checkpoints) ---------------------------------------------


def _is_cma_object(x: Any) -> bool:
    return type(x).__module__.split(".")[0] == "cma" and hasattr(x, "__dict__")


class _Capture:
    """Encode an object graph rooted at a pycma object: cma objects by their attributes, shared objects
    and cycles as references to the first path where they were met, functions as "keep the fresh one's".
    An array is stored once however often it is met; an array that is a view of another one met in the
    graph (pycma's ``dC`` is the diagonal of ``C``) is stored as that view, so it stays one after restoring."""

    def __init__(self, arrays: dict[str, np.ndarray], prefix: str, bases: set[int] | None = None):
        self.arrays, self.prefix, self.seen = arrays, prefix, {}
        self.keys: dict[int, str] = {}
        self.bases = bases  # ids of every array in the graph (None: this is the pass that collects them)
        self.met: set[int] = set()
        self.pack = Packer(arrays, prefix)

    def _key(self, a: np.ndarray) -> str:
        if id(a) not in self.keys:
            self.keys[id(a)] = self.pack.array(a)["__array__"]
        return self.keys[id(a)]

    def _array(self, x: np.ndarray) -> dict:
        self.met.add(id(x))
        if self.bases is None:
            return {}
        root = x
        while isinstance(root.base, np.ndarray):
            root = root.base
        if root is not x and id(root) in self.bases and root.flags.c_contiguous:
            offset = x.__array_interface__["data"][0] - root.__array_interface__["data"][0]
            return {"__view__": self._key(root), "offset": offset, "shape": list(x.shape), "strides": list(x.strides), "dtype": x.dtype.str}
        return {"__array__": self._key(x)}

    def __call__(self, x: Any, path: str) -> Any:
        if isinstance(x, np.ndarray):
            return self._array(x)
        if isinstance(x, (list, dict, tuple)) or _is_cma_object(x):
            if id(x) in self.seen:
                return {"__ref__": self.seen[id(x)]}
            self.seen[id(x)] = path
        if _is_cma_object(x):
            cls = type(x)
            enc = {"__obj__": cls.__qualname__, "module": cls.__module__, "attrs": {k: self(v, f"{path}.{k}") for k, v in vars(x).items()}}
            if isinstance(x, list):  # e.g. RecombinationWeights: a list with attributes
                enc["list"] = [self(v, f"{path}[{i}]") for i, v in enumerate(x)]
            elif isinstance(x, dict):  # e.g. CMAOptions
                enc["dict"] = [[self.pack(k), self(v, f"{path}[{k!r}]")] for k, v in x.items()]
            return enc
        if isinstance(x, list):
            return [self(v, f"{path}[{i}]") for i, v in enumerate(x)]
        if isinstance(x, tuple):
            return {"__tuple__": [self(v, f"{path}[{i}]") for i, v in enumerate(x)]}
        if isinstance(x, dict):
            return {"__items__": [[self.pack(k), self(v, f"{path}[{k!r}]")] for k, v in x.items()]}
        if callable(x):
            return {"__keep__": getattr(x, "__qualname__", type(x).__qualname__)}
        return self.pack(x)


def capture_object(obj: Any, arrays: dict[str, np.ndarray], prefix: str = "o") -> Any:
    """The state of a pycma optimiser (``obj``) as JSON plus ``arrays``."""
    first = _Capture({}, prefix)
    first(obj, "")
    return _Capture(arrays, prefix, bases=first.met)(obj, "")


_MISSING = object()


def _new_cma_object(enc: dict, path: str) -> Any:
    """An empty instance (no ``__init__`` run) of a class of the already imported ``cma`` package, by name."""
    import sys

    mod = sys.modules.get(str(enc.get("module")))
    if mod is None or mod.__name__.split(".")[0] != "cma":
        raise StateMismatch(f"{path}: {enc.get('module')}.{enc['__obj__']} is not a class of the loaded pycma")
    cls: Any = mod
    for part in str(enc["__obj__"]).split("."):
        cls = getattr(cls, part, None)
    if not isinstance(cls, type) or cls.__module__ != mod.__name__:
        raise StateMismatch(f"{path}: {enc.get('module')}.{enc['__obj__']} is not a class of the loaded pycma")
    return object.__new__(cls)


class _Restore:
    def __init__(self, arrays: dict[str, np.ndarray]):
        self.arrays, self.done = arrays, {}
        self.made: dict[str, np.ndarray] = {}  # one array per stored key, so shared arrays stay shared

    def _array(self, key: str) -> np.ndarray:
        if key not in self.made:
            self.made[key] = np.array(self.arrays[key])
        return self.made[key]

    def __call__(self, enc: Any, fresh: Any, path: str) -> Any:
        if isinstance(enc, dict) and "__ref__" in enc:
            if enc["__ref__"] not in self.done:
                raise StateMismatch(f"{path}: reference to {enc['__ref__']} before it")
            return self.done[enc["__ref__"]]
        if isinstance(enc, dict) and "__keep__" in enc:
            if fresh is _MISSING:
                raise StateMismatch(f"{path}: {enc['__keep__']} missing in a fresh optimiser")
            self.done[path] = fresh
            return fresh
        if isinstance(enc, dict) and "__obj__" in enc:
            if fresh is _MISSING or not _is_cma_object(fresh) or type(fresh).__qualname__ != enc["__obj__"]:
                fresh = _new_cma_object(enc, path)  # made lazily by pycma after its first iterations
            self.done[path] = fresh
            for k, v in enc["attrs"].items():
                object.__setattr__(fresh, k, self(v, getattr(fresh, k, _MISSING), f"{path}.{k}"))
            for k in [k for k in vars(fresh) if k not in enc["attrs"]]:
                object.__delattr__(fresh, k)
            if "list" in enc:
                base = list(fresh) if isinstance(fresh, list) else []
                items = [self(v, base[i] if i < len(base) else _MISSING, f"{path}[{i}]") for i, v in enumerate(enc["list"])]
                list.__setitem__(fresh, slice(None), items)
            if "dict" in enc:
                base = dict(fresh) if isinstance(fresh, dict) else {}
                items = {}
                for k_enc, v in enc["dict"]:
                    k = unpack(k_enc, self.arrays)
                    items[k] = self(v, base.get(k, _MISSING), f"{path}[{k!r}]")
                dict.clear(fresh)
                dict.update(fresh, items)
            return fresh
        if isinstance(enc, dict) and "__array__" in enc:
            return self._array(enc["__array__"])
        if isinstance(enc, dict) and "__view__" in enc:
            base = self._array(enc["__view__"])
            return np.ndarray(tuple(enc["shape"]), np.dtype(enc["dtype"]), buffer=base, offset=enc["offset"], strides=tuple(enc["strides"]))
        if isinstance(enc, list):
            out = []
            self.done[path] = out
            base = fresh if isinstance(fresh, list) else []
            out.extend(self(v, base[i] if i < len(base) else _MISSING, f"{path}[{i}]") for i, v in enumerate(enc))
            return out
        elif isinstance(enc, dict) and "__tuple__" in enc:
            base = fresh if isinstance(fresh, tuple) else ()
            out = tuple(self(v, base[i] if i < len(base) else _MISSING, f"{path}[{i}]") for i, v in enumerate(enc["__tuple__"]))
        elif isinstance(enc, dict) and "__items__" in enc:
            out = {}
            self.done[path] = out
            base = fresh if isinstance(fresh, dict) else {}
            for k_enc, v in enc["__items__"]:
                k = unpack(k_enc, self.arrays)
                out[k] = self(v, base.get(k, _MISSING), f"{path}[{k!r}]")
            return out
        else:
            return unpack(enc, self.arrays)
        self.done[path] = out
        return out


def restore_object(fresh: Any, enc: Any, arrays: dict[str, np.ndarray]) -> Any:
    """Write a state from :func:`capture_object` into ``fresh``, an optimiser made with the same
    arguments and options (its functions, e.g. the random number source, are kept).  Raises
    :class:`StateMismatch` if the two do not have the same structure (another pycma version)."""
    return _Restore(arrays)(enc, fresh, "")
