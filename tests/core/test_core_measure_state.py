"""``measure_state=segment``: B reads a uniformly drawn state of each K-step segment (the loss it enters,
equality with the default when that state is s', and the refusals; the sampler's rows are tested in
tests/data/test_data_sampler_steps.py)."""

from __future__ import annotations

import pytest
import torch

from fbperl import losses
from fbperl.agents import config_for, make_agent
from fbperl.batch import Batch
from fbperl.config import set_key, validate
from fbperl.errors import ConfigError

OBS_DIM, ACTION_DIM, BATCH = 4, 2, 32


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
    total, metrics, forward, backward, _, _ = agent._fb_terms(batch.obs, batch.action, batch.next_obs,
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
