"""The held-out protocol's table: each recipe's final checkpoint against its best evaluation and against the
checkpoints chosen without rewards, per dataset, with 95 % CIs over model seeds.

    fbperl sweep docs/studies/held-out-maze-data/sweep.yaml --local --max-concurrent 2 --out runs/held_out
    python docs/studies/held-out-maze-data/protocol_table.py runs/held_out

A run's score at an evaluation is the mean over the four reach tasks of the mean return (out of 1000). Per run:
*final* = the score at the last evaluation, *best* = the highest score over its evaluations (chosen with
rewards), *best-val* = the score at the evaluation of lowest held-out validation loss, *best-rank* = at the
highest held-out temporal rank (runs that logged it), *normalised* (FB) = at the lowest held-out
``fb_off_diag / fb_diag**2`` (the measure loss's residual term over its diagonal term squared: unchanged when
F.B is rescaled, unlike the loss). Only runs that finished every evaluation count. The CIs are the report's:
rliable's 95 % percentile bootstrap over seeds (fbperl.report.stats.summarise_matrix).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd

from fbperl.report.stats import summarise_matrix

KEEP = 0.8  # the bar: the final checkpoint keeps >= 80 % of the run's best evaluation
RECIPES = {"hilp": "maze-cpu-hilp", "fb": "maze-cpu-tiles"}
DATASETS = ["startroom_hold50", "rest_hold40", "waypoint_noise05", "waypoint_noise2_startroom"]
SELECTORS = {"final": "final", "best-val": "best-val", "best-rank": "best-rank", "normalised": "scale-free loss"}


def run_scores(run_dir: Path) -> dict | None:
    """{final, best, best-val, best-rank, normalised, steps} of one finished run; None if it is unfinished."""
    info = json.loads((run_dir / "run.json").read_text())
    if info.get("status") != "finished" or not (run_dir / "validation.csv").exists():
        return None
    evals = pd.read_csv(run_dir / "eval.csv")
    score = evals[evals["kind"] == "reward"].groupby("step")["return"].mean()
    valid = pd.read_csv(run_dir / "validation.csv").pivot(index="step", columns="metric", values="value")
    valid = valid.loc[valid.index.isin(score.index)]
    out = {"final": score.iloc[-1], "best": score.max(), "best_step": int(score.idxmax()), "steps": len(score)}
    out["best-val"] = score.loc[valid["loss"].idxmin()]
    if "temporal_rank" in valid:
        out["best-rank"] = score.loc[valid["temporal_rank"].idxmax()]
    if "fb_off_diag" in valid:
        out["normalised"] = score.loc[(valid["fb_off_diag"] / valid["fb_diag"] ** 2).idxmin()]
    return out


def collect(root: Path) -> pd.DataFrame:
    rows = []
    for agent in RECIPES:
        for dataset in DATASETS:
            for seed_dir in sorted((root / agent / "point_mass_maze" / dataset / "full").glob("seed*")):
                scores = run_scores(seed_dir)
                if scores is not None:
                    rows.append({"agent": agent, "dataset": dataset, "seed": int(seed_dir.name[4:]), **scores})
    return pd.DataFrame(rows)


def mean_ci(values) -> str:
    values = np.asarray(values, dtype=float)
    if len(values) < 2:
        return f"{values.mean():.1f} (one seed)"
    _, stats = summarise_matrix(values[:, None])
    return f"{stats.mean:.1f} [{stats.mean_ci.low:.1f}, {stats.mean_ci.high:.1f}]"


def protocol_table(frame: pd.DataFrame) -> str:
    lines = [
        "| recipe | dataset | seeds | final | best | best-val | final / best, per seed | final keeps ≥ 80 % |",
        "|---|---|---|---:|---:|---:|---|---|",
    ]
    for (agent, dataset), group in frame.groupby(["agent", "dataset"], sort=False):
        ratios = group["final"] / group["best"]
        held = int((ratios >= KEEP).sum())
        lines.append(
            f"| `{RECIPES[agent]}` ({agent}) | `{dataset}` | {', '.join(map(str, group['seed']))} "
            f"| {mean_ci(group['final'])} | {mean_ci(group['best'])} | {mean_ci(group['best-val'])} "
            f"| {' · '.join(f'{r:.2f}' for r in ratios)} | {held} of {len(group)} |"
        )
    return "\n".join(lines)


def selector_table(frame: pd.DataFrame) -> str:
    """Per agent and reward-free choice: the mean share of the best score it loses, over the runs it covers."""
    lines = [
        "| recipe | choice (no rewards) | runs | mean % of the best lost | runs losing > 20 % |",
        "|---|---|---:|---:|---:|",
    ]
    for agent, group in frame.groupby("agent", sort=False):
        for selector, label in SELECTORS.items():
            if selector not in group or group[selector].isna().all():
                continue
            chosen = group.dropna(subset=[selector])
            lost = 100 * (chosen["best"] - chosen[selector]) / chosen["best"]
            lines.append(
                f"| `{RECIPES[agent]}` ({agent}) | {label} | {len(chosen)} | {lost.mean():.0f} "
                f"| {int((lost > 100 * (1 - KEEP)).sum())} |"
            )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("root", type=Path, help="the sweep's --out folder (runs/held_out)")
    frame = collect(parser.parse_args().root)
    if frame.empty:
        raise SystemExit("no finished runs with validation.csv under that folder")
    print(protocol_table(frame))
    print()
    print(selector_table(frame))


if __name__ == "__main__":
    main()
