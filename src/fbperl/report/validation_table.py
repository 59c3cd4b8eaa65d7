"""A checkpoint chosen without rewards: how a run's held-out validation loss tracks its return, what choosing the
checkpoint by it costs, and the final checkpoint beside the best evaluation.

For a run with validation rows (validation.csv's ``loss`` L(t), the agent's own training loss on held-out
episodes at every evaluation step) and a measure m(t) at the evaluation steps it shares with them — the return
R(t) = (1/M) Σ_m score(task_m, t), the mean over the group's reward tasks, and separately, per kind of goal, the
success S(t) = 100 · (1/G) Σ_g success(g, t):

    ρ            = Spearman(−L, m) over those steps    (> 0: a lower validation loss goes with a higher measure)
    t_val        = argmin_t L(t)                        the step of best-val.pt (earliest on ties, as training keeps it)
    t_best       = argmax_t m(t)                        the best evaluation, which needs the rewards (earliest on ties)
    t_final      = max_t t
    lost         = m(t_best) − m(t_val) ≥ 0,  lost % = 100 · lost / m(t_best)
    final / best = m(t_final) / m(t_best)               (issue 53's protocol asks for ≥ 0.8)

and, where validation.csv also has ``temporal_rank`` T(t) (the acting model's mean Spearman correlation between
its goal value and the offset on held-out ladders, :mod:`fbperl.train.validation`; higher is better), the same
selection by it: ρ_T = Spearman(T, m), t_rank = argmax_t T(t), lost % (best-rank) = 100 · (m(t_best) −
m(t_rank)) / m(t_best).

Per group (agent × domain × dataset × size × net): the mean of each over seeds with a 95% percentile CI from
rliable's bootstrap over seeds (``stats.mean_curve_band``, the report's CI of a mean over runs). Runs without
validation rows are left out; with none, no table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.stats import rankdata

from fbperl.report.collect import Run, transitions_label
from fbperl.report.groups import GOAL_KINDS
from fbperl.report.render import Table, fmt, fmt_interval
from fbperl.report.sorting import arm_sort_key
from fbperl.report.stats import DEFAULT_REPS, mean_curve_band
from fbperl.report.summary import GroupResult, arm_label
from fbperl.rundir import GOAL_ANYWHERE_PREFIX, GOAL_PREFIX, TEMPORAL_RANK, VALIDATION_TOTAL

RETURN = "return"
MEASURES = {GOAL_PREFIX: "success % from the task's start", GOAL_ANYWHERE_PREFIX: "success % from random starts"}
MIN_CORRELATION_STEPS = 3  # with two steps a rank correlation is ±1 whatever the losses
STATISTICS = (
    "spearman",
    "at_best_val",
    "best",
    "final",
    "lost",
    "lost_pct",
    "final_over_best",
    "rank_spearman",
    "at_best_rank",
    "rank_lost_pct",
)
RHO_COLUMN = "Spearman ρ(−val loss, measure)"
RANK_RHO_COLUMN = "Spearman ρ(temporal rank, measure)"
DIGITS = {"spearman": 2, "final_over_best": 2, "rank_spearman": 2}  # decimals printed; every other one gets one


@dataclass(frozen=True)
class Selection:
    """One run and one measure: the rank correlation of −validation loss with it, and it at three steps."""

    measure: str
    evaluations: int  # steps with both a validation loss and the measure
    spearman: float  # NaN below MIN_CORRELATION_STEPS steps or when either series is constant
    best_val_step: int
    at_best_val: float
    best_step: int
    best: float
    final_step: int
    final: float
    rank_spearman: float = math.nan  # the same against temporal_rank (NaN: the run logged none)
    best_rank_step: int | None = None  # argmax of temporal_rank
    at_best_rank: float = math.nan

    @property
    def lost(self) -> float:
        return self.best - self.at_best_val

    @property
    def lost_pct(self) -> float:
        return 100.0 * self.lost / self.best if self.best > 0 else math.nan

    @property
    def rank_lost_pct(self) -> float:
        return 100.0 * (self.best - self.at_best_rank) / self.best if self.best > 0 else math.nan

    @property
    def final_over_best(self) -> float:
        return self.final / self.best if self.best > 0 else math.nan

    def value(self, statistic: str) -> float:
        return float(getattr(self, statistic))


def spearman(x, y) -> float:
    """Pearson correlation of the average ranks of x and y (Spearman's ρ, ties ranked by their mean rank); NaN
    below MIN_CORRELATION_STEPS points or when either is constant."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if x.size < MIN_CORRELATION_STEPS or np.all(x == x[0]) or np.all(y == y[0]):
        return math.nan
    return float(np.corrcoef(rankdata(x), rankdata(y))[0, 1])


def return_curve(run: Run, tasks: list[str]) -> dict[int, float]:
    """step -> mean over ``tasks`` of the run's score, at the steps every task was evaluated."""
    if not tasks:
        return {}
    steps = set.intersection(*(set(run.scores.get(t, {})) for t in tasks))
    return {s: math.fsum(run.scores[t][s] for t in tasks) / len(tasks) for s in sorted(steps)}


def success_curve(run: Run, goals: list[str]) -> dict[int, float]:
    """step -> success in % averaged over ``goals``, at the steps every goal was evaluated."""
    if not goals:
        return {}
    steps = set.intersection(*(set(run.success.get(g, {})) for g in goals))
    return {s: 100.0 * math.fsum(run.success[g][s] for g in goals) / len(goals) for s in sorted(steps)}


def select(
    curve: dict[int, float], losses: dict[int, float], measure: str, ranks: dict[int, float] | None = None
) -> Selection | None:
    """The Selection of one measure curve against the validation losses (finite ones) at the steps both have,
    and against ``ranks`` (temporal_rank) where it has every one of those steps; None when they share no step."""
    steps = sorted(s for s in set(curve) & set(losses) if math.isfinite(losses[s]))
    if not steps:
        return None
    values = [curve[s] for s in steps]
    best_val = min(steps, key=lambda s: losses[s])  # min/max keep the first of equal values: the earliest step
    best = max(steps, key=lambda s: curve[s])
    by_rank = {}
    if ranks and all(s in ranks and math.isfinite(ranks[s]) for s in steps):
        best_rank = max(steps, key=lambda s: ranks[s])
        by_rank = dict(
            rank_spearman=spearman([ranks[s] for s in steps], values),
            best_rank_step=best_rank,
            at_best_rank=curve[best_rank],
        )
    return Selection(
        measure,
        len(steps),
        spearman([-losses[s] for s in steps], values),
        best_val,
        curve[best_val],
        best,
        curve[best],
        steps[-1],
        curve[steps[-1]],
        **by_rank,
    )


def run_selections(result: GroupResult) -> list[tuple[Run, list[Selection]]]:
    """Per run of the group with validation rows: its return's Selection (where the group has reward tasks) and
    one per kind of goal every run evaluated."""
    goal_kinds = [p for p in GOAL_KINDS if result.group.goals(p)]
    found = []
    for run in result.group.runs:
        losses = run.validation.get(VALIDATION_TOTAL)
        if not losses:
            continue
        curves = [(RETURN, return_curve(run, result.group.tasks))]
        curves += [(MEASURES[p], success_curve(run, result.group.goals(p))) for p in goal_kinds]
        ranks = run.validation.get(TEMPORAL_RANK)
        chosen = [s for s in (select(curve, losses, name, ranks) for name, curve in curves if curve) if s is not None]
        if chosen:
            found.append((run, chosen))
    return found


def group_summary(selections: list[Selection], reps: int, seed: int) -> dict[str, tuple[float, float, float]]:
    """statistic -> (mean over the runs where it is defined, 95% CI low, high)."""
    matrix = np.array([[s.value(k) for k in STATISTICS] for s in selections], dtype=float)
    mean, band = mean_curve_band(matrix, reps=reps, seed=seed)
    return {k: (float(mean[i]), float(band[0, i]), float(band[1, i])) for i, k in enumerate(STATISTICS)}


def validation_tables(results: list[GroupResult], reps: int = DEFAULT_REPS, seed: int = 0) -> list[Table]:
    """One table per setting that has a run with validation rows: per agent, a row per seed and measure and the
    group's mean with its 95% CI."""
    by_setting: dict[tuple, list[tuple[GroupResult, list]]] = {}
    for result in sorted(results, key=lambda r: (r.key.setting, arm_sort_key(r.arm))):
        chosen = run_selections(result)
        if chosen:
            by_setting.setdefault(result.key.setting, []).append((result, chosen))
    return [
        _table(setting, groups, reps, seed + 97 * index)
        for index, (setting, groups) in enumerate(sorted(by_setting.items()))
    ]


def _table(setting: tuple[str, str, int], groups: list, reps: int, seed: int) -> Table:
    domain, dataset, transitions = setting
    size = transitions_label(transitions)
    table = Table(
        name=f"validation_{domain}_{dataset}_{size}",
        title=f"{domain} · {dataset} · {size}: the checkpoint chosen by validation loss (best-val) beside the best "
        "evaluation and the final one",
        columns=[
            "Agent",
            "Seed",
            "Measure",
            "Evals",
            RHO_COLUMN,
            "Best-val step",
            "At best-val",
            "Best step",
            "Best",
            "Final",
            "Lost (best − best-val)",
            "Lost % of best",
            "Final / best",
            RANK_RHO_COLUMN,
            "Best-rank step",
            "At best-rank",
            "Lost % of best (best-rank)",
        ],
        rows=[],
        label_columns=3,
    )
    skipped = 0
    for block, (result, chosen) in enumerate(groups):
        skipped += len(result.group.runs) - len(chosen)
        table.rule_before.add(len(table.rows))
        measures = list(dict.fromkeys(s.measure for _, selections in chosen for s in selections))
        for offset, measure in enumerate(measures):
            rows = sorted(
                ((run, s) for run, selections in chosen for s in selections if s.measure == measure),
                key=lambda pair: pair[0].seed,
            )
            _add_measure(table, result, measure, rows, reps, seed + 7 * block + offset, named=offset == 0)
    table.notes = [
        f"Per run and measure, over the evaluation steps that have both: {RHO_COLUMN} is Spearman's rank correlation "
        "of minus the validation loss (validation.csv `loss`, the agent's own training loss on its held-out "
        "episodes) with the measure, so > 0 means a lower loss goes with a higher measure (— below "
        f"{MIN_CORRELATION_STEPS} steps or for a constant series). Best-val = the step of lowest validation loss "
        "(best-val.pt, chosen without rewards); best = the step of the highest measure (chosen with them); final = "
        "the last evaluated step; earliest step on ties. The last four columns choose by validation.csv "
        "`temporal_rank` instead (the acting model's Spearman correlation between its goal value and the step "
        "offset on held-out ladders; highest = best-rank, no reward used); — for runs that logged none.",
        "Measures: return = mean over the group's reward tasks of the step's mean return; success % = goal episodes "
        "that reach the goal, averaged over the goals of one kind. Lost % and final / best are — where the best is "
        "not positive.",
        "mean rows: mean over seeds with a 95% percentile bootstrap CI over seeds (rliable); a statistic that is — "
        "for a seed is averaged over the others.",
    ]
    if skipped:
        table.notes.append(
            f"{skipped} run(s) of these groups have no validation rows (trained without "
            "`validation_episodes`) and are left out."
        )
    return table


def _add_measure(
    table: Table,
    result: GroupResult,
    measure: str,
    rows: list[tuple[Run, Selection]],
    reps: int,
    seed: int,
    named: bool,
) -> None:
    """A row per seed of one group and measure, then the group's mean [95% CI] row."""
    for index, (run, s) in enumerate(rows):
        table.rows.append(
            [
                arm_label(*result.arm) if named and index == 0 else "",
                str(run.seed),
                measure,
                str(s.evaluations),
                fmt(s.spearman, 2),
                str(s.best_val_step),
                fmt(s.at_best_val),
                str(s.best_step),
                fmt(s.best),
                fmt(s.final),
                fmt(s.lost),
                fmt(s.lost_pct),
                fmt(s.final_over_best, 2),
                fmt(s.rank_spearman, 2),
                "—" if s.best_rank_step is None else str(s.best_rank_step),
                fmt(s.at_best_rank),
                fmt(s.rank_lost_pct),
            ]
        )
        table.records.append(
            {
                **_identity(result, measure),
                "level": "run",
                "seed": run.seed,
                "evaluations": s.evaluations,
                "best_val_step": s.best_val_step,
                "best_step": s.best_step,
                "final_step": s.final_step,
                "best_rank_step": s.best_rank_step,
                **{k: s.value(k) for k in STATISTICS},
            }
        )
    summary = group_summary([s for _, s in rows], reps, seed)

    def cell(statistic: str) -> str:
        mean, low, high = summary[statistic]
        digits = DIGITS.get(statistic, 1)
        return "—" if math.isnan(mean) else f"{fmt(mean, digits)} {fmt_interval(low, high, digits)}"

    table.rows.append(
        [
            "",
            f"mean (n={len(rows)})",
            measure,
            "",
            cell("spearman"),
            "",
            cell("at_best_val"),
            "",
            cell("best"),
            cell("final"),
            cell("lost"),
            cell("lost_pct"),
            cell("final_over_best"),
            cell("rank_spearman"),
            "",
            cell("at_best_rank"),
            cell("rank_lost_pct"),
        ]
    )
    table.records.append(
        {
            **_identity(result, measure),
            "level": "group",
            "seed": None,
            "n_runs": len(rows),
            **{f"{k}{part}": summary[k][i] for k in STATISTICS for i, part in enumerate(("", "_ci_low", "_ci_high"))},
        }
    )


def _identity(result: GroupResult, measure: str) -> dict:
    key = result.key
    return {
        "domain": key.domain,
        "dataset": key.dataset,
        "transitions": key.transitions,
        "agent": arm_label(*result.arm),
        "measure": measure,
    }
