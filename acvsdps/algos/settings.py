"""The two families' settings: what each family's loop reads, the ranges of those settings, the rule
between two replay settings.  Plain data (no torch, no numba, no pycma): an algorithm's settings module,
which the registry imports, builds on it.
"""

from __future__ import annotations

from typing import Protocol

from acvsdps.core.ranges import ACTIVATION, GAMMA, OUTPUT, Check, SettingError, integer, number, one_of, sizes
from acvsdps.core.registry import Flag


class OffPolicySettings(Protocol):
    """The settings the family reads (each algorithm's dataclass has these fields, and its own)."""

    gamma: float
    batch_size: int
    """Minibatch size N, drawn uniformly with replacement."""
    buffer_size: int
    """Replay capacity M."""
    buffer_keep: int
    """First F samples that are never replaced (de Bruin et al. 2015)."""
    learning_starts: int
    """Updates start once the buffer holds MORE than this many samples."""
    minibatches: int
    """Full updates per environment step."""
    noise_theta: float
    noise_scale: float
    eval_every: int
    """A noise-free evaluation episode every this many interactions (0 = none).  Logged, not counted."""
    eval_episodes: int
    """K test episodes (:data:`EVAL_EPISODES`) at each evaluation point (every ``eval_every``) and at the end."""
    # optional (read with these defaults when an algorithm has no such field): random_steps (0;
    # :data:`RANDOM_STEPS`), sigma_schedule (the class's SIGMA_SCHEDULE), clip_actions (False),
    # train_freq (1) and replay ("random") (:data:`OFFPOLICY_NEUTRAL`)


#: ``eval_episodes`` (both families): K test episodes of the current policy (the search distribution's
#: mean), noise-free, from the fixed starts ``reset(seed=0) .. reset(seed=K-1)``
#: (:meth:`acvsdps.envs.mountaincar.BatchedEnv.test_starts`), so that every run, seed and configuration is
#: tested on the same starts; not counted, logged as ``phase=test`` (``candidate`` = the start's index).
#: At every ``eval_every`` point (off-policy: every N counted interactions; search: its mean, at the first
#: generation end at or after every multiple of N) and at the run's end.  0 (default): none.
EVAL_EPISODES: Check = (integer(0), "an integer >= 0 (test episodes from fixed starts per evaluation, not counted; 0 = none)")

#: The ranges of the family's settings (an algorithm's table of ranges includes these).
OFFPOLICY_RANGES: dict[str, Check] = {
    "gamma": GAMMA,
    "batch_size": (integer(1), "a positive integer (the minibatch size N)"),
    "buffer_size": (integer(1), "a positive integer (the replay capacity M)"),
    "buffer_keep": (integer(0), "an integer >= 0 (the first F replay samples, never replaced)"),
    "learning_starts": (integer(0), "an integer >= 0 (updates start once the buffer holds more samples than this)"),
    "minibatches": (integer(1), "a positive integer (full updates per environment step)"),
    "noise_theta": (number(0, 1, hi_open=True), "a number in [0, 1) (the AR(1) coefficient of the exploration noise)"),
    "noise_scale": (number(0), "a finite number >= 0 (the scale of the exploration noise)"),
    "eval_every": (integer(0), "an integer >= 0 (interactions between noise-free evaluation episodes; 0 = none)"),
    "eval_episodes": EVAL_EPISODES,
    "train_freq": (integer(1), "a positive integer (environment steps between two rounds of the minibatches updates; 1 = every step)"),
    "replay": (one_of("random", "fifo"), "random or fifo (once the buffer is full, a new sample overwrites a random slot of the last M - F, or the oldest)"),
}

#: The family's settings added for the factor ladder (issue 20), at their neutral values (the paper's loop; left
#: out of a configuration's hash at them, so that runs published before they existed keep their ids):
#: ``train_freq`` - the ``minibatches`` updates of a step happen only at the steps ``k * train_freq`` (counted
#: interactions per learner; Stable-Baselines3's ``train_freq``); ``replay`` - once the buffer is full, each new
#: sample overwrites a uniformly random slot among the last M - F (``random``, spec §3) or the oldest of them
#: (``fifo``, a ring over slots F..M-1; with F = 0 SB3's replay buffer).  An algorithm without the fields reads these.
OFFPOLICY_NEUTRAL = {"train_freq": 1, "replay": "random"}


#: The critic of every actor-critic (DDPG, TD3, SAC): its hidden sizes, any number of layers, and where the action
#: enters it: ``hidden``, its second layer (the paper's and Lillicrap et al.'s), or ``input``, ``Q(concat(s, a))``
#: (Stable-Baselines3's and the zoo's ``ContinuousCritic``).  ``critic_action`` is left out of a configuration's hash
#: at ``hidden`` (:data:`CRITIC_NEUTRAL`), so that runs published before it existed keep their ids.
CRITIC_RANGES: dict[str, Check] = {
    "critic_hidden": (sizes(integer(1)), "one or more positive integers h1,h2,... (the critic's hidden sizes)"),
    "critic_action": (one_of("hidden", "input"), "hidden or input (where the action enters the critic: its second layer, the paper's, "
                      "or its input, Q(concat(s, a)) as Stable-Baselines3's)"),
}
CRITIC_NEUTRAL = {"critic_action": "hidden"}


def check_critic(settings) -> None:
    """The rule between the critic's two settings (after each one's range): the action joins the second layer only
    where there is one before the output (two hidden layers or more)."""
    if settings.critic_action == "hidden" and len(settings.critic_hidden) < 2:
        raise SettingError(("critic_hidden", "critic_action"), "two sizes or more with critic_action=hidden (the action joins the second "
                           "hidden layer; critic_action=input takes one)", settings.critic_hidden)  # fmt: skip


#: The range of ``random_steps``, a family setting an algorithm may have (TD3, SAC; DDPG has none: 0):
#: the first this many interactions of each learner send uniform actions in [-1, 1] instead of its own.
RANDOM_STEPS: Check = (integer(0), "an integer >= 0 (interactions of uniform random actions before the learner's own)")


def check_replay(settings: OffPolicySettings) -> None:
    """The rule between two replay settings (after each one's range): F < M."""
    if settings.buffer_keep >= settings.buffer_size:  # F = M: the slot F + min(floor(u (M - F)), M - F - 1) is M - 1, a kept one
        raise SettingError(("buffer_keep", "buffer_size"), f"less than buffer_size ({settings.buffer_size}; the first F replay samples are never "
                           "replaced, each new one overwrites a random slot among the last M - F)", settings.buffer_keep)  # fmt: skip


class SearchSettings(Protocol):
    """The settings the family reads (each algorithm's dataclass has these fields, and its own)."""

    gamma: float
    """Discount of the paper's fitness."""
    fitness: str
    """``discounted``: -sum_t gamma^t r_t (paper); ``undiscounted``: 100 - sum_t r_t (original code)."""
    generations: int
    activation: str
    actor_output: str
    episodes_per_candidate: int
    eval_episodes: int
    """K test episodes of the mean (:data:`EVAL_EPISODES`) at each ``eval_every`` point and at the end."""
    eval_every: int
    """Counted interactions between the mean's tests (0: at the run's end only)."""
    # optional (read with these defaults when an algorithm has no such field): controller ("mlp"; what the search
    # searches, acvsdps.core.controller.KINDS: the paper's network of --size, "linear" W x + b, or "dmp", an
    # open-loop DMP of ``basis`` (10) Gaussians over ``dmp_steps`` (200) environment steps; CONTROLLER_RANGES)


def search_task_defaults(env: str) -> dict:
    """The fitness a direct search ranks by, per task (deviation 36): the paper's discounted return on its
    cars (``mountaincar``, ``gymnasium``: spec §4), the task's own undiscounted return on a Gymnasium task
    (``gym:<ID>``), as the direct-search literature ranks (ES, ARS, CEM-RL) and as the task's success is
    defined; with gamma 0.99 the discounted fitness sees about 100 of Swimmer's 1,000 steps."""
    return {"fitness": "undiscounted"} if env.startswith("gym:") else {}


#: The controller settings of every direct search (issues 19 and 20), their ranges, their neutral values (left
#: out of a configuration's hash at them: the MLP, as before they existed) and their shortcuts.
CONTROLLER_RANGES: dict[str, Check] = {
    "controller": (one_of("mlp", "linear", "dmp"), "mlp, linear or dmp (the controller the search searches)"),
    "basis": (integer(1), "a positive integer (the DMP's Gaussian basis functions per action)"),
    "dmp_steps": (integer(1), "a positive integer (the environment steps the DMP's movement lasts; then it holds its goal)"),
}
CONTROLLER_NEUTRAL = {"controller": "mlp", "basis": 10, "dmp_steps": 200}


#: The ranges of the family's settings (an algorithm's table of ranges includes these).
SEARCH_RANGES: dict[str, Check] = {
    "fitness": (one_of("discounted", "undiscounted"), "discounted or undiscounted (the fitness)"),
    "gamma": GAMMA,
    "generations": (integer(1), "a positive integer (the number of generations)"),
    "activation": ACTIVATION,
    "actor_output": OUTPUT,
    "episodes_per_candidate": (integer(1), "at least 1, an integer (noise-free episodes per candidate)"),
    "eval_episodes": EVAL_EPISODES,
    "eval_every": (integer(0), "an integer >= 0 (counted interactions between the mean's test episodes; 0 = at the end only)"),
    **CONTROLLER_RANGES,
}


# -- presets: rl-baselines3-zoo's hyperparameters (acvsdps/presets.py, --preset zoo) ---------------------
def sb3_offpolicy(hp: dict, net: str) -> tuple[dict, int | None, list[str]]:
    """The settings of the family that a Stable-Baselines3 off-policy algorithm's hyperparameters ``hp``
    (the zoo's entry over SB3's defaults) give, the budget (``n_timesteps``) and what is not applied.
    ``net``: how acvsdps's networks differ, for the note.

    SB3 trains ``gradient_steps`` times every ``train_freq`` steps: one update per step at 1 and 1, else
    the same number of updates per interaction, spread evenly (``minibatches = gradient_steps /
    train_freq`` when that is a whole number).  Its ``learning_starts`` are random actions and no update
    (``random_steps`` and ``learning_starts``); its replay is FIFO (acvsdps: once full, a random slot; never
    reached when the buffer holds the budget); its action noise is constant and the noisy action clipped
    (``sigma_schedule`` off, ``clip_actions``); Ornstein-Uhlenbeck noise (theta 0.15, dt 0.01) is the AR(1)
    noise ``n <- (1 - 0.15 dt) n + sigma sqrt(dt) eps``."""
    out: dict = {
        "gamma": float(hp["gamma"]),
        "batch_size": int(hp["batch_size"]),
        "buffer_size": int(hp["buffer_size"]),
        "buffer_keep": 0,
        "learning_starts": int(hp["learning_starts"]),
        "random_steps": int(hp["learning_starts"]),
        "terminal_mask": True,
        "sigma_schedule": False,
        "clip_actions": True,
    }
    notes = [f"networks: {net}, not the zoo's {hp.get('policy_kwargs') or 'net_arch=' + str(hp.get('net_arch'))}"]
    freq, steps = int(hp["train_freq"]), int(hp["gradient_steps"])
    if steps % freq:
        raise ValueError(f"train_freq {freq} and gradient_steps {steps}: not a whole number of updates per step")
    out["minibatches"] = steps // freq
    if freq != 1:
        notes.append(f"{steps} updates every {freq} steps applied as {steps // freq} per step")
    kind = hp.get("noise_type")
    if kind == "normal":
        out.update(noise_theta=0.0, noise_scale=float(hp["noise_std"]))
    elif kind == "ornstein-uhlenbeck":
        theta, dt = 0.15, 1e-2  # SB3's OrnsteinUhlenbeckActionNoise defaults
        out.update(noise_theta=1.0 - theta * dt, noise_scale=float(hp["noise_std"]) * dt**0.5)
    elif kind is not None:
        raise ValueError(f"noise_type {kind!r}")
    budget = int(float(hp["n_timesteps"])) if "n_timesteps" in hp else None
    return out, budget, notes


# -- the families' shortcut options, declared once (each algorithm's entry takes them; one CLI option each) --
def offpolicy_flags(terminal_mask_default: str) -> tuple[Flag, ...]:
    """``--minibatches``, ``--eval-every`` and ``--terminal-mask`` of an off-policy algorithm (its own
    default of the terminal mask, ``on`` or ``off``, in its help)."""
    return (
        Flag("minibatches", "--minibatches", short="-m",
             train="{only}: full updates per environment step (the paper: 1 or 4). [default: 1]",
             sweep="Comma list of {algo} minibatches per step ({only}), e.g. 1,4. [default: 1]"),
        EVAL_EVERY_FLAG,
        Flag("terminal_mask", "--terminal-mask/--no-terminal-mask", kind="bool",
             train=f"{{only}}: stop bootstrapping at a termination (the goal; the paper's DDPG and its code do not). [default: {terminal_mask_default}]"),
        EVAL_EPISODES_FLAG,
    )  # fmt: skip


#: ``--eval-every N`` of every algorithm (both families).
EVAL_EVERY_FLAG = Flag(
    "eval_every", "--eval-every",
    train="Noise-free evaluations every N counted interactions (not counted): off-policy, one episode (phase=eval) and the "
          "--eval-episodes tests; a search, the --eval-episodes tests of its mean at the first generation end at or after "
          "each multiple of N. [default: 0 = none]",
    sweep="Noise-free evaluations every N counted interactions (not counted; see train --help).",
)  # fmt: skip

#: ``--eval-episodes K`` of every algorithm (both families).
EVAL_EPISODES_FLAG = Flag(
    "eval_episodes", "--eval-episodes",
    train="K noise-free test episodes from fixed starts (reset seeds 0..K-1, the same for every run) at every --eval-every "
          "point and at the run's end (a search: of its mean); logged as phase=test, not counted. [default: 0 = none]",
    sweep="K noise-free test episodes from fixed starts at each evaluation (not counted; phase=test). [default: 0 = none]",
)  # fmt: skip


#: ``--controller`` and ``--basis`` of every direct search (a comma list in ``sweep``: an axis).
CONTROLLER_FLAGS = (
    Flag("controller", "--controller", kind="str",
         train="{only}: the controller searched: mlp (the paper's network of --size), linear (W x + b, ARS's) or dmp (an open-loop "
               "Dynamic Movement Primitive, --basis K Gaussians; --set dmp_steps=T, its duration, 200). [default: mlp]",
         sweep="Comma list of controllers ({only}): mlp, linear, dmp. [default: mlp]"),
    Flag("basis", "--basis",
         train="{only}: the DMP's Gaussian basis functions per action (--controller dmp). [default: 10]",
         sweep="Comma list of DMP basis sizes ({only}, --controller dmp). [default: 10]"),
)  # fmt: skip

#: The controller settings sweep takes as axes (an algorithm's ``grid_settings``).
CONTROLLER_GRID = ("controller", "basis")


def generations_flag(default: int) -> Flag:
    """``--generations`` of a search algorithm, with its default."""
    return Flag("generations", "--generations", train=f"{{only}}: number of generations. [default: {default}]",
                sweep=f"{{algo}} generations. [default: {default}]")


def popsize_flag(default: str) -> Flag:
    """``--popsize`` of a search algorithm, its default as said in the help."""
    return Flag("popsize", "--popsize", train=f"{{only}}: population size. [default: {default}]")
