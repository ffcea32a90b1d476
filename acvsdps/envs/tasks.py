"""Any Gymnasium task with a ``Box`` action space, by id (``--env gym:Pendulum-v1``), through the
``gymnasium`` package itself, behind the batched interface of :class:`acvsdps.envs.mountaincar.BatchedEnv`.

* **One env instance per row** (per learner or per candidate), made with ``gymnasium.make(id)``: the
  task's own wrappers (its ``TimeLimit``) included.  A plain list, not a vector env: a row whose
  episode ended is not stepped again until the caller resets it (a vector env steps every row), so
  every counted transition is one real ``step`` and no reset is ever a transition (no autoreset).
* **Starts are seeds**: :meth:`GymTask.start_positions` draws one integer per episode from the run's own
  stream (``rng.integers(0, 2**31 - 1)``), and :meth:`GymTask.reset` calls ``env.reset(seed=that)``.  An
  episode is thereby a function of the run's seed alone, whether the rows run alone or batched.
* **Terminated and truncated stay apart**, as the task returns them (truncated: its time limit).
* **Actions**: the controller's output in [-1, 1] (tanh; a linear output is clipped there first) is
  scaled affinely to the ``Box`` bounds, ``low + (a + 1) / 2 (high - low)``, and sent in the space's
  dtype.  Observations are returned as float64 ``[n, obs_dim]``.
* **Dimensions** come from the task's spaces (:func:`task_info`): the controller is ``obs_dim -> h1 ->
  h2 -> act_dim`` (:func:`acvsdps.envs.mountaincar.env_dims`), so parameter counts follow the task.

A missing ``gymnasium``, an unknown id, a task whose action space is not a ``Box``, or a task whose
extra is missing (Box2D, MuJoCo) is a one-line :class:`acvsdps.core.errors.ConfigError` naming what to do.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from acvsdps.core.errors import ConfigError

PREFIX = "gym:"
#: the time limit of a task whose spec gives none (its episodes are truncated there)
DEFAULT_MAX_STEPS = 1000
#: The optional extra that provides each family of tasks (``pip install 'acvsdps[EXTRA]'``).
EXTRAS = {"box2d": "box2d", "mujoco": "mujoco"}


def is_gym(name: str) -> bool:
    """Whether an environment name is a Gymnasium task id (``gym:<ID>``)."""
    return str(name).startswith(PREFIX)


@dataclass(frozen=True)
class TaskInfo:
    """What acvsdps needs of a Gymnasium task, read from its spec and spaces."""

    id: str
    obs_dim: int
    act_dim: int
    low: tuple[float, ...]
    high: tuple[float, ...]
    action_dtype: str
    max_steps: int | None
    """The spec's ``max_episode_steps`` (its time limit), or None."""
    reward_threshold: float | None
    """The spec's ``reward_threshold``, or None."""


def _gym():
    try:
        import gymnasium
    except ImportError:
        raise ConfigError("Gymnasium tasks need the gymnasium package: pip install 'acvsdps[gym]'") from None
    return gymnasium


def _extra_of(gym, env_id: str, text: str) -> str | None:
    """The acvsdps extra that provides a task: by its family (its spec's entry point), else by the error."""
    try:
        entry = str(gym.spec(env_id).entry_point).lower()
    except Exception:
        entry = ""
    return next((x for k, x in EXTRAS.items() if k in entry), None) or next((x for k, x in EXTRAS.items() if k in text.lower()), None)


def _make(env_id: str):
    gym = _gym()
    try:
        return gym.make(env_id)
    except gym.error.Error as e:  # NameNotFound, VersionNotFound, DependencyNotInstalled, ...
        if isinstance(e, gym.error.DependencyNotInstalled):
            extra = _extra_of(gym, env_id, str(e))
            hint = f"pip install 'acvsdps[{extra}]'" if extra else "install the package it names"
            raise ConfigError(f"gym:{env_id} needs a package that is missing ({hint}): {str(e).splitlines()[0]}") from None
        raise ConfigError(f"unknown Gymnasium task gym:{env_id}: {str(e).splitlines()[0]}") from None
    except ImportError as e:  # a family whose simulator (or one of its modules) is absent raises it on import
        extra = _extra_of(gym, env_id, e.name or str(e))
        hint = f"pip install 'acvsdps[{extra}]'" if extra else f"install {e.name or 'the missing module'}"
        raise ConfigError(f"gym:{env_id} needs {e.name or 'a module that is missing'} ({hint})") from None


@functools.cache
def task_info(name: str) -> TaskInfo:
    """The task's dimensions, bounds, time limit and reward threshold (one env made once per process)."""
    if not is_gym(name):
        raise ConfigError(f"not a Gymnasium task: {name!r} (write gym:<ID>, e.g. gym:Pendulum-v1)")
    env_id = name[len(PREFIX):]
    if not env_id:
        raise ConfigError("gym: needs a task id, e.g. gym:Pendulum-v1")
    if "/" in env_id or "=" in env_id:
        raise ConfigError(f"gym:{env_id}: a task id with '/' or '=' (a namespace) is not supported yet: the id names a folder of the logs (env=...)")
    gym = _gym()
    env = _make(env_id)
    try:
        act, obs = env.action_space, env.observation_space
        if not isinstance(act, gym.spaces.Box):
            raise ConfigError(f"gym:{env_id} has a {type(act).__name__} action space; acvsdps needs a continuous Box")
        if not isinstance(obs, gym.spaces.Box) or len(obs.shape) != 1:
            raise ConfigError(f"gym:{env_id} has a {type(obs).__name__} observation space of shape {getattr(obs, 'shape', None)}; acvsdps needs a flat Box")
        low, high = np.asarray(act.low, dtype=np.float64).ravel(), np.asarray(act.high, dtype=np.float64).ravel()
        if not (np.isfinite(low).all() and np.isfinite(high).all()):
            raise ConfigError(f"gym:{env_id} has unbounded actions; acvsdps scales the controller's [-1, 1] output to the bounds")
        spec = env.spec
        return TaskInfo(env_id, int(obs.shape[0]), int(low.size), tuple(low.tolist()), tuple(high.tolist()), str(act.dtype),
                        spec.max_episode_steps if spec is not None else None,
                        float(spec.reward_threshold) if spec is not None and spec.reward_threshold is not None else None)
    finally:
        env.close()


#: Return thresholds of tasks whose Gymnasium spec has no ``reward_threshold``, with their source
#: (``docs/deviations.md`` #31).
DOCUMENTED: dict[str, tuple[float, str]] = {
    "Pendulum-v1": (-200.0, "acvsdps's documented value (docs/deviations.md #31): Gymnasium gives none"),
}


def return_threshold(name: str) -> tuple[float | None, str]:
    """A Gymnasium task's success threshold on the episode return and where it comes from: its spec's
    ``reward_threshold``, else :data:`DOCUMENTED`, else ``(None, ...)``.  Without gymnasium (or the task's
    extra) here, the documented value if any."""
    task = name[len(PREFIX):] if is_gym(name) else name
    try:
        spec_threshold = task_info(name).reward_threshold
    except ConfigError:
        spec_threshold = None
    if spec_threshold is not None:
        return float(spec_threshold), "Gymnasium's reward_threshold of the task's spec"
    if task in DOCUMENTED:
        return DOCUMENTED[task]
    return None, "none: Gymnasium's spec has no reward_threshold and acvsdps documents none"


@dataclass(frozen=True)
class Success:
    """When an episode of a task succeeds (:mod:`acvsdps.analysis.success` explains the two kinds): the
    one definition that ``train``'s counters, the figures and the report share."""

    kind: str
    """``goal`` (the paper's cars) or ``return`` (a Gymnasium task)."""
    threshold: float | None
    """``return``: the return an episode must reach (None: the task has none)."""
    source: str
    """Where the threshold comes from, in words."""

    def judge(self, returns: np.ndarray, goals: np.ndarray, lengths: np.ndarray, max_length: float) -> tuple[np.ndarray, np.ndarray]:
        """``(succeeded, ok)`` per episode: ``goal`` - reached the goal, and lasted at most ``max_length``
        steps (the stay rule's threshold); ``return`` - both mean the return reached the threshold."""
        if self.kind == "goal":
            return np.asarray(goals, dtype=bool), np.asarray(lengths, dtype=float) <= max_length
        if self.threshold is None:
            none = np.zeros(len(returns), dtype=bool)
            return none, none.copy()
        ok = np.asarray(returns, dtype=float) >= self.threshold
        return ok, ok.copy()

    def succeeded(self, record: dict) -> bool:
        """Whether one logged episode (a record of the logs) succeeded."""
        return bool(self.judge([record["episode_return"]], [record["reached_goal"]], [record.get("length", 0)], float("inf"))[0][0])

    def describe(self, stay) -> tuple[str, str]:
        """``(an episode succeeds when..., it is ok for the stay rule when...)`` in words."""
        if self.kind == "goal":
            return "it reaches the goal", f"it lasts <= {stay.threshold:g} steps"
        if self.threshold is None:
            return "never (no threshold: give --task-threshold)", "never"
        return f"its return is >= {self.threshold:g}", f"its return is >= {self.threshold:g}"


def task_success(env: str, given: dict[str, float] | None = None) -> Success:
    """The success definition of environment ``env``: the paper's cars, the goal; a Gymnasium task, its
    return reaching ``given[env]`` (``--task-threshold``) or else :func:`return_threshold`."""
    if not is_gym(env):
        return Success("goal", None, "the paper's: the goal, and the stay rule's length threshold")
    if given and env in given:
        return Success("return", float(given[env]), "--task-threshold")
    value, source = return_threshold(env)
    return Success("return", value, source)


class GymTask:
    """``n`` rows of a Gymnasium task (see the module docstring); the interface of
    :class:`acvsdps.envs.mountaincar.BatchedEnv`: ``start_positions``, ``reset(rows, starts)``, ``observe``, ``step``,
    ``t`` (each row's transitions in its current episode)."""

    random_start = True

    def __init__(self, name: str, n: int, max_steps: int | None = None):
        self.info = task_info(name)
        self.name = name
        self.n = int(n)
        self.max_steps = int(self.info.max_steps or max_steps or DEFAULT_MAX_STEPS)
        self.envs = [_make(self.info.id) for _ in range(self.n)]
        self.obs = np.zeros((self.n, self.info.obs_dim))
        self.t = np.zeros(self.n, dtype=np.int64)
        self.ended = np.ones(self.n, dtype=bool)  # a row must be reset before its first step
        self.starts = np.zeros(self.n)  # each row's reset seed, and the actions sent since (a checkpoint replays them)
        self.sent: list[list[np.ndarray]] = [[] for _ in range(self.n)]
        self._low = np.asarray(self.info.low)
        self._scale = (np.asarray(self.info.high) - self._low) / 2.0
        self._dtype = np.dtype(self.info.action_dtype)

    def start_positions(self, rng: np.random.Generator | None, k: int) -> np.ndarray:
        """``k`` starts: the seeds of ``k`` resets, drawn from ``rng`` (as float64, exact below 2^53)."""
        if rng is None:
            raise ValueError(f"{self.name}: a start is a reset seed drawn from the run's stream; pass its generator")
        return rng.integers(0, 2**31 - 1, size=k).astype(np.float64)

    def test_starts(self, k: int) -> np.ndarray:
        """The starts of test episodes ``0 .. k-1`` (``--eval-episodes``): ``reset(seed=i)``, the same for
        every run, seed and configuration."""
        return np.arange(int(k), dtype=np.float64)

    def reset(self, rows=None, positions=None) -> None:
        """Start a new episode in ``rows`` (bool mask, index array or None for all), each from its start
        (a reset seed, one per selected row or one for all)."""
        idx = np.arange(self.n)[slice(None) if rows is None else rows]
        if positions is None:
            raise ValueError(f"{self.name}: reset needs starts (use start_positions(rng, k))")
        seeds = np.broadcast_to(np.asarray(positions, dtype=np.float64), idx.shape)
        for i, seed in zip(idx, seeds):
            obs, _ = self.envs[i].reset(seed=int(seed))
            self.obs[i] = obs
            self.starts[i] = seed
            self.sent[i] = []
        self.t[idx] = 0
        self.ended[idx] = False

    def observe(self) -> np.ndarray:
        """Observations ``[n, obs_dim]`` float64 (a row that ended keeps its last one)."""
        return self.obs.copy()

    def scale(self, action: np.ndarray) -> np.ndarray:
        """The controller's outputs ``[n, act_dim]`` (or ``[n]``) in [-1, 1] -> actions within the Box."""
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(self.n, self.info.act_dim), -1.0, 1.0)
        return self._low + (a + 1.0) * self._scale

    def step(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """One real ``step`` of every row whose episode has not ended; the others are not stepped (reward
        0, neither terminated nor truncated, ``t`` unchanged).  Returns ``obs [n, obs_dim], reward [n],
        terminated [n], truncated [n]``."""
        a = self.scale(action).astype(self._dtype)
        reward = np.zeros(self.n)
        term = np.zeros(self.n, dtype=bool)
        trunc = np.zeros(self.n, dtype=bool)
        for i in np.flatnonzero(~self.ended):
            self.sent[i].append(a[i].copy())
            obs, r, te, tr, _ = self.envs[i].step(a[i])
            self.obs[i], reward[i], term[i], trunc[i] = obs, float(r), bool(te), bool(tr) and not bool(te)
        self.t += ~self.ended
        self.ended |= term | trunc
        return self.observe(), reward, term, trunc

    # -- checkpoints: a task's simulator state cannot in general be copied (Box2D, MuJoCo), so a row is
    # saved as its reset seed and the actions sent since, and restored by replaying them
    def row_state(self, b: int) -> dict[str, np.ndarray]:
        """Row ``b``: its reset seed, the actions sent in its current episode, its observation, ``t`` and
        whether its episode ended."""
        sent = np.asarray(self.sent[b], dtype=self._dtype).reshape(-1, self.info.act_dim)
        return {"start": np.array([self.starts[b]]), "sent": sent, "obs": self.obs[b].copy(), "t": np.array([self.t[b]]),
                "ended": np.array([self.ended[b]])}

    def load_rows(self, states: list[dict[str, np.ndarray]]) -> None:
        """Set every row from :meth:`row_state` dicts: reset from the row's seed and replay its actions
        (the task's dynamics are deterministic given them); ValueError if the replay does not arrive at
        the saved observation."""
        if len(states) != self.n:
            raise ValueError(f"{len(states)} row states for {self.n} rows")
        for i, st in enumerate(states):
            self.reset(np.array([i]), float(st["start"][0]))
            for a in np.asarray(st["sent"]).reshape(-1, self.info.act_dim):
                self.sent[i].append(a.astype(self._dtype))
                self.obs[i] = self.envs[i].step(a.astype(self._dtype))[0]
            self.t[i], self.ended[i] = int(st["t"][0]), bool(st["ended"][0])
            if not np.array_equal(self.obs[i], st["obs"]):
                raise ValueError(f"{self.name}: row {i} did not replay to its saved state (the task is not deterministic given its seed and actions)")

    def close(self) -> None:
        for e in self.envs:
            e.close()
