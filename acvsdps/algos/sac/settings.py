"""SAC's settings (Haarnoja et al. 2018, "Soft Actor-Critic Algorithms and Applications", the version with
automatic entropy tuning), their ranges, and the memory and cost of a job.

Defaults: the paper's hyperparameter table (Adam 3e-4 for policy, critics and temperature, batch 256,
buffer 1e6, tau 0.005, gamma 0.99, one gradient step per environment step, target update every step,
target entropy -dim(A)), and where the paper is silent the reference code (Stable-Baselines3 2.9.2
``sac/sac.py``, ``sac/policies.py``; rail-berkeley/softlearning ``softlearning/algorithms/sac.py``).
``docs/drafts/sac.md`` has the table with each source.

Plain data: this module imports neither torch nor numba (the registry, the CLI and the analysis read it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

from acvsdps.algos.settings import OFFPOLICY_RANGES, OffPolicySettings, offpolicy_memory
from acvsdps.config import TrainSpec, critic_n_params
from acvsdps.core.ranges import Check, integer, number, pair
from acvsdps.envs import env_dims


def _target_entropy(v: Any) -> bool:
    return v == "auto" or number()(v)


#: The range of every setting (issue 17): the family's (:data:`acvsdps.algos.settings.OFFPOLICY_RANGES`), then SAC's own.
SAC_RANGES: dict[str, Check] = {
    **OFFPOLICY_RANGES,
    "alpha_lr": (number(0, lo_open=True), "a finite number > 0 (the Adam learning rate of log alpha, the entropy temperature)"),
    "init_alpha": (number(0, lo_open=True), "a finite number > 0 (the initial entropy temperature alpha)"),
    "target_entropy": (_target_entropy, "auto (= -act_dim) or a finite number (the entropy the temperature is tuned to)"),
    "log_std_bounds": (pair(number(), ordered=True), "two finite numbers lo,hi with lo < hi (the policy's log-std is clipped to [lo, hi])"),
    "target_update_interval": (integer(1), "a positive integer (updates between two soft target updates)"),
}

DEFAULT_SAC_BUDGET = 200_000  # interactions per seed when none is given: as DDPG's


@dataclass(frozen=True)
class SACSettings(OffPolicySettings):
    """SAC with automatic entropy tuning (Haarnoja et al. 2018b): the family's settings
    (:class:`acvsdps.algos.settings.OffPolicySettings`) at the paper's values (its Table 1) and SB3's where the paper
    is silent, and its own.  The actor's settings are the policy's (trunk, mean and log-std heads)."""

    RANGES: ClassVar[dict[str, Check]] = SAC_RANGES

    # the family's, at SAC's values
    batch_size: int = 256
    """Paper, Table 1: 256."""
    buffer_size: int = 1_000_000
    """Paper, Table 1: 1e6."""
    buffer_keep: int = 0
    """SAC's buffers are FIFO: none kept."""
    noise_theta: float = 0.0
    """Unused by SAC (its exploration is the policy's own sample); kept for the family, ranged."""
    noise_scale: float = 0.0
    """Unused by SAC."""
    random_steps: int = 100
    """SB3: sampled from the action space while ``num_timesteps < learning_starts`` (100)."""
    terminal_mask: bool = True
    """No bootstrap from a termination (a time-limit truncation bootstraps)."""
    actor_lr: float = 3e-4
    """The policy's (paper, Table 1)."""
    critic_lr: float = 3e-4
    """The twin critics' (one optimiser over both, as SB3's)."""
    tau: float = 0.005
    """Both critics' soft target update (paper, Table 1)."""
    # SAC's own
    alpha_lr: float = 3e-4
    """The Adam learning rate of log alpha (SB3: the same schedule as the others; softlearning ``alpha_lr=3e-4``)."""
    init_alpha: float = 1.0
    """Initial entropy temperature (SB3 ``ent_coef="auto"``: 1.0; softlearning: log alpha = 0)."""
    target_entropy: Any = "auto"
    """The entropy alpha is tuned to: ``auto`` = -act_dim (paper, Table 1: -dim(A)), or a number."""
    log_std_bounds: tuple[float, float] = (-20.0, 2.0)
    """The policy's log-std is clipped to [lo, hi] (SB3 ``LOG_STD_MIN``, ``LOG_STD_MAX``)."""
    target_update_interval: int = 1
    """A soft target update after every this many updates (paper, Table 1: 1)."""

    def __post_init__(self):
        te = self.target_entropy
        if isinstance(te, str) and te != "auto":  # --set target_entropy=-2 arrives as text (the default is "auto")
            try:
                object.__setattr__(self, "target_entropy", float(te))
            except ValueError:
                pass  # refused by its range below
        elif isinstance(te, int) and not isinstance(te, bool):
            object.__setattr__(self, "target_entropy", float(te))
        super().__post_init__()

    def entropy_target(self, act_dim: int) -> float:
        """The target entropy for ``act_dim`` actions: -act_dim for ``auto`` (SB3 sac.py:172-174)."""
        return -float(act_dim) if self.target_entropy == "auto" else float(self.target_entropy)

    @property
    def log_init_alpha(self) -> float:
        return math.log(self.init_alpha)


def head_n_params(hidden: tuple[int, ...], act_dim: int) -> int:
    """Parameters of the log-std head: a linear layer from the last hidden layer to the actions."""
    return hidden[-1] * act_dim + act_dim


def sac_memory(spec: TrainSpec) -> int:
    """One SAC learner: the replay buffer (:func:`acvsdps.algos.settings.replay_capacity` rows of ``2 obs + act + 2`` float32), the blocks
    of its lockstep random streams (noise 8,192, replay 8,192, batch 65,536, warm-up 1,024 and the update's normals
    65,536 doubles, or a step's worth if larger), and policy (controller + log-std head, with two Adam moments: 3 copies)
    and the twin critics (current, target and two Adam moments: 4 copies of two critics)."""
    s, n = spec.settings, spec.n_params
    ds, da = env_dims(spec.env)
    streams = 8192 + 8192 + max(65536, s.batch_size * s.minibatches) + 1024 + max(65536, 2 * s.batch_size * s.minibatches * da)
    return offpolicy_memory(spec, streams, 3 * (n + head_n_params(spec.hidden, da)) + 8 * critic_n_params(s.critic_hidden, ds, da) + 3)


def sac_cost(spec: TrainSpec) -> float:
    """Rough relative cost of a job (microseconds of the numba engine on one core), for sweep's balancing only."""
    s = spec.settings
    per_update = 1.0 * s.batch_size  # measured on a loaded 2-core machine: 1.6-1.9 us per sample and update, 5x5 and 20x10 alike
    return (spec.budget or 0) * len(spec.seeds) * (8.0 + s.minibatches * per_update / s.train_freq)


def zoo_settings(hp: dict) -> tuple[dict, int | None, list[str], str]:
    """SAC's settings from rl-baselines3-zoo's hyperparameters ``hp`` (the zoo's entry over SB3's SAC
    defaults; :func:`acvsdps.algos.settings.sb3_offpolicy` for the family's): one learning rate for the
    policy, the critics and the temperature (SB3's), its ``ent_coef`` as the initial temperature
    (``"auto"``: 1, ``"auto_X"``: X), its target update interval.  Not applied, and said: a fixed
    ``ent_coef`` (acvsdps's SAC always tunes it; it starts at that value), gSDE (``use_sde``) and
    ``log_std_init``."""
    from acvsdps.algos.settings import sb3_offpolicy

    s, budget, notes, size = sb3_offpolicy(hp)  # the policy's trunk of the zoo's sizes, its mean and log-std heads on the last
    for k in ("sigma_schedule", "clip_actions"):  # SAC's exploration is its policy's sample
        del s[k]
    s.update(noise_theta=0.0, noise_scale=0.0)
    lr = float(hp["learning_rate"])
    s.update(actor_lr=lr, critic_lr=lr, alpha_lr=lr, tau=float(hp["tau"]), target_update_interval=int(hp["target_update_interval"]))
    ent = hp["ent_coef"]
    if isinstance(ent, str):
        s["init_alpha"] = float(ent.split("_", 1)[1]) if ent.startswith("auto_") else 1.0
    else:
        s["init_alpha"] = float(ent)
        notes.append(f"ent_coef {ent} is fixed there; here the temperature starts at {ent} and is tuned")
    if hp.get("target_entropy", "auto") != "auto":
        s["target_entropy"] = float(hp["target_entropy"])
    if hp.get("use_sde"):
        notes.append("use_sde (gSDE exploration) not applied: SAC's Gaussian exploration")
    kw = str(hp.get("policy_kwargs", ""))
    if "log_std_init" in kw:
        notes.append("log_std_init not applied (the log-std head starts as the tool's initialisation)")
    return s, budget, notes, size
