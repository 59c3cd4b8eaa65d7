"""Evaluate a saved run (any checkpoint) on any task or goal: what `fbperl eval` calls."""

from __future__ import annotations

import logging
from pathlib import Path

import torch

from fbperl.errors import CheckpointError, FbperlError
from fbperl.rundir import EVAL_COLUMNS, MODEL_DIR

log = logging.getLogger("fbperl.eval")


def load_run_model(run_dir: Path, checkpoint: str | None = None, device: str = "cpu"):
    """The run's inference model: final (``model/``), ``best``, or the checkpoint of a step."""
    from fbperl.agents import make_agent
    from fbperl.train import checkpoint as ckpt
    from fbperl.train.rundirs import read_run

    info, cfg = read_run(run_dir)
    if checkpoint in (None, "final"):
        if (run_dir / MODEL_DIR).is_dir():
            return _load_saved(run_dir / MODEL_DIR, cfg, device), info, cfg
        checkpoint = None  # unfinished run: its latest checkpoint
    if checkpoint == "best":
        path = run_dir / ckpt.CHECKPOINT_DIR / ckpt.BEST
        if not path.is_file():
            raise CheckpointError(f"{run_dir}: no best checkpoint (no evaluation has run yet)")
    else:
        try:
            step = None if checkpoint is None else int(checkpoint)
        except ValueError:
            raise FbperlError(f"--checkpoint {checkpoint!r}: use a step number, 'best' or 'final'") from None
        path = ckpt.find_checkpoint(run_dir, step)
    from fbperl.envs import domain_spec

    spec = domain_spec(info["domain"])
    agent = make_agent(cfg, spec.obs_dim, spec.action_dim, discrete=spec.discrete, device=device,
                       domain=info["domain"])
    agent.load_state_dict(ckpt.load_checkpoint(path)["agent"])
    return agent.model.eval(), info, cfg


def _load_saved(directory: Path, cfg, device: str):
    from fbperl.agents.registry import AGENTS, _load_extra_agents

    _load_extra_agents()

    if AGENTS.get(cfg.agent_name).agent_class == "hilp":
        from fbperl.agents.hilp import HILPModel

        return HILPModel.load(directory, device=device)
    if AGENTS.get(cfg.agent_name).agent_class == "psm":
        from fbperl.agents.psm import PSMModel

        return PSMModel.load(directory, device=device)
    from fbperl.model import FBModel

    return FBModel.load(directory, device=device)


def evaluate_run(run_dir: Path, *, tasks=None, episodes: int = 10, checkpoint=None, seed: int = 0,
                 out: Path | None = None, video: bool = False, verify: bool = True):
    """Evaluate and write a CSV (step, task, kind, episode, return, success); returns (path, scores)."""
    from fbperl.data import Dataset
    from fbperl.envs import list_tasks
    from fbperl.evaluate import evaluate, goal_starts, is_goal_task, summarise
    from fbperl.rundir import atomic_write_bytes

    if episodes <= 0:
        raise FbperlError(f"--episodes {episodes}: must be positive")
    if video:  # before the evaluation, so a missing extra costs nothing and writes nothing
        from fbperl.errors import require

        require("imageio", "video", "writing videos")
        require("imageio_ffmpeg", "video", "writing MP4 videos")
    model, info, cfg = load_run_model(Path(run_dir), checkpoint)
    domain = info["domain"]
    dataset = Dataset.open(info["dataset_path"])  # first: opening it registers its reward-function tasks
    valid = list_tasks(domain)
    for task in tasks or []:
        if not is_goal_task(task) and task not in valid:
            from fbperl.errors import UnknownNameError

            raise UnknownNameError(f"task of {domain}", task, valid)
    if verify:  # z inference reads its rewards and states
        from fbperl.train.setup import verify_dataset

        verify_dataset(dataset, progress=True)
    if cfg.train.dataset_subset and cfg.train.dataset_subset <= len(dataset):
        dataset = dataset.subset(cfg.train.dataset_subset, seed=cfg.train.seed)  # the trainer's view of the data
    tasks, goals = run_eval_tasks(Path(run_dir), dataset, domain, tasks)
    with torch.no_grad():
        rollouts = evaluate(model, dataset, domain, tasks=tasks, episodes=episodes, seed=seed,
                            z_states=cfg.train.z_inference_states, goals=goals,
                            goal_starts=goal_starts(cfg.train.eval_goal_starts))
    label = checkpoint or "final"
    out = out or Path(run_dir) / "evaluations" / f"{label}_seed{seed}.csv"
    lines = [",".join(EVAL_COLUMNS)]
    step = info.get("steps_done", 0)
    for task, ro in rollouts.items():
        for r in ro.results:
            lines.append(",".join("" if v is None else str(v)
                                  for v in (step, task, r.kind, r.episode, r.ret, r.success, r.distance)))
    atomic_write_bytes(out, ("\n".join(lines) + "\n").encode())
    if video:
        from fbperl.video import write_task_videos

        write_task_videos(model, dataset, domain, list(rollouts), out.parent / f"{label}_videos", seed,
                          cfg.train.z_inference_states)
    return out, summarise(rollouts)


def run_eval_tasks(run_dir: Path, dataset, domain: str, tasks: list[str] | None) -> tuple[list[str], bool]:
    """(reward tasks and goals to evaluate, whether to add the maze goals) for ``fbperl eval``.

    By default what training evaluated: the dataset's relabelled tasks, plus the maze goals. A
    requested reward task the dataset has no rewards for is refused before any rollout, naming
    the tasks this run can be evaluated on.
    """
    from fbperl.errors import DatasetError
    from fbperl.evaluate import is_goal_task
    from fbperl.train.setup import eval_tasks_for, evaluates_goals

    if tasks is None:
        if not dataset.tasks and evaluates_goals(domain):
            return [], True  # nothing relabelled: the maze goals need no rewards
        return eval_tasks_for(dataset, domain), evaluates_goals(domain)
    missing = [task for task in tasks if not is_goal_task(task) and task not in dataset.tasks]
    if missing:
        relabelled = ", ".join(dataset.tasks) or "none"
        goals = " and the maze goals (goal:NAME, goal_anywhere:NAME)" if evaluates_goals(domain) else ""
        raise DatasetError(
            f"{run_dir}: no rewards for task {missing[0]!r} in its dataset {dataset.path}, so z cannot be "
            f"inferred; this run can be evaluated on its relabelled tasks ({relabelled}){goals}, or run "
            f"`fbperl data relabel {dataset.path} --task {missing[0]}` first")
    return list(tasks), False
