"""DDPG's settings (spec §3), their ranges, and the memory and cost of a job.

Plain data: this module imports neither torch nor numba (the registry, the CLI and the analysis read it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from acvsdps.algos.settings import OFFPOLICY_RANGES, OffPolicySettings, offpolicy_memory
from acvsdps.config import TrainSpec, critic_n_params
from acvsdps.core.ranges import OUTPUT, Check, SettingError, flag, integer, number, one_of, pair
from acvsdps.envs import env_dims

#: The range of every setting (issue 17): the family's (:data:`acvsdps.algos.settings.OFFPOLICY_RANGES`), then DDPG's own.
DDPG_RANGES: dict[str, Check] = {
    **OFFPOLICY_RANGES,
    "actor_output": OUTPUT,
    "inverting_gradients": (flag, "true or false (inverting gradients in the actor update)"),
    "invert_bounds": (pair(number(), ordered=True), "two finite numbers lo,hi with lo < hi (the action bounds of inverting gradients)"),
    "optimizer": (one_of("adam", "sgd"), "adam or sgd (the optimiser of actor and critic: Adam, the paper's, or plain SGD theta -= lr grad, no momentum)"),
    "actor_update": (one_of("gradient", "cem"), "gradient or cem (how the actor ascends the critic: its analytic gradient, the paper's, or one "
                     "generation of CEM-RL's cross-entropy method per update on the same mean Q)"),
    "actor_popsize": (lambda v: integer(2)(v) and v % 2 == 0, "an even integer >= 2 (candidate actors per update of actor_update=cem; mirrored pairs)"),
    "critic_l2": (number(0), "a finite number >= 0 (the critic's L2 coefficient)"),
    "sigma_schedule": (flag, "true or false (the paper's per-episode exploration scale sigma_e: 1, then U(0, 1) per episode; false: 1)"),
    "clip_actions": (flag, "true or false (clip the explored action into [-1, 1] before it is sent and stored, as Stable-Baselines3 does)"),
    "batch_norm": (flag, "true or false (batch normalization of the actor and of the critic's layers before the action, Lillicrap et al. 2016)"),
}

DEFAULT_DDPG_BUDGET = 200_000  # interactions per seed when none is given: covers the paper's curves


@dataclass(frozen=True)
class DDPGSettings(OffPolicySettings):
    """DDPG as spec §3: the family's settings (:class:`acvsdps.algos.settings.OffPolicySettings`, whose defaults
    are the paper column) and its own.  The registry entry's protocols give the original code's."""

    RANGES: ClassVar[dict[str, Check]] = DDPG_RANGES

    actor_output: str = "tanh"
    """Actor output: ``tanh`` (paper, action in [-1, 1]) or ``linear`` (original, unbounded)."""
    inverting_gradients: bool = False
    """Hausknecht & Stone's inverting gradients in the actor update (original: on, bounds ±1.2)."""
    invert_bounds: tuple[float, float] = (-1.2, 1.2)
    """Action bounds used by inverting gradients (spec §3, original code)."""
    optimizer: str = "adam"
    """``adam`` (the paper) or ``sgd``: plain SGD, ``theta <- theta - lr grad`` with the same ``actor_lr`` and
    ``critic_lr``, no momentum (torch.optim.SGD's defaults; the Adam moments stay zero, ``adam_betas`` and
    ``adam_eps`` unused): the factor ladder's optimiser rung (issue 20, deviation 67)."""
    actor_update: str = "gradient"
    """``gradient`` (the paper: Adam or SGD on ``-mean_N Q(s, mu(s))``) or ``cem``: after each critic update, one
    generation of CEM-RL's cross-entropy method (the ``cem`` algorithm's strategy, its defaults: variance 1e-3,
    added variance 1e-3 decaying to 1e-5) over the actor's parameters, scoring ``actor_popsize`` candidates by
    the updated critic's mean ``Q(s, mu(s))`` over the update's minibatch: the factor ladder's analytic-gradient
    rung (issue 20, :mod:`acvsdps.algos.actor_search`; numba engine)."""
    actor_popsize: int = 10
    """Candidate actors per update with ``actor_update=cem`` (CEM-RL's population, 10; even: mirrored pairs)."""
    critic_l2: float = 0.0064
    """Coefficient of ||W2||^2 + ||b2||^2 (critic layer-2 weights from hidden 1, and its biases)."""
    sigma_schedule: bool = True
    """The paper's per-episode exploration scale (spec §3): sigma_e = 1 in the first episode, then U(0, 1)
    per episode; false: sigma_e = 1 throughout (constant noise, as Stable-Baselines3's action noise)."""
    clip_actions: bool = False
    """Clip ``mu(s) + noise`` into [-1, 1] before it is sent and stored (Stable-Baselines3); the paper's DDPG
    sends it unclipped (the car clips it for the dynamics, its reward uses it raw)."""
    batch_norm: bool = False
    """Batch normalization (Ioffe & Szegedy 2015) as Lillicrap et al. 2016 use it (section 7) and rllab's DDPG
    implements it: on the actor's state input and before each of its hidden nonlinearities, on the critic's state
    input and before its first nonlinearity (every layer before the action joins); the minibatch's statistics in
    the update, the running ones (torch.nn.BatchNorm1d's eps 1e-5, momentum 0.1) for acting, evaluations and the
    targets.  The paper left it out (section 3); numba engine; ``final_params`` is the actor with its
    normalisation folded in (``docs/deviations.md`` 77-80)."""

    def __post_init__(self):
        super().__post_init__()
        check_batch_norm(self)


def check_batch_norm(settings: DDPGSettings) -> None:
    """The rules of ``batch_norm=true`` with other settings (after each one's range): a minibatch of at least two
    samples (its unbiased variance), the actor's analytic gradient (``actor_update=gradient``) and the paper's critic
    (``critic_action=hidden``)."""
    if not settings.batch_norm:
        return
    if settings.batch_size < 2:
        raise SettingError(("batch_size", "batch_norm"), "at least 2 with batch_norm=true (the minibatch's variance)", settings.batch_size)
    if settings.actor_update != "gradient":
        raise SettingError(("batch_norm", "actor_update"), "false with actor_update=cem (batch normalization is DDPG's gradient actor's)", True)
    if settings.critic_action != "hidden":
        raise SettingError(("batch_norm", "critic_action"), "false with critic_action=input (it normalises the critic's layers before the "
                           "action joins the second)", True)  # fmt: skip


def ddpg_memory(spec: TrainSpec) -> int:
    """One DDPG learner: the replay buffer (:func:`acvsdps.algos.settings.replay_capacity` rows of ``2 obs + act + 2`` float32, 7
    on the mountain car), the blocks of its lockstep random streams (8,192 + 8,192 + 65,536 doubles), and
    actor and critic with their targets and Adam moments (8 float32 copies)."""
    s, n = spec.settings, spec.n_params
    ds, da = env_dims(spec.env)
    bn = 6 * 2 * (ds + sum(spec.hidden) + ds + s.critic_hidden[0]) + n if s.batch_norm else 0  # BN_STATE (6 [2U] per network), the folded actor
    return offpolicy_memory(spec, 8192 + 8192 + 65536, 8 * (n + critic_n_params(s.critic_hidden, ds, da)) + bn)


def ddpg_cost(spec: TrainSpec) -> float:
    """Rough relative cost of a job (microseconds of the numba engine on one core), for sweep's balancing only."""
    per_update = 15.0 + 0.035 * (spec.n_params - 51)  # measured: 5x5 about 15 us, 20x10 about 23 us
    if spec.settings.batch_norm:  # measured: about 1.25 times the update's time (5x5)
        per_update *= 1.25
    return (spec.budget or 0) * len(spec.seeds) * (4.0 + spec.minibatches * per_update / spec.settings.train_freq)


def ddpg_settings(protocol: str = "paper", **overrides) -> DDPGSettings:
    """The DDPG settings of a protocol (spec §3), with optional overrides (unknown names raise)."""
    from acvsdps.core.registry import get

    return get("ddpg").make_settings(protocol, overrides)


def zoo_settings(hp: dict) -> tuple[dict, int | None, list[str], str]:
    """DDPG's settings from rl-baselines3-zoo's hyperparameters ``hp`` (the zoo's entry over SB3's DDPG
    defaults; :func:`acvsdps.algos.settings.sb3_offpolicy` for the family's): one learning rate for actor
    and critic, no L2 on the critic, no inverting gradients (SB3's DDPG is TD3 with one critic, no delay and
    no target smoothing), and SB3's networks; the actor's output tanh, as SB3's."""
    from acvsdps.algos.settings import sb3_offpolicy

    s, budget, notes, size = sb3_offpolicy(hp)
    lr = float(hp["learning_rate"])
    s.update(actor_lr=lr, critic_lr=lr, tau=float(hp["tau"]), critic_l2=0.0, inverting_gradients=False)
    return s, budget, notes, size
