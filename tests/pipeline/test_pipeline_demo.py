"""`fbperl demo --quick`: the whole main job on a reduced budget, and its table's anchors; (slow) the
maze CPU recipe behind the demo learns the start room's target."""

from __future__ import annotations

import re

import numpy as np
import pandas as pd
import pytest
import yaml

from fbperl.cli import main
from fbperl.data import Dataset
from fbperl.envs import list_tasks


@pytest.mark.extended
def test_quick_demo_writes_table_and_plots_and_reuses_its_dataset(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--quick", "--out", str(out), "--no-progress"]) == 0
    printed = capsys.readouterr().out
    for name in ("demo_table.md", "learning_curve.png", "learning_curve.pdf", "trajectories.png", "trajectories.pdf"):
        assert (out / name).stat().st_size > 0, name
    rows = [line for line in (out / "demo_table.md").read_text().splitlines() if line.startswith("| reach_")]
    assert [row.split("|")[1].strip() for row in rows] == list_tasks("point_mass_maze")
    assert "map-aware controller return" in printed and "goals (12 in 4 rooms)" in printed
    from fbperl.demo import HELD_OUT_PROTOCOL

    assert HELD_OUT_PROTOCOL["maze-cpu-hilp"] in printed
    assert (out / "demo_table.md").read_text().rstrip().endswith(HELD_OUT_PROTOCOL["maze-cpu-hilp"])
    for row in rows:
        cells = [c.strip() for c in row.split("|")[1:-1]]
        agent, random_return, controller = float(cells[1].split("±")[0]), float(cells[2]), float(cells[3])
        distance, random_distance = map(float, re.match(r"([\d.]+) \(([\d.]+)\)", cells[4]).groups())
        assert controller > 500 and controller > random_return and 0 <= agent <= 1000
        assert 0 <= distance < 0.8 and 0 <= random_distance < 0.8
    data_dir = next((out / "data").iterdir())
    data = Dataset.open(data_dir)
    assert data.meta["collection"]["start"] == "anywhere" and len(data) == 2_000
    collection = data.meta["collection"]
    assert (collection["algo"], collection["config"]["hold"], collection["config"]["noise"]) == ("waypoint", 20, 1.0)
    xy = np.asarray(data.observation)[:, :2]
    assert len({(bool(x > 0), bool(y > 0)) for x, y in xy}) == 4  # every room is in the data
    cfg = yaml.safe_load((out / "run" / "config.yaml").read_text())
    assert cfg["agent_name"] == "hilp" and cfg["agent"]["algorithm"] == "hilp"  # HILP on the maze-cpu-hilp recipe
    assert (
        cfg["agent"]["hilp"]["trajectory_goal"],
        cfg["agent"]["hilp"]["phi_polyak"],
        cfg["agent"]["hilp"]["reward_inference"],
        cfg["agent"]["discount"],
        cfg["arch"]["obs_norm"],
    ) == ("future", 0.05, "goal", 0.995, True)
    from fbperl.agents import load_model

    model = load_model(out / "run" / "model")
    assert type(model).__name__ == "HILPModel" and model.reward_z_depends_on_state
    assert (out / "goal_trajectories.png").stat().st_size > 0
    stamp = (data_dir / "meta.json").stat().st_mtime_ns
    assert main(["demo", "--quick", "--out", str(out), "--no-progress", "--steps", "30"]) == 0
    assert (data_dir / "meta.json").stat().st_mtime_ns == stamp  # the second run reused the dataset


@pytest.mark.extended
def test_demo_on_held_random_data_collects_it_without_the_map(tmp_path):
    """`--data random`: the demo's data until round 33 (uniform random actions held 25 steps), in its own folder."""
    out = tmp_path / "demo"
    assert main(["demo", "--quick", "--data", "random", "--out", str(out), "--no-progress", "--steps", "10"]) == 0
    (data_dir,) = (out / "data").iterdir()
    collection = Dataset.open(data_dir).meta["collection"]
    assert (collection["algo"], collection["config"]["hold"]) == ("random", 25) and "noise" not in collection["config"]
    assert data_dir.name == "maze-random-hold25-anywhere-2000"


class _Captured(Exception):
    pass


def _demo_config(monkeypatch, *argv):
    """The config `fbperl demo --quick ARGV` trains, resolved from its settings as run_demo resolves it,
    without running the demo (run_demo is stopped once the command has built its settings)."""
    import fbperl.demo as demo
    from fbperl.agents import resolve_config

    def capture(out_dir, settings, progress=True):
        raise _Captured(settings)

    monkeypatch.setattr(demo, "run_demo", capture)
    with pytest.raises(_Captured) as caught:
        main(["demo", "--quick", "--no-progress", *argv])
    settings = caught.value.args[0]
    return resolve_config(
        settings.agent, settings.recipe or demo.demo_recipe(settings.agent), settings.overrides(), domain=demo.DOMAIN
    )


def test_demo_agent_and_recipe_options_pick_the_config_that_trains(monkeypatch):
    """The two tests below, without their demos: what `--agent fb [--recipe maze-cpu-20step]` trains."""
    cfg = _demo_config(monkeypatch, "--agent", "fb", "--recipe", "maze-cpu-20step")
    agent = cfg.agent
    assert (agent.transition_steps, agent.discount, agent.q_heads, agent.fb.acting_average_from) == (20, 0.97, 1, 10000)
    assert cfg.arch.f_tiles == 0 and cfg.train.steps == 60  # --quick's budget
    cfg = _demo_config(monkeypatch, "--agent", "fb")
    assert cfg.agent_name == "fb" and cfg.agent.algorithm == "fb"
    assert (cfg.arch.f_tiles, cfg.arch.obs_norm, cfg.arch.b_input) == (12, True, "goal")


# slow: each of the next two runs a whole quick demo (~50 CPU s); the test above checks their configs by default
@pytest.mark.slow
def test_demo_trains_another_shipped_recipe(tmp_path):
    """`--agent fb --recipe maze-cpu-20step`: the 20-step held-action recipe runs on the demo's held-action data."""
    out = tmp_path / "demo"
    assert (
        main(["demo", "--quick", "--agent", "fb", "--recipe", "maze-cpu-20step", "--out", str(out), "--no-progress"])
        == 0
    )
    agent = yaml.safe_load((out / "run" / "config.yaml").read_text())["agent"]
    assert (agent["transition_steps"], agent["discount"], agent["q_heads"], agent["fb"]["acting_average_from"]) == (
        20,
        0.97,
        1,
        10000,
    )
    assert yaml.safe_load((out / "run" / "config.yaml").read_text())["arch"]["f_tiles"] == 0
    assert (out / "demo_table.md").stat().st_size > 0


@pytest.mark.slow
def test_demo_trains_fb_on_its_own_recipe(tmp_path):
    """`--agent fb` without `--recipe`: FB on maze-cpu-tiles (B on the position, F and the actor on its tiles)."""
    out = tmp_path / "demo"
    assert main(["demo", "--quick", "--agent", "fb", "--out", str(out), "--no-progress"]) == 0
    cfg = yaml.safe_load((out / "run" / "config.yaml").read_text())
    assert cfg["agent_name"] == "fb" and cfg["agent"]["algorithm"] == "fb"
    assert (cfg["arch"]["f_tiles"], cfg["arch"]["obs_norm"], cfg["arch"]["b_input"]) == (12, True, "goal")
    from fbperl.agents import load_model

    assert type(load_model(out / "run" / "model")).__name__ == "FBModel"
    assert (out / "demo_table.md").stat().st_size > 0


def test_demo_recipes_per_agent():
    from fbperl.demo import demo_recipe

    assert demo_recipe("hilp") == "maze-cpu-hilp"
    assert demo_recipe("fb") == demo_recipe("fbperl-light") == demo_recipe("vcfb") == "maze-cpu-tiles"


def test_the_table_states_the_held_out_protocols_result_for_the_shipped_recipes():
    from pathlib import Path

    from fbperl.demo import HELD_OUT_PROTOCOL, demo_recipe, format_table

    table = pd.DataFrame(
        [
            {
                "task": "reach_top_left",
                "agent": 800.0,
                "agent_ci": 10.0,
                "random policy": 0.1,
                "controller": 950.0,
                "distance": 0.05,
                "random distance": 0.4,
                "goal success": np.nan,
                "random goal success": np.nan,
            }
        ]
    )
    readme = " ".join((Path(__file__).resolve().parents[2] / "README.md").read_text().split())
    for agent in ("hilp", "fb"):
        recipe = demo_recipe(agent)
        lines = format_table(table, agent, recipe).splitlines()
        assert lines[2] == "| reach_top_left | 800.0 ± 10.0 | 0.1 | 950 | 0.050 (0.400) |  |"
        assert lines[-2:] == ["", HELD_OUT_PROTOCOL[recipe]]
        measured = HELD_OUT_PROTOCOL[recipe].split("): ", 1)[1]  # the README quotes what the demo prints
        assert measured in readme, recipe
    assert format_table(table, "fb", "maze-cpu-20step") == format_table(table, "fb")  # no protocol, no line
    assert len(format_table(table, "fb").splitlines()) == 3


def test_demo_updates_per_agent_and_evaluation_at_half():
    from fbperl.demo import DemoSettings, demo_steps

    assert demo_steps("hilp") == 24_000
    assert demo_steps("fb") == demo_steps("fbperl-light") == 16_000
    keys = dict(o.split("=", 1) for o in DemoSettings().overrides())
    assert (keys["steps"], keys["eval_every"], keys["checkpoint_every"], keys["scheduler_period"]) == (
        "24000",
        "12000",
        "12000",
        "24000",
    )
    assert keys["eval_background"] == "true"  # the half-way evaluation beside training
    keys = dict(o.split("=", 1) for o in DemoSettings(agent="fb").overrides())
    assert (keys["steps"], keys["eval_every"]) == ("16000", "8000")
    keys = dict(o.split("=", 1) for o in DemoSettings(steps=1000, eval_every=300).overrides())
    assert (keys["steps"], keys["eval_every"]) == ("1000", "300")


@pytest.mark.slow
def test_the_hilp_recipe_reaches_goals_from_random_starts(tmp_path):
    """HILP on `maze-cpu-hilp` (docs/studies/maze-cpu-recipe), on held random data (the demo's until round 33),
    for 8000 updates:
    goals from random starts succeed far more often than the random policy's 0 %. Measured at 8k on the demo's
    three datasets at discount 0.995: 39-47 % (16k: 53-58 %), fb on its recipe 6-19 %; the top-left reach task
    761-769 (the far rooms come between 8k and 16k: the whole demo is the slow test above)."""
    from fbperl.agents import resolve_config
    from fbperl.data.collect import collect
    from fbperl.data.relabel import relabel
    from fbperl.train import train

    data = collect(
        "point_mass_maze",
        "random",
        100_000,
        tmp_path / "maze",
        seed=0,
        episode_length=1000,
        options={"hold": 25},
        start="anywhere",
        progress=False,
    )
    relabel(data, ["reach_top_left"], workers=1, progress=False)
    cfg = resolve_config(
        "hilp",
        "maze-cpu-hilp",
        [
            "steps=8000",
            "eval_every=8000",
            "eval_episodes=6",
            "checkpoint_every=8000",
            "eval_goal_starts=anywhere",
            "seed=0",
            "device=cpu",
        ],
        domain="point_mass_maze",
    )
    train(cfg, data, tmp_path / "run", progress=False)
    frame = pd.read_csv(tmp_path / "run" / "eval.csv")
    goals = frame[frame["kind"] == "goal_anywhere"]
    assert len(goals) == 36, goals  # 3 episodes per goal (half the reach tasks' 6)
    assert goals["success"].astype(float).mean() >= 0.25, goals["success"].astype(float).mean()
    assert frame[frame["task"] == "reach_top_left"]["return"].mean() > 400


@pytest.mark.slow
def test_the_demo_with_seed_0_meets_the_single_seed_part_of_the_bar(tmp_path):
    """The whole `fbperl demo --seed 0` (HILP on maze-cpu-hilp, 24k updates on the held waypoint data, 8.5-12
    minutes on 2 cores): two reach tasks with the 95% CI clear of the random policy, half the controller on
    top-left and on another room, and half the goals reached from random starts. Measured on an Intel Xeon (round 33
    of docs/studies/maze-cpu-recipe/log.md): 905.5 ± 9.5 / 573.7 ± 96.0 / 804.2 ± 18.8 / 0, goals from random starts
    55 %;
    the bar's pooled parts (three rooms, goals over three seeds) are docs/studies/maze-cpu-recipe/demo_seeds.py's."""
    from fbperl.demo import DemoSettings, run_demo

    result = run_demo(tmp_path / "demo", DemoSettings(seed=0), progress=False)
    table = result.table.set_index("task")
    reach = table.loc[[t for t in table.index if t.startswith("reach_")]]
    clear = reach["agent"] - reach["agent_ci"] > reach["random policy"] + 0.5
    assert clear["reach_top_left"] and clear.sum() >= 2, reach
    half = reach["agent"] >= 0.5 * reach["controller"]
    assert half["reach_top_left"] and half.drop("reach_top_left").any(), reach
    assert table.loc["goals (12 in 4 rooms), from random starts", "goal success"] >= 0.5, table


@pytest.mark.slow
def test_the_maze_cpu_recipe_learns_the_start_room_target(tmp_path):
    """The recipe behind `fbperl demo` (docs/studies/maze-cpu-recipe/log.md), on its own data, for 6000 updates:
    `reach_top_left` far above a random policy (0-20) and the final distance well inside the start room.
    Measured: 3 demo seeds at 10k updates gave 944 / 226 / (see the results page); seed 0 at 5k: 530."""
    from fbperl.agents import resolve_config
    from fbperl.data.collect import collect
    from fbperl.data.relabel import relabel
    from fbperl.train import train

    data = collect(
        "point_mass_maze",
        "random",
        100_000,
        tmp_path / "maze",
        seed=0,
        episode_length=1000,
        options={"hold": 25},
        start="anywhere",
        progress=False,
    )
    relabel(data, ["reach_top_left"], workers=1, progress=False)
    cfg = resolve_config(
        "fb",
        "maze-cpu",
        [
            "steps=6000",
            "eval_every=6000",
            "eval_episodes=6",
            "checkpoint_every=6000",
            "eval_goal_starts=default",
            "seed=0",
            "device=cpu",
        ],
        domain="point_mass_maze",
    )
    assert (cfg.agent.discount, cfg.agent.z_dim, cfg.arch.obs_norm, cfg.arch.b_input) == (0.99, 100, True, "goal")
    result = train(cfg, data, tmp_path / "run", progress=False)
    frame = pd.read_csv(tmp_path / "run" / "eval.csv")
    reach = frame[frame["task"] == "reach_top_left"]
    assert result.final_scores["reach_top_left"] > 150, result.final_scores
    assert reach["distance"].mean() < 0.06


def test_demo_helper_returns_its_work_and_is_terminated_when_the_demo_fails():
    """The demo's side process (`_Beside`): results come back (errors re-raised in the demo), and an exception in the
    demo (Ctrl-C included) terminates the helper instead of waiting for its work."""
    import math
    import time

    from fbperl.demo import _Beside

    with _Beside() as beside:
        assert beside.submit(math.sqrt, 4.0).get() == 2.0
        with pytest.raises(ValueError, match="math domain error"):
            beside.submit(math.sqrt, -1.0).get()
    started = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        with _Beside() as beside:
            beside.submit(time.sleep, 120)
            workers = list(beside._pool._pool)
            raise KeyboardInterrupt
    assert time.monotonic() - started < 60 and not any(w.is_alive() for w in workers)
