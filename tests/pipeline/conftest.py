"""Shared fixtures: one tiny relabelled maze dataset per session."""

from __future__ import annotations

import pytest

TINY = ["net=demo", "batch_size=32", "log_every=10", "z_inference_states=200", "eval_episodes=1"]


@pytest.fixture(scope="session")
def maze_dataset(tmp_path_factory):
    from fbperl.data.collect import collect
    from fbperl.data.relabel import relabel
    from fbperl.envs import list_tasks

    path = tmp_path_factory.mktemp("data") / "maze-random"
    collect("point_mass_maze", "random", 2000, path, seed=0, progress=False)
    relabel(path, list_tasks("point_mass_maze"), workers=1, progress=False)
    return path
