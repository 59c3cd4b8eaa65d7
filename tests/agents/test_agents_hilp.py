"""HILP: the Hilbert value's maths, z inference from rewards and goals, and phi learning temporal distance."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from fbperl.agents import config_for, make_agent
from fbperl.agents.hilp import HILPAgent, HILPModel, hilbert_value, hilbert_value_loss, intrinsic_reward
from fbperl.batch import Batch
from fbperl.config import set_key
from fbperl.errors import FbperlError

TINY = {"batch_size": 64, "preprocessor_hidden_dim": 32, "preprocessor_feature_dim": 16, "f_hidden_dim": 32,
        "b_hidden_dim": 64, "hilp_phi_hidden_dim": 64, "actor_hidden_dim": 32, "z_dim": 16, "seed": 0}


def _hilp(obs_dim=24, action_dim=6, discrete=False, **overrides) -> HILPAgent:
    cfg = config_for("hilp", "demo")
    for key, value in {**TINY, **overrides}.items():
        set_key(cfg, key, value)
    return make_agent(cfg, obs_dim, action_dim, discrete=discrete)


def test_make_agent_builds_hilp_with_the_fb_surface():
    agent = _hilp()
    assert isinstance(agent, HILPAgent) and isinstance(agent.model, HILPModel)
    assert HILPModel.goal_z_depends_on_state is True
    assert agent.cfg.agent.expectile == 0.95 and agent.cfg.agent.q_heads == 2
    for attr in ("update", "state_dict", "load_state_dict", "parameters_vector", "step"):
        assert hasattr(agent, attr)


def test_hilbert_value_and_losses_by_hand():
    phi_s, phi_g = torch.tensor([[0.0, 0.0], [1.0, 1.0]]), torch.tensor([[3.0, 4.0], [1.0, 1.0]])
    torch.testing.assert_close(hilbert_value(phi_s, phi_g), torch.tensor([-5.0, -1e-3]))
    # expectile weight follows the sign of the advantage, not of the residual
    loss = hilbert_value_loss(torch.tensor([1.0, -1.0]), torch.tensor([2.0, 2.0]), 0.9)
    assert loss.item() == pytest.approx((0.9 * 4 + 0.1 * 4) / 2)
    z = torch.tensor([[1.0, 2.0]])
    assert intrinsic_reward(torch.tensor([[1.0, 1.0]]), torch.tensor([[2.0, 0.0]]), z).item() == pytest.approx(-1.0)


def test_reward_inference_recovers_the_direction_of_a_linear_reward():
    """Rewards exactly (phi(s') - phi(s))^T z*: least squares returns sqrt(d) z*/|z*|."""
    model = _hilp().model
    g = torch.Generator().manual_seed(0)
    obs, next_obs = torch.randn(500, 24, generator=g), torch.randn(500, 24, generator=g)
    z_star = torch.randn(16, generator=g)
    rewards = (model.features(next_obs) - model.features(obs)) @ z_star
    z = model.infer_z_from_rewards(next_obs, rewards, obs=obs)
    assert z.norm().item() == pytest.approx(4.0, rel=1e-4)
    assert torch.nn.functional.cosine_similarity(z, z_star, dim=0).item() > 0.999
    assert torch.count_nonzero(model.infer_z_from_rewards(next_obs, torch.zeros(500), obs=obs)) == 0
    with pytest.raises(FbperlError, match="obs="):
        model.infer_z_from_rewards(next_obs, rewards)


def test_goal_inference_is_normalised_and_state_dependent():
    model = _hilp().model
    goal, s1, s2 = torch.randn(24), torch.randn(24), torch.randn(24)
    z1, z2 = model.infer_z_from_goal(goal, obs=s1), model.infer_z_from_goal(goal, obs=s2)
    assert z1.shape == (16,) and z1.norm().item() == pytest.approx(4.0, rel=1e-4)
    assert not torch.allclose(z1, z2)
    expected = model.features(goal[None]) - model.features(s1[None])
    torch.testing.assert_close(z1, 4.0 * expected[0] / expected.norm())
    batch = model.infer_z_from_goal(goal.expand(5, -1), obs=torch.randn(5, 24))
    assert batch.shape == (5, 16)
    with pytest.raises(FbperlError, match="obs="):
        model.infer_z_from_goal(goal)


def _chain_batch(n_states: int, rng: np.random.Generator, size: int) -> Batch:
    """Deterministic chain: action 0 steps left, action 1 steps right (clipped at the ends)."""
    s = rng.integers(n_states, size=size)
    a = rng.integers(2, size=size)
    s_next = np.clip(s + 2 * a - 1, 0, n_states - 1)
    eye = np.eye(n_states, dtype=np.float32)
    return Batch(torch.from_numpy(eye[s]), torch.from_numpy(a), torch.from_numpy(eye[s_next]), torch.ones(size))


def test_phi_learns_temporal_distance_on_a_chain():
    """After training, -V(s, g) = ||phi(s) - phi(g)|| grows with the number of steps |s - g|."""
    torch.set_num_threads(1)  # the CPU is shared; more threads only contend
    n = 8
    agent = _hilp(obs_dim=n, action_dim=2, discrete=True, lr=1e-3, discount=0.9)
    rng = np.random.default_rng(0)
    for _ in range(600):
        agent.update(_chain_batch(n, rng, 64))
    phi = agent.model.features(torch.eye(n))
    distance = torch.cdist(phi, phi).numpy()
    steps = np.abs(np.arange(n)[:, None] - np.arange(n)[None, :])
    by_steps = [distance[steps == k].mean() for k in range(1, n)]
    print("mean ||phi(s) - phi(g)|| by |s - g|:", np.round(by_steps, 2))
    assert all(b > a for a, b in zip(by_steps, by_steps[1:]))
    assert np.corrcoef(distance[steps > 0], steps[steps > 0])[0, 1] > 0.9
