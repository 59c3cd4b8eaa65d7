"""`fbperl train` and `fbperl eval`."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

EXIT_DIVERGED = 3


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "train",
        help="train an agent on an offline dataset (or --resume a run)",
        description="Train an agent. Config: agent preset -> --config YAML -> key=value.",
    )
    p.add_argument("--agent", help="agent name (see `fbperl agents`)")
    p.add_argument("--data", help="dataset folder (fbperl data collect / import-exorl)")
    p.add_argument("--out", help="run folder to create")
    p.add_argument("--config", help="YAML file of config keys")
    p.add_argument("--resume", metavar="RUN", help="continue this run from its latest checkpoint")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out folder")
    p.add_argument("--wandb", metavar="PROJECT", nargs="?", const="fbperl", help="also log to Weights & Biases")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--no-verify",
        action="store_true",
        help="do not re-hash the dataset's arrays against meta.json before training (recorded in run.json)",
    )
    p.add_argument("overrides", nargs="*", metavar="key=value", help="config overrides, e.g. steps=1000 net=small")
    p.set_defaults(func=run_train)

    e = subparsers.add_parser("eval", help="zero-shot evaluation of a trained run")
    e.add_argument("run", help="run folder")
    e.add_argument(
        "--tasks",
        nargs="+",
        help="tasks (reward-based), goal:NAME (maze goal from the top-left start) or goal_anywhere:NAME (from a "
        "random free position); default: what training evaluated (the dataset's relabelled tasks, plus the maze goals)",
    )
    e.add_argument("--episodes", type=int, default=10, help="episodes per reward task (default 10)")
    e.add_argument(
        "--goal-episodes",
        type=int,
        default=None,
        help="episodes per goal (default: the run's eval_goal_episodes; 0: the domain's, OGBench's 50)",
    )
    e.add_argument(
        "--checkpoint",
        default=None,
        help="STEP, 'best' (highest return), 'best-val' (lowest validation loss), 'best-rank' (highest held-out "
        "temporal_rank; neither uses a reward) or "
        "'final' (default: final model)",
    )
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--out", help="CSV to write (default RUN/evaluations/<checkpoint>_seed<seed>.csv)")
    e.add_argument(
        "--video", action="store_true", help="also write an MP4 per task (needs a GL backend + fbperl[video])"
    )
    e.add_argument("--no-verify", action="store_true", help="do not re-hash the dataset against meta.json first")
    e.set_defaults(func=run_eval)


def run_train(args: argparse.Namespace) -> int:
    from fbperl.agents import resolve_config
    from fbperl.errors import ConfigError, DivergenceError
    from fbperl.train import resume, train

    try:
        if args.resume:
            if args.agent or args.data or args.out or args.config or args.overrides:
                raise ConfigError("--resume RUN takes no other arguments: the run folder holds its config")
            result = resume(
                args.resume, progress=not args.no_progress, wandb_project=args.wandb, verify=not args.no_verify
            )
        else:
            missing = [
                flag
                for flag, value in (("--agent", args.agent), ("--data", args.data), ("--out", args.out))
                if not value
            ]
            if missing:
                raise ConfigError(f"train needs {', '.join(missing)} (or --resume RUN)")
            if not Path(args.data).exists():
                raise ConfigError(f"dataset {args.data} does not exist")
            from fbperl.data.dataset import read_meta

            domain = read_meta(Path(args.data))["domain"]
            cfg = resolve_config(args.agent, args.config, args.overrides, domain=domain)
            result = train(
                cfg,
                args.data,
                args.out,
                overwrite=args.overwrite,
                progress=not args.no_progress,
                wandb_project=args.wandb,
                verify=not args.no_verify,
            )
    except DivergenceError as exc:
        print(f"fbperl: diverged: {exc}", file=sys.stderr)
        return EXIT_DIVERGED
    _print_scores(f"finished {result.steps_done} updates in {result.out_dir}", result.final_scores)
    return 0


def _print_scores(header: str, scores: dict[str, float], fits: dict[str, float] | None = None) -> None:
    """One line per task: its mean return and, with ``fits``, its reward fit (R^2 of r on the learnt features)."""
    import math

    print(header)
    if scores:
        width = max(len(t) for t in scores)
        for task, score in scores.items():
            fit = (fits or {}).get(task)
            note = (
                ""
                if fit is None
                else "  reward fit R^2 " + ("n/a (constant reward)" if math.isnan(fit) else f"{fit:.3f}")
            )
            print(f"  {task:<{width}}  {score:8.1f}{note}")


def run_eval(args: argparse.Namespace) -> int:
    import contextlib

    from fbperl.evaluate import evaluate_run
    from fbperl.locks import folder_lock

    run, out = Path(args.run), Path(args.out) if args.out else None
    # its CSV (and videos) go into the run folder unless --out is elsewhere: then it is one of the run's writers
    writes_into_run = out is None or out.absolute().resolve().is_relative_to(run.absolute().resolve())
    hint = "wait for it to finish, or write the evaluation outside the run folder with --out FILE"
    with folder_lock(run, "run", hint) if writes_into_run else contextlib.nullcontext():
        path, scores, fits = evaluate_run(
            run,
            tasks=args.tasks,
            episodes=args.episodes,
            checkpoint=args.checkpoint,
            seed=args.seed,
            out=out,
            video=args.video,
            verify=not args.no_verify,
            goal_episodes=args.goal_episodes,
        )
    _print_scores(f"wrote {path}", scores, fits)
    return 0
