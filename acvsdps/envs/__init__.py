"""Environments: the paper's mountain car (:mod:`.mountaincar`, spec §1), any Gymnasium task with a Box
action space (:mod:`.tasks`, ``gym:<ID>``), and what every algorithm asks of them: a name checked, its
dimensions, a factory of batched environments and a cache of them."""

from __future__ import annotations

from collections.abc import Callable

from acvsdps.core.errors import ConfigError
from acvsdps.envs.mountaincar import BatchedEnv, make_env
from acvsdps.envs.tasks import PREFIX, is_gym

ENVS = ("mountaincar", "gymnasium")
#: Any Gymnasium task with a Box action space, by id: ``gym:Pendulum-v1`` (:mod:`acvsdps.envs.tasks`).
GYM_PREFIX = PREFIX


def check_env(env: str) -> str:
    """``env`` if it names an environment (one of :data:`ENVS`, or ``gym:<ID>`` of an installed
    Gymnasium task with a Box action space); else a one-line ConfigError."""
    if is_gym(env):
        from acvsdps.envs.tasks import task_info

        task_info(env)  # raises ConfigError: gymnasium missing, unknown id, missing extra, not a Box
        return env
    if env not in ENVS:
        raise ConfigError(f"unknown environment {env!r}: choose one of {', '.join(ENVS)}, or gym:<ID> (a Gymnasium task, e.g. gym:Pendulum-v1)")
    return env


def env_dims(env: str) -> tuple[int, int]:
    """``(observation dimension, action dimension)`` of an environment: ``(2, 1)`` for both mountain
    cars; a Gymnasium task's from its spaces."""
    if is_gym(env):
        from acvsdps.envs.tasks import task_info

        info = task_info(env)
        return info.obs_dim, info.act_dim
    return 2, 1


def env_max_steps(env: str) -> int:
    """The most transitions an episode of ``env`` can have: its time limit (a Gymnasium task's
    ``max_episode_steps``, 1,000 where its spec gives none, as :class:`acvsdps.envs.tasks.GymTask` truncates;
    999 for both mountain cars)."""
    if is_gym(env):
        from acvsdps.envs.tasks import DEFAULT_MAX_STEPS, task_info

        return int(task_info(env).max_steps or DEFAULT_MAX_STEPS)
    from acvsdps.envs.constants import MAX_STEPS

    return MAX_STEPS


EnvFactory = Callable[[int], BatchedEnv]


class EnvCache:
    """Environments for rollouts that reset every row (evaluations, candidates), by number of rows: a
    Gymnasium task's are costly to make, so they are made once per size and reused; the paper's cars are
    cheap and made afresh each time."""

    def __init__(self, env_name: str, factory: EnvFactory):
        self.reuse = is_gym(env_name)
        self.factory = factory
        self.made: dict[int, BatchedEnv] = {}

    def get(self, n: int) -> BatchedEnv:
        if not self.reuse:
            return self.factory(n)
        if n not in self.made:
            self.made[n] = self.factory(n)
        return self.made[n]

    def clear(self) -> None:
        self.made.clear()


def default_env_factory(env_name: str) -> EnvFactory:
    return lambda n: make_env(env_name, n)
