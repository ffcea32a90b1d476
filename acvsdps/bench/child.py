"""The child side of every ``acvsdps bench`` measurement, and the parent's end of the protocol.

The parent (:func:`run_child`) starts ``python -m acvsdps.bench TASK_JSON`` (:mod:`acvsdps.bench.__main__`,
which calls :func:`child_main`) in a fresh interpreter with one thread per library, and stops it after a
timeout.  The child runs the measurement its task's ``kind`` names (acvsdps's ``make_spec`` + ``train``;
a peer from :mod:`acvsdps.bench.peers`: SB3's DDPG, TD3 or SAC, sb3-contrib's ARS, the pycma, NumPy CEM
or NumPy OpenAI-ES loop; pycma's ask+tell alone, acvsdps's CMA-ES with its rollouts) and writes JSON
report lines on stdout after a fixed prefix, the last one its result (``"done": true``) or its error.
Peak resident memory and CPU time come from the kernel (``wait4``); the scaling study's children also
limit their own address space (``RLIMIT_AS``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from acvsdps.run.logs import CHECKOUT

#: the line prefix a child writes its reports after (anything else on its stdout is ignored)
_MARK = "@@acvsdps-bench "
#: environment of every child: one thread for every library that could start more
_ONE_THREAD = {k: "1" for k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS", "VECLIB_MAXIMUM_THREADS")}


@dataclass
class ChildResult:
    ok: bool
    reports: list[dict[str, Any]]
    """Every report line the child wrote (the last one is its result when ``ok``)."""
    peak_rss_mib: float
    cpu_s: float
    wall_s: float
    returncode: int | None
    timed_out: bool = False
    error: str = ""

    @property
    def result(self) -> dict[str, Any]:
        return self.reports[-1] if self.reports else {}


def _child_env() -> dict[str, str]:
    env = dict(os.environ)
    env.update(_ONE_THREAD)
    root = str(CHECKOUT)  # this acvsdps, whatever the caller's sys.path
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def _maxrss_mib(ru) -> float:
    return ru.ru_maxrss / (1024.0 * 1024.0 if sys.platform == "darwin" else 1024.0)  # bytes on macOS, KiB on Linux


def run_child(task: dict[str, Any], timeout: float) -> ChildResult:
    """Run ``task`` in a fresh interpreter (one thread per library); stop it after ``timeout`` seconds.

    Its peak RSS and CPU time come from the kernel (``wait4``), so they are known even when the
    child is stopped or dies."""
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen(
            [sys.executable, "-m", "acvsdps.bench", json.dumps(task)], stdout=out, stderr=err, stdin=subprocess.DEVNULL, env=_child_env()
        )
        timed_out = False
        try:
            while True:
                pid, status, ru = os.wait4(proc.pid, os.WNOHANG)
                if pid:
                    break
                if time.perf_counter() - t0 > timeout:
                    timed_out = True
                    proc.kill()  # our own child, by its pid
                    pid, status, ru = os.wait4(proc.pid, 0)
                    break
                time.sleep(0.02)
        except BaseException:  # e.g. Ctrl-C: never leave a measurement running behind us
            proc.kill()
            proc.wait()
            raise
        wall = time.perf_counter() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)  # reaped here: tell Popen
        out.seek(0)
        err.seek(0)
        lines, stderr = out.read().splitlines(), err.read()
    reports = []
    for line in lines:
        if line.startswith(_MARK):
            try:
                reports.append(json.loads(line[len(_MARK) :]))
            except json.JSONDecodeError:
                pass
    rc = proc.returncode
    ok = rc == 0 and not timed_out and bool(reports) and reports[-1].get("done") is True
    error = ""
    if not ok:
        if timed_out:
            error = f"stopped after {timeout:.0f} s"
        elif reports and reports[-1].get("error"):
            error = reports[-1]["error"]
        elif rc is not None and rc < 0:
            error = f"killed by signal {-rc}" + (" (out of memory?)" if -rc == 9 else "")
        else:
            tail = [x for x in stderr.strip().splitlines() if x.strip()]
            error = tail[-1] if tail else f"exit status {rc}"
    return ChildResult(ok, reports, _maxrss_mib(ru), ru.ru_utime + ru.ru_stime, wall, rc, timed_out, error)


def _report(obj: dict[str, Any]) -> None:
    print(_MARK + json.dumps(obj), flush=True)


def _current_rss_mib() -> float:
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


def _limit_memory(extra_bytes: int | None) -> None:
    """Let this process map at most ``extra_bytes`` more than it has now (``RLIMIT_AS``), so that a
    too-large allocation fails with MemoryError instead of pressing the machine."""
    if not extra_bytes:
        return
    import resource

    vm = 0
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmSize:"):
                    vm = int(line.split()[1]) * 1024
    except OSError:
        return
    resource.setrlimit(resource.RLIMIT_AS, (vm + int(extra_bytes), vm + int(extra_bytes)))


def acvsdps_spec(task: dict[str, Any]):
    """The :class:`acvsdps.config.TrainSpec` an ``acvsdps`` task runs: ``make_spec`` of its algorithm, size and
    seeds ``0..seeds-1``, with its ``minibatches``, ``budget``, ``generations`` and ``settings`` where given."""
    from acvsdps.config import make_spec

    kw: dict[str, Any] = {"size": task["size"], "seeds": f"0-{task['seeds'] - 1}", "engine": task.get("engine", "numba")}
    kw.update({k: task[k] for k in ("minibatches", "budget", "generations") if k in task})
    kw.update(task.get("settings", {}))  # the bench's own overrides (TD3: updates from the 101st step, as SB3's)
    return make_spec(task["algo"], **kw)


def measure_acvsdps(task: dict[str, Any]) -> dict[str, Any]:
    """acvsdps interactions/s of one configuration: ``make_spec`` + ``train`` into a temporary folder."""
    import torch

    torch.set_num_threads(1)
    from acvsdps.core.registry import get_backend
    from acvsdps.run.runner import train

    spec = acvsdps_spec(task)
    get_backend(spec.algo)  # import the backend outside the timed part
    with tempfile.TemporaryDirectory(prefix="acvsdps-bench-") as d:
        t0, c0 = time.perf_counter(), time.process_time()
        res = train(spec, out=d, quiet=True)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return {"steps": int(sum(r.env_steps for r in res)), "wall_s": wall, "cpu_s": cpu, "seeds": len(res)}


def _cma_x0(n: int):
    import numpy as np

    return np.random.default_rng(0).uniform(-0.5, 0.5, n)


def measure_cma_asktell(task: dict[str, Any]) -> dict[str, Any]:
    """pycma ask+tell alone (a sphere fitness, no rollouts) per generation, as acvsdps configures it."""
    import numpy as np

    from acvsdps.algos.cmaes.backend import make_es
    from acvsdps.algos.cmaes.settings import default_popsize
    from acvsdps.config import n_params, parse_size

    n = n_params(parse_size(task["size"]))
    lam = default_popsize(n)
    base = _current_rss_mib()
    _limit_memory(task.get("mem_limit_bytes"))
    _report({"phase": "start", "n_params": n, "popsize": lam, "baseline_rss_mib": base})
    rng = np.random.default_rng(1)
    t0 = time.perf_counter()
    es = make_es(_cma_x0(n), 0.5, lam, rng, task["diagonal"])
    init_s = time.perf_counter() - t0
    times: list[float] = []
    budget = 0.5 * task["time_limit"]
    start, cstart = time.perf_counter(), time.process_time()
    eig0 = getattr(es.sm, "count_eigen", 0)
    for g in range(task["generations"]):
        t = time.perf_counter()
        X = es.ask()
        es.tell(X, [float(np.dot(x, x)) for x in X])
        times.append(time.perf_counter() - t)
        _report({"phase": "gen", "gen": g + 1, "gen_s": times[-1], "init_s": init_s})
        if time.perf_counter() - start > budget:
            break
    cpu_share = (time.process_time() - cstart) / max(time.perf_counter() - start, 1e-9)
    out: dict[str, Any] = {"n_params": n, "popsize": lam, "init_s": init_s, "gen_s": times, "baseline_rss_mib": base, "cpu_share": cpu_share}
    if not task["diagonal"]:
        # pycma decomposes C only every `lazy_update_gap` generations: time one decomposition, so that
        # the per-generation cost can include its share even when the short run saw none
        out["eigen_in_gens"] = int(es.sm.count_eigen - eig0)
        out["eigen_gap"] = float(es.sm.lazy_update_gap)
        _report({"phase": "eigen", **out})
        t = time.perf_counter()
        es.sm.update_now(-1)
        out["eigen_s"] = time.perf_counter() - t
    return out


def measure_cma_rollout(task: dict[str, Any]) -> dict[str, Any]:
    """acvsdps's CMA-ES backend (one seed: ask, batched rollouts, tell, the mean's evaluation) per generation."""
    import torch

    torch.set_num_threads(1)
    from acvsdps.config import make_spec
    from acvsdps.core.registry import get_backend

    spec = make_spec("cmaes", size=task["size"], seeds="0", generations=task["generations"], diagonal=True if task["diagonal"] else None)
    cls = get_backend("cmaes")
    base = _current_rss_mib()
    _limit_memory(task.get("mem_limit_bytes"))
    t0 = time.perf_counter()
    backend = cls(spec)
    init_s = time.perf_counter() - t0
    _report({"phase": "start", "n_params": spec.n_params, "baseline_rss_mib": base, "init_s": init_s})
    times: list[float] = []
    steps: list[int] = []
    budget = 0.8 * task["time_limit"]
    start, cstart = time.perf_counter(), time.process_time()
    it = backend.run()
    for _ in range(task["generations"]):
        t = time.perf_counter()
        ev = next(it, None)
        if ev is None:
            break
        times.append(time.perf_counter() - t)
        total = sum(ev.env_steps.values()) + sum(r.env_steps for r in ev.finished)
        steps.append(int(total))
        _report({"phase": "gen", "gen": len(times), "gen_s": times[-1], "env_steps": steps[-1], "init_s": init_s})
        if time.perf_counter() - start > budget:
            break
    cpu_share = (time.process_time() - cstart) / max(time.perf_counter() - start, 1e-9)
    return {"n_params": spec.n_params, "init_s": init_s, "gen_s": times, "env_steps": steps, "baseline_rss_mib": base, "cpu_share": cpu_share}


def _measure_sb3(task: dict[str, Any]) -> dict[str, Any]:
    from acvsdps.bench.peers import measure_sb3_ddpg
    from acvsdps.config import parse_size

    return measure_sb3_ddpg(parse_size(task["size"]), task["minibatches"], task["steps"], task["warmup"])


def _measure_pycma(task: dict[str, Any]) -> dict[str, Any]:
    from acvsdps.bench.peers import measure_pycma
    from acvsdps.config import parse_size

    return measure_pycma(parse_size(task["size"]), task["generations"], **task.get("settings", {}))


def _peer(name: str) -> Callable[[dict[str, Any]], dict[str, Any]]:
    """The child of a peer ``peers.measure_<name>(hidden, ..., settings)`` whose task carries acvsdps's settings."""

    def run(task: dict[str, Any]) -> dict[str, Any]:
        from acvsdps.bench import peers
        from acvsdps.config import parse_size

        fn = getattr(peers, f"measure_{name}")
        hidden, s = parse_size(task["size"]), task["settings"]
        if name.startswith("sb3_"):
            return fn(hidden, s, task["steps"], **({"warmup": task["warmup"]} if "warmup" in task else {}))
        return fn(hidden, task["generations"], s)

    return run


_KINDS: dict[str, Callable[[dict[str, Any]], dict[str, Any]]] = {
    "acvsdps": measure_acvsdps,
    "sb3": _measure_sb3,
    "sb3_td3": _peer("sb3_td3"),
    "sb3_sac": _peer("sb3_sac"),
    "sb3_ars": _peer("sb3_ars"),
    "pycma": _measure_pycma,
    "cem_loop": _peer("cem"),
    "openaies_loop": _peer("openaies"),
    "cma_asktell": measure_cma_asktell,
    "cma_rollout": measure_cma_rollout,
}


def child_main(argv: list[str]) -> int:
    """``python -m acvsdps.bench TASK_JSON``: run one measurement, report it on stdout."""
    import warnings

    warnings.simplefilter("ignore")
    task = json.loads(argv[0])
    try:
        res = _KINDS[task["kind"]](task)
    except MemoryError as e:
        _report({"error": f"out of memory ({type(e).__name__}: {str(e)[:120]})", "oom": True})
        return 3
    except Exception as e:  # noqa: BLE001 - reported to the parent, which prints it
        oom = "MemoryError" in repr(e) or "Unable to allocate" in str(e)
        _report({"error": f"{type(e).__name__}: {str(e).splitlines()[0][:200] if str(e) else ''}", "oom": oom})
        return 1
    _report({**res, "done": True})
    return 0
