"""`fbperl demo`: the whole method on a laptop CPU in minutes.

collect a point-mass-maze dataset (D4RL maze2d-style: a map-aware controller driving to uniformly drawn goals,
its actions drowned in Gaussian noise of std 1.0 and each noisy action held 20 steps, from rest anywhere; the
agent sees neither the goals nor any reward; ``--data random``: uniform random actions held 25 steps)
-> relabel the four reach tasks -> train HILP on its measured CPU recipe (``maze-cpu-hilp``: ``net=demo``,
normalised inputs, phi's goals from the future of each transition's episode, a 200-step horizon
(discount 0.995), reach rewards read as latent goals, 24k updates; docs/studies/maze-cpu-recipe) ->
zero-shot evaluation on the reach tasks and the 12 maze goals (from the top-left start and from
random starts), against a uniform random policy and a map-aware controller -> a table, a learning
curve and pictures of the trajectories. ``--agent fb`` trains FB on its own recipe (``maze-cpu-tiles``: B on
the maze's position, F and the actor also on a tile coding of it, one F head on exact 20-step held-action
transitions, 16k updates); FB-PERL-light (``--agent fbperl-light``) scores higher than FB on that recipe but takes ~24
minutes. docs/studies/maze-cpu-recipe holds the measurements behind every setting.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from fbperl.rundir import EVAL_CSV, MODEL_DIR

log = logging.getLogger("fbperl.demo")
DOMAIN = "point_mass_maze"
# Each agent's measured demo recipe (src/fbperl/configs/NAME.yaml) and its updates; agents not listed train on FB's.
RECIPES = {"hilp": "maze-cpu-hilp"}
FB_RECIPE = "maze-cpu-tiles"
# HILP: 24k updates keep the far rooms in every seed where 16k reach them in one seed of three, and still fit the
# demo's 15 minutes on two cores with the half-way evaluation beside training; FB's tile recipe was measured at 16k
# (docs/studies/maze-cpu-recipe)
STEPS = {"hilp": 24_000}
FB_STEPS = 16_000


# What the held-out protocol measured of each demo recipe (docs/studies/held-out-maze-data: the recipe unchanged on
# four maze datasets it was not tuned on, its final checkpoint against its best evaluation), printed under the
# demo's table. The study page holds the runs and the command that reproduces them; the README quotes these lines.
HELD_OUT_PROTOCOL = {
    "maze-cpu-hilp": (
        "Held-out protocol (docs/studies/held-out-maze-data): on maze data it was not tuned on, this recipe's "
        "final checkpoint kept ≥ 80 % of its best evaluation in 10 of 10 runs so far (0.81 to 1.00)."
    ),
    "maze-cpu-tiles": (
        "Held-out protocol (docs/studies/held-out-maze-data): on maze data it was not tuned on, this recipe's "
        "final checkpoint kept ≥ 80 % of its best evaluation in 9 of 12 runs (3 seeds x 4 datasets; 0.71, 0.57 and "
        "0.09 in the others)."
    ),
}


def demo_recipe(agent: str) -> str:
    """The recipe ``fbperl demo --agent AGENT`` trains on without ``--recipe``."""
    return RECIPES.get(agent, FB_RECIPE)


def demo_steps(agent: str) -> int:
    """The gradient updates ``fbperl demo --agent AGENT`` trains for without ``--steps``."""
    return STEPS.get(agent, FB_STEPS)


# The demo's datasets (``fbperl demo --data NAME``): collector and its options. ``waypoint`` is the default;
# ``random`` collects without the map (docs/studies/maze-cpu-recipe compares the two).
DATASETS = {"waypoint": ("waypoint", {"hold": 20, "noise": 1.0}), "random": ("random", {"hold": 25})}


@dataclass
class DemoSettings:
    """Sized so the whole demo takes about 8-15 minutes on a 2-core laptop CPU (measured: 477-888 s)."""

    transitions: int = 100_000
    # Episodes from rest at uniform free positions in all four rooms, 1000 steps each. The waypoint controller's
    # action plus N(0, 1) noise (clipped: 48% of action components at +-1), each noisy action held 20 steps:
    # 287 room changes in 100k transitions against 90 for uniform random actions held 25 steps, the previous
    # demo data, on which HILP missed the bottom-left room in two seeds of three (docs/studies/maze-cpu-recipe).
    # Noise 0.3 is too narrow: no agent learns from it (docs/studies/regulariser-on-narrow-data).
    collector: str = DATASETS["waypoint"][0]
    collector_options: dict = field(default_factory=lambda: dict(DATASETS["waypoint"][1]))
    start: str = "anywhere"
    episode_length: int = 1000
    # HILP on its recipe is the agent that reaches targets in three rooms within the budget; fbperl-light beats fb
    # on FB's recipe but its slower update makes the demo ~24 minutes, past the 15 it is sized for
    # (docs/studies/maze-cpu-recipe)
    agent: str = "hilp"
    recipe: str | None = None  # None: demo_recipe(agent)
    steps: int | None = None  # gradient updates; None: demo_steps(agent)
    eval_every: int | None = None  # None: at half the updates and at the end
    eval_episodes: int = 10
    trajectories_per_task: int = 3  # episodes drawn per task in the trajectory figures
    z_states: int = 10_000  # labelled states of reward z inference
    seed: int = 0
    extra_overrides: list[str] = field(default_factory=list)

    def updates(self) -> int:
        return self.steps if self.steps is not None else demo_steps(self.agent)

    def recipe_name(self) -> str:
        return self.recipe or demo_recipe(self.agent)

    def evaluation_period(self) -> int:
        return self.eval_every if self.eval_every is not None else max(1, self.updates() // 2)

    def overrides(self) -> list[str]:
        steps, every = self.updates(), self.evaluation_period()
        return [
            f"seed={self.seed}",
            f"steps={steps}",
            f"eval_every={every}",
            f"eval_episodes={self.eval_episodes}",
            f"checkpoint_every={every}",
            f"log_every={min(100, every)}",
            f"z_inference_states={self.z_states}",
            f"scheduler_period={steps}",
            "device=cpu",
            "eval_background=true",  # the half-way evaluation on the core a 1-thread training leaves idle
            *self.extra_overrides,
        ]

    def dataset_name(self) -> str:
        options = "".join(f"-{k}{v}" for k, v in sorted(self.collector_options.items()))
        return f"maze-{self.collector}{options}-{self.start}-{self.transitions}"


QUICK = DemoSettings(
    transitions=2_000,
    episode_length=100,
    steps=60,
    eval_every=60,
    eval_episodes=2,
    trajectories_per_task=1,
    z_states=500,
    extra_overrides=["batch_size=64"],
)


class RandomPolicy:
    """Uniform actions in [-1, 1]^dA: the floor every zero-shot score is read against."""

    goal_z_depends_on_state = False
    device = torch.device("cpu")

    def __init__(self, action_dim: int, seed: int):
        self.action_dim = action_dim
        self.generator = torch.Generator().manual_seed(seed)

    def act(self, obs, z):
        return torch.rand(obs.shape[0], self.action_dim, generator=self.generator) * 2 - 1

    def infer_z_from_goal(self, goal_obs, obs=None):
        return torch.zeros(goal_obs.shape[0], 1)

    def infer_z_from_rewards(self, next_obs, rewards, obs=None, terminal=None):
        return torch.zeros(1)


@dataclass
class DemoResult:
    out_dir: Path
    table: pd.DataFrame
    files: list[Path]


def run_demo(out_dir: Path, settings: DemoSettings | None = None, progress: bool = True) -> DemoResult:
    """Collect, train, score and draw; the random policy's and the controller's scores, and half the figure's
    rollouts, run in a helper process on the core a 1-thread training leaves idle (the same numbers either way)."""
    from fbperl.agents import load_model, resolve_config
    from fbperl.data import Dataset
    from fbperl.envs import list_tasks
    from fbperl.train import train

    # a fresh instance per call: DemoSettings holds a dict and a list that a shared default would carry over
    settings = settings if settings is not None else DemoSettings()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    data_path = _ensure_dataset(out_dir / "data" / settings.dataset_name(), settings, progress)
    cfg = resolve_config(settings.agent, settings.recipe_name(), settings.overrides(), domain=DOMAIN)
    run_dir = out_dir / "run"
    tasks = list_tasks(DOMAIN)
    with _Beside() as beside:
        baselines = beside.submit(baseline_scores, data_path, tasks, settings)
        result = train(cfg, data_path, run_dir, overwrite=True, progress=progress)
        dataset = Dataset.open(data_path)
        model = load_model(run_dir / MODEL_DIR)  # the class model.json names (HILP with --agent hilp)
        table = _score_table(run_dir / EVAL_CSV, baselines.get(), tasks)
        files = _write_outputs(out_dir, run_dir, model, dataset, tasks, table, settings, beside)
    log.info("demo finished: %s (%d updates)", out_dir, result.steps_done)
    return DemoResult(out_dir, table, files)


class _Beside:
    """One helper process (a fresh interpreter, one thread) for the demo's work that does not need training's
    result yet. Leaving the block normally waits for it; an exception (Ctrl-C included) terminates it."""

    def __enter__(self) -> _Beside:
        import multiprocessing

        self._pool = multiprocessing.get_context("spawn").Pool(1, initializer=_helper_init)
        return self

    def submit(self, fn, *args):
        """Start ``fn(*args)`` in the helper; ``.get()`` on the result waits for it (and re-raises its error)."""
        return self._pool.apply_async(fn, args)

    def __exit__(self, exc_type, *_) -> None:
        if exc_type is None:
            self._pool.close()
        else:
            self._pool.terminate()
        self._pool.join()


def _helper_init() -> None:
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the main process's: it terminates the helper
    torch.set_num_threads(1)


def _ensure_dataset(path: Path, settings: DemoSettings, progress: bool) -> Path:
    """Collect and relabel once; a second demo run reuses a complete dataset."""
    from fbperl.data import Dataset
    from fbperl.data.collect import collect
    from fbperl.data.relabel import relabel
    from fbperl.envs import list_tasks
    from fbperl.errors import DatasetError

    try:
        if set(list_tasks(DOMAIN)) <= set(Dataset.open(path).tasks):
            return path
    except DatasetError:
        pass
    if not (path / "meta.json").is_file():
        collect(
            DOMAIN,
            settings.collector,
            settings.transitions,
            path,
            seed=settings.seed,
            overwrite=True,
            progress=progress,
            command="fbperl demo",
            start=settings.start,
            episode_length=settings.episode_length,
            options=dict(settings.collector_options),
        )
    relabel(path, list_tasks(DOMAIN), progress=progress)
    return path


def ci95(values) -> float:
    """Half-width of the normal-approximation 95% confidence interval of the mean of ``values``."""
    values = np.asarray(values, dtype=float)
    return float(1.96 * values.std(ddof=1) / np.sqrt(len(values))) if len(values) > 1 else float("nan")


def baseline_scores(data_path: Path, tasks: list[str], settings: DemoSettings) -> dict:
    """The table's anchors: the uniform random policy's mean return and final distance per reach task and its goal
    success from random starts, and the map-aware controller's mean return per reach task."""
    from fbperl.data import Dataset
    from fbperl.envs.maze_controller import controller_returns
    from fbperl.evaluate import evaluate

    dataset = Dataset.open(data_path)
    random_policy = RandomPolicy(dataset.action_dim, settings.seed)
    baseline = evaluate(
        random_policy,
        dataset,
        DOMAIN,
        tasks=tasks,
        episodes=settings.eval_episodes,
        seed=settings.seed + 99,
        z_states=10,
        goals=True,
        goal_starts=("anywhere",),
    )
    anywhere = [r.success for key, ro in baseline.items() if key.startswith("goal_anywhere:") for r in ro.results]
    return {
        "return": {t: float(np.mean([r.ret for r in baseline[t].results])) for t in tasks},
        "distance": {t: float(np.mean([r.distance for r in baseline[t].results])) for t in tasks},
        "goal success from random starts": float(np.mean(anywhere)) if anywhere else np.nan,
        "controller": {
            t: float(controller_returns(t, episodes=min(3, settings.eval_episodes), seed=settings.seed).mean())
            for t in tasks
        },
    }


def _score_table(eval_csv: Path, baselines: dict, tasks: list[str]) -> pd.DataFrame:
    """Final-step returns (mean, 95% CI over episodes) and final distances, for the agent and a random
    policy, and goal success from the top-left start and from random starts (``baselines``: baseline_scores)."""
    frame = pd.read_csv(eval_csv)
    final = frame[frame["step"] == frame["step"].max()]
    rows = []
    for task in tasks:
        mine = final[final["task"] == task]
        rows.append(
            {
                "task": task,
                "agent": mine["return"].mean(),
                "agent_ci": ci95(mine["return"]),
                "random policy": baselines["return"][task],
                "controller": baselines["controller"][task],
                "distance": mine["distance"].mean(),
                "random distance": baselines["distance"][task],
                "goal success": np.nan,
                "random goal success": np.nan,
            }
        )
    for kind, label in (("goal", "from the top-left start"), ("goal_anywhere", "from random starts")):
        goals = final[final["kind"] == kind]
        if not len(goals):
            continue
        rows.append(
            {
                "task": f"goals ({goals['task'].nunique()} in 4 rooms), {label}",
                "agent": goals["return"].mean(),
                "agent_ci": ci95(goals["return"]),
                "random policy": np.nan,
                "controller": np.nan,
                "distance": goals["distance"].mean(),
                "random distance": np.nan,
                "goal success": goals["success"].astype(float).mean(),
                "random goal success": (
                    baselines["goal success from random starts"] if kind == "goal_anywhere" else np.nan
                ),
            }
        )
    return pd.DataFrame(rows)


def format_table(table: pd.DataFrame, agent: str, recipe: str | None = None) -> str:
    """The demo's markdown table; under it, the held-out protocol's line for ``recipe`` where it has one."""
    lines = [
        f"| task | {agent} return (± 95% CI) | random policy return | map-aware controller return "
        f"| final distance to target (random) | goal success (random) |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for _, row in table.iterrows():
        rnd = "" if np.isnan(row["random policy"]) else f"{row['random policy']:.1f}"
        ceiling = "" if np.isnan(row["controller"]) else f"{row['controller']:.0f}"
        distance = f"{row['distance']:.3f}"
        if not np.isnan(row["random distance"]):
            distance += f" ({row['random distance']:.3f})"
        success = "" if np.isnan(row["goal success"]) else f"{100 * row['goal success']:.0f}%"
        if not np.isnan(row["random goal success"]):
            success += f" ({100 * row['random goal success']:.0f}%)"
        ci = "" if np.isnan(row["agent_ci"]) else f" ± {row['agent_ci']:.1f}"
        lines.append(f"| {row['task']} | {row['agent']:.1f}{ci} | {rnd} | {ceiling} | {distance} | {success} |")
    if recipe in HELD_OUT_PROTOCOL:
        lines += ["", HELD_OUT_PROTOCOL[recipe]]
    return "\n".join(lines)


def _write_outputs(out_dir, run_dir, model, dataset, tasks, table, settings, beside: _Beside) -> list[Path]:
    from fbperl.envs.maze import GOALS
    from fbperl.evaluate import labelled_indices, reward_task_z, rollout
    from fbperl.figures import plot_learning_curves, plot_maze_trajectories
    from fbperl.files import atomic_write_bytes

    names = list(GOALS)
    split = len(names) - (len(names) + len(tasks)) // 2  # goals drawn here; the helper draws as many rollouts
    helper_goals = beside.submit(goal_trajectories, run_dir / MODEL_DIR, names[split:], settings)
    markdown = format_table(table, settings.agent, settings.recipe_name())
    atomic_write_bytes(out_dir / "demo_table.md", (markdown + "\n").encode())
    files = [out_dir / "demo_table.md"]
    files += plot_learning_curves(
        run_dir / EVAL_CSV,
        out_dir / "learning_curve",
        title=f"{settings.agent} on point_mass_maze ({settings.collector}, {settings.transitions} transitions)",
    )
    rows = labelled_indices(dataset, settings.z_states, settings.seed)
    paths = {}
    for i, task in enumerate(tasks):
        z = reward_task_z(model, dataset, task, rows)
        ro = rollout(model, DOMAIN, task, settings.trajectories_per_task, seed=settings.seed + 7 + i, z=z, record=True)
        paths[task] = ro.trajectories
    files += plot_maze_trajectories(
        paths,
        out_dir / "trajectories",
        title=f"{settings.agent}: zero-shot reach tasks from their start (start o, end x)",
    )
    goal_paths = {**goal_trajectories(model, names[:split], settings), **helper_goals.get()}
    files += plot_maze_trajectories(
        goal_paths,
        out_dir / "goal_trajectories",
        goals=GOALS,
        title=f"{settings.agent}: zero-shot goals (*) from random starts (start o, end x)",
    )
    return files


def goal_trajectories(model, names: list[str], settings: DemoSettings) -> dict[str, np.ndarray]:
    """Recorded episodes (episodes, steps + 1, obs) towards the named maze goals from random starts;
    ``model`` is a model or its folder."""
    from fbperl.agents import load_model
    from fbperl.envs.maze import GOALS, goal_observation
    from fbperl.evaluate import rollout

    if isinstance(model, (str, Path)):
        model = load_model(model)
    paths = {}
    for name in names:
        j = list(GOALS).index(name)
        ro = rollout(
            model,
            DOMAIN,
            f"goal_anywhere:{name}",
            settings.trajectories_per_task,
            seed=settings.seed + 300 + j,
            goal_obs=goal_observation(GOALS[name]),
            record=True,
            start="anywhere",
        )
        paths[name] = ro.trajectories
    return paths
