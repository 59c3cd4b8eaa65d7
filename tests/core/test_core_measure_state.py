"""``measure_state=segment``: B reads a uniformly drawn state of each K-step segment (sampler rows, the loss
it enters, equality with the default when that state is s', and the refusals)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from fbperl import losses
from fbperl.agents import config_for, make_agent
from fbperl.batch import Batch
from fbperl.config import set_key, validate
from fbperl.data import Dataset, TransitionSampler
from fbperl.data.collect import collect
from fbperl.errors import ConfigError

OBS_DIM, ACTION_DIM, BATCH = 4, 2, 32


@pytest.fixture(scope="module")
def held(tmp_path_factory):
    path = tmp_path_factory.mktemp("held") / "maze"
    collect("point_mass_maze", "random", 400, path, seed=0, episode_length=100, options={"hold": 10},
            progress=False, start="anywhere")
    return Dataset.open(path)


def test_segment_states_are_the_next_observations_of_rows_inside_the_segment(held):
    sampler = TransitionSampler(held, batch_size=256, seed=3, steps=4, segment_states=True)
    rows, offsets = sampler.sample_indices(), sampler.sample_segment_offsets(256)
    batch = sampler.batch_at(rows, offsets)
    next_obs = np.asarray(held.array("next_observation"))
    np.testing.assert_array_equal(batch.next_obs.numpy(), next_obs[rows + 3])  # the bootstrap state is unchanged
    np.testing.assert_array_equal(batch.measure_obs.numpy(), next_obs[rows + offsets])  # s_{t+k}, k = offset + 1
    assert set(offsets.tolist()) == {0, 1, 2, 3}
    # sample() draws rows then offsets from the one generator, so a saved state replays the same batches
    state = sampler.state_dict()
    first = sampler.sample()
    sampler.load_state_dict(state)
    again = sampler.sample()
    assert torch.equal(first.measure_obs, again.measure_obs) and torch.equal(first.obs, again.obs)
    assert TransitionSampler(held, batch_size=8, seed=3, steps=4).sample().measure_obs is None  # off by default
    with pytest.raises(ValueError, match="values in 0..3"):
        sampler.batch_at(rows, offsets + 1)
    with pytest.raises(ConfigError, match="needs transition_steps > 1"):
        TransitionSampler(held, steps=1, segment_states=True)


def build(**overrides):
    cfg = config_for("fb", "demo")
    for key, value in {"batch_size": BATCH, "z_dim": 8, "q_heads": 1, "policy_noise": 0.0,
                       "transition_steps": 4, "measure_state": "segment", **overrides}.items():
        set_key(cfg, key, value)
    torch.manual_seed(0)
    return make_agent(cfg, OBS_DIM, ACTION_DIM)


def make_batch(seed: int = 0) -> Batch:
    g = torch.Generator().manual_seed(seed)
    obs, next_obs, measure_obs = (torch.randn(BATCH, OBS_DIM, generator=g) for _ in range(3))
    return Batch(obs=obs, action=torch.rand(BATCH, ACTION_DIM, generator=g) * 2 - 1, next_obs=next_obs,
                 discount=torch.ones(BATCH), measure_obs=measure_obs)


def test_b_reads_the_segment_state_and_the_target_bootstraps_from_the_next_state():
    agent, batch = build(), make_batch()
    z = agent.sample_z(batch.next_obs)
    gamma = torch.full((BATCH,), agent.cfg.agent.discount)
    total, metrics, forward, backward, _ = agent._fb_terms(batch.obs, batch.action, batch.next_obs,
                                                           batch.measure_obs, z, gamma, torch.zeros(BATCH, ACTION_DIM))
    model = agent.model
    with torch.no_grad():
        next_action = model.actor(batch.next_obs, z)
        target = (agent.target_forward(batch.next_obs, next_action, z)[0] @ agent.target_backward(batch.measure_obs).T)
    b_u = model.backward_map(batch.measure_obs)
    fb, _, diag = losses.fb_measure_loss_factored(model.forward_map(batch.obs, batch.action, z), b_u, target, gamma)
    ortho = losses.orthonormality_loss(b_u)[0]
    torch.testing.assert_close(backward, b_u)
    torch.testing.assert_close(metrics["fb_loss"], fb)
    torch.testing.assert_close(total, fb + agent.cfg.agent.ortho_coef * ortho)
    # the positive of row i is F_i . B(u_i), not F_i . B(s'_i)
    torch.testing.assert_close(diag, -(forward[0] * b_u).sum(-1).mean())


def test_a_segment_state_equal_to_the_next_state_is_the_default_update():
    seg, plain = build(), build(measure_state="next")
    batch = make_batch()
    same = Batch(obs=batch.obs, action=batch.action, next_obs=batch.next_obs, discount=batch.discount,
                 measure_obs=batch.next_obs)
    default = Batch(obs=batch.obs, action=batch.action, next_obs=batch.next_obs, discount=batch.discount)
    for _ in range(3):
        seg.update(same)
        plain.update(default)
    for p, q in zip(seg.model.parameters(), plain.model.parameters()):
        torch.testing.assert_close(p, q)


@pytest.mark.parametrize("agent, overrides, message", [
    ("fb", {"transition_steps": 1}, "needs transition_steps > 1"),
    ("fbperl-reg", {"transition_steps": 4}, "fbperl-reg bootstraps from B"),
    ("hilp", {"transition_steps": 4}, "hilp bootstraps from B"),
])
def test_segment_states_are_refused_where_they_do_not_fit(agent, overrides, message):
    cfg = config_for(agent, "demo")
    for key, value in {**overrides, "measure_state": "segment"}.items():
        set_key(cfg, key, value)
    with pytest.raises(ConfigError, match=message):
        validate(cfg)
