"""The factor ladder as a study (issue 20): what explains DDPG's sample-efficiency advantage over CMA-ES?

The paper's discussion (§5) names three candidate sources of the gap - the analytic gradient of DDPG against
CMA-ES's gradient-free search, DDPG's reuse of samples through its replay buffer, and a critic that summarises a
trajectory's performance without running it - and its conclusion (§6) asks for "impoverished versions of both
algorithms where the sources of the various factors are neutralized one by one"; it adds that an open-loop
controller (a DMP) "would probably be more favorable to CMA-ES".  :data:`RUNGS` is that ladder as data, from the
CMA-ES side to the DDPG side, the paper's two configurations the endpoints: each rung names the factor it
neutralises (or adds), what else it changes, its configuration and budget, and its source.  Adding a rung is one
entry of :data:`RUNGS` (its configuration's settings must exist: ``make_spec(algo, **settings)``).

``acvsdps sweep --study factors --seeds 0-9`` runs every rung (:func:`acvsdps.studies.sweep_grid`); ``acvsdps
report`` picks this study for those runs and writes the section "What explains DDPG's advantage?"
(:func:`acvsdps.analysis.factor_ladder`: per rung and measure the KM median with its CI, its ratio to each endpoint, and
the probability of improvement over the rung below) and the ladder figure.  The study tests no claim: the paper
makes none about the ladder.  docs/factors.md describes every rung.
"""

from __future__ import annotations

from acvsdps.analysis.episodes import Config
from acvsdps.studies import FigureSpec, Panel, Rung, Study, register
from acvsdps.studies.paper2016 import CMAES_5, COLORS, DDPG_X1_5, DDPG_X4_5, THRESHOLD

#: The paper's budgets (spec §6): DDPG 200,000 interactions, CMA-ES 200 generations.
DDPG_BUDGET, CMAES_GENERATIONS = 200_000, 200
#: The critic rungs' real episodes per generation (``critic_runs``; deviation 95): a third of pycma's 15 (the critic ranks
#: the other ten), and one (the critic ranks them all).
IN_PART, WHOLLY = 5, 1

#: The rungs, bottom (the CMA-ES side) first.  A rung's ``config`` names its settings that are not the defaults
#: (:class:`acvsdps.analysis.Config`): a run with any other setting off its default is not that rung.
RUNGS: tuple[Rung, ...] = (
    Rung("CMA-ES, open-loop DMP",
         "the policy class in CMA-ES's favour: an open-loop Dynamic Movement Primitive of 11 parameters (10 Gaussian weights "
         "and a goal) instead of the paper's 51-parameter closed-loop network",
         Config("cmaes", "dmp10"),
         "the paper §6 (an open-loop DMP 'would probably be more favorable to CMA-ES'); Ijspeert et al. 2013",
         changes="no feedback: one action sequence (dmp_steps=200 steps, weights scaled by a gain of 10) whatever the state, "
                 "from starts that vary; 11 parameters to search instead of 51 (pycma's population 11 instead of 15)",
         generations=CMAES_GENERATIONS, color="#8c564b"),
    Rung("CMA-ES, linear controller",
         "the network's size and non-linearity: a linear feedback controller tanh(W x + b) of 3 parameters",
         Config("cmaes", "linear"),
         "ARS's policy class (Mania et al. 2018); the paper §6 (simpler representations)",
         changes="3 parameters to search instead of 51 (population 7 instead of 15); a controller that cannot bend its "
                 "action over the state plane",
         generations=CMAES_GENERATIONS, color="#e377c2"),
    Rung("CMA-ES", "none: the paper's direct policy search, its 51-parameter network (an endpoint)", CMAES_5,
         "the paper §2.2, §4 (Figs. 2-4)", generations=CMAES_GENERATIONS, endpoint=True, color=COLORS[CMAES_5]),
    Rung("CMA-ES, 5 of 15 run, at random",
         "the control of the next rung: the same pre-selection with the critic's ranks replaced by a random order (no critic), "
         "so that what running fewer candidates does alone is measured",
         Config("cmaes", "5x5", settings=(("critic_runs", IN_PART), ("ranker", "random"))),
         "deviation 96 (the control of a surrogate's pre-selection)",
         changes=f"{IN_PART} real episodes per generation instead of 15 (the first generation: 15); the other 10 candidates told "
                 "after them in a random order",
         generations=CMAES_GENERATIONS, color="#c49c94"),
    Rung("CMA-ES, 10 of 15 ranked by a critic",
         "the critic, in part (§5 'a critic that summarises a trajectory's performance without running it'): each generation after the "
         f"first runs only the {IN_PART} of its 15 candidates that a critic ranks best, the other 10 ranked by the critic alone; the "
         "critic is DDPG's, learned from every transition the seed's episodes produced",
         Config("cmaes", "5x5", settings=(("critic_runs", IN_PART),)),
         "the paper §5; surrogate pre-selection (Emmerich et al. 2002); DDPG's critic and its actor objective (§2.1); deviations 93-96",
         changes=f"{IN_PART} real episodes per generation instead of 15 (the first generation: 15); the candidates not run take the "
                 "ranks after those run, in the critic's order (its mean Q(s, mu(s)) over 1,000 replay states); one critic update "
                 "(minibatch 64) per real interaction, towards the search's mean policy",
         generations=CMAES_GENERATIONS, color="#ff9896"),
    Rung("CMA-ES, 1 of 15 run, at random",
         "the control of the next rung: one candidate per generation run, the order of the 15 random (no critic)",
         Config("cmaes", "5x5", settings=(("critic_runs", WHOLLY), ("ranker", "random"))),
         "deviation 96",
         changes="1 real episode per generation instead of 15 (the first generation: 15); the ranks told carry no information",
         generations=CMAES_GENERATIONS, color="#dbdb8d"),
    Rung("CMA-ES, wholly ranked by a critic",
         "the critic, wholly: each generation after the first the critic ranks all 15 candidates and only its best is run (its real "
         "fitness is not needed to rank it: its episode feeds the critic)",
         Config("cmaes", "5x5", settings=(("critic_runs", WHOLLY),)),
         "the paper §5; deviations 93-96",
         changes="1 real episode per generation instead of 15 (the first generation: 15); the update follows the critic's ranks alone",
         generations=CMAES_GENERATIONS, color="#e6550d"),
    Rung("DDPG, gradient-free actor",
         "the analytic gradient (§5 'analytic gradient descent versus stochastic gradient-free search'): the actor ascends the "
         "critic by one generation of CEM-RL's cross-entropy method per update instead of its gradient step",
         Config("ddpg", "5x5", 1, settings=(("actor_update", "cem"),)),
         "the paper §5; CEM-RL's CEM (Pourchot & Sigaud 2019); deviations 75-76",
         changes="10 candidate actors per update scored by the updated critic's mean Q over the minibatch (the critic learns as "
                 "DDPG's); steps of the elites' spread (std about 0.03 decaying to 0.003) instead of Adam's; about 15 times the "
                 "computation per update",
         budget=DDPG_BUDGET, color="#7f7f7f"),
    Rung("DDPG, each sample once",
         "reuse of samples (§5 'better reuse of sample data'): a buffer of the 64 most recent transitions and one minibatch of 64 "
         "every 64 steps, so that each transition takes part in one update only (drawn once on average)",
         Config("ddpg", "5x5", 1, settings=(("replay", "fifo"), ("train_freq", 64), ("buffer_size", 64), ("buffer_keep", 0))),
         "the paper §5; deviations 68-70 (Stable-Baselines3's train_freq and ring buffer)",
         changes="64 times fewer updates, each on the last 64 steps only: correlated, nearly on-policy samples (the buffer's "
                 "decorrelation and its pool of early samples go too); updates start at interaction 128",
         budget=DDPG_BUDGET, color="#bcbd22"),
    Rung("DDPG, one sample per update",
         "reuse of samples (§5 'better reuse of sample data'): minibatches of one transition, so that over a run each stored "
         "transition is drawn about once (200,000 draws for 200,000 transitions) instead of about 64 times",
         Config("ddpg", "5x5", 1, settings=(("batch_size", 1),)),
         "the paper §5; its DDPG (§2.1) with batch_size 1",
         changes="each gradient step is estimated from one transition instead of 64 (far noisier, 64 times less computation); "
                 "the transitions are still drawn at random from the whole buffer (off-policy, decorrelated) and the learning "
                 "rates stay the paper's",
         budget=DDPG_BUDGET, color="#9467bd"),
    Rung("DDPG, plain SGD",
         "the optimised gradient descent (§5: 'optimized analytical gradient descent algorithms provided in deep learning "
         "toolboxes'): plain SGD, theta <- theta - lr grad, instead of Adam",
         Config("ddpg", "5x5", 1, settings=(("optimizer", "sgd"),)),
         "the paper §5; deviation 67",
         changes="no momentum and no per-parameter scaling at the paper's learning rates (actor 0.01, critic 0.005): far smaller "
                 "steps where the gradients are small; the gradient itself is the same",
         budget=DDPG_BUDGET, color="#17becf"),
    Rung("DDPG", "none: the paper's actor-critic, its 51-parameter actor, 1 minibatch of 64 per step (an endpoint)", DDPG_X1_5,
         "the paper §2.1, §4 (Figs. 2-4)", budget=DDPG_BUDGET, endpoint=True, color=COLORS[DDPG_X1_5]),
    Rung("DDPG, batch normalisation",
         "adds the mechanism of DDPG the paper left out (§3, §6): batch normalisation of the actor's state input and hidden "
         "layers and of the critic's layers before the action, as Lillicrap et al. 2016 used it",
         Config("ddpg", "5x5", 1, settings=(("batch_norm", True),)),
         "the paper §6; Lillicrap et al. 2016 §7; rllab's DDPG (bn=True); deviations 77-80",
         changes="a learnt scale and shift per normalised unit (63 learnt values instead of 51 in the actor, 313 instead of 291 "
                 "in the critic) and the biases of normalised layers held at zero; acting and the targets use running "
                 "statistics; about 23 % more computation per update",
         budget=DDPG_BUDGET, color="#393b79"),
    Rung("DDPG, 4 minibatches per step",
         "more reuse of samples: 4 minibatches of 64 per step, each stored transition drawn about 256 times",
         DDPG_X4_5, "the paper §4, Fig. 3 (its claim 3)",
         changes="4 times the updates (and the computation) per interaction", budget=DDPG_BUDGET, color=COLORS[DDPG_X4_5]),
)  # fmt: skip

GRID = tuple(r.config for r in RUNGS)

#: Colours: the paper's for its configurations, the rung's own for the others.
RUNG_COLORS = {r.config: r.color for r in RUNGS if r.color}

_CMAES_SIDE = tuple(r.config for r in RUNGS if r.config.algo == "cmaes")
_DDPG_SIDE = tuple(r.config for r in RUNGS if r.config.algo != "cmaes")

FIGURES = (
    FigureSpec("factors_ladder", "What explains DDPG's advantage? - the factor ladder: KM median interactions per rung", "ladder", configs=GRID),
    FigureSpec("factors_curves", "The rungs: time per episode ({view})", "curves",
               (Panel("length", _CMAES_SIDE, "(a) the CMA-ES side"), Panel("length", _DDPG_SIDE, "(b) the DDPG side"))),
    FigureSpec("factors_sample_complexity", "Sample complexity of the rungs - fraction of runs that got there, over interactions", "km", configs=GRID),
    FigureSpec("factors_outcomes", "Run outcomes per rung", "outcomes"),
)

STUDY = register(Study(
    name="factors",
    title="the factor ladder: what explains DDPG's advantage over CMA-ES?",
    grid=GRID,
    colors=RUNG_COLORS,
    threshold=THRESHOLD,
    figures=FIGURES,
    claims=(),
    ladder=RUNGS,
    ladder_title="What explains DDPG's advantage?",
    ladder_note="The paper (§5) offers three explanations of DDPG's sample-efficiency advantage over CMA-ES - the analytic "
                "gradient against a gradient-free search, the reuse of samples through the replay buffer, a critic that summarises "
                "a trajectory - and asks (§6) for impoverished versions of both algorithms in which they are neutralised one by "
                "one. Each rung below is one such version (docs/factors.md), ordered from the CMA-ES side to the DDPG side; "
                "the paper's two configurations are the endpoints.",
))
