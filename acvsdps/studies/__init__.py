"""Studies: a paper's grid, colours, figures and claims, as data (no torch).

A :class:`Study` names its configurations by column values and non-default settings (:class:`acvsdps.analysis.Config`), lists
its figures as :class:`FigureSpec` and its claims as :class:`Claim` - ``Claim(id, text, needs, test)``
plus the prose templates the report renders the claim's numbers with.  :func:`evaluate` tests every
claim in one loop: a claim whose configurations are missing or thin is inconclusive before its test
runs; a test gets the runs of what it needs and returns a :class:`Finding` (a verdict, why, and
numbers - no prose).  The report (:mod:`acvsdps.report.render`) renders the findings.

:func:`pick` chooses the study whose grid the runs are; ``acvsdps report --study NAME`` chooses one,
``--study none`` reports any runs generically.  A study may also say what it runs (:attr:`Study.runs`, or
the rungs of a factor ladder, :class:`Rung`): ``acvsdps sweep --study NAME`` expands them into one grid
(:func:`sweep_grid`).  A new study is a module with one :class:`Study`, added to :data:`STUDIES` by
:func:`register`.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import pandas as pd

from acvsdps.analysis.episodes import Config, configs_table, resolve
from acvsdps.analysis.options import AnalysisError, Options

SUPPORTED, NOT_SUPPORTED, INCONCLUSIVE = "supported", "not supported", "inconclusive"


@dataclass(frozen=True)
class Panel:
    """One axes of a curve figure: ``metric`` (``length`` or ``episode_return``) of ``configs``
    (``None``: every configuration of the runs); ``optional`` ones are drawn when present and not
    reported missing when absent.  ``episodes``: the episode view it draws (None: the options'; ``test``:
    the test episodes of ``--eval-episodes``)."""

    metric: str
    configs: tuple[Config, ...] | None = None
    title: str | None = None
    optional: tuple[Config, ...] = ()
    episodes: str | None = None


@dataclass(frozen=True)
class FigureSpec:
    """A figure: its file ``name``, ``title`` (``{view}`` is replaced by the curve statistic or "pooled
    view") and ``kind``: ``curves`` (one axes per :class:`Panel`), ``policies`` (one final policy per
    configuration of ``configs``, Fig. 1), ``km`` (Kaplan-Meier curves of both sample-complexity
    measures), ``outcomes`` (run outcomes), ``profiles`` (across tasks: performance profiles, drawn
    only when the runs span two tasks or more), ``aggregate`` (across tasks: the IQM of normalised scores
    against interactions, likewise) or ``ladder`` (a study's factor ladder: one row per rung, its KM
    medians with their CIs)."""

    name: str
    title: str
    kind: str
    panels: tuple[Panel, ...] = ()
    configs: tuple[Config, ...] = ()
    """``policies``: the configurations shown (if one is missing, another of its algorithm stands in);
    ``km``: the configurations whose absence the figure notes."""
    policy_names: tuple[str, ...] = ()
    """``policies``: what each shown policy is ("final actor"), parallel to ``configs``."""


@dataclass(frozen=True)
class Finding:
    """What a claim's test found: ``verdict`` (supported / not supported / inconclusive), ``why`` (keys
    of the claim's ``explanations``, rendered and joined by "; "), ``numbers`` (by name, for the
    templates), ``form`` (which of the claim's ``statistic`` templates; ``none``: no statistic)."""

    verdict: str
    why: tuple[str, ...]
    numbers: Mapping[str, Any] = field(default_factory=dict)
    form: str = ""


@dataclass(frozen=True)
class Claim:
    """A claim of a study: ``id``, ``text``, the configurations it ``needs`` (each with at least
    ``options.min_runs`` runs, or the claim is inconclusive), and ``test(evidence, runs) -> Finding``,
    where ``runs`` holds one ``(label, rows of the sample-complexity table)`` per need.  ``statistic``
    (by form) and ``explanations`` (by why) are templates of :data:`acvsdps.analysis.format.FORMATTER`
    over the finding's numbers."""

    id: int
    text: str
    needs: tuple[Config, ...]
    test: Callable[[Evidence, list[tuple[str, pd.DataFrame]]], Finding]
    statistic: Mapping[str, str]
    explanations: Mapping[str, str]


@dataclass(frozen=True)
class GenVariant:
    """A variant of a generalization comparison (claim 6's sensitivity): ``key``, configurations A and
    B, the per-policy ``column`` compared, and whether only the runs that learned enter."""

    key: str
    a: Config
    b: Config
    column: str
    learned_only: bool = False
    text: str = ""
    """What the variant compares, in words (``{learned}``: what "learned" means under the options)."""


@dataclass(frozen=True)
class Planned:
    """One configuration a study runs (``acvsdps sweep --study NAME``): ``config`` with the interaction
    ``budget`` (None: the algorithm's default, DDPG's 200,000) and, for a search, its ``generations`` (None:
    the default, CMA-ES's 200)."""

    config: Config
    budget: int | None = None
    generations: int | None = None


@dataclass(frozen=True)
class Rung:
    """One rung of a factor ladder (:attr:`Study.ladder`): a configuration in which one candidate source of an
    advantage is neutralised (or added), as data.  ``name`` is how the ladder's table and figure call it;
    ``factor``: what it neutralises (or adds); ``changes``: what else it changes; ``source``: where it comes
    from (a section of the paper, a reference); ``endpoint``: one of the two configurations whose gap the
    ladder explains."""

    name: str
    factor: str
    config: Config
    source: str
    changes: str = ""
    budget: int | None = None
    generations: int | None = None
    endpoint: bool = False
    color: str = ""
    """Its colour in every figure (empty: one picked from its label, :func:`acvsdps.analysis.config_color`)."""

    @property
    def planned(self) -> Planned:
        return Planned(self.config, self.budget, self.generations)


@dataclass(frozen=True)
class Study:
    """A paper as data: see the module docstring."""

    name: str
    title: str
    grid: tuple[Config, ...]
    """The configurations of its figures and claims; missing ones are listed under Warnings."""
    colors: Mapping[Config, str]
    threshold: float
    """The episode length (steps) the paper counts as converged; the report notes a different one."""
    figures: tuple[FigureSpec, ...]
    claims: tuple[Claim, ...]
    generalization: tuple[GenVariant, ...] = ()
    """Comparisons of final policies over the state plane; their configurations' policies are run
    from the start grid (:func:`acvsdps.analysis.generalization.policy_generalization`)."""
    generalization_claim: int | None = None
    """The claim whose test uses the generalization table (the report's sensitivity table says so)."""
    generalization_note: str = ""
    """What the report says above the generalization variants (``{n_pos}``, ``{n_vel}``: the start grid)."""
    generalization_pair: tuple[str, str] = ("A", "B")
    """How the report's generalization table names the two sides."""
    sensitivity_note: str = ""
    """What the report says above its sensitivity table (which claims use the measure)."""
    runs: tuple[Planned, ...] = ()
    """What ``acvsdps sweep --study NAME`` runs (:func:`sweep_grid`); a study with a :attr:`ladder` runs its rungs."""
    ladder: tuple[Rung, ...] = ()
    """A factor ladder, bottom rung first (:class:`Rung`; two of them endpoints): the report's ladder section
    (:func:`acvsdps.analysis.factor_ladder`) and figure (a :class:`FigureSpec` of kind ``ladder``)."""
    ladder_title: str = ""
    """The ladder section's heading."""
    ladder_note: str = ""
    """What the report says above the ladder's tables."""
    aliases: tuple[str, ...] = ()
    """Other names ``--study`` takes for it (``paper`` for ``paper2016``)."""
    decide: tuple[Any, ...] = ()
    """The comparisons its claims rest on, which ``sweep --until-decided`` adds seeds to until each is decided
    (:class:`acvsdps.studies.decided.Comparison`)."""

    def applies(self, configs: pd.DataFrame, options: Options) -> bool:
        """Whether the runs are this study's grid: at least one of its configurations is there (at the
        options' protocol and env)."""
        return self.coverage(configs, options) > 0

    def coverage(self, configs: pd.DataFrame, options: Options) -> int:
        """How many configurations of its grid the runs have (at the options' protocol and env)."""
        return sum(1 for c in self.grid if resolve(configs, c, options.protocol, options.env)[0])

    def planned(self) -> tuple[Planned, ...]:
        """What ``sweep --study`` runs: :attr:`runs`, else the ladder's rungs."""
        return self.runs or tuple(r.planned for r in self.ladder)

    def endpoints(self) -> tuple[Rung, Rung]:
        """The ladder's two endpoints, bottom first."""
        ends = [r for r in self.ladder if r.endpoint]
        if len(ends) != 2:
            raise ValueError(f"study {self.name}: a ladder has two endpoints, this one {len(ends)}")
        return ends[0], ends[1]

    def policy_configs(self) -> tuple[Config, ...]:
        """The configurations whose final policies its generalization comparisons run."""
        out: list[Config] = []
        for v in self.generalization:
            for c in (v.a, v.b):
                if c not in out:
                    out.append(c)
        return tuple(out)


#: The generic figures of runs without a study (or with one, after its own): every configuration.
GENERIC_FIGURES = (
    FigureSpec("curves", "Time (a) and reward (b) per episode ({view})", "curves",
               (Panel("length", None, "(a) time per episode"), Panel("episode_return", None, "(b) reward per episode"))),
    FigureSpec("sample_complexity", "Sample complexity - fraction of runs that got there, over interactions", "km"),
    FigureSpec("outcomes", "Run outcomes per configuration", "outcomes"),
    FigureSpec("profiles", "Across tasks - performance profiles of threshold-normalised scores", "profiles"),
    FigureSpec("sample_efficiency", "Across tasks - IQM of threshold-normalised scores over interactions", "aggregate"),
)

STUDIES: dict[str, Study] = {}
#: The built-in studies' modules, imported by name on first use (in this order: the first wins a tie in :func:`pick`).
BUILTIN = ("acvsdps.studies.paper2016", "acvsdps.studies.factors")


def register(study: Study) -> Study:
    """Add ``study`` to :data:`STUDIES` (by its name) and return it."""
    STUDIES[study.name] = study
    return study


def get(name: str) -> Study:
    """The study called ``name`` (or one of its :attr:`Study.aliases`); AnalysisError (one line) for another name."""
    _load()
    if name in STUDIES:
        return STUDIES[name]
    alias = next((s for s in STUDIES.values() if name in s.aliases), None)
    if alias is None:
        raise AnalysisError(f"unknown study {name!r}: choose one of {', '.join([*STUDIES, 'none'])}")
    return alias


def registered() -> list[Study]:
    """Every registered study (the built-ins loaded), in registration order."""
    _load()
    return list(STUDIES.values())


def _load() -> None:
    for name in BUILTIN:  # by name: each imports this module (registers itself), so this module imports none of them
        importlib.import_module(name)


def pick(configs: pd.DataFrame, options: Options) -> Study | None:
    """The study of ``options.study`` (``"none"``: no study); without one, the registered study whose grid
    the runs cover most (:meth:`Study.coverage`: the most of its configurations there, then the larger share of
    its grid; the first registered on a tie), or None when the runs have none of any study's configurations.
    The paper's runs are the paper's study (5 of its 5 configurations, 3 of the factor ladder's), the ladder's
    runs the ladder's."""
    _load()
    if options.study == "none":
        return None
    if options.study is not None:
        return get(options.study)
    scored = [(s.coverage(configs, options), s) for s in STUDIES.values()]
    best = max(scored, key=lambda t: (t[0], t[0] / max(1, len(t[1].grid))), default=(0, None))  # max keeps the first of equals
    return best[1] if best[0] > 0 else None


def config_settings(c: Config) -> tuple[str, dict[str, Any]]:
    """What ``train`` takes for a study's configuration: its ``--size`` and its settings by name - the ones it
    names, the controller its size names (``linear``; ``dmpK``: ``controller=dmp, basis=K``; the size then 5x5)
    and ``minibatches`` where the algorithm has it."""
    from acvsdps.core.registry import get as get_algorithm

    fields = {f.name for f in dataclasses.fields(get_algorithm(c.algo).settings)}
    settings: dict[str, Any] = dict(c.settings)
    size = c.size
    if c.size == "linear" or c.size.startswith("dmp"):
        settings["controller"] = "linear" if c.size == "linear" else "dmp"
        if c.size != "linear":
            settings["basis"] = int(c.size[3:])
        size = "5x5"
    if "minibatches" in fields:
        settings["minibatches"] = c.minibatches
    return size, settings


def sweep_grid(study: Study, seeds: str, budget: Mapping[str, int] | None = None, generations: int | None = None,
               **common: Any) -> list:  # fmt: skip
    """The jobs of ``acvsdps sweep --study NAME``: each configuration the study runs (:meth:`Study.planned`)
    expanded by :func:`acvsdps.run.grid.expand_grid` on ``seeds`` - one grid, one sweep, resumable as any.
    ``budget`` (algorithm -> interactions) and ``generations`` replace the study's own (a smaller run of the same
    grid); ``common``: expand_grid's other keywords (``engine``, ``device``).  A configuration's size names its
    controller (``linear``, ``dmpK``: ``--controller``, ``--basis``), its ``minibatches`` DDPG's setting."""
    from acvsdps.core.registry import get as get_algorithm
    from acvsdps.run.grid import expand_grid

    specs = []
    for p in study.planned():
        c, entry = p.config, get_algorithm(p.config.algo)
        fields = {f.name for f in dataclasses.fields(entry.settings)}
        size, settings = config_settings(c)
        gens = generations if generations is not None else p.generations
        if gens is not None and "generations" in fields:
            settings["generations"] = gens
        n = (budget or {}).get(c.algo, p.budget)
        specs += expand_grid(c.algo, size, seeds, budget=n, settings=settings, **common)
    return specs


# ---------------------------------------------------------------------------------------------------
# testing the claims: one loop
# ---------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Evidence:
    """What claims are tested on: ``sc`` (:func:`acvsdps.analysis.sample_complexity`, runs with at
    least one chosen episode), the labelled ``episodes`` (every phase), ``gen`` (the generalization
    table, or None when the policies were not run), the ``options`` and whether to measure memory."""

    sc: pd.DataFrame
    episodes: pd.DataFrame
    options: Options
    gen: pd.DataFrame | None = None
    memory: bool = True
    settings: Mapping[str, Mapping[str, Any]] | None = None
    power: bool = True
    """Whether the claims' tests estimate their power and the seeds they need (:mod:`acvsdps.analysis.power`;
    the sensitivity's re-tests do not)."""
    """Each configuration hash's settings (:func:`acvsdps.analysis.cfg_settings`), by which configurations that
    name settings are found (:class:`acvsdps.analysis.Config`); None: by their columns alone."""

    @functools.cached_property
    def configs(self) -> pd.DataFrame:
        """The configurations of ``sc`` (made once per evidence, not once per claim)."""
        return configs_table(self.sc, self.settings)

    def need(self, needs: tuple[Config, ...]) -> tuple[list[tuple[str, pd.DataFrame]], str, list[str]]:
        """``(found, n, problems)``: per need its label and runs, the runs per configuration in words,
        and what makes a claim inconclusive (a configuration missing or under ``options.min_runs``)."""
        configs = self.configs
        found, ns, problems = [], [], []
        for c in needs:
            lab, want = resolve(configs, c, self.options.protocol, self.options.env)
            if lab is None:
                problems.append(f"{want} missing")
                ns.append(f"{want}: 0")
                continue
            s = self.sc[self.sc["label"] == lab]
            ns.append(f"{lab}: {len(s)}")
            if len(s) < self.options.min_runs:
                problems.append(f"{lab} has {len(s)} runs (< {self.options.min_runs})")
            found.append((lab, s))
        return found, "; ".join(ns), problems


@dataclass(frozen=True)
class ClaimResult:
    """A claim, what its test found, and the runs per configuration it used (in words)."""

    claim: Claim
    finding: Finding
    n: str


def evaluate(study: Study, evidence: Evidence) -> list[ClaimResult]:
    """Test every claim of ``study`` on ``evidence``, in one loop (see the module docstring)."""
    out = []
    sc = evidence.sc[evidence.sc["n_episodes"] > 0]
    evidence = Evidence(sc, evidence.episodes, evidence.options, evidence.gen, evidence.memory, evidence.settings, evidence.power)
    for claim in study.claims:
        found, n, problems = evidence.need(claim.needs)
        if problems:
            finding = Finding(INCONCLUSIVE, ("thin",), {"problems": "; ".join(problems)}, form="none")
        else:
            finding = claim.test(evidence, found)
        out.append(ClaimResult(claim, finding, n))
    return out


def generalization_verdict(r: Mapping[str, Any], alpha: float = 0.05, min_runs: int = 5) -> tuple[str, str]:
    """The verdict of "A's final policies generalise better than B's" on
    :func:`acvsdps.analysis.compare_generalization`, and why: ``(inconclusive, thin)`` with fewer than
    ``min_runs`` policies on a side; ``(supported, better)`` iff PoI > 0.5 and p < alpha; else not
    supported: ``not significantly`` (PoI > 0.5), ``worse`` (PoI < 0.5 and p < alpha: B significantly
    better), ``not better``."""
    if min(r["n_a"], r["n_b"]) < min_runs:
        return INCONCLUSIVE, "thin"
    if r["poi"] > 0.5 and r["p"] < alpha:
        return SUPPORTED, "better"
    if r["poi"] > 0.5:
        return NOT_SUPPORTED, "not significantly"
    if r["poi"] < 0.5 and r["p"] < alpha:
        return NOT_SUPPORTED, "worse"
    return NOT_SUPPORTED, "not better"


def generalization_sensitivity(study: Study, gen: pd.DataFrame, sc: pd.DataFrame, options: Options,
                               settings: Mapping[str, Mapping[str, Any]] | None = None) -> pd.DataFrame:  # fmt: skip
    """Every generalization variant of ``study`` (:class:`GenVariant`) in one loop: one row per
    variant, ``variant, a, b, column, learned_only`` and the numbers of
    :func:`acvsdps.analysis.compare_generalization` (NaN when a configuration is missing), ``verdict``
    and ``why`` (:func:`generalization_verdict`; ``missing`` when a configuration is).  ``learned_only``:
    the runs whose ``options.measure`` was observed; ``settings``: as :class:`Evidence`'s."""
    from acvsdps.analysis.policies import compare_generalization

    sc = sc[sc["n_episodes"] > 0]
    configs = configs_table(sc, settings)
    m = options.measure
    rows = []
    for v in study.generalization:
        la, want_a = resolve(configs, v.a, options.protocol, options.env)
        lb, want_b = resolve(configs, v.b, options.protocol, options.env)
        row: dict[str, Any] = {"variant": v.key, "a": la or want_a, "b": lb or want_b, "column": v.column, "learned_only": v.learned_only}
        if la is None or lb is None:
            rows.append({**row, "verdict": INCONCLUSIVE, "why": "missing"})
            continue
        a, b = sc[sc["label"] == la], sc[sc["label"] == lb]
        if v.learned_only:
            a, b = a[a[f"{m}_observed"].astype(bool)], b[b[f"{m}_observed"].astype(bool)]
        r = compare_generalization(gen, a, b, v.column, options.test)
        verdict, why = generalization_verdict(r, options.alpha, options.min_runs)
        rows.append({**row, **{k: x for k, x in r.items() if k != "column"}, "verdict": verdict, "why": why})
    cols = ["variant", "a", "b", "column", "learned_only", "n_a", "n_b", "median_a", "median_b", "mean_a", "mean_b",
            "full_a", "full_b", "poi", "p", "verdict", "why"]
    return pd.DataFrame(rows).reindex(columns=cols)
