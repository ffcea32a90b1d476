"""Bad input, every command (issue 7 part 4): the complete catalogue, one parametrized case each.

Every case asserts the same contract (:func:`refused`): exit code exactly 2; stderr exactly one line,
starting with ``acvsdps: error:`` and holding a phrase that names the problem (and, where a file is
involved, the file's path); nothing on stdout; and nothing already written changed or lost, nothing
created: every file and folder under the watched folders (bytes, mtime, mode; hidden files included)
is the same after the command as before it.

Cases run in-process through :func:`acvsdps.cli.main` (no subprocess: each would import torch again).
Commands that would start real work if a case slipped through are guarded: a sweep may not start
workers, a bench may not start its children (:func:`no_work`).  The runs folder is one tiny real
training (CMA-ES 2 generations, DDPG 300 interactions at two budgets: two configurations sharing a
base label), made once per session and copied per test.
"""

from __future__ import annotations

import builtins
import dataclasses
import errno
import json
import os
import shutil
import stat
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from acvsdps import analysis as A
from acvsdps import config
from acvsdps.cli import main
from acvsdps.config import make_spec
from acvsdps.core import registry
from acvsdps.core.ranges import SettingError
from acvsdps.report import results as R
from acvsdps.run import logs
from acvsdps.run.runner import train

DDPG_A = dict(seeds="0-1", budget=300)  # two DDPG configurations that differ only in the budget:
DDPG_B = dict(seeds="0-1", budget=400)  # the same label "DDPG x1 5x5", two config ids
CMAES = dict(seeds="0-1", generations=2)


# -- fixtures and helpers ------------------------------------------------------------------------------
@pytest.fixture(scope="session")
def tiny_runs(tmp_path_factory):
    out = tmp_path_factory.mktemp("bad_input") / "runs"
    train(make_spec("cmaes", **CMAES), out=out, quiet=True)
    train(make_spec("ddpg", **DDPG_A), out=out, quiet=True)
    train(make_spec("ddpg", **DDPG_B), out=out, quiet=True)
    return out


@pytest.fixture
def runs(tiny_runs, tmp_path) -> Path:
    dst = tmp_path / "runs"
    shutil.copytree(tiny_runs, dst)
    return dst


def run_of(root: Path, algo: str, seed: int, **kw) -> Path:
    """The folder of one run of the fixture."""
    return logs.run_dir(root, make_spec(algo, **(kw or {"cmaes": CMAES, "ddpg": DDPG_A}[algo])), seed)


def snapshot(*roots: Path) -> dict[str, tuple]:
    """Every file and folder under ``roots``: bytes, mtime and mode (files), mode (folders), or absent."""
    snap: dict[str, tuple] = {}
    for root in roots:
        root = Path(root)
        if not root.exists():
            snap[str(root)] = ("absent",)
            continue
        for dirpath, _dirnames, filenames in os.walk(root):
            st = os.stat(dirpath)
            snap[dirpath] = ("dir", st.st_mode)
            for name in filenames:
                f = os.path.join(dirpath, name)
                st = os.stat(f)
                snap[f] = ("file", Path(f).read_bytes(), st.st_mtime_ns, st.st_mode)
    return snap


def refused(capsys, argv: list, phrase: str | list[str], named: tuple = (), watch: tuple = ()) -> str:
    """Run ``acvsdps argv`` and check the contract of every bad input (see the module's docstring)."""
    before = snapshot(*watch)
    capsys.readouterr()
    rc = main([str(a) for a in argv])
    cap = capsys.readouterr()
    lines = cap.err.splitlines()
    assert rc == 2, (rc, cap.err)
    assert len(lines) == 1 and cap.err == lines[0] + "\n", cap.err
    line = lines[0]
    assert line.startswith("acvsdps: error: "), line
    for p in [phrase] if isinstance(phrase, str) else phrase:
        assert p in line, (p, line)
    for f in named:
        assert str(f) in line, (str(f), line)
    assert cap.out == "", cap.out
    after = snapshot(*watch)
    assert after == before, sorted(set(after.items()) ^ set(before.items()), key=str)[:4]
    return line


@pytest.fixture
def no_work(monkeypatch):
    """A case that slips through validation must fail the test, not start training, a sweep or a benchmark."""
    import acvsdps.bench.child as bench_child  # where the comparison and the scaling study read run_child
    import acvsdps.run.runner as runner
    import acvsdps.run.sweep as sweep

    def forbidden(*a, **k):
        raise AssertionError("validation let a bad input through: work started")

    monkeypatch.setattr(runner, "_run_batch", forbidden)
    monkeypatch.setattr(sweep, "ProcessPoolExecutor", forbidden)
    monkeypatch.setattr(bench_child, "run_child", forbidden)


@pytest.fixture
def eight_gib(monkeypatch):
    """Memory cases must not depend on this machine: 8 GiB available."""
    monkeypatch.setattr(config, "available_memory", lambda: 8 * 2**30)


class FullDisk:
    """A disk under ``root`` that fills during the write of the ``whole + 1``-th file opened there for
    writing (through a patched ``open``): the first ``whole`` files are written whole, that one gets
    ``partial`` bytes, then the write fails as the OS's does (``OSError(ENOSPC)`` without a file name:
    write(2) does not say which file), and so does every later one.  ``done`` counts whole files."""

    def __init__(self, root: Path, whole: int, partial: int = 1000):
        self.root, self.whole, self.partial = str(Path(root).resolve()), whole, partial
        self.opened = self.done = 0
        self.full = False

    def open(self, file, mode="r", *a, **k):
        f = builtins.open(file, mode, *a, **k)
        if any(c in mode for c in "wax+") and str(Path(file).resolve()).startswith(self.root):
            self.opened += 1
            return _Quota(f, self, fits=self.opened <= self.whole)
        return f


class _Quota:
    def __init__(self, f, disk: FullDisk, fits: bool):
        self.f, self.disk, self.fits = f, disk, fits

    def write(self, data):
        if self.fits:
            return self.f.write(data)
        n = min(len(data), self.disk.partial)
        self.f.write(data[:n])
        self.disk.partial -= n
        self.disk.full = True
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    def close(self):
        if self.fits:
            self.disk.done += 1
        self.f.close()

    def __getattr__(self, k):
        return getattr(self.f, k)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def read_only(path: Path, monkeypatch) -> None:
    """Make ``path`` read-only.  Root ignores permission bits, so for root ``os.access`` answers as it
    does for anyone else on such a folder (and as it does for root too on a read-only mount: EROFS)."""
    path.chmod(stat.S_IRUSR | stat.S_IXUSR | stat.S_IRGRP | stat.S_IXGRP)
    if os.geteuid() == 0:
        real = os.access

        def access(p, mode, *a, **k):
            if mode & os.W_OK and not os.stat(p).st_mode & stat.S_IWUSR:
                return False
            return real(p, mode, *a, **k)

        monkeypatch.setattr(os, "access", access)


def rewrite_parquet(f: Path, table: pa.Table | None = None, meta: dict | None = None, drop_meta: bool = False) -> None:
    t = pq.ParquetFile(f).read() if table is None else table
    if drop_meta:
        t = t.replace_schema_metadata(None)
    elif meta is not None:
        t = t.replace_schema_metadata({b"acvsdps": json.dumps(meta).encode()})
    pq.write_table(t, f)


def embedded(f: Path) -> dict:
    return json.loads(pq.read_schema(f).metadata[b"acvsdps"])


# -- train ---------------------------------------------------------------------------------------------
TRAIN = [
    # malformed sizes
    (["--size", "5by5"], "malformed size '5by5'"),
    (["--size", "0x5"], "malformed size '0x5'"),
    (["--size", "-1x5"], "malformed size '-1x5'"),
    (["--size", ""], "malformed size ''"),
    # seed ranges
    (["--seeds", "3-1"], "range 3-1 is empty"),
    (["--seeds", "a-b"], "malformed seeds 'a-b'"),
    (["--seeds", "1,,2"], "malformed seeds '1,,2'"),
    (["--seeds", "-1"], "malformed seeds '-1'"),
    (["--seeds", "0-3,"], "malformed seeds '0-3,'"),
    (["--seeds", "99999999999999999999"], "is too large"),
    # budgets, generations, population sizes
    (["--budget", "0"], "budget must be a positive number"),
    (["--budget", "-5"], "budget must be a positive number"),
    (["--budget", "1.5"], "--budget"),  # not an integer: click's message, one line
    (["--algo", "cmaes", "--generations", "0"], "--generations must be a positive integer"),
    (["--algo", "cmaes", "--generations", "-2"], "--generations must be a positive integer"),
    (["--algo", "cmaes", "--popsize", "0"], "--popsize must be an integer >= 2"),
    (["--algo", "cmaes", "--popsize", "-3"], "--popsize must be an integer >= 2"),
    (["--minibatches", "0"], "--minibatches must be a positive integer"),
    (["--eval-every", "-1"], "--eval-every must be an integer >= 0"),
    (["--threads", "0"], "--threads must be at least 1"),
    # unknown names
    (["--algo", "ppo"], "unknown algorithm 'ppo'"),
    (["--protocol", "tf"], "unknown protocol 'tf'"),
    (["--env", "cartpole"], "unknown environment 'cartpole'"),
    (["--engine", "jax"], "unknown engine 'jax'"),
    (["--device", "tpu"], "unknown device 'tpu'"),
    (["--device", "cuda"], "--device cuda needs --engine torch"),
    (["--no-such-option"], "No such option: --no-such-option"),
    # options that do not apply (refused, not silently ignored)
    (["--algo", "cmaes", "--minibatches", "4"], "--minibatches applies to DDPG, TD3 and SAC only"),
    (["--algo", "ddpg", "--popsize", "10"], "--popsize applies to CMA-ES, sep-CMA-ES, CEM and OpenAI-ES only"),
    (["--algo", "cmaes", "--terminal-mask"], "--terminal-mask applies to DDPG, TD3 and SAC only"),
    (["--algo", "cmaes", "--no-terminal-mask"], "--terminal-mask applies to DDPG, TD3 and SAC only"),
    (["--algo", "ddpg", "--generations", "3"], "--generations applies to CMA-ES, sep-CMA-ES, CEM, ARS and OpenAI-ES only"),
    (["--algo", "ddpg", "--popsize", "10"], "--popsize applies to CMA-ES, sep-CMA-ES, CEM and OpenAI-ES only"),
    (["--algo", "ddpg", "--cma-diagonal"], "--cma-diagonal applies to CMA-ES only"),
]


@pytest.mark.parametrize("args,phrase", TRAIN, ids=[" ".join(a) or "empty" for a, _ in TRAIN])
def test_train_refuses_malformed_values(args, phrase, tmp_path, capsys, no_work):
    refused(capsys, ["train", *args, "--out", tmp_path / "out"], phrase, watch=(tmp_path,))


MEMORY = [
    (["--seeds", "0-1000000", "--budget", "100"], "1,000,001 seed(s) of ddpg 5x5"),  # replay buffers and random blocks
    (["--size", "100000x100000"], "ddpg 100000x100000"),  # ten billion weights
    (["--algo", "cmaes", "--size", "300x300"], "cmaes 300x300"),  # pycma's n x n matrices, n = 91,201
    (["--algo", "cmaes", "--size", "300x300", "--seeds", "0-3", "--popsize", "50"], "4 seed(s) of cmaes 300x300"),
]


@pytest.mark.parametrize("args,what", MEMORY, ids=[" ".join(a) for a, _ in MEMORY])
def test_train_refuses_a_job_that_would_not_fit_with_the_estimate(args, what, tmp_path, capsys, eight_gib, no_work):
    """Estimated before anything is allocated or written; the line gives the estimate and what is available."""
    line = refused(capsys, ["train", *args, "--out", tmp_path / "out"], ["would need about", "GiB for", what, "more than the 8.0 GiB available"],
                   watch=(tmp_path,))  # fmt: skip
    need = float(line.split("would need about ")[1].split(" GiB")[0].replace(",", ""))
    assert need > 8.0


def test_train_refuses_more_seeds_than_can_be_listed_before_listing_them(tmp_path, capsys, no_work):
    """``0-99999999999`` is counted, not expanded (listing 10^11 seeds would exhaust memory first)."""
    refused(capsys, ["train", "--seeds", "0-99999999999", "--out", tmp_path / "out"], ["too many seeds", "100,000,000,000", "GiB"], watch=(tmp_path,))


# -- settings and their ranges (issue 17 part 3) ---------------------------------------------------------
# Every field of DDPGSettings and CMAESSettings has a range (acvsdps.algos.ddpg.settings.DDPG_RANGES, ...cmaes...CMAES_RANGES;
# docs/usage.md "Settings and their ranges"); a value outside it is refused by the dataclass itself, so
# the CLI, sweep and the Python API all refuse it.  Through the CLI the line names the --set item as typed.
NAN, INF = float("nan"), float("inf")

#: Values outside each setting's range, the type included (a bool for an int, a list for a pair...).
#: Every field must have a row: a setting added without a range fails test_every_setting_has_a_range.
BAD_SETTINGS: dict[str, dict[str, list]] = {
    "ddpg": {
        "activation": ["sigmoid", "tanh", "", 1],
        "later_activation": ["sigmoid", "linear", "Relu", None],
        "actor_output": ["relu", "softplus", None],
        "inverting_gradients": [1, "true", None],
        "invert_bounds": [(1.2, -1.2), (1.0, 1.0), (-1.2,), (-1.2, 0.0, 1.2), (NAN, 1.2), (-INF, 1.2), [-1.2, 1.2], (True, 2.0)],
        "critic_lr": [0.0, -0.005, NAN, INF, "0.005", True],
        "actor_lr": [0.0, -1.0, NAN, INF],
        "adam_betas": [(0.9, 1.0), (-0.1, 0.999), (0.9,), (NAN, 0.999), [0.9, 0.999]],
        "adam_eps": [0.0, -1e-8, NAN, INF],
        "gamma": [5.0, -0.1, 1.0001, NAN, INF],
        "tau": [-1.0, 0.0, 1.5, NAN],
        "batch_size": [0, -3, True, 64.0, None],
        "buffer_size": [0, -1, 1e5, True],
        "buffer_keep": [-1, 2.0, False],
        "learning_starts": [-5, -1, 1.5, True],
        "minibatches": [0, -1, True, 4.0],
        "terminal_mask": [1, 0, "yes", None],
        "critic_hidden": [(0, 10), (20, -1), (20,), (), (20, 0, 5), (20.0, 10), [20, 10], (True, 10)],
        "critic_action": ["concat", "", "Hidden", None, 1],
        "critic_l2": [-0.0064, NAN, INF],
        "noise_theta": [1.0, 1.5, -0.1, NAN],
        "noise_scale": [-0.4, NAN, INF],
        "eval_every": [-1, 0.5, True],
        "random_steps": [-1, 1.5, True, None],
        "sigma_schedule": [1, "no", None],
        "clip_actions": [0, "true", None],
        "eval_episodes": [-1, 2.5, True, None],
        "optimizer": ["rmsprop", "SGD", "", None, 1],
        "actor_update": ["cmaes", "CEM", "", None, True],
        "actor_popsize": [0, 1, 3, 7, -2, 4.0, True],
        "train_freq": [0, -1, 1.5, True, None],
        "replay": ["lifo", "FIFO", "ring", "", None, 0],
        "batch_norm": [1, 0, "true", None],
    },
    "cmaes": {
        "sigma0": [0.0, -0.5, NAN, INF, True],
        "popsize": [1, 0, -3, 2.5, True, "15"],
        "fitness": ["mean", "", "Discounted", None],
        "gamma": [1.5, -1.0, NAN],
        "generations": [0, -2, 1.0, True],
        "activation": ["tanh", "linear"],
        "later_activation": ["linear", "gelu"],
        "actor_output": ["softplus", "relu"],
        "diagonal": [1, "false", None],
        "episodes_per_candidate": [0, -1, 2.0, True],
        "eval_episodes": [-3, 1.0, False],
        "eval_every": [-1, 0.5, True],
        "controller": ["rbf", "", "MLP", None, 1],
        "basis": [0, -2, 2.5, True],
        "dmp_steps": [0, -1, 1.5, True],
        "critic_runs": [-1, 1.5, True, None],
        "ranker": ["Critic", "", None, 1],
    },
}

#: Values at the edges of the ranges, accepted (the ranges are not tighter than the settings are).
EDGE_SETTINGS = {
    "ddpg": [dict(gamma=0.0), dict(gamma=1.0), dict(gamma=1), dict(tau=1.0), dict(tau=1e-12), dict(batch_size=1), dict(buffer_size=1, buffer_keep=0),
             dict(buffer_size=200, buffer_keep=199), dict(buffer_keep=0), dict(learning_starts=0), dict(noise_scale=0.0), dict(noise_theta=0.0),
             dict(noise_theta=0.999), dict(critic_l2=0.0), dict(eval_every=0), dict(eval_episodes=0), dict(eval_episodes=1),
             dict(adam_betas=(0.0, 0.0)), dict(critic_hidden=(1, 1)), dict(optimizer="sgd"),
             dict(critic_hidden=(20, 10, 5)), dict(critic_hidden=(1,), critic_action="input"), dict(critic_action="input"),
             dict(actor_update="cem", actor_popsize=2), dict(train_freq=1), dict(train_freq=10**6),
             dict(replay="fifo"), dict(replay="fifo", buffer_size=64, buffer_keep=0, train_freq=64), dict(replay="fifo", buffer_size=2, buffer_keep=1),
             dict(invert_bounds=(-1, 1)), dict(critic_lr=1, actor_lr=1e-9), dict(activation="softplus", actor_output="linear", inverting_gradients=True),
             dict(batch_norm=True), dict(batch_norm=True, batch_size=2, optimizer="sgd", inverting_gradients=True, terminal_mask=True)],
    "cmaes": [dict(controller="linear"), dict(controller="dmp", basis=1, dmp_steps=1),
              dict(popsize=None), dict(popsize=2), dict(generations=1), dict(gamma=0.0), dict(gamma=1.0), dict(sigma0=1e-9), dict(fitness="undiscounted"),
              dict(diagonal=True), dict(episodes_per_candidate=1), dict(critic_runs=0), dict(critic_runs=1), dict(critic_runs=14),
              dict(critic_runs=2, ranker="random", controller="linear"),
              dict(eval_episodes=7), dict(eval_every=1), dict(activation="softplus", actor_output="linear")],
}


def _bad_cases():
    for algo, table in BAD_SETTINGS.items():
        for name, values in table.items():
            for v in values:
                yield pytest.param(algo, name, v, id=f"{algo}-{name}={v!r}")


def test_every_setting_has_a_range():
    """Every field of both dataclasses has a row in the table of ranges and one here; a field added later
    without a range fails (the dataclass refuses to be made, and this test names it)."""
    from acvsdps.algos.cmaes.settings import CMAES_RANGES
    from acvsdps.algos.ddpg.settings import DDPG_RANGES
    from acvsdps.core import registry as algorithms

    for algo, ranges in (("ddpg", DDPG_RANGES), ("cmaes", CMAES_RANGES)):
        fields = {f.name for f in dataclasses.fields(algorithms.get(algo).settings)}
        assert set(ranges) == fields, (algo, set(ranges) ^ fields)
        assert set(BAD_SETTINGS[algo]) == fields, (algo, set(BAD_SETTINGS[algo]) ^ fields)


@pytest.mark.parametrize("algo,name,value", list(_bad_cases()))
def test_a_setting_outside_its_range_is_refused_by_the_settings(algo, name, value):
    """Through the Python API (make_spec, the settings dataclass, dataclasses.replace): a one-line
    ConfigError naming the setting (or its option) and its range."""
    options = {f.setting: f.option.split("/")[0] for a in registry.ALGORITHMS.values() for f in a.flags}  # the entries' shortcut options
    lead = options.get(name, name)
    makers = [lambda: dataclasses.replace(make_spec(algo).settings, **{name: value})]
    if value is not None:  # make_spec reads None as "not given"
        makers.append(lambda: make_spec(algo, **{name: value}))
    for make in makers:
        with pytest.raises(config.ConfigError) as e:
            make()
        msg = str(e.value)
        assert "\n" not in msg and msg.startswith(f"{lead} must be "), msg
        assert msg.endswith(f", got {value!r}"), msg


@pytest.mark.parametrize("algo", ["ddpg", "cmaes"])
@pytest.mark.parametrize("protocol", config.PROTOCOLS)
def test_defaults_and_protocols_are_in_range(algo, protocol):
    from acvsdps.core import registry as algorithms

    entry = algorithms.get(algo)
    entry.settings()
    s = entry.make_settings(protocol, {})
    assert dataclasses.replace(s) == s
    for kw in EDGE_SETTINGS[algo]:
        make_spec(algo, protocol=protocol, **kw)


def test_the_first_f_replay_samples_need_a_replaceable_rest():
    """F >= M breaks the replay rule (slot F + min(floor(u (M - F)), M - F - 1) is then M - 1, a kept
    slot): refused whether F or M is the one given, and whichever is given first."""
    for kw in (dict(buffer_size=200, buffer_keep=300), dict(buffer_size=200, buffer_keep=200), dict(buffer_size=200), dict(buffer_keep=100_000)):
        with pytest.raises(SettingError, match=r"buffer_keep must be less than buffer_size \(\d+; the first F replay samples are never replaced"):
            make_spec("ddpg", **kw)


#: ``train --set`` through the CLI: the issue's six cases first, then at least one for every other setting
#: that --set can type out of range (a bool setting's bad text is refused by the parser, below).
SET_TRAIN = [
    (["--set", "batch_size=0"], "--set batch_size=0: batch_size must be a positive integer (the minibatch size N), got 0"),
    (["--set", "batch_size=-3"], "--set batch_size=-3: batch_size must be a positive integer"),
    (["--set", "buffer_size=200", "--set", "buffer_keep=300"], "--set buffer_size=200 --set buffer_keep=300: buffer_keep must be less than buffer_size (200"),
    (["--set", "tau=-1"], "--set tau=-1: tau must be a number in (0, 1]"),
    (["--set", "gamma=5"], "--set gamma=5: gamma must be a number in [0, 1]"),
    (["--set", "learning_starts=-5"], "--set learning_starts=-5: learning_starts must be an integer >= 0"),
    # the rest of DDPG's settings
    (["--set", "buffer_size=200"], "--set buffer_size=200: buffer_keep must be less than buffer_size (200; the first F"),  # the default F = 20000
    (["--set", "buffer_keep=100000"], "--set buffer_keep=100000: buffer_keep must be less than buffer_size (100000"),  # F = M
    (["--set", "buffer_size=0"], "--set buffer_size=0: buffer_size must be a positive integer"),
    (["--set", "buffer_keep=-1"], "--set buffer_keep=-1: buffer_keep must be an integer >= 0"),
    (["--set", "activation=sigmoid"], "--set activation=sigmoid: activation must be relu or softplus"),
    (["--set", "actor_output=relu"], "--set actor_output=relu: actor_output must be tanh or linear"),
    (["--set", "invert_bounds=1.2,-1.2"], "--set invert_bounds=1.2,-1.2: invert_bounds must be two finite numbers lo,hi with lo < hi"),
    (["--set", "invert_bounds=1"], "--set invert_bounds=1: invert_bounds must be two finite numbers"),
    (["--set", "critic_lr=0"], "--set critic_lr=0: critic_lr must be a finite number > 0"),
    (["--set", "critic_lr=nan"], "--set critic_lr=nan: critic_lr must be a finite number > 0"),
    (["--set", "actor_lr=inf"], "--set actor_lr=inf: actor_lr must be a finite number > 0"),
    (["--set", "adam_betas=0.9,1"], "--set adam_betas=0.9,1: adam_betas must be two numbers b1,b2 in [0, 1)"),
    (["--set", "adam_eps=0"], "--set adam_eps=0: adam_eps must be a finite number > 0"),
    (["--set", "critic_hidden=20,0"], "--set critic_hidden=20,0: critic_hidden must be one or more positive integers"),
    (["--set", "critic_hidden=20"], "--set critic_hidden=20: critic_hidden must be two sizes or more with critic_action=hidden"),
    (["--set", "critic_l2=-1"], "--set critic_l2=-1: critic_l2 must be a finite number >= 0"),
    (["--set", "noise_theta=1"], "--set noise_theta=1: noise_theta must be a number in [0, 1)"),
    (["--set", "noise_scale=-0.4"], "--set noise_scale=-0.4: noise_scale must be a finite number >= 0"),
    (["--set", "minibatches=0"], "--set minibatches=0: minibatches must be a positive integer"),
    (["--set", "eval_every=-1"], "--set eval_every=-1: eval_every must be an integer >= 0"),
    (["--set", "terminal_mask=maybe"], "--set terminal_mask=maybe: not a value of DDPG's terminal_mask"),
    (["--set", "inverting_gradients=2"], "--set inverting_gradients=2: not a value of DDPG's inverting_gradients"),
    (["--set", "batch_size=1.5"], "--set batch_size=1.5: not a value of DDPG's batch_size"),
    (["--set", "optimizer=rmsprop"], "--set optimizer=rmsprop: optimizer must be adam or sgd (the optimiser of actor and critic"),
    (["--set", "train_freq=0"], "--set train_freq=0: train_freq must be a positive integer (environment steps between two rounds"),
    (["--set", "train_freq=2.5"], "--set train_freq=2.5: not a value of DDPG's train_freq"),
    (["--set", "replay=lifo"], "--set replay=lifo: replay must be random or fifo"),
    (["--algo", "td3", "--set", "replay=ring"], "--set replay=ring: replay must be random or fifo"),
    # a setting given twice, by its option and by --set (was a traceback: make_spec got it twice)
    (["--minibatches", "2", "--set", "minibatches=3"], "--minibatches and --set minibatches=3 both give minibatches: give one"),
    (["--terminal-mask", "--set", "terminal_mask=false"], "--terminal-mask and --set terminal_mask=false both give terminal_mask"),
    # CMA-ES
    (["--algo", "cmaes", "--set", "sigma0=0"], "--set sigma0=0: sigma0 must be a finite number > 0"),
    (["--algo", "cmaes", "--set", "sigma0=-inf"], "--set sigma0=-inf: sigma0 must be a finite number > 0"),
    (["--algo", "cmaes", "--set", "popsize=1"], "--set popsize=1: popsize must be an integer >= 2, or none"),
    (["--algo", "cmaes", "--set", "fitness=mean"], "--set fitness=mean: fitness must be discounted or undiscounted"),
    (["--algo", "cmaes", "--set", "gamma=1.5"], "--set gamma=1.5: gamma must be a number in [0, 1]"),
    (["--algo", "cmaes", "--set", "generations=0"], "--set generations=0: generations must be a positive integer"),
    (["--algo", "cmaes", "--set", "activation=tanh"], "--set activation=tanh: activation must be relu or softplus"),
    (["--algo", "cmaes", "--set", "actor_output=softplus"], "--set actor_output=softplus: actor_output must be tanh or linear"),
    (["--algo", "cmaes", "--set", "episodes_per_candidate=0"], "--set episodes_per_candidate=0: episodes_per_candidate must be at least 1"),
    (["--algo", "cmaes", "--set", "diagonal=sometimes"], "--set diagonal=sometimes: not a value of CMA-ES's diagonal"),
    (["--algo", "cmaes", "--popsize", "4", "--set", "popsize=5"], "--popsize and --set popsize=5 both give popsize"),
    (["--algo", "cmaes", "--cma-diagonal", "--set", "diagonal=false"], "--cma-diagonal and --set diagonal=false both give diagonal"),
    (["--algo", "cmaes", "--set", "critic_runs=-1"], "--set critic_runs=-1: critic_runs must be an integer >= 0 (candidates run per generation"),
    (["--algo", "cmaes", "--set", "critic_runs=15"], "critic_runs=15: at most popsize - 1 (14) candidates are run per generation"),  # pycma's 15 for 51
    (["--algo", "cmaes", "--popsize", "4", "--set", "critic_runs=4"], "critic_runs=4: at most popsize - 1 (3) candidates"),
    (["--algo", "cmaes", "--controller", "linear", "--set", "critic_runs=3"], "critic_runs with its critic needs the paper's network controller"),
    (["--algo", "cmaes", "--engine", "torch", "--set", "critic_runs=3"], "critic_runs with its critic needs the paper's network controller (controller=mlp)"),
    (["--algo", "cmaes", "--set", "critic_runs=3", "--set", "episodes_per_candidate=2"], "critic_runs runs one episode per candidate (episodes_per_candidate"),
    (["--algo", "cmaes", "--set", "ranker=random"], "ranker=random ranks the candidates of critic_runs=K: give critic_runs too"),
    (["--algo", "cmaes", "--set", "ranker=best"], "--set ranker=best: ranker must be critic or random"),
    # several values are a grid (sweep); train runs one configuration (issue 18, item 4)
    (["--set", "tau=0.001,0.01"], "--set tau=0.001,0.01: 2 values of tau, but train runs one configuration: use acvsdps sweep"),
    (["--set", "critic_hidden=[20,10],[40,20]"], "--set critic_hidden=[20,10],[40,20]: 2 values of critic_hidden, but train runs one configuration"),
    (["--algo", "cmaes", "--set", "sigma0=0.3,0.5,0.7"], "--set sigma0=0.3,0.5,0.7: 3 values of sigma0, but train runs one configuration"),
    (["--set", "critic_hidden=20,10,40,20"], "ambiguous --set critic_hidden=20,10,40,20: critic_hidden is a tuple of 2"),
    (["--set", "critic_hidden=[20,0]"], "--set critic_hidden=[20,0]: critic_hidden must be one or more positive integers"),  # one tuple in brackets
]


@pytest.mark.parametrize("args,phrase", SET_TRAIN, ids=[" ".join(a) for a, _ in SET_TRAIN])
def test_train_refuses_a_setting_outside_its_range(args, phrase, tmp_path, capsys, no_work):
    refused(capsys, ["train", *args, "--out", tmp_path / "out"], phrase, watch=(tmp_path,))


def test_train_into_a_runs_folder_refuses_a_setting_and_leaves_the_runs(runs, capsys, no_work):
    refused(capsys, ["train", "--set", "batch_size=0", "--out", runs], "--set batch_size=0: batch_size must be", watch=(runs,))


SET_SWEEP = [
    (["--set", "batch_size=0"], "--set batch_size=0: batch_size must be a positive integer"),
    (["--set", "gamma=5"], "--set gamma=5: gamma must be a number in [0, 1]"),  # both algorithms have gamma: the first refuses
    (["--algos", "cmaes", "--set", "gamma=-1"], "--set gamma=-1: gamma must be a number in [0, 1]"),
    (["--algos", "ddpg", "--set", "buffer_keep=300", "--set", "buffer_size=200"], "--set buffer_keep=300 --set buffer_size=200: buffer_keep must be less than"),
    (["--algos", "ddpg", "--set", "minibatches=0"], "--set minibatches=0: minibatches must be a positive integer"),
    (["--algos", "cmaes", "--set", "sigma0=nan"], "--set sigma0=nan: sigma0 must be a finite number > 0"),
    (["--algos", "cmaes", "--set", "popsize=1"], "--set popsize=1: popsize must be an integer >= 2"),
    (["--algos", "ddpg", "--minibatches", "1,4", "--set", "minibatches=4"], "--minibatches and --set minibatches=4 both give minibatches"),
    (["--algos", "cmaes", "--generations", "3", "--set", "generations=4"], "--generations and --set generations=4 both give generations"),
    # a setting as a grid axis, --set NAME=V1,V2 (issue 18, item 4): every value typed and in range, the syntax exact
    (["--algos", "ddpg", "--set", "tau=0.01,-1"], "--set tau=0.01,-1: tau must be a number in (0, 1] (the soft target update factor), got -1.0"),
    (["--algos", "ddpg", "--set", "critic_hidden=[20,10],[20,0]"], "--set critic_hidden=[20,10],[20,0]: critic_hidden must be one or more positive integers"),
    (["--algos", "cmaes", "--set", "popsize=none,1"], "--set popsize=none,1: popsize must be an integer >= 2"),
    (["--set", "gamma=0.9,5"], "--set gamma=0.9,5: gamma must be a number in [0, 1]"),
    (["--algos", "ddpg", "--set", "tau=0.1,,0.2"], "malformed --set tau=0.1,,0.2: empty item"),
    (["--algos", "ddpg", "--set", "tau=0.1,"], "malformed --set tau=0.1,: empty item"),
    (["--algos", "ddpg", "--set", "tau=0.1,x"], "--set tau=0.1,x: x is not a value of DDPG's tau"),
    (["--algos", "ddpg", "--set", "batch_size=32,1.5"], "--set batch_size=32,1.5: 1.5 is not a value of DDPG's batch_size"),
    (["--algos", "ddpg", "--set", "optimizer=adam,sgdm"], "--set optimizer=adam,sgdm: optimizer must be adam or sgd"),
    (["--algos", "ddpg", "--set", "train_freq=1,64,0"], "--set train_freq=1,64,0: train_freq must be a positive integer"),
    (["--algos", "ddpg", "--set", "replay=random,fifo,lifo"], "--set replay=random,fifo,lifo: replay must be random or fifo"),
    (["--algos", "cmaes", "--set", "train_freq=1,4"], "--set train_freq: not a setting of cmaes (it is one of DDPG, TD3, SAC)"),
    (["--algos", "cmaes", "--set", "optimizer=sgd"], "--set optimizer: not a setting of cmaes (it is one of DDPG)"),
    (["--algos", "ddpg", "--set", "terminal_mask=true,maybe"], "--set terminal_mask=true,maybe: maybe is not a value of DDPG's terminal_mask"),
    (["--algos", "ddpg", "--set", "tau=[0.1],[0.2]"], "malformed --set tau=[0.1],[0.2]: brackets are for tuple settings"),
    (["--algos", "ddpg", "--set", "critic_hidden=[20,10],40"], "malformed --set critic_hidden=[20,10],40: a tuple setting takes one tuple bare"),
    (["--algos", "ddpg", "--set", "critic_hidden=[20,10"], "malformed --set critic_hidden=[20,10: a tuple setting takes one tuple bare"),
    (["--algos", "ddpg", "--set", "critic_hidden=[[20,10]]"], "malformed --set critic_hidden=[[20,10]]"),
    (["--algos", "ddpg", "--set", "critic_hidden=[20,10],,[40,20]"], "malformed --set critic_hidden=[20,10],,[40,20]"),
    (["--algos", "ddpg", "--set", "critic_hidden=[]"], "malformed --set critic_hidden=[]: empty item in a tuple"),
    (["--algos", "ddpg", "--set", "critic_hidden=[20,,10]"], "malformed --set critic_hidden=[20,,10]: empty item in a tuple"),
    (["--algos", "ddpg", "--set", "critic_hidden=[20,10],[40,x]"], "--set critic_hidden=[20,10],[40,x]: [40,x] is not a value of DDPG's critic_hidden"),
    (["--algos", "ddpg", "--set", "critic_hidden=20,10,40,20"], "ambiguous --set critic_hidden=20,10,40,20: critic_hidden is a tuple of 2"),
    (["--algos", "ddpg", "--set", "invert_bounds=-1,1,-2,2"], "ambiguous --set invert_bounds=-1,1,-2,2"),
    (["--algos", "cmaes", "--set", "tau=0.001,0.01"], "--set tau: not a setting of cmaes (it is one of DDPG, TD3, SAC)"),
    (["--algos", "ddpg", "--set", "sigma0=0.3,0.5"], "--set sigma0: not a setting of ddpg (it is one of CMA-ES, sep-CMA-ES)"),
    (["--algos", "ddpg", "--minibatches", "1,4", "--set", "minibatches=1,2"], "--minibatches and --set minibatches=1,2 both give minibatches"),
    (["--algos", "cmaes", "--generations", "2", "--set", "generations=2,3"], "--generations and --set generations=2,3 both give generations"),
]


@pytest.mark.parametrize("args,phrase", SET_SWEEP, ids=[" ".join(a) for a, _ in SET_SWEEP])
def test_sweep_refuses_a_setting_outside_its_range(args, phrase, tmp_path, capsys, no_work):
    refused(capsys, ["sweep", "--quiet", *args, "--out", tmp_path / "out"], phrase, watch=(tmp_path,))


# -- settings files (--config FILE.toml, issue 19): the same names and checks as --set, the file named ----------
CONFIG = [
    ("batch_size = 0", [], "cfg.toml: batch_size = 0: batch_size must be a positive integer (the minibatch size N), got 0"),
    ("tau = -1.0", [], "cfg.toml: tau = -1.0: tau must be a number in (0, 1]"),
    ("buffer_keep = 300\nbuffer_size = 200", [], "cfg.toml: buffer_keep = 300 cfg.toml: buffer_size = 200: buffer_keep must be less than"),
    ("[ddpg]\ngamma = 5", [], "cfg.toml: [ddpg] gamma = 5: gamma must be a number in [0, 1]"),
    ('tau = "x"', [], 'cfg.toml: tau = "x": not a value of DDPG\'s tau (like 0.001)'),
    ("batch_size = 1.5", [], "cfg.toml: batch_size = 1.5: not a value of DDPG's batch_size"),
    ("critic_hidden = [20, 0]", [], "cfg.toml: critic_hidden = [20, 0]: critic_hidden must be one or more positive integers"),
    ("critic_hidden = [[20, 10]]", [], "a setting takes a number, true/false, text or an array of numbers"),
    ("sigma0 = 0.3", [], "cfg.toml: sigma0 = 0.3: not a setting of ddpg (it is one of CMA-ES, sep-CMA-ES)"),
    ("colour = 1", [], "cfg.toml: colour = 1: not a setting of ddpg"),
    ("[cmaes]\nsigma0 = 0.3", [], "--config {cfg}: [cmaes] is not an algorithm of this command (the command's: ddpg)"),
    ("[ddpg.actor]\nx = 1", [], "[ddpg.actor]: tables go one level deep"),
    ("tau = ", [], "--config {cfg}: not valid TOML"),
    ("tau = 0.01", ["--set", "tau=-1"], "--set tau=-1: tau must be a number in (0, 1]"),  # --set wins, and is the one named
    (None, [], "--config {cfg}: no such file"),
]


@pytest.mark.parametrize("text,args,phrase", CONFIG, ids=[str(t) + " " + " ".join(a) for t, a, _ in CONFIG])
def test_a_settings_file_is_checked_as_set_is_and_named_in_the_error(text, args, phrase, tmp_path, capsys, no_work):
    cfg = tmp_path / "cfg.toml"
    if text is not None:
        cfg.write_text(text + "\n")
    phrase = phrase.replace("cfg.toml", str(cfg)).replace("{cfg}", str(cfg))
    refused(capsys, ["train", "--config", cfg, *args, "--out", tmp_path / "out"], phrase, watch=(tmp_path,))
    if text is not None and not args:
        refused(capsys, ["sweep", "--quiet", "--algos", "ddpg", "--config", cfg, "--out", tmp_path / "out"],
                phrase.replace("the command's: ddpg", "the command's: ddpg"), watch=(tmp_path,))  # fmt: skip


# -- sweep ---------------------------------------------------------------------------------------------
SWEEP = [
    (["--sizes", "5x5,,"], "malformed --sizes '5x5,,': empty item"),
    (["--sizes", ""], "--sizes is empty"),
    (["--sizes", "5x5,5by5"], "malformed size '5by5'"),
    (["--minibatches", "0"], "malformed --minibatches '0'"),
    (["--minibatches", "1,,4"], "malformed --minibatches '1,,4': empty item"),
    (["--minibatches", "1,x"], "malformed --minibatches '1,x'"),
    (["--algos", "ppo"], "unknown algorithm 'ppo' in --algos"),
    (["--algos", "ddpg,,cmaes"], "malformed --algos 'ddpg,,cmaes': empty item"),
    (["--seeds", "3-1"], "range 3-1 is empty"),
    (["--budget-ddpg", "0"], "budget must be a positive number"),
    (["--budget-cmaes", "-1"], "budget must be a positive number"),
    (["--generations", "0"], "--generations must be a positive integer"),
    (["--workers", "-1"], "--workers must be >= 0"),
    (["--seeds-per-job", "-1"], "--seeds-per-job must be >= 0"),
    (["--retries", "-1"], "--retries must be >= 0"),  # it used to create --out first
    (["--protocol", "tf"], "unknown protocol 'tf'"),
    (["--engine", "jax"], "unknown engine 'jax'"),
    # options that do not apply to the grid's algorithms (were silently ignored)
    (["--algos", "cmaes", "--minibatches", "4"], "--minibatches applies to DDPG, TD3 and SAC only, and --algos 'cmaes' has no ddpg, td3, sac"),
    (["--algos", "cmaes", "--budget-ddpg", "1000"], "--budget-ddpg applies to DDPG only"),
    (["--algos", "ddpg", "--cma-diagonal"], "--cma-diagonal applies to CMA-ES only, and --algos 'ddpg' has no cmaes"),
    (["--algos", "ddpg", "--generations", "3"],
     "--generations applies to CMA-ES, sep-CMA-ES, CEM, ARS and OpenAI-ES only, and --algos 'ddpg' has no cmaes, sepcmaes, cem, ars, openaies"),
    (["--algos", "ddpg", "--budget-cmaes", "1000"], "--budget-cmaes applies to CMA-ES only"),
    (["--algos", "ddpg", "--cma-diagonal"], "--cma-diagonal applies to CMA-ES only"),
    # sweep --until-decided (issue 21 part 2): its options alone, a cap under the first round, a step of 0, a comparison
    # of a configuration the grid has not, or none at all
    (["--max-seeds", "30"], "--max-seeds applies to --until-decided only"),
    (["--seeds-step", "5"], "--seeds-step applies to --until-decided only"),
    (["--compare", "DDPG x1 5x5:CMA-ES 5x5"], "--compare applies to --until-decided only"),
    (["--family", "bonferroni"], "--family applies to --until-decided only"),
    (["--until-decided", "--family", "holm"], "unknown --family 'holm': choose one of none, bonferroni"),
    (["--until-decided", "--max-seeds", "5"], "--max-seeds 5 is smaller than the first round: --seeds gives 10 seeds"),
    (["--until-decided", "--max-seeds", "1", "--seeds", "0"], "--max-seeds must be at least 2"),
    (["--until-decided", "--seeds-step", "0"], "--seeds-step must be at least 1, got 0"),
    (["--until-decided", "--compare", "DDPG x4 5x5:CMA-ES 5x5"],
     "--compare 'DDPG x4 5x5:CMA-ES 5x5': 'DDPG x4 5x5' is not a configuration of the grid (its labels: DDPG x1 5x5, CMA-ES 5x5)"),
    (["--until-decided", "--compare", "DDPG x1 5x5"], "malformed --compare 'DDPG x1 5x5': give A:B"),
    (["--until-decided", "--compare", "CMA-ES 5x5:CMA-ES 5x5"], "compares a configuration with itself"),
    (["--until-decided", "--algos", "ddpg"],
     "--until-decided: no study's claims compare configurations that the grid holds: name the comparisons with --compare A:B"),
    (["--until-decided", "--study", "factors"], "--until-decided: the factors study names no comparison"),
]


@pytest.mark.parametrize("args,phrase", SWEEP, ids=[" ".join(a) or "empty" for a, _ in SWEEP])
def test_sweep_refuses_malformed_lists_and_values(args, phrase, tmp_path, capsys, no_work):
    refused(capsys, ["sweep", "--quiet", *args, "--out", tmp_path / "out"], phrase, watch=(tmp_path,))


@pytest.mark.parametrize(
    "args,what",
    [
        (["--algos", "ddpg", "--seeds", "0-1000000"], "1,000,001 seed(s) of ddpg 5x5"),
        # each job of the split grid is estimated: one seed of a 300x300 CMA-ES alone does not fit
        (["--algos", "cmaes", "--sizes", "5x5,300x300", "--seeds", "0-3", "--seeds-per-job", "1"], "1 seed(s) of cmaes 300x300"),
    ],
)
def test_sweep_refuses_a_job_that_would_not_fit_with_the_estimate(args, what, tmp_path, capsys, eight_gib, no_work):
    refused(capsys, ["sweep", "--quiet", *args, "--out", tmp_path / "out"], ["would need about", what, "8.0 GiB available"], watch=(tmp_path,))


def test_sweep_into_a_runs_folder_leaves_its_runs_as_they_were(runs, capsys, no_work):
    """A bad sweep over an existing runs folder: refused, the runs untouched."""
    refused(capsys, ["sweep", "--quiet", "--algos", "ddpg", "--generations", "3", "--out", runs],
            "--generations applies to CMA-ES, sep-CMA-ES, CEM, ARS and OpenAI-ES only", watch=(runs,))  # fmt: skip


# -- bench ---------------------------------------------------------------------------------------------
BENCH = [
    (["--repeat", "0"], "--repeat must be at least 1, got 0"),
    (["--repeat", "-1"], "--repeat must be at least 1"),
    (["--only", "nosuch"], "unknown configuration 'nosuch' in --only"),
    (["--only", ","], "--only is empty"),
    (["--quick", "--budget-scale", "0"], "--budget-scale must be positive"),
    (["--time-limit", "5"], "--time-limit applies to --cma-scaling only"),  # was silently ignored
    (["--generations", "3"], "--generations applies to --cma-scaling only"),
    (["--cma-scaling", "--quick"], "apply to the comparison, not to --cma-scaling"),
    (["--cma-scaling", "--generations", "0"], "--generations must be at least 1"),
    (["--cma-scaling", "--time-limit", "0"], "--time-limit must be positive"),
    (["--cma-scaling", "--mem-limit-gib", "-1"], "--mem-limit-gib must be positive"),
    (["--cma-scaling", "--sizes", "5by5"], "malformed size '5by5'"),
]


@pytest.mark.parametrize("args,phrase", BENCH, ids=[" ".join(a) for a, _ in BENCH])
def test_bench_refuses_bad_values(args, phrase, tmp_path, capsys, no_work):
    refused(capsys, ["bench", *args, "--json", tmp_path / "bench.json"], phrase, watch=(tmp_path,))


def test_bench_refuses_a_json_path_it_cannot_write(tmp_path, capsys, no_work):
    (tmp_path / "taken").mkdir()
    refused(capsys, ["bench", "--quick", "--json", tmp_path / "taken"], "is a directory", named=(tmp_path / "taken",), watch=(tmp_path,))
    refused(capsys, ["bench", "--quick", "--json", tmp_path / "nowhere" / "b.json"], "does not exist", named=(tmp_path / "nowhere",), watch=(tmp_path,))


# -- plot and report: the runs folder --------------------------------------------------------------------
CMDS = ["plot", "report"]


def analyse(cmd: str, runs: Path, out: Path, *extra) -> list:
    return [cmd, runs, "--out", out, "--resamples", "10", *extra]


@pytest.mark.parametrize("cmd", CMDS)
def test_missing_runs_folder(cmd, tmp_path, capsys):
    refused(capsys, analyse(cmd, tmp_path / "nope", tmp_path / "out"), "does not exist", named=(tmp_path / "nope",), watch=(tmp_path,))


@pytest.mark.parametrize("cmd", CMDS)
def test_runs_folder_is_a_file(cmd, tmp_path, capsys):
    (tmp_path / "runs").write_text("not a folder")
    refused(capsys, analyse(cmd, tmp_path / "runs", tmp_path / "out"), "is not a directory", named=(tmp_path / "runs",), watch=(tmp_path,))


@pytest.mark.parametrize("cmd", CMDS)
def test_empty_runs_folder(cmd, tmp_path, capsys):
    (tmp_path / "runs").mkdir()
    refused(capsys, analyse(cmd, tmp_path / "runs", tmp_path / "out"), "holds no complete run", named=(tmp_path / "runs",), watch=(tmp_path,))


@pytest.mark.parametrize("cmd", CMDS)
def test_runs_folder_of_foreign_files_only(cmd, tmp_path, capsys):
    """A random ``x.parquet`` (not one of ours) and a text file: no run, and the line says what is there."""
    root = tmp_path / "runs"
    (root / "sub").mkdir(parents=True)
    pq.write_table(pa.table({"x": [1, 2, 3]}), root / "x.parquet")
    (root / "sub" / "notes.txt").write_text("hello")
    refused(capsys, analyse(cmd, root, tmp_path / "out"), ["holds no complete run", "2 other file(s), none an acvsdps log"], watch=(tmp_path,))


@pytest.mark.parametrize("cmd", CMDS)
def test_foreign_parquet_named_episodes_in_a_run_folder(cmd, runs, tmp_path, capsys):
    """Someone else's table saved under our name (other columns, no acvsdps metadata)."""
    victim = run_of(runs, "ddpg", 1) / "episodes.parquet"
    pq.write_table(pa.table({"step": [1, 2], "reward": [0.5, 0.25]}), victim)
    refused(capsys, analyse(cmd, runs, tmp_path / "out"), ["foreign file", "not an acvsdps log"], named=(victim,), watch=(tmp_path,))


@pytest.mark.parametrize("cmd", CMDS)
def test_log_without_version_and_other_columns(cmd, runs, tmp_path, capsys):
    """acvsdps metadata without a schema version counts as version 1 only if the columns are version 1's."""
    victim = run_of(runs, "cmaes", 0) / "episodes.parquet"
    meta = embedded(victim)
    meta.pop("schema_version")
    rewrite_parquet(victim, pq.ParquetFile(victim).read().drop_columns(["saturated_frac"]), meta=meta)
    refused(capsys, analyse(cmd, runs, tmp_path / "out"), ["foreign file", "no schema version: read as version 1", "missing saturated_frac"],
            named=(victim,), watch=(tmp_path,))  # fmt: skip


@pytest.mark.parametrize("cmd", CMDS)
def test_truncated_episodes_parquet(cmd, runs, tmp_path, capsys):
    victim = run_of(runs, "cmaes", 1) / "episodes.parquet"
    data = victim.read_bytes()
    victim.write_bytes(data[: len(data) // 2])  # a full disk or a copy cut short
    refused(capsys, analyse(cmd, runs, tmp_path / "out"), ["damaged log", "--skip-bad"], named=(victim,), watch=(tmp_path,))


@pytest.mark.parametrize("cmd", CMDS)
@pytest.mark.parametrize("content,phrase", [('{"status": "complete", "config": {', "damaged metadata"), ("[1, 2, 3]", "not an acvsdps run's metadata")],
                         ids=["invalid-json", "foreign-json"])  # fmt: skip
def test_corrupt_run_json_beside_a_good_parquet(cmd, content, phrase, runs, tmp_path, capsys):
    victim = run_of(runs, "ddpg", 0) / "_run.json"
    victim.write_text(content)
    refused(capsys, analyse(cmd, runs, tmp_path / "out"), phrase, named=(victim,), watch=(tmp_path,))


@pytest.mark.parametrize("cmd", CMDS)
def test_corrupt_run_json_of_an_unfinished_run(cmd, runs, tmp_path, capsys):
    """An interrupted run (no episodes file) whose _run.json is damaged is named too, not skipped silently."""
    d = run_of(runs, "ddpg", 7)
    d.mkdir(parents=True)
    (d / "_run.json").write_text('{"status": "interr')
    refused(capsys, analyse(cmd, runs, tmp_path / "out"), "damaged metadata", named=(d / "_run.json",), watch=(tmp_path,))


@pytest.mark.parametrize("cmd", CMDS)
def test_log_of_another_schema_version(cmd, runs, tmp_path, capsys):
    victim = run_of(runs, "cmaes", 0) / "episodes.parquet"
    rewrite_parquet(victim, meta={**embedded(victim), "schema_version": 2})
    refused(capsys, analyse(cmd, runs, tmp_path / "out"), ["log of another schema version", "schema version 2", "reads version 1"],
            named=(victim,), watch=(tmp_path,))  # fmt: skip


@pytest.mark.parametrize("cmd", CMDS)
def test_run_json_of_another_schema_version(cmd, runs, tmp_path, capsys):
    victim = run_of(runs, "cmaes", 1) / "_run.json"
    victim.write_text(json.dumps({**json.loads(victim.read_text()), "schema_version": 2}))
    refused(capsys, analyse(cmd, runs, tmp_path / "out"), ["metadata of another schema version", "schema version 2"], named=(victim,), watch=(tmp_path,))


@pytest.mark.parametrize("cmd", CMDS)
def test_runs_of_two_configurations_in_one_configuration_folder(cmd, runs, tmp_path, capsys):
    """A run of configuration B copied into configuration A's folder (``cfg=A/seed=1``) would be pooled
    with A's runs under A's label: refused, naming the file and both config ids."""
    a, b = make_spec("ddpg", **DDPG_A).config_id(), make_spec("ddpg", **DDPG_B).config_id()
    dst = run_of(runs, "ddpg", 1)
    shutil.rmtree(dst)
    shutil.copytree(run_of(runs, "ddpg", 1, **DDPG_B), dst)
    line = refused(capsys, analyse(cmd, runs, tmp_path / "out"), ["misplaced run", "pooled under one label"], named=(dst / "episodes.parquet",),
                   watch=(tmp_path,))  # fmt: skip
    assert f"configuration {b} but lies under cfg={a}" in line


@pytest.mark.parametrize("cmd", CMDS)
def test_run_copied_under_another_seed(cmd, runs, tmp_path, capsys):
    """seed=0 copied to seed=5: the same run counted twice."""
    dst = run_of(runs, "cmaes", 5)
    shutil.copytree(run_of(runs, "cmaes", 0), dst)
    refused(capsys, analyse(cmd, runs, tmp_path / "out"), ["misplaced run", "says seed=0 but it lies under seed=5"],
            named=(dst / "episodes.parquet",), watch=(tmp_path,))  # fmt: skip


@pytest.mark.parametrize("cmd", CMDS)
def test_every_run_bad_with_skip_bad_is_still_an_error(cmd, runs, tmp_path, capsys):
    for f in runs.rglob("episodes.parquet"):
        f.write_bytes(b"PAR1 not really")
    refused(capsys, analyse(cmd, runs, tmp_path / "out", "--skip-bad"), ["holds no complete run", "left out (--skip-bad)"], watch=(tmp_path,))


@pytest.mark.parametrize("cmd", CMDS)
@pytest.mark.parametrize("args,phrase", [(["--boot-seed", "-1"], "--boot-seed must be >= 0"), (["--resamples", "1"], "--resamples must be at least 10"),
                                         (["--stat", "mode"], "unknown statistic 'mode'"), (["--episodes", "best"], "unknown episode view 'best'"),
                                         (["--threshold", "0"], "threshold must be a positive")])  # fmt: skip
def test_bad_analysis_options(cmd, args, phrase, runs, tmp_path, capsys):
    refused(capsys, analyse(cmd, runs, tmp_path / "out", *args), phrase, watch=(tmp_path,))


# -- plot and report: the output folder ------------------------------------------------------------------
def old_outputs(out: Path) -> None:
    """An output folder holding an earlier, good report and figures (what must not be lost)."""
    (out / "figures").mkdir(parents=True)
    (out / "report.md").write_text("# the earlier report\n")
    (out / "report.html").write_text("<html>earlier</html>")
    for name in ("fig1_policies", "fig2_ddpg_vs_cmaes"):
        (out / f"{name}.png").write_bytes(b"\x89PNG earlier " + name.encode())
        (out / "figures" / f"{name}.png").write_bytes(b"\x89PNG earlier " + name.encode())


@pytest.mark.parametrize("cmd", CMDS)
def test_output_is_a_file(cmd, runs, tmp_path, capsys):
    (tmp_path / "out").write_text("keep me")
    refused(capsys, analyse(cmd, runs, tmp_path / "out"), "is not a directory", named=(tmp_path / "out",), watch=(tmp_path,))


@pytest.mark.parametrize("cmd", CMDS)
def test_read_only_output_folder(cmd, runs, tmp_path, capsys, monkeypatch):
    out = tmp_path / "out"
    old_outputs(out)
    read_only(out, monkeypatch)
    try:
        refused(capsys, analyse(cmd, runs, out), "is not writable", named=(out,), watch=(tmp_path,))
        refused(capsys, analyse(cmd, runs, out / "new"), "is not writable", named=(out / "new",), watch=(tmp_path,))  # nothing made under it
    finally:
        out.chmod(0o755)


@pytest.mark.parametrize("cmd", CMDS)
def test_full_disk_while_writing_figures(cmd, runs, tmp_path, capsys, monkeypatch):
    """The disk fills in the middle of a figure (the first two files fit whole, the third only in part):
    one line naming the file, exit 2, and the earlier report and figures exactly as they were: no
    partial file replaces a good one, no new figure replaces an old one while others stay old, and
    nothing new is left behind (the hidden staging folder is removed)."""
    out = tmp_path / "out"
    old_outputs(out)
    disk = FullDisk(out, whole=2)  # fig1's PNG and PDF are written whole, fig2's PNG only in part
    monkeypatch.setattr(logs, "open", disk.open, raising=False)  # figures are written by logs.atomic_write_bytes
    sub = out / "figures" if cmd == "report" else out
    refused(capsys, analyse(cmd, runs, out), ["cannot write", "fig2_ddpg_vs_cmaes.png", "No space left on device", "[ENOSPC]", "nothing in"],
            named=(sub / "fig2_ddpg_vs_cmaes.png",), watch=(tmp_path,))  # fmt: skip
    assert disk.done == 2 and disk.full  # files were written before the disk filled, and one was cut short


@pytest.mark.parametrize("cmd", CMDS)
def test_full_disk_into_a_new_output_folder_leaves_no_folder(cmd, runs, tmp_path, capsys, monkeypatch):
    out = tmp_path / "new" / "out"
    monkeypatch.setattr(logs, "open", FullDisk(tmp_path, whole=0).open, raising=False)
    refused(capsys, analyse(cmd, runs, out), "No space left on device", named=(out,), watch=(tmp_path,))


# -- train: the output folder ------------------------------------------------------------------------------
def test_train_into_a_file(tmp_path, capsys):
    (tmp_path / "file").write_text("keep me")
    refused(capsys, ["train", "--algo", "cmaes", "--generations", "1", "--out", tmp_path / "file" / "runs"], "is not a directory",
            named=(tmp_path / "file",), watch=(tmp_path,))  # fmt: skip


def test_train_into_a_read_only_runs_folder(runs, tmp_path, capsys, monkeypatch):
    read_only(runs, monkeypatch)
    try:
        refused(capsys, ["train", "--algo", "cmaes", "--generations", "1", "--seeds", "5", "--out", runs], "is not writable", named=(runs,), watch=(tmp_path,))
    finally:
        runs.chmod(0o755)


@pytest.mark.parametrize("whole", [0, 1], ids=["sidecar-does-not-fit", "sidecar-fits-log-does-not"])
def test_train_on_a_full_disk(whole, runs, tmp_path, capsys, monkeypatch):
    """The disk fills while a new run is written (a seed beside the runs already there): one line naming
    the file that did not fit (the writer knows which; a failed write(2) does not say), exit 2, the runs
    already there untouched, and the failed run leaves nothing (no temporary file, no _run.json, no
    empty folder)."""
    disk = FullDisk(runs, whole=whole)
    monkeypatch.setattr(logs, "open", disk.open, raising=False)
    target = logs.run_dir(runs, make_spec("cmaes", generations=1, seeds="5"), 5) / (logs.META if whole == 0 else logs.EPISODES)
    refused(capsys, ["train", "--algo", "cmaes", "--generations", "1", "--seeds", "5", "--quiet", "--out", runs],
            [f"cannot write {str(target)!r}", "No space left on device", "[ENOSPC]"], named=(runs,), watch=(tmp_path,))  # fmt: skip
    assert disk.done == whole and disk.full


# -- what is accepted: --skip-bad, labels, versions ------------------------------------------------------------
def test_skip_bad_leaves_out_and_lists_every_kind_of_bad_run(runs, tmp_path, capsys):
    """With --skip-bad, runs that are damaged, foreign, of another version or misplaced are left out,
    each listed (stderr and the report's warnings), the rest reported; the bad files are left as they are."""
    bad = {
        "truncated": run_of(runs, "cmaes", 1) / "episodes.parquet",
        "version": run_of(runs, "ddpg", 0, **DDPG_B) / "episodes.parquet",
        "json": run_of(runs, "ddpg", 0) / "_run.json",
    }
    data = bad["truncated"].read_bytes()
    bad["truncated"].write_bytes(data[:100])
    rewrite_parquet(bad["version"], meta={**embedded(bad["version"]), "schema_version": 7})
    bad["json"].write_text("{")
    misplaced = run_of(runs, "ddpg", 9)
    shutil.copytree(run_of(runs, "ddpg", 1), misplaced)
    bad["misplaced"] = misplaced / "episodes.parquet"
    before = snapshot(runs)
    out = tmp_path / "rep"
    assert main([str(a) for a in analyse("report", runs, out, "--skip-bad")]) == 0
    err = capsys.readouterr().err
    md = (out / "report.md").read_text()
    for kind, f in {"damaged log": bad["truncated"], "log of another schema version": bad["version"], "damaged metadata": bad["json"],
                    "misplaced run": bad["misplaced"]}.items():  # fmt: skip
        assert f"acvsdps: skipped {kind} {f}:" in err
        assert f"left out (--skip-bad): {kind} {f}:" in md
    assert "3 complete runs" in md  # 7 episodes files (6 runs and the misplaced copy), 4 left out
    assert snapshot(runs) == before
    assert not [p for p in out.rglob(".*")]  # no staging or temporary file left


def test_two_configurations_under_one_label_are_kept_apart(tiny_runs):
    """Two DDPG budgets share the base label "DDPG x1 5x5" (a label names algorithm, minibatches, size,
    protocol and env, not the budget).  Pooling them would mix two configurations' runs in one curve
    and one statistic, so a careful tool either refuses or keeps them apart.  acvsdps keeps them apart
    (both are legitimate runs a user may want side by side): each label is tagged with its config id,
    "DDPG x1 5x5 [<cfg>]", and the report warns that it did so.  What is refused is a run lying in
    another configuration's folder (test_runs_of_two_configurations_in_one_configuration_folder): the
    one way runs of two configurations could share a config id, and so a label, without notice."""
    a, b = make_spec("ddpg", **DDPG_A).config_id(), make_spec("ddpg", **DDPG_B).config_id()
    assert a != b
    df = A.with_labels(logs.read_runs(tiny_runs))
    labels = df[df.algo == "ddpg"].groupby("cfg")["label"].unique()
    assert list(labels[a]) == [f"DDPG x1 5x5 [{a}]"] and list(labels[b]) == [f"DDPG x1 5x5 [{b}]"]
    per_label = A.run_table(df).groupby("label").size().to_dict()
    assert per_label == {f"DDPG x1 5x5 [{a}]": 2, f"DDPG x1 5x5 [{b}]": 2, "CMA-ES 5x5": 2}
    sc = A.sample_complexity(df, "paper", A.StayRule())
    assert sc.groupby("label").size().to_dict() == per_label  # and so is every statistic
    # the analysis (figures, report) names them by the setting in which they differ, from their _run.json
    res = R.compute(A.load_runs(tiny_runs), A.Options(n_resamples=10), claims=False)
    assert set(res.configs["label"]) == {"DDPG x1 5x5 [budget=300]", "DDPG x1 5x5 [budget=400]", "CMA-ES 5x5"}
    assert A.run_table(res.episodes).groupby("label").size().to_dict() == {"DDPG x1 5x5 [budget=300]": 2, "DDPG x1 5x5 [budget=400]": 2,
                                                                           "CMA-ES 5x5": 2}


def test_schema_version_is_written_and_a_log_without_one_reads_as_version_1(runs):
    f = run_of(runs, "cmaes", 0) / "episodes.parquet"
    assert embedded(f)["schema_version"] == logs.SCHEMA_VERSION == 1
    assert json.loads((f.parent / "_run.json").read_text())["schema_version"] == 1
    n = len(logs.read_runs(runs))
    meta = embedded(f)
    meta.pop("schema_version")
    rewrite_parquet(f, meta=meta)  # as written by acvsdps before the field
    side = json.loads((f.parent / "_run.json").read_text())
    side.pop("schema_version")
    (f.parent / "_run.json").write_text(json.dumps(side))
    assert len(logs.read_runs(runs)) == n and not logs.read_runs(runs).attrs["skipped"]
    assert len(logs.read_run_metas(runs)) == 6
