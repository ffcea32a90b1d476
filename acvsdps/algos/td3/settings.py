"""TD3's settings (Fujimoto, van Hoof & Meger 2018), their ranges, and the memory and cost of a job.

Plain data: this module imports neither torch nor numba (the registry, the CLI and the analysis read it).

Sources: the paper's Appendix C ("Network and hyper-parameters", its Table 3) and the reference code
sfujim/TD3 at the paper's camera-ready commit bc98e62 (``main.py`` defaults, lines 38-48; ``TD3.py``
``train()``, line 94) and at its current commit 34770cc (``main.py`` lines 41-50, ``TD3.py`` lines 74-87),
whose later defaults (batch 256, Adam 3e-4, 25,000 random steps) are the ``original`` protocol.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from acvsdps.algos.settings import OFFPOLICY_RANGES, OffPolicySettings, offpolicy_memory
from acvsdps.config import TrainSpec, critic_n_params
from acvsdps.core.ranges import OUTPUT, Check, integer, number
from acvsdps.envs import env_dims

#: The range of every setting: the family's (:data:`acvsdps.algos.settings.OFFPOLICY_RANGES`), then TD3's own.
TD3_RANGES: dict[str, Check] = {
    **OFFPOLICY_RANGES,
    "actor_output": OUTPUT,
    "policy_noise": (number(0), "a finite number >= 0 (the std of the target policy smoothing noise)"),
    "noise_clip": (number(0), "a finite number >= 0 (the target smoothing noise is clipped to [-noise_clip, noise_clip])"),
    "policy_delay": (integer(1), "a positive integer (critic updates per actor and target update)"),
}

#: Interactions per seed when none is given: DDPG's (the paper's curves), so that the two compare on one axis.
DEFAULT_TD3_BUDGET = 200_000
#: The paper's purely exploratory phase (Appendix C; bc98e62 main.py:38 ``start_timesteps`` 1e4).
START_TIMESTEPS = 10_000


@dataclass(frozen=True)
class TD3Settings(OffPolicySettings):
    """TD3 as Fujimoto et al. (2018) on the tool's networks: the family's settings
    (:class:`acvsdps.algos.settings.OffPolicySettings`) at the paper's values (Appendix C, Table 3) and its code's at
    the camera-ready commit, and its own; the registry entry's ``original`` protocol gives the reference code's
    current defaults."""

    RANGES: ClassVar[dict[str, Check]] = TD3_RANGES

    # the family's, at TD3's values (the paper's Table 3 and the camera-ready code bc98e62; current code: the original protocol)
    actor_lr: float = 1e-3  # Table 3 (bc98e62 TD3.py:70, torch's default; current code 3e-4)
    critic_lr: float = 1e-3  # Table 3 (current code 3e-4, TD3.py:87)
    tau: float = 0.005  # for the actor target and both critic targets (Table 3; TD3.py:75)
    terminal_mask: bool = True  # not_done (TD3.py:123); truncations are never terminal (main.py:127)
    batch_size: int = 100  # Table 3 (bc98e62 main.py:43; current code 256)
    buffer_size: int = 1_000_000  # utils.py max_size=int(1e6)
    buffer_keep: int = 0  # none kept (deviation 41)
    random_steps: int = START_TIMESTEPS  # main.py start_timesteps: 1e4 (bc98e62 main.py:38), 25e3 in the current code (main.py:41)
    learning_starts: int = START_TIMESTEPS  # the first update right after the warm-up, as main.py:136 (if t >= start_timesteps: train)
    noise_theta: float = 0.0  # plain Gaussian exploration noise,
    noise_scale: float = 0.1  # N(0, 0.1) (Table 3; main.py --expl_noise 0.1)
    # TD3's own
    actor_output: str = "tanh"
    """Actor output: ``tanh`` (the paper: ``max_action * tanh``, actions in [-1, 1] here) or ``linear``."""
    policy_noise: float = 0.2
    """Std of the target policy smoothing noise (paper Sec. 5.3 / App. C: N(0, 0.2); TD3.py:76)."""
    noise_clip: float = 0.5
    """The smoothing noise is clipped to [-noise_clip, noise_clip] (paper: (-0.5, 0.5); TD3.py:77)."""
    policy_delay: int = 2
    """The actor and the targets are updated on every ``policy_delay``-th update (paper: d = 2; TD3.py:78 policy_freq)."""


#: The blocks of a TD3 learner's lockstep streams, doubles: the family's noise, replay, batch and warm-up
#: streams (8,192 + 8,192 + 65,536 + 1,024) and its target smoothing noise (65,536).
STREAM_DOUBLES = 8192 + 8192 + 65536 + 1024 + 65536


def td3_memory(spec: TrainSpec) -> int:
    """One TD3 learner (:func:`acvsdps.algos.settings.offpolicy_memory`): its streams' blocks, the actor and two critics
    with their targets and Adam moments (4 float32 copies of each), the kernel's scratch (a few ``[width, N]`` rows)."""
    s, n = spec.settings, spec.n_params
    ds, da = env_dims(spec.env)
    scratch = (4 * sum(spec.hidden) + 4 * sum(s.critic_hidden) + 4 * (ds + da) + 8) * s.batch_size * s.minibatches
    return offpolicy_memory(spec, STREAM_DOUBLES, 4 * (n + 2 * critic_n_params(s.critic_hidden, ds, da)) + scratch)


def td3_cost(spec: TrainSpec) -> float:
    """Rough relative cost of a job (microseconds of the numba engine on one core), for sweep's balancing only.
    Measured on 4 seeds, batch 100: 5x5 about 50 us per learner-update, 20x10 about 60 us (two critics' targets
    and steps, the actor every second update: about three DDPG updates of 64 samples)."""
    s = spec.settings
    per_update = (50.0 + 0.045 * (spec.n_params - 51)) * s.batch_size / 100
    return (spec.budget or 0) * len(spec.seeds) * (4.0 + spec.minibatches * per_update / s.train_freq)


def zoo_settings(hp: dict) -> tuple[dict, int | None, list[str], str]:
    """TD3's settings from rl-baselines3-zoo's hyperparameters ``hp`` (the zoo's entry over SB3's TD3
    defaults; :func:`acvsdps.algos.settings.sb3_offpolicy` for the family's): one learning rate for actor and
    critics, SB3's delay and target smoothing.  TD3's noise is constant and its action clipped already (its
    ``explore``), as SB3's."""
    from acvsdps.algos.settings import sb3_offpolicy

    s, budget, notes, size = sb3_offpolicy(hp)
    del s["sigma_schedule"], s["clip_actions"]  # TD3 has neither: constant noise, clipped (SB3's)
    lr = float(hp["learning_rate"])
    s.update(actor_lr=lr, critic_lr=lr, tau=float(hp["tau"]), policy_delay=int(hp["policy_delay"]),
             policy_noise=float(hp["target_policy_noise"]), noise_clip=float(hp["target_noise_clip"]))  # fmt: skip
    return s, budget, notes, size
