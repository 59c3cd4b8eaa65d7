"""`fbperl demo --quick`: the whole main job on a reduced budget, and its table's anchors."""

from __future__ import annotations

import re

import numpy as np

from fbperl.cli import main
from fbperl.data import Dataset
from fbperl.envs import list_tasks


def test_quick_demo_writes_table_and_plots_and_reuses_its_dataset(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--quick", "--out", str(out), "--no-progress"]) == 0
    printed = capsys.readouterr().out
    for name in ("demo_table.md", "learning_curve.png", "learning_curve.pdf", "trajectories.png", "trajectories.pdf"):
        assert (out / name).stat().st_size > 0, name
    rows = [line for line in (out / "demo_table.md").read_text().splitlines() if line.startswith("| reach_")]
    assert [row.split("|")[1].strip() for row in rows] == list_tasks("point_mass_maze")
    assert "map-aware controller return" in printed and "goals (12 in 4 rooms)" in printed
    for row in rows:
        cells = [c.strip() for c in row.split("|")[1:-1]]
        agent, random_return, controller = float(cells[1].split("±")[0]), float(cells[2]), float(cells[3])
        distance, random_distance = map(float, re.match(r"([\d.]+) \(([\d.]+)\)", cells[4]).groups())
        assert controller > 500 and controller > random_return and 0 <= agent <= 1000
        assert 0 <= distance < 0.8 and 0 <= random_distance < 0.8
    data_dir = next((out / "data").iterdir())
    data = Dataset.open(data_dir)
    assert data.meta["collection"]["start"] == "anywhere" and len(data) == 2_000
    xy = np.asarray(data.observation)[:, :2]
    assert len({(bool(x > 0), bool(y > 0)) for x, y in xy}) == 4  # every room is in the data
    stamp = (data_dir / "meta.json").stat().st_mtime_ns
    assert main(["demo", "--quick", "--out", str(out), "--no-progress", "--steps", "30"]) == 0
    assert (data_dir / "meta.json").stat().st_mtime_ns == stamp  # the second run reused the dataset
