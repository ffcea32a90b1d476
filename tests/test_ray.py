"""``sweep --executor ray`` (issue 10) on a real local Ray instance started by these tests.

The same jobs as the local executor, run as Ray tasks whose writes travel back to the driver: logs
identical to a local sweep, complete runs skipped, an injected worker crash retried from the checkpoint
that reached the driver, what is shipped to a cluster's tasks (and, slow, the tasks running the shipped
copy), cuda jobs as many as the cluster's GPUs, the driver's numba warm-up only for this machine's jobs,
and (slow) a sweep stopped by a signal that resumes.  Skipped, with the reason, only where Ray is not
installed (the test extra installs it); the refusals run everywhere.
"""

from __future__ import annotations

import glob
import io
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
from rich.console import Console

from acvsdps.core.errors import ConfigError
from acvsdps.run import logs
from acvsdps.run.sweep import expand_grid, run_sweep
from acvsdps.testing import leftovers, logged_results

TINY = dict(algos="ddpg,cmaes", minibatches="1,4", sizes="5x5", seeds="0-1", budget_ddpg=400, generations=2)
NO_RAY = "Ray is not installed: pip install 'acvsdps[ray]' (the test extra installs it)"
#: long enough for a few DDPG checkpoints
LONGER = dict(algos="ddpg,cmaes", sizes="5x5", seeds="0-1", budget_ddpg=2500, generations=3)


@pytest.fixture(scope="module")
def local_ray():
    ray = pytest.importorskip("ray", reason=NO_RAY)
    ray.init(address="local", num_cpus=2, include_dashboard=False, logging_level="warning")  # a new instance, never a cluster already running here
    yield ray
    ray.shutdown()


def assert_same_logs(a, b) -> None:
    """Every logged number and every ``_run.json`` field but the clock's (acvsdps.testing.CLOCK_FIELDS)."""
    df_a, meta_a = logged_results(a)
    df_b, meta_b = logged_results(b)
    assert len(df_a) > 0 and len(meta_a) > 0
    pd.testing.assert_frame_equal(df_a, df_b, check_exact=True)
    assert sorted(meta_a) == sorted(meta_b)
    for run in meta_a:
        assert meta_a[run] == meta_b[run], run


def test_a_ray_sweep_writes_the_local_sweeps_logs_and_skips_complete_runs(local_ray, tmp_path):
    jobs = run_sweep(expand_grid(**TINY), tmp_path / "ray", executor="ray", quiet=True)
    assert [(j.label, j.state, j.attempts) for j in jobs] == [("ddpg x1 5x5", "done", 1), ("ddpg x4 5x5", "done", 1), ("cmaes 5x5", "done", 1)]
    from acvsdps.run.runner import train

    for spec in expand_grid(**TINY):  # what a local sweep writes (its jobs run train; test_sweep.py checks 1 vs 2 workers)
        train(spec, out=tmp_path / "local", quiet=True)
    assert_same_logs(tmp_path / "ray", tmp_path / "local")
    assert leftovers(tmp_path / "ray") == []  # no lock, checkpoint or temporary file
    # what travelled: the records and metadata of each finished run came back to the driver
    for j in jobs:
        assert j.transfer["run_bytes"] > 1000 and j.transfer["from_task_bytes"] >= j.transfer["run_bytes"], j.transfer
        assert j.transfer["attempts"] == 1
    # the driver skips complete runs without submitting anything, and redoes only a lost one
    again = run_sweep(expand_grid(**TINY), tmp_path / "ray", executor="ray", quiet=True)
    assert [j.state for j in again] == ["skipped"] * 3 and all(not j.transfer for j in again)
    (logs.run_dir(tmp_path / "ray", expand_grid(**TINY)[1], 1) / logs.EPISODES).unlink()
    again = run_sweep(expand_grid(**TINY), tmp_path / "ray", executor="ray", quiet=True)
    assert [j.state for j in again] == ["skipped", "done", "skipped"] and again[1].spec.seeds == (1,)
    assert_same_logs(tmp_path / "ray", tmp_path / "local")


#: A job that runs no numba kernel (Gymnasium's car steps in NumPy, the torch engine acts): a shipped copy
#: of the package, at a new path, would compile them again (about 30 s)
NO_KERNEL = dict(algos="cmaes", env="gymnasium", engine="torch", sizes="5x5", seeds="0", generations=1)


def test_a_sweep_ships_acvsdps_to_a_cluster_and_not_to_the_local_instance_it_starts(tmp_path, monkeypatch):
    """The rule and what it hands Ray (``ray.init`` stood in for, stopped there): the job-level runtime_env
    names the driver's package folder, without bytecode and numba caches, and an empty working_dir; only
    with ``--address``, unless ``ship`` says otherwise.  (The real thing: the slow test below.)"""
    ray = pytest.importorskip("ray", reason=NO_RAY)
    from acvsdps.run.ray_executor import SHIP_EXCLUDES, RayExecutor, package_dir

    envs: list = []

    def init(**kwargs):
        env = kwargs.get("runtime_env")
        envs.append(env and {**env, "working_dir_files": list(Path(env["working_dir"]).iterdir())})
        raise ConnectionError("stopped here")

    monkeypatch.setattr(ray, "is_initialized", lambda: False)
    monkeypatch.setattr(ray, "init", init)
    for address, ship in ((None, None), ("auto", None), ("10.0.0.1:6379", None), ("auto", False), (None, True)):
        with pytest.raises(ConfigError, match="could not"):
            RayExecutor(tmp_path, None, 60.0, Console(quiet=True), quiet=True, address=address, ship=ship).__enter__()
    assert [env is not None for env in envs] == [False, True, True, False, True]
    for env in filter(None, envs):
        assert env["py_modules"] == [str(package_dir())] and set(env["excludes"]) == set(SHIP_EXCLUDES) >= {"__pycache__", "*.nbi", "*.nbc"}
        assert env["working_dir_files"] == [] and not Path(env["working_dir"]).exists()  # empty, and removed when the sweep ends


@pytest.mark.slow
def test_a_sweep_on_a_cluster_ships_the_drivers_acvsdps_to_its_tasks(local_ray, tmp_path):
    """A driver that connects to a running cluster (``--address``; here the fixture's instance, joined by
    a second process run from the checkout, as a user runs it) ships its own copy of the package: the task
    imported that copy, not the checkout nor the installed package (Ray would put the driver's folder, the
    checkout, first on the workers' path: the shipped env's empty working_dir keeps it off), without the
    numba caches, and wrote the local job's logs (code revision included: the driver's).  Slow: 16 to 23 s
    on a busy 2-core machine, most of it the new job's Ray workers starting and importing torch and pycma."""
    from acvsdps.run.ray_executor import package_dir
    from acvsdps.run.runner import train

    address = local_ray.get_runtime_context().gcs_address
    code = ("import json, sys\n"
            "from acvsdps.run.sweep import expand_grid, run_sweep\n"
            f"jobs = run_sweep(expand_grid(**{NO_KERNEL!r}), sys.argv[1], executor='ray', address=sys.argv[2], quiet=True)\n"
            "print(json.dumps([[j.state, j.note, j.error, j.transfer] for j in jobs]))\n")  # fmt: skip
    proc = subprocess.run([sys.executable, "-c", code, str(tmp_path / "ray"), address], capture_output=True, text=True, timeout=300,
                          cwd=package_dir().parent)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    [(state, note, error, transfer)] = json.loads(proc.stdout.strip().splitlines()[-1])
    assert (state, note, error) == ("done", "", "")  # no note: the task ran the driver's sources
    shipped = Path(transfer["package"])
    assert shipped.name == "acvsdps" and shipped != package_dir()
    assert not shipped.is_relative_to(package_dir().parent) and "site-packages" not in shipped.parts
    assert not [p for p in shipped.rglob("*") if p.suffix in (".nbi", ".nbc")]  # the driver's numba caches stayed behind
    train(expand_grid(**NO_KERNEL)[0], out=tmp_path / "local", quiet=True)  # what a local sweep's job writes
    assert_same_logs(tmp_path / "ray", tmp_path / "local")


def test_shipping_needs_a_sweep_that_joins_ray_itself(local_ray, tmp_path):
    """Ray initialised before the sweep (here the fixture): its job's runtime_env is the caller's, and
    forcing ``ship`` is one line rather than tasks that silently run the installed package."""
    from acvsdps.run.ray_executor import RayExecutor

    with pytest.raises(ConfigError, match="initialised before this one") as e:
        with RayExecutor(tmp_path, None, 60.0, Console(quiet=True), quiet=True, ship=True):
            pass
    assert "\n" not in str(e.value)


class _NoTask:
    """Stands in for the executor's Ray task: records what each submission asks Ray for, runs nothing."""

    def __init__(self):
        self.asked: list[dict] = []

    def options(self, **kw):
        self.asked.append(kw)
        return self

    def remote(self, *args):
        return object()  # the task's ref


def test_cuda_jobs_in_flight_follow_the_clusters_gpus_and_cpu_jobs_the_workers(tmp_path, monkeypatch):
    """A cluster with 3 GPUs and ``--workers 2`` (fake resources; the executor's submissions reach no
    Ray): 3 cuda jobs at a time, each asking for a GPU, and 2 CPU jobs beside them; a cuda job that ends
    makes room for one more.  (Before, cuda jobs were limited by --workers: 2.)"""
    ray = pytest.importorskip("ray", reason=NO_RAY)
    from acvsdps.run.ray_executor import RayExecutor

    monkeypatch.setattr(ray, "cluster_resources", lambda: {"CPU": 16.0, "GPU": 3.0})
    ex = RayExecutor(tmp_path, 2, 60.0, Console(quiet=True), quiet=True, address="auto")
    ex.task, ex.inbox = _NoTask(), None
    cuda = expand_grid(algos="cmaes", engine="torch", device="cuda", sizes="5x5", seeds="0-9", generations=1)[0]
    cpu = expand_grid(algos="cmaes", sizes="20x10", seeds="0-9", generations=1)[0]  # other runs: the driver locks each job's
    keys = iter(range(100))

    def fill(spec) -> int:
        n = 0
        while n < 10 and ex.free(spec) > 0:
            ex.submit(next(keys), spec.with_seeds([n]), False)
            n += 1
        return n

    try:
        assert fill(cuda) == 3  # the cluster's GPUs, not --workers
        assert [a["num_gpus"] for a in ex.task.asked] == [1, 1, 1]
        assert fill(cpu) == 2  # --workers, as before
        assert [a["num_gpus"] for a in ex.task.asked[3:]] == [0, 0]
        del ex.started[0]  # a cuda job ended
        assert ex.free(cuda) == 1 and ex.free(cpu) == 0 and ex.free() == 0
    finally:
        for _, locks in ex.running.values():
            for lock in locks:
                lock.release()


def test_a_cuda_job_on_a_ray_cluster_without_a_gpu_is_one_line_not_a_hang(local_ray, tmp_path):
    """The fixture's instance has no GPU: a cuda job is refused before anything runs (Ray would keep the
    task waiting for a GPU forever)."""
    if local_ray.cluster_resources().get("GPU"):
        pytest.skip("this machine's Ray instance has a GPU")
    grid = expand_grid(algos="cmaes", engine="torch", device="cuda", seeds="0", generations=1)
    with pytest.raises(ConfigError, match="--device cuda: the Ray cluster has no GPU") as e:
        run_sweep(grid, tmp_path, executor="ray", quiet=True)
    assert "\n" not in str(e.value)
    assert not list(tmp_path.rglob("_run.json")) and leftovers(tmp_path) == []


class _DoneAtOnce:
    """An executor that runs nothing: every job it is given is done at once; records what the sweep asked."""

    title = "fake"
    stats: dict = {}
    asked: list = []

    def __init__(self, *args, **kwargs):
        self.ended: list = []

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def free(self, spec=None) -> int:
        _DoneAtOnce.asked.append(spec)
        return 1

    def submit(self, key, spec, restart) -> None:
        self.ended.append(("done", key, 0))

    def busy(self) -> bool:
        return bool(self.ended)

    def poll(self, timeout):
        events, self.ended = self.ended, []
        return events


def test_the_driver_compiles_no_kernel_for_the_local_instance_nor_a_cluster(tmp_path, monkeypatch):
    """A Ray sweep's driver compiles nothing, on its own instance or with ``--address``: each task compiles (or loads
    from its node's numba cache) the kernels it runs when it first runs them (tests/test_kernel_cache.py: what a local
    sweep compiles)."""
    pytest.importorskip("ray", reason=NO_RAY)
    from acvsdps.run import ray_executor

    numba_job = expand_grid(algos="cmaes", seeds="0", generations=1)
    compiled: list = []
    monkeypatch.setattr("acvsdps.algos.warm_up", lambda *a, **k: compiled.append(1))
    monkeypatch.setattr(ray_executor, "RayExecutor", _DoneAtOnce)
    for address in (None, "auto"):
        _DoneAtOnce.asked = []
        jobs = run_sweep(numba_job, tmp_path / str(address), executor="ray", address=address, quiet=True)
        assert [j.state for j in jobs] == ["done"] and compiled == [], address
        assert _DoneAtOnce.asked == [numba_job[0]]  # the sweep asks for room for that job (a cuda job needs a GPU)


def test_an_injected_worker_crash_is_retried_from_the_checkpoint_that_reached_the_driver(local_ray, tmp_path):
    """The job's first attempt dies (os._exit in its Ray worker: Ray's WorkerCrashedError) right after its
    first checkpoint was written on the driver's disk.  Without retries the job fails and that checkpoint
    stays there; with one retry the job goes on from it, and the logs are those of an uninterrupted sweep."""
    from acvsdps.run.runner import train

    grid = expand_grid(**LONGER)
    for spec in grid:  # what a local sweep writes (its jobs run train; test_sweep.py checks 1 vs 2 workers)
        train(spec, out=tmp_path / "local", quiet=True)

    failed = run_sweep(grid, tmp_path / "ray0", executor="ray", retries=0, checkpoint_every=0.05, inject_failure="ddpg x1 5x5", quiet=True)
    assert [(j.label, j.state, j.attempts) for j in failed] == [("ddpg x1 5x5", "failed", 1), ("cmaes 5x5", "done", 1)]
    assert "WorkerCrashedError" in failed[0].error
    kept = glob.glob(f"{tmp_path / 'ray0'}/algo=ddpg/**/_checkpoint.npz", recursive=True)
    assert kept, "the checkpoint sent before the crash is on the driver's disk"
    assert not glob.glob(f"{tmp_path / 'ray0'}/algo=ddpg/**/episodes.parquet", recursive=True)
    assert not glob.glob(f"{tmp_path / 'ray0'}/**/_lock", recursive=True)  # the driver let go of the failed job's runs

    retried = run_sweep(grid, tmp_path / "ray1", executor="ray", retries=1, checkpoint_every=0.05, inject_failure="ddpg x1 5x5", quiet=True)
    assert [(j.label, j.state, j.attempts) for j in retried] == [("ddpg x1 5x5", "done", 2), ("cmaes 5x5", "done", 1)]
    assert retried[0].transfer["attempts"] == 2 and retried[0].transfer["checkpoint_bytes"] > 0
    resumed = [m for m in logs.read_run_metas(tmp_path / "ray1") if m.get("resumed_at_env_steps")]
    assert resumed and all(m["config"]["algo"] == "ddpg" and m["resumed_at_env_steps"][0] > 0 for m in resumed)
    assert_same_logs(tmp_path / "ray1", tmp_path / "local")
    assert leftovers(tmp_path / "ray1") == []

    # the failed sweep, run again, resumes from the checkpoint it kept, to the same logs
    again = run_sweep(grid, tmp_path / "ray0", executor="ray", quiet=True)
    assert [j.state for j in again] == ["done", "skipped"]
    assert any(m.get("resumed_at_env_steps") for m in logs.read_run_metas(tmp_path / "ray0"))
    assert_same_logs(tmp_path / "ray0", tmp_path / "local")


def test_a_job_failing_on_the_driver_is_retried_reported_and_the_others_go_on(local_ray, tmp_path):
    """As with the local executor (test_sweep.py): a file stands where the CMA-ES job's folder must be."""
    (tmp_path / "algo=cmaes").write_text("not a folder")
    jobs = run_sweep(expand_grid(algos="ddpg,cmaes", sizes="5x5", seeds="0", budget_ddpg=300, generations=1), tmp_path, executor="ray", retries=1, quiet=True)
    assert {j.label: (j.state, j.attempts) for j in jobs} == {"ddpg x1 5x5": ("done", 1), "cmaes 5x5": ("failed", 2)}
    assert "Error" in jobs[1].error and "algo=cmaes" in jobs[1].error
    assert set(logs.read_runs(tmp_path).algo) == {"ddpg"}
    assert (tmp_path / "algo=cmaes").read_text() == "not a folder"


def test_a_job_whose_runs_another_process_holds_waits_for_them(local_ray, tmp_path):
    """The driver holds each run's lock while its job runs on the cluster: a run locked by another
    process is waited for (noted in the table), and skipped if that process completed it."""
    import threading

    from acvsdps.run.locks import RunLock

    grid = expand_grid(algos="cmaes", sizes="5x5", seeds="0-1", generations=2)
    held = RunLock(logs.run_dir(tmp_path, grid[0], 1))
    assert held.acquire()
    threading.Timer(2.0, held.release).start()
    t0 = time.monotonic()
    said = io.StringIO()
    jobs = run_sweep(grid, tmp_path, executor="ray", console=Console(file=said, width=300))
    assert jobs[0].state == "done" and time.monotonic() - t0 >= 2.0
    assert "cmaes 5x5: seed(s) 1 are being run by pid" in said.getvalue()
    assert len(logs.read_run_metas(tmp_path)) == 2 and leftovers(tmp_path) == []


def _cli(*args: str, block_ray: bool = False) -> subprocess.CompletedProcess:
    code = "import sys\n" + ("sys.modules['ray'] = None  # as if Ray were not installed\n" if block_ray else "")
    code += "from acvsdps.cli import main\nsys.exit(main(sys.argv[1:]))\n"
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=120)


def test_the_ray_executors_refusals_are_one_line_and_write_nothing(tmp_path):
    out = tmp_path / "runs"
    base = ["sweep", "--algos", "cmaes", "--seeds", "0", "--generations", "1", "--out", str(out)]
    proc = _cli(*base, "--executor", "ray", block_ray=True)
    assert proc.returncode == 2 and proc.stderr.strip().splitlines() == [
        "acvsdps: error: --executor ray needs Ray, which is not installed: pip install 'acvsdps[ray]'"]
    for extra, says in (
        (["--executor", "dask"], "unknown --executor 'dask': choose from local, ray"),
        (["--address", "auto"], "--address applies to --executor ray only"),
    ):
        proc = _cli(*base, *extra)
        assert proc.returncode == 2 and proc.stderr.strip().splitlines() == [f"acvsdps: error: {says}"], proc.stderr
    assert not out.exists()


def test_an_address_where_no_cluster_answers_is_one_line(tmp_path):
    pytest.importorskip("ray", reason=NO_RAY)
    import socket

    with socket.socket() as s:  # a port that nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    for address, says in ((f"127.0.0.1:{port}", f"no Ray cluster answers at '127.0.0.1:{port}'"), ("127.0.0.1:http", "malformed --address")):
        proc = _cli("sweep", "--algos", "cmaes", "--seeds", "0", "--generations", "1", "--executor", "ray", "--address", address,
                    "--out", str(tmp_path / "runs"))
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2 and len(lines) == 1 and lines[0].startswith(f"acvsdps: error: {says}"), proc.stderr
    assert not (tmp_path / "runs").exists()  # refused before anything was written


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_ray_sweep_stopped_by_a_signal_checkpoints_on_the_driver_and_resumes(sig, tmp_path):
    """Ctrl-C (or SIGTERM) to a ray sweep that started its own local Ray instance: every task is
    cancelled (SIGINT in its worker), checkpoints and stops; the checkpoints reach the driver's disk;
    the same command resumes them to the logs of an uninterrupted local sweep."""
    pytest.importorskip("ray", reason=NO_RAY)
    grid = dict(algos="ddpg,cmaes", sizes="5x5", seeds="0-1", budget_ddpg=40000, generations=120)
    run_sweep(expand_grid(**grid), tmp_path / "reference", workers=2, quiet=True)
    out = tmp_path / "runs"
    cmd = [sys.executable, "-m", "acvsdps", "sweep", "--algos", "ddpg,cmaes", "--sizes", "5x5", "--seeds", "0-1", "--budget-ddpg", "40000",
           "--generations", "120", "--executor", "ray", "--workers", "2", "-q", "--out", str(out)]  # fmt: skip
    proc = subprocess.Popen(cmd + ["--checkpoint-every", "0.5"], stderr=subprocess.PIPE, text=True)
    t0 = time.time()
    while not glob.glob(f"{out}/algo=ddpg/**/_checkpoint.npz", recursive=True) and time.time() - t0 < 300 and proc.poll() is None:
        time.sleep(0.05)  # Ray's start and the first checkpoints take seconds here, minutes on a loaded machine
    assert proc.poll() is None and glob.glob(f"{out}/algo=ddpg/**/_checkpoint.npz", recursive=True), "no DDPG checkpoint within 300 s"
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=180)
    assert proc.returncode == 128 + sig, err
    assert not glob.glob(f"{out}/algo=ddpg/**/episodes.parquet", recursive=True)  # stopped before DDPG's end
    statuses = {m["config"]["algo"]: m["status"] for m in logs.read_run_metas(out) if m["config"]["algo"] == "ddpg"}
    assert statuses == {"ddpg": "interrupted"}
    assert len(glob.glob(f"{out}/algo=ddpg/**/_checkpoint.npz", recursive=True)) == 2  # every DDPG seed checkpointed when stopped
    done = subprocess.run(cmd, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert all(m.get("resumed_at_env_steps") for m in logs.read_run_metas(out) if m["config"]["algo"] == "ddpg")
    assert_same_logs(out, tmp_path / "reference")
    assert leftovers(out) == []


def test_a_task_touches_no_file_of_the_output_and_its_writes_make_the_local_logs(tmp_path):
    """No shared filesystem: a job run with a ShippedStore naming a folder that does not exist on its
    machine creates nothing there; its forwarded writes, applied by the driver's RunStore, are the logs
    a local job writes (here without Ray: the task's body, the driver's side by hand)."""
    from acvsdps.run.ray_executor import ShippedStore
    from acvsdps.run.runner import RunStore, train

    spec = expand_grid(algos="ddpg", sizes="5x5", seeds="0-1", budget_ddpg=2000)[0]
    elsewhere = tmp_path / "on-the-driver" / "runs"
    sent: list = []
    store = ShippedStore(str(elsewhere), "acvsdps sweep (driver)", {}, lambda method, args: sent.append((method, args)))
    res = train(spec, quiet=True, store=store, checkpoint_every=0.01)
    assert not (tmp_path / "on-the-driver").exists()
    assert [r.status for r in res] == ["complete", "complete"] and all(str(elsewhere) in r.path for r in res)
    methods = [m for m, _ in sent]
    assert methods.count("write_run") == 2 and "save_checkpoint" in methods
    driver = RunStore(elsewhere)
    for method, args in sent:
        getattr(driver, method)(*args)
    train(spec, out=tmp_path / "local", quiet=True)
    assert_same_logs(elsewhere, tmp_path / "local")
    assert leftovers(elsewhere) == []  # the last write of each run removed its checkpoint
    assert {m["command"] for m in logs.read_run_metas(elsewhere)} == {"acvsdps sweep (driver)"}


@pytest.mark.slow
def test_a_sweep_over_two_ray_nodes_writes_the_local_sweeps_logs(tmp_path):
    """Two Ray nodes (ray.cluster_utils.Cluster: two raylets on this machine), one CPU each: the jobs run
    on both, every file is written by the driver, and the logs are the local executor's."""
    ray = pytest.importorskip("ray", reason=NO_RAY)
    from ray.cluster_utils import Cluster

    from acvsdps.run.ray_executor import package_dir

    if ray.is_initialized():
        ray.shutdown()
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False})
    try:
        cluster.add_node(num_cpus=1)
        jobs = run_sweep(expand_grid(**TINY), tmp_path / "ray", executor="ray", address=cluster.address, quiet=True)
        assert [j.state for j in jobs] == ["done"] * 3
        assert len({j.transfer["node"] for j in jobs}) == 2  # both nodes ran jobs
        assert not ray.is_initialized()  # the sweep connected to the cluster, and let go of it at the end
        assert all(j.transfer["package"] != str(package_dir()) for j in jobs)  # the cluster's tasks ran the shipped copy
        # without --address, a sweep starts its own instance even while a cluster runs on this machine
        alone = run_sweep(expand_grid(algos="cmaes", sizes="5x5", seeds="0", generations=1), tmp_path / "alone", executor="ray", quiet=True)
        assert alone[0].state == "done" and alone[0].transfer["node"] not in {j.transfer["node"] for j in jobs}
        assert alone[0].transfer["package"] == str(package_dir())  # its own instance's workers import the installed package
    finally:
        cluster.shutdown()
    run_sweep(expand_grid(**TINY), tmp_path / "local", workers=2, quiet=True)
    assert_same_logs(tmp_path / "ray", tmp_path / "local")


def test_a_signal_half_way_through_the_drivers_writes_loses_none_of_them(local_ray, tmp_path):
    """The driver stopped (KeyboardInterrupt) while reading or applying what tasks sent: the inbox keeps
    every item until the driver acknowledges it, so the next read (the one a stopping sweep makes)
    applies the interrupted write and the rest; nothing is lost, and the logs are a local job's.  (Found
    by the slow SIGTERM test: a signal inside the driver's ray.get lost a finished CMA-ES job's runs.)"""
    from acvsdps.run.ray_executor import RayExecutor, ShippedStore, _nbytes
    from acvsdps.run.runner import train

    spec = expand_grid(algos="cmaes", sizes="5x5", seeds="0-2", generations=2)[0]
    sent: list = []
    train(spec, quiet=True, store=ShippedStore(str(tmp_path / "ray"), "cmd", {}, lambda m, a: sent.append((m, a))), checkpoint_every=0)
    assert [m for m, _ in sent] == ["write_run"] * 3
    ex = RayExecutor(tmp_path / "ray", None, 60.0, Console(quiet=True), quiet=True)
    with ex:  # Ray is already initialised (the fixture): used and left running
        ex.current[0] = 1  # job 0, attempt 1, as _start records it
        for method, args in sent:
            local_ray.get(ex.inbox.put.remote(("store", (0, 1), (method, args, _nbytes(args)))))
        real, calls = ex.store.write_run, []

        def interrupted_on_the_second(*args):
            calls.append(args[1])
            if len(calls) == 2:
                raise KeyboardInterrupt
            real(*args)

        ex.store.write_run = interrupted_on_the_second
        local_ray.get(ex.inbox.take.remote(ex.acked))  # a reply lost on the way (a signal inside ray.get): nothing is dropped by reading
        with pytest.raises(KeyboardInterrupt):
            ex._deliver()
        ex.store.write_run = real
        assert len(logs.read_run_metas(tmp_path / "ray")) == 1
        ex._deliver()
        assert ex._deliver() == [] and local_ray.get(ex.inbox.take.remote(ex.acked)) == []  # all applied, all acknowledged
    train(spec, out=tmp_path / "local", quiet=True, checkpoint_every=0)
    assert_same_logs(tmp_path / "ray", tmp_path / "local")
