"""Statistics of every group, both variants: the numbers every table, plot and CSV is drawn from.

For a group with score matrix X (runs × tasks): per task m, mean_n X[n, m], std, IQM and 95% CIs;
for the domain, rliable's aggregate mean and IQM over all of X (see ``stats.summarise_matrix``). Goal
success (maze): the same aggregates over the (runs × goals) matrix of final success rates, in percent.
Against a baseline (``--baseline``): every other group's probability of improvement over the baseline's
group of the same setting, P(X > Y) per task and over tasks (see ``stats.improvement_probabilities``).
"""

from __future__ import annotations

import itertools
import sys
from dataclasses import dataclass, field

from tqdm import tqdm

from fbperl.report.collect import ReportInputError
from fbperl.report.groups import GOAL_KINDS, VARIANTS, RunGroup
from fbperl.report.reference import AVERAGE_TASK, PER_DATASET_TABLES, ThesisLookup, thesis_size_class
from fbperl.report.sorting import arm_sort_key
from fbperl.report.stats import DEFAULT_REPS, Improvement, ScoreStats, improvement_probabilities, summarise_matrix


@dataclass
class GroupResult:
    """A group and its statistics: ``task_stats[variant][task]``, ``domain_stats[variant]`` and
    ``goal_stats[prefix]`` (final success rate in percent over runs × goals of one kind, where evaluated)."""

    group: RunGroup
    task_stats: dict[str, dict[str, ScoreStats]]
    domain_stats: dict[str, ScoreStats]
    goal_stats: dict[str, ScoreStats] = field(default_factory=dict)

    @property
    def key(self):
        return self.group.key

    @property
    def arm(self) -> tuple[str, str]:
        """(agent, net): what a table column stands for."""
        return (self.group.key.agent, self.group.key.net)


def summarise_groups(
    groups: list[RunGroup], reps: int = DEFAULT_REPS, seed: int = 0, progress: bool = False
) -> list[GroupResult]:
    """Run the rliable bootstrap for every group and variant (one bootstrap per group and variant)."""
    results = []
    bar = tqdm(groups, desc=f"bootstrap ({reps} reps)", unit="group", disable=not progress, file=sys.stderr)
    for index, group in enumerate(bar):
        task_stats, domain_stats = {}, {}
        for offset, variant in enumerate(VARIANTS):
            per_task, domain = summarise_matrix(group.score_matrix(variant), reps=reps, seed=seed + 2 * index + offset)
            task_stats[variant] = dict(zip(group.tasks, per_task))
            domain_stats[variant] = domain
        goal_stats = {}
        for offset, prefix in enumerate(GOAL_KINDS):
            if group.goals(prefix):
                _, goal_stats[prefix] = summarise_matrix(100.0 * group.goal_success_matrix(prefix), reps=reps,
                                                         seed=seed + 2 * len(groups) + 2 * index + offset)
        results.append(GroupResult(group, task_stats, domain_stats, goal_stats))
    return results


@dataclass
class ImprovementResult:
    """P(group > baseline) on the tasks both evaluated: ``task_probs[variant][task]``, ``domain[variant]``."""

    result: GroupResult
    baseline: GroupResult
    tasks: list[str]
    task_probs: dict[str, dict[str, Improvement]]
    domain: dict[str, Improvement]


def improvements_over(
    results: list[GroupResult], baseline: str, reps: int = DEFAULT_REPS, seed: int = 0
) -> list[ImprovementResult]:
    """Each group's probability of improvement over the baseline's group of its setting (both variants).

    ``baseline`` names an agent column as the tables do (``fb:base [demo]``), or its agent (``fb:base``),
    or the agent without its sweep variant (``fb``); settings without it are left out. An error when no
    setting has it, or when it names several columns of one setting.
    """
    if not any(baseline in _arm_names(r) for r in results):
        known = ", ".join(sorted({arm_label(*r.arm) for r in results}))
        raise ReportInputError(f"--baseline {baseline!r} names no agent column of these runs; they have: {known}")
    found = []
    draws = itertools.count(seed)  # one bootstrap seed per comparison and variant
    for setting in sorted({r.key.setting for r in results}):
        chosen = [r for r in results if r.key.setting == setting]
        matches = sorted((r for r in chosen if baseline in _arm_names(r)), key=lambda r: arm_sort_key(r.arm))
        if len(matches) > 1:
            raise ReportInputError(f"--baseline {baseline!r} is ambiguous: it names "
                                   f"{', '.join(arm_label(*r.arm) for r in matches)}; give one of these")
        if not matches:
            continue
        base = matches[0]
        for result in (r for r in chosen if r is not base):
            tasks = [t for t in result.group.tasks if t in base.group.tasks]
            if not tasks:
                continue
            task_probs, domain = {}, {}
            for variant in VARIANTS:
                x = result.group.score_matrix(variant)[:, [result.group.tasks.index(t) for t in tasks]]
                y = base.group.score_matrix(variant)[:, [base.group.tasks.index(t) for t in tasks]]
                per_task, domain[variant] = improvement_probabilities(x, y, reps=reps, seed=next(draws))
                task_probs[variant] = dict(zip(tasks, per_task))
            found.append(ImprovementResult(result, base, tasks, task_probs, domain))
    return found


def _arm_names(result: GroupResult) -> set[str]:
    agent, net = result.arm
    return {arm_label(agent, net), agent, agent.split(":")[0]}


def arm_label(agent: str, net: str) -> str:
    """Column label: the agent, plus the net preset when it is not the default ``thesis``."""
    return agent if net == "thesis" else f"{agent} [{net}]"


def summary_records(results: list[GroupResult], lookup: ThesisLookup) -> list[dict]:
    """Long-format rows (group × variant × task, plus 'all tasks') with every statistic and the thesis match,
    then the group's goal success per kind of goal (level ``goals``, final, in percent)."""
    records = []
    for result in results:
        for variant in VARIANTS:
            rows = [(t, "task", s) for t, s in result.task_stats[variant].items()]
            rows.append(("all tasks", "domain", result.domain_stats[variant]))
            for task, level, stats in rows:
                records.append({**_group_fields(result), "task": task, "level": level, "variant": variant,
                                **_stats_fields(result, stats),
                                **_thesis_match(result, task if level == "task" else AVERAGE_TASK, stats, lookup)})
        for prefix, stats in result.goal_stats.items():
            records.append({**_group_fields(result), "task": f"{GOAL_KINDS[prefix]} (success %)", "level": "goals",
                            "variant": "final", **_stats_fields(result, stats)})
    return records


def _group_fields(result: GroupResult) -> dict:
    key = result.key
    return {"agent": key.agent, "net": key.net, "domain": key.domain, "dataset": key.dataset,
            "dataset_names": " ".join(sorted({r.dataset_name for r in result.group.runs})),
            "transitions": key.transitions}


def _stats_fields(result: GroupResult, stats: ScoreStats) -> dict:
    return {"n_runs": stats.n_runs, "seeds": " ".join(map(str, result.group.seeds)),
            "partial_included": result.group.partial_included,
            "mean": stats.mean, "std": stats.std, "mean_ci_low": stats.mean_ci.low,
            "mean_ci_high": stats.mean_ci.high, "iqm": stats.iqm, "iqm_ci_low": stats.iqm_ci.low,
            "iqm_ci_high": stats.iqm_ci.high}


def _thesis_match(result: GroupResult, task: str, stats: ScoreStats, lookup: ThesisLookup) -> dict:
    """The per-dataset thesis cell of a row and ours − thesis (by IQM where the thesis printed one)."""
    key = result.key
    size = thesis_size_class(key.transitions)
    entry = lookup.cell(lookup.first_table(PER_DATASET_TABLES, key.dataset, size), key.dataset, size,
                        key.domain, task, key.agent)
    if entry is None:
        return {"thesis_table": None, "thesis_value": None, "thesis_std": None, "thesis_statistic": None,
                "diff_vs_thesis": None}
    ours = stats.iqm if entry.compares_to_iqm else stats.mean
    if task == AVERAGE_TASK and lookup.averaged_tasks(entry) != {(key.domain, t) for t in result.group.tasks}:
        ours = None  # the thesis averaged other tasks: nothing to compare
    return {"thesis_table": entry.table, "thesis_value": entry.mean, "thesis_std": entry.std,
            "thesis_statistic": entry.statistic, "diff_vs_thesis": None if ours is None else ours - entry.mean}
