"""Where gradients go: B regulariser into B and F, O's loss not into F, targets only by Polyak,
the actor step leaves F/B alone and the FB step leaves the actor alone."""

from __future__ import annotations

import pytest
import torch

from fbperl import losses
from fbperl.agents import config_for, make_agent
from fbperl.batch import Batch
from fbperl.config import ConfigError, set_key, validate

OBS_DIM, ACTION_DIM, BATCH = 6, 3, 64


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    before = torch.get_num_threads()
    torch.set_num_threads(1)  # small tensors; extra threads only contend on a shared machine
    yield
    torch.set_num_threads(before)


def build(agent_name: str, **overrides):
    cfg = config_for(agent_name, "demo")
    for key, value in {"batch_size": BATCH, "z_dim": 16, **overrides}.items():
        set_key(cfg, key, value)
    return make_agent(cfg, OBS_DIM, ACTION_DIM)


def make_batch(seed: int = 0) -> Batch:
    g = torch.Generator().manual_seed(seed)
    return Batch(obs=torch.randn(BATCH, OBS_DIM, generator=g),
                 action=torch.rand(BATCH, ACTION_DIM, generator=g) * 2 - 1,
                 next_obs=torch.randn(BATCH, OBS_DIM, generator=g),
                 discount=torch.ones(BATCH))


def snapshot(module: torch.nn.Module) -> list[torch.Tensor]:
    return [p.detach().clone() for p in module.parameters()]


def unchanged(module: torch.nn.Module, before: list[torch.Tensor]) -> bool:
    return all(torch.equal(p, q) for p, q in zip(module.parameters(), before))


def grad_norm(module: torch.nn.Module) -> float:
    return sum(float(p.grad.abs().sum()) for p in module.parameters() if p.grad is not None)


def zero_grads(*modules: torch.nn.Module) -> None:
    for m in modules:
        m.zero_grad(set_to_none=True)


def regulariser_inputs():
    """fbperl-reg's model and O, and the B regulariser's inputs on one batch: (model, O, z, F.z, B(s'), O(s').z)."""
    agent = build("fbperl-reg")
    model, value, batch = agent.model, agent.in_sample_value, make_batch()
    z = agent.sample_z(batch.next_obs)
    f_dot_z = (model.forward_map(batch.obs, batch.action, z) * z).sum(-1).min(0).values
    next_b = model.backward_map(batch.next_obs)
    next_o = (value(batch.next_obs, z) * z).sum(-1)
    return model, value, z, f_dot_z, next_b, next_o


def test_b_regulariser_gradient_reaches_b_and_f_but_not_o():
    model, value, z, f_dot_z, next_b, next_o = regulariser_inputs()
    zero_grads(model, value)
    losses.b_regulariser_loss(f_dot_z, next_b, z, next_o, 0.98).backward()
    assert grad_norm(model.backward_map) > 0  # through the implicit reward: B is not detached
    assert grad_norm(model.forward_map) > 0
    assert grad_norm(value) == 0  # O's target term is a stop-gradient


def test_b_regulariser_with_detached_reward_trains_f_only_and_keeps_its_value():
    model, value, z, f_dot_z, next_b, next_o = regulariser_inputs()
    literal = losses.b_regulariser_loss(f_dot_z, next_b, z, next_o, 0.98)
    zero_grads(model, value)
    detached = losses.b_regulariser_loss(f_dot_z, next_b, z, next_o, 0.98, detach_reward=True)
    detached.backward()
    torch.testing.assert_close(detached, literal)  # same loss value, only the gradient's path differs
    assert all(p.grad is None for p in model.backward_map.parameters())
    assert grad_norm(model.forward_map) > 0
    assert grad_norm(value) == 0


def test_b_regulariser_with_detached_covariance_still_trains_b_and_keeps_its_value():
    model, value, z, f_dot_z, next_b, next_o = regulariser_inputs()
    literal = losses.b_regulariser_loss(f_dot_z, next_b, z, next_o, 0.98, ridge=0.1)
    zero_grads(model, value)
    literal.backward(retain_graph=True)
    literal_b = [p.grad.clone() for p in model.backward_map.parameters()]
    zero_grads(model, value)
    row_only = losses.b_regulariser_loss(f_dot_z, next_b, z, next_o, 0.98, ridge=0.1, detach_covariance=True)
    row_only.backward()
    torch.testing.assert_close(row_only, literal)
    assert grad_norm(model.backward_map) > 0 and grad_norm(model.forward_map) > 0 and grad_norm(value) == 0
    assert not all(torch.allclose(p.grad, g) for p, g in zip(model.backward_map.parameters(), literal_b))


def test_o_losses_give_f_no_gradient():
    """L_O (expectile along z) and the orthogonal regression of O on F train O only."""
    agent = build("fbperl-reg")
    model, value, batch = agent.model, agent.in_sample_value, make_batch()
    z = agent.sample_z(batch.next_obs)
    zero_grads(model, value)
    forward = model.forward_map(batch.obs, batch.action, z)
    f_dot_z = (forward * z).sum(-1).min(0).values
    o_vector = value(batch.obs, z)
    o_dot_z = (o_vector * z).sum(-1)
    loss = losses.in_sample_value_loss(f_dot_z, o_dot_z, 0.7)
    loss = loss + losses.orthogonal_regression_loss(forward.mean(0), o_vector, z)
    loss.backward()
    assert all(p.grad is None for p in model.forward_map.parameters())
    assert all(p.grad is None for p in model.backward_map.parameters())
    assert grad_norm(value) > 0


def test_without_the_in_sample_target_fbperl_reg_bootstraps_with_fbs_own_target_and_o_only_regularises():
    """in_sample_target=false: T = F^-(s', clip(pi(s', z) + noise), z)^T B^-(s'), O does not enter it."""
    agent = build("fbperl-reg", in_sample_target=False)
    model, batch = agent.model, make_batch()
    z = agent.sample_z(batch.next_obs)
    noise = agent._target_noise(batch.next_obs)
    assert noise is not None and noise.shape == (BATCH, ACTION_DIM)  # TD3 smoothing, as in fb
    with torch.no_grad():
        target = agent._target_measure(batch.next_obs, z, noise, batch.next_obs)
        action = (model.actor(batch.next_obs, z) + (0.2 * noise).clamp(-0.3, 0.3)).clamp(-1, 1)
        by_hand = agent.target_forward(batch.next_obs, action, z).min(0).values @ agent.target_backward(batch.next_obs).T
        torch.nn.init.constant_(next(agent.in_sample_value.parameters()), 3.0)  # O changed: the target is not
        again = agent._target_measure(batch.next_obs, z, noise, batch.next_obs)
    torch.testing.assert_close(target, by_hand)
    torch.testing.assert_close(again, target)
    literal = build("fbperl-reg")
    assert literal._target_noise(batch.next_obs) is None  # thesis-literal: O(s', z) needs no target action
    metrics = agent.update(batch)
    assert {"o_loss", "b_reg_loss"} <= set(metrics)  # O still trains, for the B regulariser's bootstrap


def q_loss_terms(agent):
    """The FB terms of one batch for an agent bootstrapping its regulariser with FB's target, and that target by
    hand: (the terms' arguments, metrics, B(s'), F.z, z, discount, F^-(s', a', z).z with a' the smoothed action)."""
    batch = make_batch()
    z = agent.sample_z(batch.next_obs)
    noise = agent._target_noise(batch.next_obs)
    discount = agent._discount(batch)
    args = (batch.obs, batch.action, batch.next_obs, batch.next_obs, z, discount, noise)
    with torch.no_grad():
        _, metrics, _, backward, f_dot_z, _ = agent._fb_terms(*args)
        action = (agent.model.actor(batch.next_obs, z) + (0.2 * noise).clamp(-0.3, 0.3)).clamp(-1, 1)
        target_q = (agent.target_forward(batch.next_obs, action, z) * z).sum(-1).min(0).values
    return args, metrics, backward, f_dot_z, z, discount, target_q


def test_b_regulariser_bootstrapped_with_fbs_target_is_the_implicit_reward_q_loss_and_ignores_o():
    """b_reg_bootstrap=target_f: L_B = mean (F.z - r_hat(s') - gamma F^-(s', a', z).z)^2 (thesis eq. 4.7), a' the
    smoothed target action of FB's own target; O neither enters it nor is read for it."""
    no_dropout = {"f_dropout": 0.0, "b_dropout": 0.0}  # two calls of the FB terms draw the same F and B
    agent = build("fbperl-reg", in_sample_target=False, b_reg_bootstrap="target_f", b_reg_ridge=0.1, **no_dropout)
    assert not agent._reads_next_o()
    args, metrics, backward, f_dot_z, z, discount, target_q = q_loss_terms(agent)
    with torch.no_grad():
        reward = losses.implicit_reward(backward, z, ridge=0.1)
        by_hand = (f_dot_z - reward - discount * target_q).pow(2).mean()
        torch.nn.init.constant_(next(agent.in_sample_value.parameters()), 3.0)  # O changed: L_B is not
        again = agent._fb_terms(*args)[1]["b_reg_loss"]
    torch.testing.assert_close(metrics["b_reg_loss"], by_hand)
    torch.testing.assert_close(again, metrics["b_reg_loss"])
    with_o = build("fbperl-reg", in_sample_target=False, b_reg_ridge=0.1, **no_dropout)  # the default: O(s', z).z
    with torch.no_grad():
        assert not torch.allclose(with_o._fb_terms(*args)[1]["b_reg_loss"], by_hand)


def test_b_regulariser_bootstrap_is_validated():
    cfg = config_for("fbperl-reg", "demo")
    set_key(cfg, "b_reg_bootstrap", "target_f")
    with pytest.raises(ConfigError, match="needs in_sample_target=false"):
        validate(cfg)
    set_key(cfg, "in_sample_target", False)
    validate(cfg)
    set_key(cfg, "b_reg_bootstrap", "fb")
    with pytest.raises(ConfigError, match="choose one of: o, target_f"):
        validate(cfg)


def test_whitened_b_regulariser_rewards_b_dot_z_in_the_agents_loss():
    """b_reg_reward=whitened: L_B = mean (F.z - B(s').z - gamma F^-(s', a', z).z)^2, no covariance inverse."""
    no_dropout = {"f_dropout": 0.0, "b_dropout": 0.0}
    agent = build("fbperl-reg", in_sample_target=False, b_reg_bootstrap="target_f", b_reg_reward="whitened",
                  b_reg_detach_reward=True, **no_dropout)
    _, metrics, backward, f_dot_z, z, discount, target_q = q_loss_terms(agent)
    with torch.no_grad():
        by_hand = (f_dot_z - (backward * z).sum(-1) - discount * target_q).pow(2).mean()
        inverse = (f_dot_z - losses.implicit_reward(backward, z) - discount * target_q).pow(2).mean()
    torch.testing.assert_close(metrics["b_reg_loss"], by_hand)
    assert not torch.allclose(by_hand, inverse)  # a random B is not orthonormal: the two rewards differ
    assert agent.update(make_batch())["b_reg_loss"].isfinite()


def test_b_regulariser_reward_is_validated():
    cfg = config_for("fbperl-reg", "demo")
    set_key(cfg, "b_reg_reward", "whitened")
    validate(cfg)
    set_key(cfg, "b_reg_ridge", 0.1)
    with pytest.raises(ConfigError, match="b_reg_reward=whitened has no covariance to invert"):
        validate(cfg)
    set_key(cfg, "b_reg_reward", "pinv")
    with pytest.raises(ConfigError, match="choose one of: inverse_covariance, whitened"):
        validate(cfg)


@pytest.mark.parametrize("agent_name", ["fb", "fbperl-reg"])
def test_targets_get_no_gradient_and_move_by_polyak_only(agent_name):
    agent = build(agent_name)
    alpha = agent.cfg.agent.polyak
    old_f, old_b = snapshot(agent.target_forward), snapshot(agent.target_backward)
    agent.update(make_batch())
    agent.update(make_batch(1))  # two updates: the second starts from targets != online
    old_f, old_b = snapshot(agent.target_forward), snapshot(agent.target_backward)
    agent.update(make_batch(2))
    for online, target, old in ((agent.model.forward_map, agent.target_forward, old_f),
                                (agent.model.backward_map, agent.target_backward, old_b)):
        for p_online, p_target, p_old in zip(online.parameters(), target.parameters(), old):
            assert not p_target.requires_grad and p_target.grad is None
            # target <- (1 - alpha) target_old + alpha online (online after this update's step)
            torch.testing.assert_close(p_target, (1 - alpha) * p_old + alpha * p_online, rtol=0, atol=1e-6)
        assert not unchanged(target, old)


def test_actor_step_changes_only_the_actor():
    agent = build("fbperl-light")
    batch = make_batch()
    z = agent.sample_z(batch.next_obs)
    f, b, t_f, t_b = (snapshot(m) for m in (agent.model.forward_map, agent.model.backward_map,
                                             agent.target_forward, agent.target_backward))
    actor = snapshot(agent.model.actor)
    agent._update_actor(batch.obs, z, batch.action)
    assert unchanged(agent.model.forward_map, f) and unchanged(agent.model.backward_map, b)
    assert unchanged(agent.target_forward, t_f) and unchanged(agent.target_backward, t_b)
    assert not unchanged(agent.model.actor, actor)


def test_awr_actor_regresses_onto_dataset_actions_weighted_by_f_minus_o_and_trains_the_actor_only():
    agent = build("fbperl-reg", actor_objective="awr", actor_awr_temperature=2.0, f_dropout=0.0, b_dropout=0.0)
    batch = make_batch()
    z = agent.sample_z(batch.next_obs)
    with torch.no_grad():
        q = (agent.model.forward_map(batch.obs, batch.action, z) * z).sum(-1).min(0).values
        advantage = q - (agent.in_sample_value(batch.obs, z) * z).sum(-1)
        weights = torch.exp(2.0 * advantage / advantage.std()).clamp(max=100.0)
        by_hand = (weights * (agent.model.actor(batch.obs, z) - batch.action).pow(2).sum(-1)).mean()
    loss, q_data = agent._actor_terms(batch.obs, z, batch.action)
    torch.testing.assert_close(loss, by_hand)
    torch.testing.assert_close(q_data, q)
    others = [snapshot(m) for m in (agent.model.forward_map, agent.model.backward_map, agent.in_sample_value)]
    actor = snapshot(agent.model.actor)
    agent._update_actor(batch.obs, z, batch.action)
    assert all(unchanged(m, before) for m, before in
               zip((agent.model.forward_map, agent.model.backward_map, agent.in_sample_value), others))
    assert not unchanged(agent.model.actor, actor)


def test_td3_bc_actor_adds_the_pull_towards_dataset_actions():
    agent = build("fb", actor_objective="td3_bc", actor_bc_alpha=2.5)
    batch = make_batch()
    z = agent.sample_z(batch.next_obs)
    loss, q = agent._actor_terms(batch.obs, z, batch.action)
    with torch.no_grad():
        bc = (agent.model.actor(batch.obs, z) - batch.action).pow(2).mean()
    torch.testing.assert_close(loss, -2.5 * q.mean() / q.abs().mean() + bc)
    assert agent.update(batch)["actor_loss"].isfinite()


def test_actor_objective_is_validated():
    for agent_name, key, value, message in (
            ("fb", "actor_objective", "awr", "needs o_network=true"),
            ("hilp", "actor_objective", "td3_bc", "is for the FB family"),
            ("fb", "actor_objective", "bc", "choose one of: ddpg, td3_bc, awr"),
            ("fb", "actor_bc_alpha", 0.0, "must be > 0")):
        cfg = config_for(agent_name, "demo")
        with pytest.raises(ConfigError, match=message):
            set_key(cfg, key, value)  # a name outside the choices fails here, the rest in validate
            validate(cfg)
    cfg = config_for("fb", "demo")
    set_key(cfg, "actor_objective", "td3_bc")
    with pytest.raises(ConfigError, match="needs a continuous action space"):
        make_agent(cfg, OBS_DIM, 4, discrete=True)


@pytest.mark.parametrize("agent_name", ["fb", "fbperl-reg"])
def test_fb_step_leaves_the_actor_unchanged(agent_name):
    agent = build(agent_name)
    batch = make_batch()
    z = agent.sample_z(batch.next_obs)
    actor, f, b = (snapshot(m) for m in (agent.model.actor, agent.model.forward_map, agent.model.backward_map))
    agent._update_fb(batch, z)
    assert unchanged(agent.model.actor, actor)
    assert all(p.grad is None for p in agent.model.actor.parameters())
    assert not unchanged(agent.model.forward_map, f) and not unchanged(agent.model.backward_map, b)
    if agent.in_sample_value is not None:
        assert grad_norm(agent.in_sample_value) > 0  # O trains in the same step, with the same optimiser


def test_stale_actor_gradients_on_f_do_not_leak_into_the_fb_step():
    """The actor step back-propagates through F; the FB step must start from fresh gradients."""
    reference = build("fbperl-light", f_dropout=0.0)
    polluted = build("fbperl-light", f_dropout=0.0)
    batch = make_batch()
    z = reference.sample_z(batch.next_obs)
    polluted.sample_z(batch.next_obs)  # keep the two generators in step
    polluted._update_actor(batch.obs, z)  # leaves .grad on F's parameters
    polluted.model.actor.load_state_dict(reference.model.actor.state_dict())
    reference._update_fb(batch, z)
    polluted._update_fb(batch, z)
    for p, q in zip(reference.model.forward_map.parameters(), polluted.model.forward_map.parameters()):
        torch.testing.assert_close(p, q, rtol=0, atol=0)


def test_annealed_b_regulariser_weight_falls_linearly_to_zero_and_scales_only_the_regulariser():
    """b_reg_anneal_from / b_reg_anneal_steps: the weight is b_reg_coef until update 100, then falls linearly to 0 over
    200 updates; the FB terms add weight x L_B and nothing else changes with it."""
    no_dropout = {"f_dropout": 0.0, "b_dropout": 0.0}
    keys = {"in_sample_target": False, "b_reg_bootstrap": "target_f", "b_reg_reward": "whitened", "b_reg_coef": 0.1,
            **no_dropout}
    agent = build("fbperl-reg", b_reg_anneal_from=100, b_reg_anneal_steps=200, **keys)
    weights = [agent.b_reg_weight(step) for step in (0, 100, 150, 200, 299, 300, 10_000)]
    assert weights == pytest.approx([0.1, 0.1, 0.075, 0.05, 0.0005, 0.0, 0.0])
    assert build("fbperl-reg", **keys).b_reg_weight(10_000) == 0.1  # anneal_steps 0: constant (SPEC)
    assert build("fbperl-reg", **keys)._b_reg_weight() is None
    args, metrics, *_ = q_loss_terms(agent)
    with torch.no_grad():
        totals = [agent._fb_terms(*args, None, torch.tensor(w))[0] for w in (0.0, 0.03)]
        constant = agent._fb_terms(*args)  # no weight given: b_reg_coef
    torch.testing.assert_close(totals[1] - totals[0], 0.03 * metrics["b_reg_loss"], rtol=1e-4, atol=1e-4)
    torch.testing.assert_close(constant[0] - totals[0], 0.1 * metrics["b_reg_loss"], rtol=1e-4, atol=1e-4)
    agent.step = 150
    assert "b_reg_weight" not in metrics and float(agent.update(make_batch())["b_reg_weight"]) == pytest.approx(0.075)


@pytest.mark.parametrize("overrides, message", [
    ({"b_reg_anneal_steps": -1}, "must be >= 0"),
    ({"b_reg_coef": 0.0, "b_reg_anneal_steps": 100}, "needs b_reg_coef > 0"),
])
def test_b_regulariser_anneal_is_validated(overrides, message):
    cfg = config_for("fbperl-reg", "demo")
    for key, value in overrides.items():
        set_key(cfg, key, value)
    with pytest.raises(ConfigError, match=message):
        validate(cfg)
