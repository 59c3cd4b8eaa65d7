"""Relabelling throughput: one process vs a pool of worker processes, measured in one run.

    python benchmarks/relabel.py [--quick] [--domain walker] [--task walk] [--transitions 40000] [--workers N]

Collects a random dataset of the domain (not timed), then computes the task's reward column
twice — in this process, and over ``--workers`` spawned processes (default: all CPUs) — and
prints states/s of each and their ratio. Pool start-up (spawning, importing MuJoCo) is inside
the timed region: it is what a user waits for. The columns must be identical. ``--quick``: 10,000
transitions (pool start-up then weighs more, so the ratio is a lower bound).
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from fbperl.data import Dataset
from fbperl.data.relabel import compute_rewards


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--domain", default="walker")
    parser.add_argument("--task", default="walk")
    parser.add_argument("--quick", action="store_true", help="10,000 transitions")
    parser.add_argument("--transitions", type=int, default=None, help="default 40,000 (10,000 with --quick)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = parser.parse_args()
    args.transitions = args.transitions or (10_000 if args.quick else 40_000)

    from fbperl.data.collect import collect  # imports torch: kept out of the workers' imports

    folder = Path(tempfile.mkdtemp(prefix="fbperl-relabel-bench-"))
    try:
        path = collect(args.domain, "random", args.transitions, folder / "ds", progress=False)
        dataset = Dataset.open(path)
        start = time.perf_counter()
        single = compute_rewards(dataset, [args.task], workers=1, progress=False)[args.task]
        single_rate = len(dataset) / (time.perf_counter() - start)
        start = time.perf_counter()
        pooled = compute_rewards(dataset, [args.task], workers=args.workers, progress=False)[args.task]
        pool_rate = len(dataset) / (time.perf_counter() - start)
        assert np.array_equal(single, pooled), "pooled rewards differ from the single-process ones"
        print(f"{args.domain}/{args.task}, {len(dataset):,} states, {os.cpu_count()} CPUs")
        print(f"one process:          {single_rate:,.0f} states/s")
        print(f"pool of {args.workers} processes:   {pool_rate:,.0f} states/s")
        print(f"ratio pool / one:     {pool_rate / single_rate:.2f}x")
    finally:
        shutil.rmtree(folder)


if __name__ == "__main__":
    main()
