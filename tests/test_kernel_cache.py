"""The compiled kernels' cache is keyed on every kernel module's contents (acvsdps.numba_cache_dir): numba alone
keys a cached function on its own file, so a function that inlines a building block of another module kept
stale compiled code after that module changed."""

from __future__ import annotations

import shutil
import subprocess
import sys

from acvsdps import PACKAGE, numba_cache_dir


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
