"""The two families' settings, declared once: :class:`OffPolicySettings` (what the off-policy loop and every
actor-critic read) and :class:`SearchSettings` (what the search loop reads), their ranges and the rules between
them.  An algorithm's settings extend one of them: its own fields, and a new default where its source differs
(a field redeclared with its default only).  Plain data (no torch, no numba, no pycma): an algorithm's settings
module, which the registry imports, builds on it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from acvsdps.core.ranges import ACTIVATION, GAMMA, LATER_ACTIVATION, OUTPUT, Check, SettingError, check_ranges, flag, integer, number, one_of, pair, sizes
from acvsdps.core.registry import Algorithm, Flag, register
from acvsdps.envs import env_dims, env_max_steps

#: ``eval_episodes`` (both families): K test episodes of the current policy (the search distribution's
#: mean), noise-free, from the fixed starts ``reset(seed=0) .. reset(seed=K-1)``
#: (:meth:`acvsdps.envs.mountaincar.BatchedEnv.test_starts`), so that every run, seed and configuration is
#: tested on the same starts; not counted, logged as ``phase=test`` (``candidate`` = the start's index).
#: At every ``eval_every`` point (off-policy: every N counted interactions; search: its mean, at the first
#: generation end at or after every multiple of N) and at the run's end.  0 (default): none.
EVAL_EPISODES: Check = (integer(0), "an integer >= 0 (test episodes from fixed starts per evaluation, not counted; 0 = none)")

#: The family's settings added for the factor ladder (issue 20), at their neutral values (the paper's loop; left
#: out of a configuration's hash at them, so that runs published before they existed keep their ids):
#: ``train_freq`` - the ``minibatches`` updates of a step happen only at the steps ``k * train_freq`` (counted
#: interactions per learner; Stable-Baselines3's ``train_freq``); ``replay`` - once the buffer is full, each new
#: sample overwrites a uniformly random slot among the last M - F (``random``, spec §3) or the oldest of them
#: (``fifo``, a ring over slots F..M-1; with F = 0 SB3's replay buffer).  An algorithm without the fields reads these.
#: ``later_activation`` (issue 32) - the hidden layers after the first: tanh, the paper's.
OFFPOLICY_NEUTRAL = {"train_freq": 1, "replay": "random", "later_activation": "tanh"}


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


#: The range of ``random_steps``, a family setting (DDPG's paper default: 0):
#: the first this many interactions of each learner send uniform actions in [-1, 1] instead of its own.
RANDOM_STEPS: Check = (integer(0), "an integer >= 0 (interactions of uniform random actions before the learner's own)")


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
    "random_steps": RANDOM_STEPS,
    "terminal_mask": (flag, "true or false (stop bootstrapping at terminations)"),
    "activation": ACTIVATION,
    "later_activation": LATER_ACTIVATION,
    "actor_lr": (number(0, lo_open=True), "a finite number > 0 (the actor's Adam learning rate)"),
    "critic_lr": (number(0, lo_open=True), "a finite number > 0 (the critic's Adam learning rate)"),
    "adam_betas": (pair(number(0, 1, hi_open=True)), "two numbers b1,b2 in [0, 1) (Adam's moment decays)"),
    "adam_eps": (number(0, lo_open=True), "a finite number > 0 (Adam's epsilon)"),
    "tau": (number(0, 1, lo_open=True), "a number in (0, 1] (the soft target update factor)"),
    **CRITIC_RANGES,
}


def replay_capacity(spec) -> int:
    """The rows of each learner's replay buffer: ``buffer_size``, or fewer when the budget cannot fill it.  A run
    ends at the first episode end at or after its budget, so it stores fewer than ``budget + T`` transitions, ``T``
    the task's longest episode (:func:`acvsdps.envs.env_max_steps`; 1,000 at least, the rows it always had, so
    that no run of a shorter task changes)."""
    M = spec.settings.buffer_size
    return M if spec.budget is None else min(M, spec.budget + max(1000, env_max_steps(spec.env)))


def offpolicy_memory(spec, streams: int, floats: int) -> int:
    """One off-policy learner's bytes: its replay buffer (:func:`replay_capacity` rows of ``2 obs + act + 2`` float32),
    ``streams`` doubles of lockstep random blocks and ``floats`` float32 of networks, moments and scratch."""
    ds, da = env_dims(spec.env)
    return replay_capacity(spec) * (2 * ds + da + 2) * 4 + streams * 8 + floats * 4


def check_replay(settings: OffPolicySettings) -> None:
    """The rule between two replay settings (after each one's range): F < M."""
    if settings.buffer_keep >= settings.buffer_size:  # F = M: the slot F + min(floor(u (M - F)), M - F - 1) is M - 1, a kept one
        raise SettingError(("buffer_keep", "buffer_size"), f"less than buffer_size ({settings.buffer_size}; the first F replay samples are never "
                           "replaced, each new one overwrites a random slot among the last M - F)", settings.buffer_keep)  # fmt: skip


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
CONTROLLER_NEUTRAL = {"controller": "mlp", "basis": 10, "dmp_steps": 200, "later_activation": "tanh"}


#: The ranges of the family's settings (an algorithm's table of ranges includes these).
SEARCH_RANGES: dict[str, Check] = {
    "fitness": (one_of("discounted", "undiscounted"), "discounted or undiscounted (the fitness)"),
    "gamma": GAMMA,
    "generations": (integer(1), "a positive integer (the number of generations)"),
    "activation": ACTIVATION,
    "later_activation": LATER_ACTIVATION,
    "actor_output": OUTPUT,
    "episodes_per_candidate": (integer(1), "at least 1, an integer (noise-free episodes per candidate)"),
    "eval_episodes": EVAL_EPISODES,
    "eval_every": (integer(0), "an integer >= 0 (counted interactions between the mean's test episodes; 0 = at the end only)"),
    **CONTROLLER_RANGES,
}


@dataclass(frozen=True)
class OffPolicySettings:
    """What the off-policy family's loop and its actor-critics read, with the paper's DDPG values as defaults
    (spec §3).  An algorithm's dataclass extends it (DDPG, TD3, SAC): its own fields, and its source's default
    where it differs.  ``__post_init__`` checks every field against the class's :attr:`RANGES` and the rules
    between critic and replay settings."""

    RANGES: ClassVar[dict[str, Check]] = OFFPOLICY_RANGES

    gamma: float = 0.99
    """Discount factor (the paper's, also its CMA-ES fitness's)."""
    batch_size: int = 64
    """Minibatch size N, drawn uniformly with replacement."""
    buffer_size: int = 100_000
    """Replay capacity M."""
    buffer_keep: int = 20_000
    """First F samples that are never replaced (de Bruin et al. 2015)."""
    learning_starts: int = 100
    """Updates start once the buffer holds MORE than this many samples."""
    minibatches: int = 1
    """Full updates per environment step (1 or 4 in the paper)."""
    noise_theta: float = 0.4
    """AR(1) exploration noise: n <- noise_theta * n + noise_scale * sigma_e * eps."""
    noise_scale: float = 0.4
    eval_every: int = 0
    """A noise-free evaluation episode every this many interactions (0 = none).  Logged, not counted."""
    eval_episodes: int = 0
    """K test episodes from fixed starts (``reset(seed=0..K-1)``), noise-free, not counted, logged as ``phase=test``
    at each evaluation point and at the run's end (0 = none; :data:`EVAL_EPISODES`)."""
    train_freq: int = 1
    """The ``minibatches`` updates happen only at the counted interactions ``k * train_freq`` (the paper: 1, every
    step; Stable-Baselines3's ``train_freq``; :data:`OFFPOLICY_NEUTRAL`)."""
    replay: str = "random"
    """Once the buffer is full, a new sample overwrites a uniformly random slot among the last M - F (``random``, the
    paper's) or the oldest of them (``fifo``, a ring; with ``buffer_keep=0`` Stable-Baselines3's buffer)."""
    random_steps: int = 0
    """The first this many interactions send uniform random actions in [-1, 1] (the paper: none; Stable-Baselines3
    does so during its ``learning_starts``)."""
    terminal_mask: bool = False
    """``y = r + gamma (1 - d) Q'`` with d the replay row's termination; the paper and its code bootstrap (false).
    Truncations are never terminal."""
    activation: str = "relu"
    """Hidden-layer-1 activation of actor and critic (paper: relu; original: softplus)."""
    later_activation: str = "tanh"
    """The activation of actor's and critic's hidden layers after the first (the paper's: tanh; Stable-Baselines3's
    and the zoo's: relu, every hidden layer)."""
    actor_lr: float = 0.01
    """The actor's Adam learning rate (paper 0.01; original 0.005)."""
    critic_lr: float = 0.005
    """The critic's Adam learning rate (paper 0.005; original 0.01)."""
    adam_betas: tuple[float, float] = (0.9, 0.999)
    """Adam's moment decays (torch.optim.Adam's defaults)."""
    adam_eps: float = 1e-8
    tau: float = 0.001
    """Soft target update factor: theta' <- (1 - tau) theta' + tau theta."""
    critic_hidden: tuple[int, ...] = (20, 10)
    """The critic's hidden sizes, any number (:data:`CRITIC_RANGES`)."""
    critic_action: str = "hidden"
    """Where the action enters the critic: ``hidden``, its second layer (the paper's), or ``input``, ``Q(concat(s, a))``
    (Stable-Baselines3's)."""

    def __post_init__(self):
        check_ranges(self, self.RANGES)
        check_critic(self)
        check_replay(self)


@dataclass(frozen=True)
class SearchSettings:
    """What the search family's loop reads (every direct search: CMA-ES, sep-CMA-ES, CEM, ARS, OpenAI-ES).  An
    algorithm's dataclass extends it: its own fields, ``generations`` and, where its source differs, ``fitness``.
    ``__post_init__`` checks every field against the class's :attr:`RANGES`."""

    RANGES: ClassVar[dict[str, Check]] = SEARCH_RANGES

    fitness: str = "undiscounted"
    """``undiscounted``: 100 - sum_t r_t on the paper's cars (it ranks as -sum_t r_t; the original code's and the
    direct-search literature's return); ``discounted``: -sum_t gamma^t r_t (the paper's CMA-ES)."""
    gamma: float = 0.99
    """The discount of the ``discounted`` fitness."""
    generations: int = 200
    """Stop after this many generations (or at the interaction budget, whichever comes first)."""
    activation: str = "relu"
    """Controller hidden-layer-1 activation (paper relu, original softplus)."""
    later_activation: str = "tanh"
    """The controller's hidden layers after the first (the paper's: tanh; Stable-Baselines3's: relu)."""
    actor_output: str = "tanh"
    """Controller output (paper tanh, original linear)."""
    episodes_per_candidate: int = 1
    """Noise-free episodes per candidate, every one counted; its fitness is their mean (the paper: 1).  On a task
    with random starts one episode is a noisy fitness: more episodes per candidate average the noise."""
    eval_episodes: int = 0
    """K test episodes from fixed starts (``reset(seed=0..K-1)``), noise-free, not counted, logged as ``phase=test``
    at each evaluation point and at the run's end (0 = none; :data:`EVAL_EPISODES`)."""
    eval_every: int = 0
    """The mean's test episodes (``eval_episodes``) at the first generation end at or after every this many counted
    interactions, and at the run's end (0: at the run's end only)."""
    controller: str = "mlp"
    """The controller searched: ``mlp`` (the paper's network, ``--size``), ``linear`` (``out(W x + b)``) or ``dmp``
    (an open-loop DMP; :mod:`acvsdps.core.controller`)."""
    basis: int = 10
    """The DMP's Gaussian basis functions per action (``controller = dmp``)."""
    dmp_steps: int = 200
    """The environment steps the DMP's movement lasts (its ``tau``); after them it settles on its goal."""

    def __post_init__(self):
        check_ranges(self, self.RANGES)


#: The ranges of the pycma strategies' shared settings (CMA-ES, sep-CMA-ES).
PYCMA_RANGES: dict[str, Check] = {
    **SEARCH_RANGES,
    "sigma0": (number(0, lo_open=True), "a finite number > 0 (the initial step size)"),
    "popsize": (lambda v: v is None or integer(2)(v), "an integer >= 2, or none for pycma's default floor(4 + 3 ln n)"),
}


@dataclass(frozen=True)
class PycmaSettings(SearchSettings):
    """The search family's settings with pycma's two (CMA-ES, sep-CMA-ES), at the paper's CMA-ES values (spec §4)."""

    RANGES: ClassVar[dict[str, Check]] = PYCMA_RANGES

    fitness: str = "discounted"
    """The paper's CMA-ES fitness, -sum_t gamma^t r_t; ``undiscounted``: 100 - sum_t r_t (its original code)."""
    sigma0: float = 0.5
    """Initial step size."""
    popsize: int | None = None
    """Population size; ``None`` means pycma's default floor(4 + 3 ln n): 15 for 51 parameters, 20 for 281."""


# -- presets: rl-baselines3-zoo's hyperparameters (acvsdps/presets.py, --preset zoo) ---------------------
def sb3_net_arch(hp: dict) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """The actor's and the critic's hidden sizes of an SB3 entry ``hp``: its ``policy_kwargs``' ``net_arch`` (a list for
    both, or ``dict(pi=[...], qf=[...])``), else the algorithm's default ``net_arch``."""
    import re

    kw = str(hp.get("policy_kwargs", ""))

    def sizes(text: str) -> tuple[int, ...]:
        return tuple(int(x) for x in text.replace(" ", "").split(",") if x)

    if m := re.search(r"net_arch\s*=\s*\[([^\]]*)\]", kw):
        return sizes(m[1]), sizes(m[1])
    if "net_arch" in kw and (pi := re.search(r"pi\s*=\s*\[([^\]]*)\]", kw)) and (qf := re.search(r"qf\s*=\s*\[([^\]]*)\]", kw)):
        return sizes(pi[1]), sizes(qf[1])
    if "net_arch" in kw:
        raise ValueError(f"policy_kwargs {kw!r}: a net_arch this tool cannot read")
    arch = tuple(int(x) for x in hp["net_arch"])
    return arch, arch


def sb3_offpolicy(hp: dict) -> tuple[dict, int | None, list[str], str]:
    """The settings of the family that a Stable-Baselines3 off-policy algorithm's hyperparameters ``hp``
    (the zoo's entry over SB3's defaults) give, the budget (``n_timesteps``), what is not applied, and the actor's
    hidden sizes (``400x300``; the ``--size`` a preset gives).  SB3's networks: its ``net_arch`` for actor and critic
    (:func:`sb3_net_arch`), relu in every hidden layer (``later_activation``), the critic on ``concat(s, a)``
    (``critic_action=input``, SB3's ``ContinuousCritic``); their initialisation stays the tool's (PyTorch's
    default in SB3: the output layers U(+-1/sqrt(fan_in)), here U(+-3e-4), as the paper's).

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
    actor, critic = sb3_net_arch(hp)
    out.update(critic_hidden=critic, critic_action="input", activation="relu", later_activation="relu")
    notes = ["initialisation: the tool's (output layers U(+-3e-4); SB3's PyTorch default U(+-1/sqrt(fan_in)))"]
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
    return out, budget, notes, "x".join(map(str, actor))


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


# -- the families' registry entries, declared once (an algorithm's __init__.py gives its own fields) --
#: A direct search's logged episodes per episode view: its mean's noise-free episodes stand for it.
SEARCH_EPISODES = {"paper": "mean", "train": "candidates", "eval": "mean", "candidates": "candidates", "mean": "mean"}

#: The 2016 code's controller (the acvsdps paper's original protocol): softplus, a linear output.
SEARCH_ORIGINAL = {"activation": "softplus", "actor_output": "linear"}


def _backend(name: str, backend: str) -> str:
    """``module:Class`` of a backend named by its class in ``acvsdps/algos/<name>/backend.py`` (or given whole)."""
    return backend if ":" in backend else f"acvsdps.algos.{name}.backend:{backend}"


def search_entry(name: str, display: str, settings: type, backend: str, *, generations: int, popsize: str | None = None,
                 flags: tuple[Flag, ...] = (), original: dict | None = None, id_neutral: dict | None = None, **entry) -> Algorithm:
    """Register a direct search ``name`` (shown as ``display``; its ``settings`` dataclass; its ``backend`` class in
    its folder's ``backend.py``): the family's protocols (``original``: :data:`SEARCH_ORIGINAL` and the algorithm's
    own overrides), episodes, controller settings and flags (``--generations`` at its default, ``--popsize`` when its
    default is said, its own ``flags``, then the family's), with ``entry``'s other fields (memory, cost, ...)."""
    return register(Algorithm(
        name=name, display=display, settings=settings, backend=_backend(name, backend),
        protocols={"paper": {}, "original": {**SEARCH_ORIGINAL, **(original or {})}},
        default_budget=None,  # the settings' generations
        paper_phase="eval",
        episodes=dict(SEARCH_EPISODES),
        # added after runs were published (the controller, and the algorithm's own): left out of the hash at these values
        id_neutral={**CONTROLLER_NEUTRAL, **(id_neutral or {})},
        grid_settings=CONTROLLER_GRID,
        flags=(generations_flag(generations), *(() if popsize is None else (popsize_flag(popsize),)), *flags,
               EVAL_EVERY_FLAG, EVAL_EPISODES_FLAG, *CONTROLLER_FLAGS),
        budget_flag=True,
        budget_note=f", {generations} generations",
        **entry,
    ))  # fmt: skip


def offpolicy_entry(name: str, display: str, settings: type, backend: str, *, terminal_mask_default: str,
                    id_neutral: dict | None = None, warm_up: str = "acvsdps.algos.offpolicy:warm_up", **entry) -> Algorithm:
    """Register an off-policy actor-critic ``name`` (as :func:`search_entry`; its numba kernels compiled ahead by the
    family's :func:`acvsdps.algos.offpolicy.warm_up` unless ``warm_up`` is given): the family's grid (``--minibatches``,
    in its label), flags (its default of the terminal mask, ``on`` or ``off``) and neutral settings, with ``entry``'s
    other fields (protocols, budget, memory, ...)."""
    return register(Algorithm(
        name=name, display=display, settings=settings, backend=_backend(name, backend),
        warm_up=warm_up,
        label_settings=(("minibatches", "x{}"),),
        grid_settings=("minibatches",),
        paper_phase="train",
        flags=offpolicy_flags(terminal_mask_default=terminal_mask_default),
        budget_flag=True,
        # added after runs were published: left out of the configuration's hash at these values
        id_neutral={**OFFPOLICY_NEUTRAL, **CRITIC_NEUTRAL, **(id_neutral or {})},
        **entry,
    ))  # fmt: skip
