"""`fbperl demo`: collect -> train -> zero-shot table + plots on the point-mass maze, on the CPU."""

from __future__ import annotations

import argparse
import time
from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser("demo", help="small maze dataset, short CPU training, zero-shot table + plots")
    p.add_argument(
        "--out", default="fbperl-demo", help="output folder (default ./fbperl-demo; a rerun reuses its dataset)"
    )
    p.add_argument("--quick", action="store_true", help="a 1-minute smoke version (tiny data, few updates)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--steps",
        type=int,
        help="gradient updates (default 24000 for hilp, 16000 for the FB family; evaluated at half and at the end)",
    )
    p.add_argument("--transitions", type=int, help="dataset size (default 100000)")
    p.add_argument(
        "--data",
        choices=["waypoint", "random"],
        default="waypoint",
        help="waypoint (default): the map-aware controller to random goals, action noise 1.0, each action "
        "held 20 steps; random: uniform random actions held 25 steps (no map used; compared in "
        "docs/studies/maze-cpu-recipe)",
    )
    p.add_argument(
        "--agent",
        help="agent to train (default hilp; fb trains on FB's recipe maze-cpu-tiles, as does any "
        "agent without its own; fbperl-light scores higher than fb on it but takes ~24 minutes)",
    )
    p.add_argument(
        "--recipe",
        help="shipped recipe or YAML file to train on (default: the agent's measured recipe, "
        "maze-cpu-hilp for hilp, maze-cpu-tiles for the FB family; e.g. maze-cpu with "
        "--agent fb --steps 10000, the one-step recipe that keeps the start room)",
    )
    p.add_argument("--no-progress", action="store_true")
    p.add_argument(
        "overrides", nargs="*", metavar="key=value", help="config overrides on top of the recipe (e.g. batch_size=256)"
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import dataclasses

    from fbperl.demo import DATASETS, QUICK, DemoSettings, format_table, run_demo

    settings = QUICK if args.quick else DemoSettings()
    collector, options = DATASETS[args.data]
    changes = {"seed": args.seed, "collector": collector, "collector_options": dict(options)}
    if args.steps:
        changes.update(steps=args.steps, eval_every=None)  # evaluated at half the updates and at the end
    if args.transitions:
        changes["transitions"] = args.transitions
    if args.agent:
        changes["agent"] = args.agent
    if args.recipe:
        changes["recipe"] = args.recipe
    if args.overrides:
        changes["extra_overrides"] = [*settings.extra_overrides, *args.overrides]
    settings = dataclasses.replace(settings, **changes)
    started = time.time()
    result = run_demo(Path(args.out), settings, progress=not args.no_progress)
    print(format_table(result.table, settings.agent, settings.recipe_name()))
    print(f"\nwrote {', '.join(str(f) for f in result.files if f.suffix != '.pdf')} in {time.time() - started:.0f} s")
    print(
        f"next: fbperl report {result.out_dir / 'run'} --out {result.out_dir / 'report'}"
        f"   |   fbperl serve {result.out_dir / 'run'}"
    )
    return 0
