"""Analysis of a runs folder, in layers (no torch), in rliable's order:

1. :mod:`.episodes` - configurations (columns, labels, order) and which episodes are used;
2. :mod:`.curves` - per-run curves on a common grid of interactions, aggregates with bootstrap bands;
3. :mod:`.complexity` - censored sample complexity (first success, "stays"), Kaplan-Meier, and the
   one pairwise comparison (probability of improvement, Mann-Whitney U, common horizon); :mod:`.ladder`
   - a factor ladder of configurations on those (medians, their ratios to the endpoints, rung over rung);
4. :mod:`.outcomes` - what each run ended as, its stability, the run that stands for a configuration.

:mod:`.options` holds the one options object (:class:`Options`, the :class:`StayRule` among it),
:mod:`.format` the one set of formatters, :mod:`.policies` the final policies (Fig. 1, claim 6),
:mod:`.runs` the reading of a runs folder.  :func:`compute` runs the layers once and returns
:class:`Results`, which :mod:`acvsdps.report.plots` draws and :mod:`acvsdps.report.render` renders; a paper's
grid, figures and claims are a study (:mod:`acvsdps.studies`).

Every function takes the tidy per-episode table of :func:`acvsdps.run.logs.read_runs` (one row per
episode) or a table derived from it and returns a new table; nothing is modified in place.  Every
statistic is defined in ``docs/analysis.md``; every bootstrap takes a seed.  The names below are the
layers' public names, importable from here.
"""

from __future__ import annotations

from acvsdps.analysis.complexity import (
                                         KM,
                                         KMCurve,
                                         Pair,
                                         at_horizon,
                                         censored_values,
                                         compare_configs,
                                         compare_pair,
                                         compare_values,
                                         horizon_sides,
                                         kaplan_meier,
                                         km_curves,
                                         km_median_ci,
                                         km_quantile,
                                         mann_whitney_p,
                                         probability_of_improvement,
                                         sample_complexity,
                                         sample_complexity_table,
                                         stay_index,
)
from acvsdps.analysis.curves import STAT_FUNCS, aggregate_curves, bootstrap_ci, interaction_grid, pooled_curve, run_curves, statistic
from acvsdps.analysis.episodes import (
                                         CONFIG_KEYS,
                                         FREE_SETTINGS,
                                         OTHER_COLORS,
                                         RUN_KEYS,
                                         Config,
                                         cfg_names,
                                         cfg_settings,
                                         config_color,
                                         config_label,
                                         config_order,
                                         configs_table,
                                         default_settings,
                                         meta_label,
                                         ordered_episodes,
                                         ordered_labels,
                                         resolve,
                                         row_settings,
                                         run_table,
                                         select_episodes,
                                         settings_match,
                                         size_params,
                                         with_labels,
)
from acvsdps.analysis.format import FORMATTER, format_count
from acvsdps.analysis.ladder import Ladder, Ratio, Step, factor_ladder, median_ratio
from acvsdps.analysis.options import (
                                         EPISODE_DESCRIPTIONS,
                                         EPISODE_VIEWS,
                                         MEASURES,
                                         METRICS,
                                         STAT_NAMES,
                                         STATS,
                                         STAY_FIELDS,
                                         TEST_LONG,
                                         TEST_NAMES,
                                         TEST_SHORT,
                                         TESTS,
                                         VIEWS,
                                         AnalysisError,
                                         Options,
                                         StayRule,
                                         check_episodes,
                                         check_measure,
                                         check_stat,
                                         check_test,
)
from acvsdps.analysis.outcomes import (
                                         COLLAPSED,
                                         NEVER,
                                         OUTCOMES,
                                         REACHED,
                                         STAYED,
                                         STUCK,
                                         learned_runs,
                                         outcome_counts,
                                         outcome_labels,
                                         representative_seed,
                                         stability,
)
from acvsdps.analysis.policies import GEN_MEASURES, PolicyView, compare_generalization, generalization_values, policy_map, policy_trajectory, policy_view
from acvsdps.analysis.power import Power, resampling_power
from acvsdps.analysis.runs import Runs, load_runs, metas_table, wall_time_table
from acvsdps.analysis.sequential import Sequential, sequential_decisions, sequential_test
from acvsdps.envs.mountaincar import GOAL_POSITION, MAX_STEPS
