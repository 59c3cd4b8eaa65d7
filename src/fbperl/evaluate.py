"""Zero-shot evaluation: infer z for a task or goal, then roll the policy out, all episodes batched;
and :func:`evaluate_run`, what ``fbperl eval`` calls on a saved run.

All ``episodes`` of a task run at once in a :class:`~fbperl.envs.VectorEnv` and every step is one
batched forward pass of the policy. A task's z is inferred from a fixed, seeded set of labelled
dataset states (SPEC section 7), so the same checkpoint and seed always give the same returns.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from fbperl import rundir
from fbperl.data import Dataset
from fbperl.envs import VectorEnv, list_tasks
from fbperl.errors import DatasetError, FbperlError, UnknownNameError, require
from fbperl.rundir import GOAL_ANYWHERE_PREFIX, GOAL_PREFIX, is_goal_task  # noqa: F401  (re-exported)

GOAL_EVAL_TASK = "reach_top_left"  # any maze task: goal episodes score by distance, not by its reward
GOAL_STARTS = {"default": GOAL_PREFIX, "anywhere": GOAL_ANYWHERE_PREFIX}


def goal_starts(setting: str) -> tuple[str, ...]:
    """The ``eval_goal_starts`` config value -> the start distributions of the goal evaluation."""
    return ("default", "anywhere") if setting == "both" else (setting,)


@dataclass
class EpisodeResult:
    task: str
    kind: str  # "reward", "goal" (from the task's start) or "goal_anywhere" (from a random free position)
    episode: int
    ret: float
    success: float | None = None  # goal episodes: 1 if the final state is within the goal radius
    distance: float | None = None  # maze: final distance from the task's target or the goal


@dataclass
class Rollout:
    """Per-episode returns plus the (episodes, T + 1, obs_dim) trajectories when recorded."""

    results: list[EpisodeResult]
    trajectories: np.ndarray | None = None
    rewards: np.ndarray | None = None  # (episodes, T)
    extra: dict = field(default_factory=dict)


def labelled_indices(dataset: Dataset, n_states: int, seed: int) -> np.ndarray:
    """The fixed set of dataset rows used for reward inference (same for every task and step)."""
    rng = np.random.default_rng(seed + 10_007)
    n = len(dataset)
    if n_states >= n:
        return np.arange(n)
    return np.sort(rng.choice(n, size=n_states, replace=False))


def reward_task_z(model, dataset: Dataset, task: str, rows: np.ndarray) -> torch.Tensor:
    """z_R from the labelled rows: the reward of transition i is r(s'_i), paired with B(s'_i)."""
    next_obs = dataset.gather("next_observation", rows)
    obs = dataset.gather("observation", rows)
    rewards = np.asarray(dataset.reward(task)[rows], dtype=np.float32)
    return model.infer_z_from_rewards(next_obs, rewards, obs=obs)


@torch.no_grad()
def rollout(model, domain: str, task: str, episodes: int, seed: int, *, z: torch.Tensor | None = None,
            goal_obs: np.ndarray | None = None, workers: int = 0, record: bool = False,
            max_steps: int | None = None, start: str = "default") -> Rollout:
    """Run ``episodes`` episodes in parallel with z fixed (reward task) or inferred from a goal.

    ``start``: ``default`` (the task's own reset) or a start distribution of
    :mod:`fbperl.envs.starts` (``anywhere``: at rest at a seeded uniform free position).
    """
    from fbperl.envs.starts import start_sampler

    is_goal = goal_obs is not None
    kind = ("goal" if start == "default" else f"goal_{start}") if is_goal else "reward"
    env_task = GOAL_EVAL_TASK if is_goal and domain == "point_mass_maze" else task
    device = model.device
    sampler = start_sampler(domain, start)
    with VectorEnv(domain, env_task, num_envs=episodes, seed=seed, num_workers=workers) as envs:
        obs = envs.reset()
        if sampler is not None:
            rng = np.random.default_rng(seed + 20_011)
            obs = envs.place(np.stack([sampler(rng) for _ in range(episodes)]))
        horizon = max_steps or _episode_length(domain)
        z_batch = None if z is None else z.to(device).expand(episodes, -1)
        state_dependent = is_goal and getattr(model, "goal_z_depends_on_state", False)
        if is_goal:
            goal_t = torch.as_tensor(np.asarray(goal_obs, np.float32), device=device).expand(episodes, -1)
            if not state_dependent:
                z_batch = model.infer_z_from_goal(goal_t)
        returns = np.zeros(episodes)
        trajectory = [obs.copy()] if record else None
        step_rewards = []
        for _ in range(horizon):
            obs_t = torch.as_tensor(obs, device=device)
            z_step = model.infer_z_from_goal(goal_t, obs=obs_t) if state_dependent else z_batch
            action = model.act(obs_t, z_step).cpu().numpy()
            obs, reward, done = envs.step(action)
            if is_goal:
                reward = goal_reward(obs, goal_obs)
            returns += reward
            step_rewards.append(np.asarray(reward, dtype=np.float32))
            if record:
                trajectory.append(obs.copy())
            if np.all(done):
                break
    success, distance = None, [None] * episodes
    if domain == "point_mass_maze":
        from fbperl.envs.maze import REACH_TARGETS, goal_distance, goal_success

        target = goal_obs[:2] if is_goal else REACH_TARGETS.get(task)
        if target is not None:
            distance = [float(d) for d in np.atleast_1d(goal_distance(obs, target))]
        if is_goal:
            success = [float(goal_success(o, target)) for o in obs]
    results = [EpisodeResult(task, kind, i, float(returns[i]), None if success is None else success[i], distance[i])
               for i in range(episodes)]
    traj = np.stack(trajectory, 1) if record else None
    return Rollout(results, traj, np.stack(step_rewards, 1) if record else None)


def _episode_length(domain: str) -> int:
    from fbperl.envs import domain_spec

    return domain_spec(domain).episode_length


def goal_reward(obs: np.ndarray, goal_obs: np.ndarray) -> np.ndarray:
    """Goal-reaching reward: the maze's ``near`` term at the goal (1 within the radius, 0.1 at twice it)."""
    from dm_control.utils.rewards import tolerance

    from fbperl.envs.maze import TARGET_RADIUS, goal_distance

    distance = np.asarray(goal_distance(obs, goal_obs[:2]))
    return tolerance(distance, bounds=(0, TARGET_RADIUS), margin=TARGET_RADIUS)


def evaluate(model, dataset: Dataset, domain: str, *, tasks: list[str] | None = None, episodes: int = 10,
             seed: int = 0, z_states: int = 10_000, goals: bool | None = None, workers: int = 0,
             record: bool = False, goal_starts: tuple[str, ...] = ("default", "anywhere")) -> dict[str, Rollout]:
    """Zero-shot evaluation on reward tasks (z from labelled states) and, on the maze, on goals.

    Maze goals run from each start of ``goal_starts``: ``default`` gives the ``goal:NAME`` entries
    (from the task's top-left start), ``anywhere`` the ``goal_anywhere:NAME`` ones (from rest at a
    uniform free position). Asking for ``goal:NAME`` or ``goal_anywhere:NAME`` in ``tasks`` runs that one.
    """
    tasks = list(tasks) if tasks is not None else list_tasks(domain)
    was_training = getattr(model, "training", False)
    if was_training:
        model.eval()  # once for the whole evaluation: no dropout, no per-step mode switching
    try:
        return _evaluate_tasks(model, dataset, domain, tasks, episodes, seed, z_states, goals, workers, record,
                               goal_starts)
    finally:
        if was_training:
            model.train()


def _evaluate_tasks(model, dataset, domain, tasks, episodes, seed, z_states, goals, workers, record, goal_starts):
    rows = labelled_indices(dataset, z_states, seed)
    out: dict[str, Rollout] = {}
    for i, task in enumerate(tasks):
        if is_goal_task(task):
            continue
        z = reward_task_z(model, dataset, task, rows)
        out[task] = rollout(model, domain, task, episodes, seed=seed * 1000 + i, z=z, workers=workers, record=record)
    if goals is None:
        goals = domain == "point_mass_maze" and tasks == list_tasks(domain)
    asked = [(start, t[len(prefix):]) for t in tasks for start, prefix in GOAL_STARTS.items() if t.startswith(prefix)]
    if goals and not asked:
        from fbperl.envs.maze import GOALS

        asked = [(start, name) for start in goal_starts for name in GOALS]
    if asked:
        from fbperl.envs.maze import GOALS, goal_observation

        for start, name in asked:
            if name not in GOALS:
                from fbperl.errors import UnknownNameError

                raise UnknownNameError("maze goal", name, GOALS)
            j = list(GOALS).index(name) + (0 if start == "default" else 100)
            task = GOAL_STARTS[start] + name
            out[task] = rollout(model, domain, task, max(1, episodes // 2), seed=seed * 1000 + 500 + j,
                                goal_obs=goal_observation(GOALS[name]), workers=workers, record=record, start=start)
    return out


def summarise(rollouts: dict[str, Rollout]) -> dict[str, float]:
    """Task -> mean return over its episodes."""
    return {task: float(np.mean([r.ret for r in ro.results])) for task, ro in rollouts.items()}


def evaluate_run(run_dir: Path, *, tasks=None, episodes: int = 10, checkpoint=None, seed: int = 0,
                 out: Path | None = None, video: bool = False, verify: bool = True):
    """Evaluate and write a CSV (step, task, kind, episode, return, success); returns (path, scores)."""
    from fbperl.agents import load_run_model

    if episodes <= 0:
        raise FbperlError(f"--episodes {episodes}: must be positive")
    if video:  # before the evaluation, so a missing extra costs nothing and writes nothing
        require("imageio", "video", "writing videos")
        require("imageio_ffmpeg", "video", "writing MP4 videos")
    model, info, cfg = load_run_model(Path(run_dir), checkpoint)
    domain = info["domain"]
    dataset = Dataset.open(info["dataset_path"])  # first: opening it registers its reward-function tasks
    valid = list_tasks(domain)
    for task in tasks or []:
        if not is_goal_task(task) and task not in valid:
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
    out = out or rundir.evaluation_csv(run_dir, label, seed)
    rundir.write_eval_csv(out, rundir.eval_rows(info.get("steps_done", 0), rollouts))
    if video:
        from fbperl.video import write_task_videos

        rows = labelled_indices(dataset, cfg.train.z_inference_states, seed)
        task_z = {task: reward_task_z(model, dataset, task, rows) for task in rollouts if not is_goal_task(task)}
        write_task_videos(model, domain, task_z, out.parent / f"{label}_videos", seed)
    return out, summarise(rollouts)


def run_eval_tasks(run_dir: Path, dataset, domain: str, tasks: list[str] | None) -> tuple[list[str], bool]:
    """(reward tasks and goals to evaluate, whether to add the maze goals) for ``fbperl eval``.

    By default what training evaluated: the dataset's relabelled tasks, plus the maze goals. A
    requested reward task the dataset has no rewards for is refused before any rollout, naming
    the tasks this run can be evaluated on.
    """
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
