"""The compiled kernels' cache is keyed on every kernel module's contents (acvsdps.numba_cache_dir): numba alone
keys a cached function on its own file, so a function that inlines a building block of another module kept
stale compiled code after that module changed.  And a kernel is compiled when it first runs, by the run that runs
it: the set-up and a sweep's driver compile nothing, ``acvsdps.algos.warm_up`` (``make compile``, for the tests)
compiles what it is asked to."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from acvsdps import PACKAGE, numba_cache_dir

TESTS = str(Path(__file__).parent)


def test_a_change_to_any_kernel_module_gives_another_cache_and_others_do_not(tmp_path):
    copy = tmp_path / "acvsdps"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    first = numba_cache_dir(copy)
    assert first.parent == copy / "__pycache__" and first.name.startswith("numba-")
    assert numba_cache_dir(copy) == first  # the same contents: the same cache (a copy, a Ray worker's package)
    (copy / "report" / "render.py").write_text((copy / "report" / "render.py").read_text() + "\n# an edit of no kernel\n")
    assert numba_cache_dir(copy) == first
    # a module that mentions numba but compiles nothing (the search's driver, the logs): the same cache, so an edit
    # there does not recompile every kernel (it did, 1-2 minutes each time, when every file mentioning numba counted)
    for plain in (copy / "algos" / "search.py", copy / "run" / "logs.py", copy / "__init__.py"):  # __init__: its docstrings name numba.njit
        assert b"numba" in plain.read_bytes()
        plain.write_text(plain.read_text() + "\n# an edit of no kernel\n")
        assert numba_cache_dir(copy) == first, plain
    k = copy / "numerics" / "kernels.py"  # a building block that DDPG's, TD3's and SAC's updates inline
    k.write_text(k.read_text().replace("ONE = F32(1.0)", "ONE = F32(1.0)  # edited"))
    second = numba_cache_dir(copy)
    assert second != first
    # a module a kernel module takes its constants from: numba freezes them into the compiled code, so an edit of
    # envs/constants.py (which never mentions numba) must give another cache too
    c = copy / "envs" / "constants.py"
    assert b"numba" not in c.read_bytes()
    c.write_text(c.read_text() + "\n# an edited constant\n")
    assert numba_cache_dir(copy) not in (first, second)


def test_numba_uses_it_unless_the_user_chose_a_cache():
    code = "import acvsdps, numba; print(numba.config.CACHE_DIR)"
    got = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert got == str(numba_cache_dir())
    env = {"NUMBA_CACHE_DIR": "/tmp/acvsdps-user-choice", "PATH": ""}
    got = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env).stdout.strip()
    assert got == "/tmp/acvsdps-user-choice"


def compiled(cache: Path) -> set[str]:
    """The functions numba compiled into the cache folder ``cache`` (its index files: ``kernels.mc_rollout-511.py311.nbi``)."""
    return {f.name.split("-")[0].split(".")[-1] for f in cache.rglob("*.nbi")}


#: What the paper's car needs whatever the algorithm: acting, the car's step, the compiled rollouts (warm_up's shared part)
SHARED = {"policy_actions", "mc_step_rows", "mc_rollout"}


def test_a_sweep_compiles_the_kernels_its_jobs_run_and_no_other(tmp_path):
    """A CMA-ES sweep on the paper's car compiles its rollouts' kernel and nothing else: not DDPG's, TD3's or SAC's
    updates, as the driver's warm-up of every algorithm did (4 min 50 s of CPU on 2 cores, for any sweep)."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    cmd = [sys.executable, "-m", "acvsdps", "sweep", "--algos", "cmaes", "--sizes", "5x5", "--seeds", "0", "--generations", "1"]
    cmd += ["--out", str(tmp_path / "runs"), "-q"]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert compiled(tmp_path / "cache") == {"mc_rollout"}


#: A plug-in whose kernels' warm-up only says which process ran it
TINY = """
import os
from pathlib import Path
import toy_algorithm
from acvsdps.core.registry import Algorithm, register

def warm():
    (Path(os.environ["WARMED"]) / f"tiny-{os.getpid()}").touch()

register(Algorithm(name="tiny", display="Tiny", backend="toy_algorithm:ToySearch", settings=toy_algorithm.ToySettings, warm_up="tiny_warm:warm"))
"""


def test_warm_up_compiles_the_algorithms_asked_for_in_as_many_processes(tmp_path):
    """warm_up(names) compiles the shared kernels and those algorithms' own only (here a plug-in's and CMA-ES's, which
    has none: no DDPG kernel); with 2 processes the plug-in's part runs in another process than the caller, with 1
    in the caller."""
    (tmp_path / "tiny_warm.py").write_text(TINY)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"), "WARMED": str(tmp_path / "warmed"), "ACVSDPS_PLUGINS": "tiny_warm",
           "PYTHONPATH": os.pathsep.join([str(tmp_path), TESTS, os.environ.get("PYTHONPATH", "")])}  # fmt: skip
    for processes in (2, 1):  # the second loads the shared kernels the first compiled
        (tmp_path / "warmed").mkdir()
        code = f"import os; from acvsdps.algos import warm_up; warm_up(['tiny', 'cmaes'], processes={processes}); print(os.getpid())"
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
        assert proc.returncode == 0, proc.stderr
        assert compiled(tmp_path / "cache") == SHARED
        (warmed,) = [int(f.name.split("-")[1]) for f in (tmp_path / "warmed").iterdir()]
        assert (warmed == int(proc.stdout.split()[-1])) == (processes == 1), processes
        shutil.rmtree(tmp_path / "warmed")


def _make_n(target: str, tmp_path: Path) -> str:
    """What ``make TARGET`` would run in a fresh checkout (``make -n`` with the virtualenv in ``tmp_path``, absent)."""
    if shutil.which("make") is None or not (PACKAGE.parent / "Makefile").is_file():
        pytest.skip("needs make and the checkout's Makefile")
    proc = subprocess.run(["make", "-n", "-C", str(PACKAGE.parent), target, f"VENV={tmp_path / 'venv'}"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def test_the_demos_set_up_installs_no_test_extra_and_compiles_nothing(tmp_path):
    """make demo installs the CPU torch, then the package without extras, neither byte-compiled by pip, and compiles
    nothing before its sweep (which compiles DDPG's and CMA-ES's kernels as it runs them); make test installs the test
    extra, byte-compiles the environment on every core and compiles every algorithm's kernels first, in parallel
    (acvsdps.algos.warm_up, one process per core), then runs the suite."""
    demo = _make_n("demo", tmp_path)
    torch, package = "pip install -q --no-compile torch==", "pip install -q --no-compile -e .\n"
    assert torch in demo and package in demo
    assert "[test" not in demo and "warm_up" not in demo and "compileall" not in demo and "acvsdps sweep" in demo
    assert demo.index(torch) < demo.index(package) < demo.index("acvsdps sweep")
    test = _make_n("test", tmp_path)
    extra = "pip install -q --no-compile -e '.[test]'"
    assert extra in test and "compileall -q -j 0" in test and "warm_up(processes=None)" in test
    assert test.index(extra) < test.index("compileall -q -j 0") < test.index("warm_up(processes=None)") < test.index("-m pytest")
