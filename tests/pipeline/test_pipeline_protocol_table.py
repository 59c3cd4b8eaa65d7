"""docs/studies/held-out-maze-data/protocol_table.py: final, best and the reward-free choices of each run, read
from hand-set eval.csv / validation.csv, and the share of the best each choice loses."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

SCRIPT = Path(__file__).resolve().parents[2] / "docs" / "studies" / "held-out-maze-data" / "protocol_table.py"
TASKS = ["reach_top_left", "reach_top_right", "reach_bottom_left", "reach_bottom_right"]


def _fake_run(root: Path, agent: str, dataset: str, seed: int, scores: dict, valid: dict, status="finished") -> None:
    """A run whose mean reach return at each step is scores[step] (every task scores it), with the validation
    metrics valid[metric][step]."""
    run = root / agent / "point_mass_maze" / dataset / "full" / f"seed{seed}"
    run.mkdir(parents=True)
    (run / "run.json").write_text(json.dumps({"status": status}))
    rows = [
        {"step": step, "task": task, "kind": "reward", "episode": e, "return": score + (1 if e else -1)}
        for step, score in scores.items()
        for task in TASKS
        for e in range(2)
    ]
    pd.DataFrame(rows).to_csv(run / "eval.csv", index=False)
    rows = [
        {"step": step, "metric": metric, "value": value} for metric, by in valid.items() for step, value in by.items()
    ]
    pd.DataFrame(rows).to_csv(run / "validation.csv", index=False)


def _load():
    sys.path.insert(0, str(SCRIPT.parent))
    try:
        import protocol_table
    finally:
        sys.path.pop(0)
    return protocol_table


def test_each_choice_reads_its_own_step(tmp_path):
    scores = {4000: 400.0, 8000: 100.0, 12000: 300.0}
    valid = {
        "loss": {4000: 5.0, 8000: -1.0, 12000: 2.0},  # lowest at 8k
        "temporal_rank": {4000: 0.1, 8000: 0.2, 12000: 0.9},  # highest at 12k
        "fb_off_diag": {4000: 1.0, 8000: 8.0, 12000: 9.0},
        "fb_diag": {4000: -1.0, 8000: -2.0, 12000: -3.0},  # off / diag^2: 1, 2, 1 -> earliest lowest, 4k
    }
    _fake_run(tmp_path, "fb", "rest_hold40", 0, scores, valid)
    out = _load().run_scores(tmp_path / "fb" / "point_mass_maze" / "rest_hold40" / "full" / "seed0")
    assert out["final"] == pytest.approx(300.0) and out["best"] == pytest.approx(400.0)
    assert out["best_step"] == 4000 and out["steps"] == 3
    assert out["best-val"] == pytest.approx(100.0)
    assert out["best-rank"] == pytest.approx(300.0)
    assert out["normalised"] == pytest.approx(400.0)


def test_unfinished_runs_and_missing_metrics(tmp_path):
    table = _load()
    _fake_run(tmp_path, "hilp", "startroom_hold50", 1, {6000: 1.0}, {"loss": {6000: 0.0}}, status="running")
    assert table.run_scores(tmp_path / "hilp" / "point_mass_maze" / "startroom_hold50" / "full" / "seed1") is None
    _fake_run(tmp_path, "hilp", "startroom_hold50", 0, {6000: 200.0, 12000: 150.0}, {"loss": {6000: 1.0, 12000: 0.5}})
    out = table.run_scores(tmp_path / "hilp" / "point_mass_maze" / "startroom_hold50" / "full" / "seed0")
    assert "best-rank" not in out and "normalised" not in out  # an agent that logs neither
    assert out["best-val"] == pytest.approx(150.0)


def test_tables_from_the_command_line(tmp_path):
    loss = {"loss": {4000: 0.0, 8000: 1.0}}
    _fake_run(tmp_path, "fb", "waypoint_noise05", 0, {4000: 500.0, 8000: 100.0}, loss)  # final 0.20 of best
    _fake_run(tmp_path, "fb", "waypoint_noise05", 1, {4000: 100.0, 8000: 500.0}, loss)  # final is the best
    _fake_run(tmp_path, "fb", "waypoint_noise05", 2, {4000: 400.0, 8000: 360.0}, loss)  # 0.90
    done = subprocess.run([sys.executable, str(SCRIPT), str(tmp_path)], capture_output=True, text=True, check=True)
    lines = done.stdout.splitlines()
    row = next(line for line in lines if "`waypoint_noise05`" in line)
    cells = [cell.strip() for cell in row.strip("|").split("|")]
    assert cells[2] == "0, 1, 2"
    assert cells[3].startswith("320.0 [")  # final: (100 + 500 + 360) / 3
    assert cells[4].startswith("466.7 [")  # best: (500 + 500 + 400) / 3
    assert cells[5].startswith("333.3 [")  # best-val at 4k: (500 + 100 + 400) / 3
    assert cells[6] == "0.20 · 1.00 · 0.90" and cells[7] == "2 of 3"
    final = next(line for line in lines if line.startswith("| `maze-cpu-tiles` (fb) | final |"))
    # lost: 80 %, 0 %, 10 % -> mean 30, one run over 20 %
    assert [cell.strip() for cell in final.strip("|").split("|")][2:] == ["3", "30", "1"]
    best_val = next(line for line in lines if line.startswith("| `maze-cpu-tiles` (fb) | best-val |"))
    assert [cell.strip() for cell in best_val.strip("|").split("|")][2:] == ["3", "27", "1"]  # 0, 80, 0 % lost


def test_no_runs_is_an_error(tmp_path):
    done = subprocess.run([sys.executable, str(SCRIPT), str(tmp_path)], capture_output=True, text=True)
    assert done.returncode != 0 and "no finished runs" in done.stderr
