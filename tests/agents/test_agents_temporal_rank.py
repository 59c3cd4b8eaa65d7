"""The held-out temporal-rank diagnostic (issue 53): ladders of later states of the same held-out episode, and
the mean Spearman correlation between a model's goal value and minus the offset, computed exactly."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from fbperl.agents import config_for, make_agent
from fbperl.agents.hilp import hilbert_value
from fbperl.config import set_key
from fbperl.data import Dataset
from fbperl.data.collect import collect
from fbperl.data.validation import split
from fbperl.train.validation import LADDER_MAX_OFFSET, TEMPORAL_RANK, Ladders, Validation

EPISODES, LENGTH = 6, 100


@pytest.fixture(scope="module")
def maze(tmp_path_factory):
    path = tmp_path_factory.mktemp("ladders") / "maze"
    collect("point_mass_maze", "random", EPISODES * LENGTH, path, seed=0, episode_length=LENGTH, progress=False)
    return Dataset.open(path)


def rows_of(dataset: Dataset, obs: torch.Tensor) -> np.ndarray:
    """The row of each observation (random maze states are unique to their row)."""
    table = np.asarray(dataset.gather("observation", np.arange(len(dataset))), dtype=np.float32)
    found = [np.flatnonzero((table == o).all(1)) for o in obs.numpy()]
    assert all(len(f) == 1 for f in found)
    return np.array([f[0] for f in found])


class Stub(torch.nn.Module):
    """A model whose goal value is a given function of (s, g)."""

    def __init__(self, value):
        super().__init__()
        self.value = value

    def goal_value(self, obs, goal):
        return self.value(obs, goal)


def test_ladders_are_later_states_of_the_anchor_episode_at_powers_of_two(maze):
    ladders = Ladders.build(maze, seed=3, device=torch.device("cpu"), n=40)
    assert ladders.offsets == (1, 2, 4, 8, 16, 32, 64)  # 100-step episodes: the largest power of two below 100
    anchors = rows_of(maze, ladders.anchors)
    episode = np.asarray(maze.gather("episode", np.arange(len(maze)))).reshape(-1)
    for i, k in enumerate(ladders.offsets):
        goals = rows_of(maze, ladders.goals[:, i])
        np.testing.assert_array_equal(goals, anchors + k)
        np.testing.assert_array_equal(episode[goals], episode[anchors])
    again = Ladders.build(maze, seed=3, device=torch.device("cpu"), n=40)
    assert torch.equal(again.anchors, ladders.anchors) and torch.equal(again.goals, ladders.goals)
    assert not torch.equal(Ladders.build(maze, seed=4, device=torch.device("cpu"), n=40).anchors, ladders.anchors)


def test_ladders_never_leave_the_held_out_episodes(maze):
    held_out = split(maze, 2, seed=0).held_out
    ladders = Ladders.build(held_out, seed=0, device=torch.device("cpu"))
    episode = np.asarray(maze.gather("episode", np.arange(len(maze)))).reshape(-1)
    kept = set(held_out.episode_ids().tolist())
    for obs in (ladders.anchors, ladders.goals.reshape(-1, ladders.goals.shape[-1])):
        assert set(episode[rows_of(maze, obs)].tolist()) <= kept


def test_the_longest_ladder_is_capped_and_short_episodes_have_none(tmp_path):
    assert LADDER_MAX_OFFSET == 256
    long_path, short_path = tmp_path / "long", tmp_path / "short"
    collect("point_mass_maze", "random", 600, long_path, seed=0, episode_length=600, progress=False)
    assert Ladders.build(Dataset.open(long_path), 0, torch.device("cpu")).offsets[-1] == 256
    collect("point_mass_maze", "random", 40, short_path, seed=0, episode_length=4, progress=False)
    assert Ladders.build(Dataset.open(short_path), 0, torch.device("cpu")) is None  # offsets 1, 2 only


def test_temporal_rank_is_one_for_a_value_that_falls_with_distance_and_minus_one_reversed(maze):
    ladders = Ladders.build(maze, seed=0, device=torch.device("cpu"), n=16)
    steps = {}  # the value of a ladder's goal k is -k: a perfect ranking, and +k a reversed one

    def by_offset(sign):
        def value(obs, goal):
            k = torch.tensor(ladders.offsets, dtype=torch.float32).repeat(obs.shape[0] // len(ladders.offsets))
            steps["seen"] = obs.shape[0]
            return -sign * k

        return value

    assert ladders.temporal_rank(Stub(by_offset(1))) == pytest.approx(1.0)
    assert ladders.temporal_rank(Stub(by_offset(-1))) == pytest.approx(-1.0)
    assert steps["seen"] == 16 * len(ladders.offsets)
    assert ladders.temporal_rank(Stub(lambda obs, goal: torch.zeros(obs.shape[0]))) == 0.0


def test_temporal_rank_matches_a_hand_computed_spearman_with_ties(maze):
    """Values 3, 3, 1, 2, 0, 0, -1 over offsets 1..64: average ranks of ties, then Pearson against the ranks of -k."""
    ladders = Ladders.build(maze, seed=0, device=torch.device("cpu"), n=2)
    pattern = torch.tensor([3.0, 3.0, 1.0, 2.0, 0.0, 0.0, -1.0])
    value_ranks = np.array([6.5, 6.5, 4.0, 5.0, 2.5, 2.5, 1.0])
    offset_ranks = np.arange(7, 0, -1, dtype=float)
    expected = np.corrcoef(value_ranks, offset_ranks)[0, 1]
    got = ladders.temporal_rank(Stub(lambda obs, goal: pattern.repeat(2)))
    assert got == pytest.approx(expected, abs=1e-12)


def agent_for(name: str, obs_dim: int, action_dim: int):
    cfg = config_for(name, "demo")
    set_key(cfg, "batch_size", 16)
    return make_agent(cfg, obs_dim, action_dim)


def test_fb_goal_value_is_the_q_of_the_goal_policy_at_the_goal_z():
    torch.manual_seed(0)
    model = agent_for("fb", 4, 2).acting_model.eval()
    obs, goal = torch.randn(5, 4), torch.randn(5, 4)
    z = model.infer_z_from_goal(goal)
    expected = model.q_values(obs, model.actor(obs, z), z)
    torch.testing.assert_close(model.goal_value(obs, goal), expected, rtol=0, atol=0)


def test_hilp_goal_value_is_minus_the_phi_distance():
    torch.manual_seed(0)
    model = agent_for("hilp", 4, 2).acting_model.eval()
    obs, goal = torch.randn(5, 4), torch.randn(5, 4)
    expected = hilbert_value(model.phi(obs), model.phi(goal))
    torch.testing.assert_close(model.goal_value(obs, goal), expected, rtol=0, atol=0)
    assert (model.goal_value(obs, obs) > model.goal_value(obs, goal)).all()  # a state is nearest to itself


@pytest.mark.parametrize("name", ["fb", "hilp"])
def test_validation_reports_the_acting_models_temporal_rank(maze, name):
    """Validation.losses adds temporal_rank of the acting model, the same on every call, in [-1, 1]."""
    torch.manual_seed(0)
    cfg = config_for(name, "demo")
    set_key(cfg, "batch_size", 32)
    set_key(cfg, "validation_rows", 64)
    agent = make_agent(cfg, maze.obs_dim, maze.action_dim)
    validation = Validation.build(cfg, maze, torch.device("cpu"), discrete=False, future_discount=0.99)
    first, second = validation.losses(agent), validation.losses(agent)
    assert first == second
    assert TEMPORAL_RANK in first and -1.0 <= first[TEMPORAL_RANK] <= 1.0
    assert first[TEMPORAL_RANK] == validation.ladders.temporal_rank(agent.acting_model)
