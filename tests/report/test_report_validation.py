"""The report's validation table (issue 53): Spearman ρ(−validation loss, return) over the evaluation steps, the
return at the best-val, best and final steps, the return lost by choosing by validation loss, final / best, and the
group's means with their CIs, on run folders written by hand."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
from scipy.stats import spearmanr

from fbperl.report import build_report
from fbperl.report.collect import ReportInputError, load_runs
from fbperl.report.groups import group_runs
from fbperl.report.render import to_latex
from fbperl.report.summary import summarise_groups
from fbperl.report.validation_table import MEASURES, RETURN, spearman, validation_tables
from fbperl.rundir import EVAL_COLUMNS, GOAL_PREFIX, VALIDATION_COLUMNS

STEPS = (1000, 2000, 3000, 4000, 5000)
TASKS = ("reach_top_left", "reach_top_right")
GOALS = ("goal:a", "goal:b")
FROM_START = MEASURES[GOAL_PREFIX]
# a run whose lowest loss (step 3000) is not its best return (step 4000): −loss ranks 1 2 5 4 3, returns 1 3 2 5 4
UNEVEN = dict(returns=[100, 300, 200, 500, 400], losses=[5.0, 4.0, 1.0, 2.0, 3.0])


def write_run(root, name, seed, returns, losses=None, success=None, steps=STEPS, ranks=None):
    """A finished maze run: ``returns[i]`` the mean over TASKS at ``steps[i]`` (top-left +50, top-right −50),
    ``success[i]`` each goal's success rate there (4 episodes a goal), ``losses[i]`` validation.csv's ``loss``
    (no validation.csv without them), ``ranks[i]`` its ``temporal_rank``."""
    run = root / name
    run.mkdir(parents=True)
    (run / "run.json").write_text(
        json.dumps(
            {
                "agent": "hilp",
                "domain": "point_mass_maze",
                "dataset": "maze_rnd",
                "dataset_path": None,
                "dataset_checksum": "abc",
                "dataset_transitions": 100_000,
                "net": "demo",
                "seed": seed,
                "steps_total": steps[-1],
                "steps_done": steps[-1],
                "status": "finished",
                "validation_episodes": [3, 7] if losses else [],
                "validation_transitions": 200 if losses else 0,
            }
        )
    )
    (run / "config.yaml").write_text("agent_name: hilp\nnet: demo\n")
    with open(run / "eval.csv", "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(EVAL_COLUMNS)
        for i, step in enumerate(steps):
            for task, offset in zip(TASKS, (50.0, -50.0)):
                writer.writerow([step, task, "reward", 0, returns[i] + offset, "", ""])
            for goal in GOALS if success else ():
                for episode in range(4):
                    hit = float(episode < round(4 * success[i]))
                    writer.writerow([step, goal, "goal", episode, hit, hit, ""])
    if losses:
        with open(run / "validation.csv", "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(VALIDATION_COLUMNS)
            for step, loss in zip(steps, losses):
                writer.writerows([[step, "loss", repr(loss)], [step, "phi_loss", repr(2 * loss)]])
            for step, rank in zip(steps, ranks or ()):
                writer.writerow([step, "temporal_rank", repr(rank)])
    return run


def tables_of(root, reps=200):
    groups, _ = group_runs(load_runs([root]))
    return validation_tables(summarise_groups(groups, reps=20), reps=reps)


def records(table, level, measure=RETURN, seed=None):
    return [
        r
        for r in table.records
        if r["level"] == level and r["measure"] == measure and (seed is None or r["seed"] == seed)
    ]


def test_spearman_is_exact_and_best_val_is_the_lowest_loss_step(tmp_path):
    # −loss ranks 1 2 5 4 3, return ranks 1 3 2 5 4: Σd² = 12, ρ = 1 − 6·12 / (5·24) = 0.4
    write_run(
        tmp_path,
        "s0",
        0,
        **UNEVEN,
        success=[0, 0.25, 0.5, 0.5, 1.0],
    )
    (table,) = tables_of(tmp_path)
    assert table.name == "validation_point_mass_maze_rnd_100k"
    (run,) = records(table, "run")
    assert run["spearman"] == pytest.approx(0.4, abs=1e-12)
    assert (run["evaluations"], run["best_val_step"], run["best_step"], run["final_step"]) == (5, 3000, 4000, 5000)
    assert (run["at_best_val"], run["best"], run["final"]) == (200.0, 500.0, 400.0)
    assert run["lost"] == 300.0 and run["lost_pct"] == pytest.approx(60.0)
    assert run["final_over_best"] == pytest.approx(0.8)
    # success: ranks 1 2 3.5 3.5 5 (a tie) against 1 2 5 4 3: ρ = 6.5 / √(10 · 9.5)
    (goals,) = records(table, "run", FROM_START)
    assert goals["spearman"] == pytest.approx(6.5 / math.sqrt(95), abs=1e-12)
    assert goals["spearman"] == pytest.approx(spearmanr([-5, -4, -1, -2, -3], [0, 25, 50, 50, 100]).statistic)
    assert (goals["best_val_step"], goals["at_best_val"]) == (3000, 50.0)
    assert (goals["best_step"], goals["best"]) == (5000, 100.0)
    assert (goals["lost"], goals["lost_pct"], goals["final_over_best"]) == (50.0, 50.0, 1.0)
    seed_row = next(row for row in table.rows if row[1] == "0" and row[2] == RETURN)
    assert seed_row == [
        "hilp [demo]",
        "0",
        RETURN,
        "5",
        "0.40",
        "3000",
        "200.0",
        "4000",
        "500.0",
        "400.0",
        "300.0",
        "60.0",
        "0.80",
        "—",  # no temporal_rank rows: no best-rank selection
        "—",
        "—",
        "—",
    ]


def test_the_group_row_is_the_mean_over_seeds_with_its_bootstrap_interval(tmp_path):
    write_run(tmp_path, "s0", 0, **UNEVEN)
    write_run(tmp_path, "s1", 1, returns=[100, 200, 300, 400, 500], losses=[5.0, 4.0, 3.0, 2.0, 1.0])  # ρ = 1, lost 0
    write_run(tmp_path, "s2", 2, returns=[100, 200, 300, 400, 500])  # no validation rows: left out
    (table,) = tables_of(tmp_path)
    assert sorted(r["seed"] for r in records(table, "run")) == [0, 1]
    (group,) = records(table, "group")
    assert group["n_runs"] == 2
    assert group["spearman"] == pytest.approx(0.7) and group["lost"] == 150.0 and group["lost_pct"] == 30.0
    assert group["final_over_best"] == pytest.approx(0.9) and group["at_best_val"] == 350.0
    # a percentile bootstrap of the mean of two seeds reaches both seeds' values at its 2.5% and 97.5% points
    assert (group["lost_ci_low"], group["lost_ci_high"]) == (0.0, 300.0)
    assert (group["final_over_best_ci_low"], group["final_over_best_ci_high"]) == pytest.approx((0.8, 1.0))
    mean_row = next(row for row in table.rows if row[1] == "mean (n=2)")
    assert mean_row[4] == "0.70 [0.40, 1.00]" and mean_row[10] == "150.0 [0.0, 300.0]"
    assert any("1 run(s) of these groups have no validation rows" in note for note in table.notes)
    assert "ρ(−val loss, measure)" in table.columns[4] and "> 0 means a lower loss" in table.notes[0]


def test_ties_pick_the_earliest_step_and_few_steps_give_no_correlation(tmp_path):
    write_run(tmp_path, "s0", 0, returns=[300, 300], losses=[2.0, 2.0], steps=(1000, 2000))
    (table,) = tables_of(tmp_path)
    (run,) = records(table, "run")
    assert (run["best_val_step"], run["best_step"], run["evaluations"]) == (1000, 1000, 2)
    assert math.isnan(run["spearman"]) and run["lost"] == 0.0
    assert table.rows[0][4] == "—"
    assert math.isnan(spearman([1, 2, 3], [5, 5, 5])) and spearman([1, 2, 3], [3, 2, 1]) == pytest.approx(-1.0)


def test_a_best_that_is_not_positive_has_no_ratio(tmp_path):
    write_run(tmp_path, "s0", 0, returns=[-300, -100, -200], losses=[3.0, 1.0, 2.0], steps=(1, 2, 3))
    (table,) = tables_of(tmp_path)
    (run,) = records(table, "run")
    assert (run["at_best_val"], run["best"], run["lost"]) == (-100.0, -100.0, 0.0)
    assert math.isnan(run["lost_pct"]) and math.isnan(run["final_over_best"])


def test_no_table_without_validation_rows(tmp_path):
    write_run(tmp_path, "s0", 0, returns=[100, 300, 200, 500, 400], success=[0, 0.25, 0.5, 0.5, 1.0])
    assert tables_of(tmp_path) == []


def test_the_report_writes_the_table_and_its_section(tmp_path):
    write_run(tmp_path / "runs", "s0", 0, **UNEVEN)
    write_run(tmp_path / "runs", "s1", 1, returns=[100, 200, 300, 400, 500], losses=[5.0, 4.0, 3.0, 2.0, 1.0])
    result = build_report([tmp_path / "runs"], tmp_path / "report", bootstrap_reps=50)
    stem = tmp_path / "report" / "tables" / "validation_point_mass_maze_rnd_100k"
    for suffix in (".md", ".tex", ".csv"):
        assert stem.with_suffix(suffix).is_file()
    assert stem.with_suffix(".tex").read_text().isascii() and r"$\rho$" in stem.with_suffix(".tex").read_text()
    with open(stem.with_suffix(".csv")) as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["level"], r["seed"], r["lost"]) for r in rows] == [
        ("run", "0", "300.0"),
        ("run", "1", "0.0"),
        ("group", "", "150.0"),
    ]
    page = (tmp_path / "report" / "REPORT.md").read_text()
    assert "A checkpoint chosen without rewards" in page and "| 0.40 | 3000 | 200.0 | 4000 |" in page
    assert "`tables/validation_*`" in page and result.results
    without = tmp_path / "plain"
    write_run(without, "s0", 0, returns=[100, 300, 200, 500, 400])
    build_report([without], tmp_path / "report2", bootstrap_reps=20)
    assert not list((tmp_path / "report2" / "tables").glob("validation_*"))
    assert "A checkpoint chosen without rewards" not in (tmp_path / "report2" / "REPORT.md").read_text()


def test_a_corrupt_validation_csv_is_a_one_line_report_error(tmp_path):
    run = write_run(tmp_path, "s0", 0, **UNEVEN)
    (run / "validation.csv").write_text("step,metric,value\n1000,loss,not-a-number\n")
    with pytest.raises(ReportInputError, match=r"corrupt .*validation\.csv line 2: expected step,metric,value"):
        load_runs([tmp_path])


def test_latex_of_the_table_has_no_unicode_left(tmp_path):
    write_run(
        tmp_path,
        "s0",
        0,
        **UNEVEN,
        success=[0, 0.25, 0.5, 0.5, 1.0],
    )
    (table,) = tables_of(tmp_path)
    assert to_latex(table).isascii()
    assert np.isfinite([r["spearman"] for r in table.records]).all()


def test_best_rank_is_the_highest_temporal_rank_step_beside_best_val(tmp_path):
    # T ranks 2 5 4 3 1 against returns 1 3 2 5 4: Σd² = 1 + 4 + 4 + 4 + 9 = 22, ρ_T = 1 − 6·22 / 120 = −0.1
    write_run(
        tmp_path,
        "s0",
        0,
        **UNEVEN,
        ranks=[0.2, 0.9, 0.5, 0.4, 0.1],
    )
    write_run(
        tmp_path, "s1", 1, returns=[100, 200, 300, 400, 500], losses=[5.0, 4.0, 3.0, 2.0, 1.0], ranks=[0.1] * 4 + [0.3]
    )
    (table,) = tables_of(tmp_path)
    first, second = records(table, "run", seed=0)[0], records(table, "run", seed=1)[0]
    assert first["rank_spearman"] == pytest.approx(-0.1, abs=1e-12)
    assert (first["best_rank_step"], first["at_best_rank"]) == (2000, 300.0)
    assert first["rank_lost_pct"] == pytest.approx(40.0) and first["lost_pct"] == pytest.approx(60.0)
    assert (second["best_rank_step"], second["rank_lost_pct"]) == (5000, 0.0)
    (group,) = records(table, "group")
    assert group["rank_lost_pct"] == pytest.approx(20.0) and group["at_best_rank"] == pytest.approx(400.0)
    row = next(row for row in table.rows if row[1] == "0" and row[2] == RETURN)
    assert row[-4:] == ["-0.10", "2000", "300.0", "40.0"]
    assert table.columns[-4] == "Spearman ρ(temporal rank, measure)"


def test_a_run_missing_a_temporal_rank_step_gets_no_best_rank(tmp_path):
    write_run(tmp_path, "s0", 0, **UNEVEN, ranks=[0.2] * 4)
    (table,) = tables_of(tmp_path)
    (run,) = records(table, "run")
    assert run["best_rank_step"] is None and math.isnan(run["rank_lost_pct"])
