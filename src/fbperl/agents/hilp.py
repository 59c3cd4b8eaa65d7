"""HILP: Hilbert foundation policies (Park, Kreiman & Levine 2024, "Foundation policies with Hilbert
representations"), the non-FB baseline of thesis Table 6.2.

One update:

1. Hilbert representation phi: a goal-conditioned value V(s, g) = -||phi(s) - phi(g)|| trained
   IQL-style (reward -1 until s = g, expectile ``hilp_expectile`` = 0.95 weighted by the sign of the
   advantage, two phi networks and their Polyak targets, the target taking their min);
2. z: Gaussian on the sqrt(d) sphere, or (with probability ``mix_ratio``) the whitened
   phi(s') - phi(s) of a random batch transition;
3. latent critic Q_z(s, a) = F(s, a, z)^T z for the intrinsic reward r_z = (phi(s') - phi(s))^T z,
   TD3-style (two heads, the target from the head with the smaller Q, target policy smoothing);
   F is a successor feature of phi(s') - phi(s), regressed on phi(s') - phi(s) + gamma F^-(s', a', z)
   as in HILP's zero-shot code with ``q_loss=False`` (its walker / cheetah setting; on our tabular
   harness it learns the advantages about twice as well as the scalar Q-loss on r_z);
4. actor maximising min_heads Q_z(s, pi(s, z)).

Zero-shot: z_R = sqrt(d) normalise(argmin_z sum_k (r_k - (phi(s'_k) - phi(s_k))^T z)^2) (least squares);
z_g = sqrt(d) normalise(phi(g) - phi(s)), recomputed at every state (``goal_z_depends_on_state``).

Goal sampling. HILP samples goals from the future of the same trajectory (geometric offset) or uniformly
from the dataset (p = 0.375). With ``hilp_trajectory_goal=future`` (default) the sampler adds ``future_obs``
to each batch: s_{t+k} of the transition's own episode, k >= 1 geometric with continuation
``hilp_goal_discount`` (0.99, HILP's ``future``), cut at the episode's end. With ``next`` (or a batch
without ``future_obs``, e.g. the tabular harness) the trajectory goal is s', the nearest future state
(V(s, s') bootstraps from V(s', s') = 0), and temporal distances to far goals are learnt only by
bootstrapping through V(s', g). On the maze the future goals are what lets phi span rooms within a CPU
budget, and a discount of 0.995 what keeps its distance from saturating between far rooms
(docs/studies/maze-cpu-recipe).

Reward tasks (``hilp_reward_inference``): HILP's least-squares z (``regression``), or ``goal``: the
reward-weighted mean of phi(s') is a latent goal, acted on like a goal (``z_at``).

Hyper-parameters (sources: [Z] HILP's zero-shot code hilp_zsrl, ``SFAgentConfig`` and its README
commands; [G] HILP's goal-conditioned code hilp_gcrl/main.py flags; [S] SPEC 3):
  expectile 0.95 [S, G] ([Z]'s ExoRL runs use 0.5 for reward tasks, 0.9 for goal tasks: ``hilp_expectile=``);
  value discount = ``discount`` 0.98 [Z hilp_discount; 0.96 in its walker command];
  phi: Linear-LayerNorm-Tanh 512, Linear-ReLU 512, Linear d (``hilp_phi_hidden_dim``, ``hilp_phi_layers``)
  [Z phi_hidden_dim]; phi lr = ``hilp_phi_lr_coef`` 5 x ``lr`` [Z lr_coef], phi target Polyak
  ``hilp_phi_polyak`` 0.005 [Z, G tau]; critic/actor lr 1e-4 [Z lr];
  critic target Polyak ``polyak`` 0.01 [Z sf_target_tau]; critic = original FB forward map with two heads,
  actor = FB actor, widths 1024 / 512 [Z hidden_dim, feature_dim]; z_dim 50, mix_ratio 0.5 [Z];
  policy noise 0.2 clipped at 0.3 [Z stddev_schedule, stddev_clip]; batch 1024 [Z]; Adam, no scheduler [Z];
  orthogonal init [Z utils.weight_init]; random-goal probability ``hilp_random_goal`` 0.375 [Z, G p_randomgoal].
HILP ignores ``autocast`` and ``compile``. Discrete actions are supported (the critic is evaluated
for every action; the target and the policy take the argmax), which the tabular tests use.
"""

from __future__ import annotations

from typing import Any

import torch
from torch import nn

from fbperl import losses
from fbperl.agents.persistence import NamedStateMixin
from fbperl.agents.training import frozen_copy, make_optimizer, transition_discount, validation_mode
from fbperl.batch import Batch
from fbperl.config import Config
from fbperl.errors import FbperlError
from fbperl.model import (
    FBModel,
    ModelSpec,
    as_tensor,
    build_actor,
    build_forward,
    centres_rewards,
    every_action,
    mix_z,
    sample_gaussian_z,
)
from fbperl.nets.init import init_weights
from fbperl.nets.inputs import set_input_statistics, with_input
from fbperl.nets.mlp import mlp, project_to_sphere

GOAL_REACHED_EPS = 1e-6  # ||s - g|| below this is "goal reached" (reward 0, no bootstrap)


def hilbert_value(phi_obs: torch.Tensor, phi_goal: torch.Tensor) -> torch.Tensor:
    """V(s, g) = -||phi(s) - phi(g)||, with the squared distance clamped at 1e-6 (finite gradient at s = g)."""
    return -(phi_obs - phi_goal).pow(2).sum(-1).clamp_min(1e-6).sqrt()


def hilbert_value_loss(advantage: torch.Tensor, residual: torch.Tensor, expectile: float) -> torch.Tensor:
    """L = mean |tau - 1[A < 0]| (Q - V)^2: the expectile weight follows the target advantage A (HILP's IQL form)."""
    weight = torch.where(advantage >= 0, expectile, 1.0 - expectile)
    return (weight * residual.pow(2)).mean()


def intrinsic_reward(phi_obs: torch.Tensor, phi_next: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
    """r_z(s, s') = (phi(s') - phi(s))^T z."""
    return ((phi_next - phi_obs) * z).sum(-1)


def successor_feature_loss(forward: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """L = sum_heads mean ||F_h(s, a, z) - [phi(s') - phi(s) + gamma F^-(s', a', z)]||^2 / d (target detached).

    Q_z = F^T z, so this regresses every reward direction z' at once; its z-projection is the TD3
    Q-loss on r_z = (phi(s') - phi(s))^T z (HILP's ``q_loss=False`` form, used for walker and cheetah).
    """
    return (forward - target.detach()).pow(2).mean((-2, -1)).sum()


def build_phi(spec: ModelSpec) -> nn.Module:
    """phi(s): an MLP on the observation (standardised with ``obs_norm``; only the goal space with ``b_input=goal``:
    phi takes B's place)."""
    a = spec.arch

    def make(in_dim):
        return mlp(in_dim, a.hilp_phi_hidden_dim, spec.z_dim, a.hilp_phi_layers)

    return with_input(make, spec.obs_dim, spec.b_input_indices, a.obs_norm)


class HILPModel(FBModel):
    """HILP inference model: phi(s), the latent critic F(s, a, z) (Q_z = F^T z) and the actor pi(s, z).

    It reuses FBModel's acting, action encoding and persistence; phi takes B's place in z inference.
    """

    goal_z_depends_on_state = True
    MODEL_CLASS = "hilp"

    def __init__(self, spec: ModelSpec):
        nn.Module.__init__(self)
        self.spec = spec
        self.forward_map = build_forward(spec)
        self.phi = build_phi(spec)
        self.actor = build_actor(spec)
        if spec.planning_recursions:  # HILP-Plan's waypoint candidates: dataset states saved with the model
            self.register_buffer("planning_obs", torch.zeros(spec.planning_states, spec.obs_dim))
        self._planning_phi: tuple | None = None  # (phi parameter versions, (phi(planning_obs), squared norms))

    def set_planning_states(self, obs) -> None:
        """Store the dataset states HILP-Plan picks waypoints from ((planning_states, obs_dim))."""
        obs = as_tensor(obs, self.device).float()
        if obs.shape != self.planning_obs.shape:
            raise FbperlError(f"planning states of shape {tuple(obs.shape)}, expected {tuple(self.planning_obs.shape)}")
        self.planning_obs.copy_(obs)
        self._planning_phi = None

    def _candidate_features(self) -> tuple[torch.Tensor, torch.Tensor]:
        """phi of the stored planning states and their squared norms, recomputed only when phi's parameters or
        the states changed."""
        key = (
            self.planning_obs._version,
            self.planning_obs.data_ptr(),
            *(p._version for p in self.phi.parameters()),
            *(p.data_ptr() for p in self.phi.parameters()),
        )
        if self._planning_phi is None or self._planning_phi[0] != key:
            features = torch.cat([self.features(chunk) for chunk in self.planning_obs.split(8192)])
            self._planning_phi = (key, (features, features.pow(2).sum(-1)))
        return self._planning_phi[1]

    @torch.no_grad()
    def waypoint(self, phi_goal: torch.Tensor, phi_state: torch.Tensor) -> torch.Tensor:
        """HILP-Plan: ``planning_recursions`` times, phi_goal <- the mean phi of the ``planning_knns`` stored states
        w with the smallest max(||phi(w) - phi(s)||, ||phi(w) - phi_goal||) (the midpoint) -- unless that mean is
        no nearer phi(s) than phi_goal (HILP's code has no such guard: near the goal, the k states around the
        midpoint average to a point beyond it); (n, d) in and out. Without planning, phi_goal itself."""
        if not self.spec.planning_recursions:
            return phi_goal
        candidates, candidates_sq = self._candidate_features()
        k = min(self.spec.planning_knns, candidates.shape[0])

        def squared_distances(points):  # (n, m): ||p||^2 + ||w||^2 - 2 p.w, one matrix product
            cross = torch.addmm(candidates_sq[None], points, candidates.T, alpha=-2.0)
            return cross + points.pow(2).sum(-1, keepdim=True)

        to_state = squared_distances(phi_state)
        for _ in range(self.spec.planning_recursions):
            # the max of two distances ranks as the max of their squares
            spread = torch.maximum(to_state, squared_distances(phi_goal))
            nearest = spread.topk(k, dim=-1, largest=False).indices  # (n, k)
            waypoint = candidates[nearest].mean(1)
            # near the goal, the k states around the midpoint average to a point farther than the goal: keep the goal
            closer = (waypoint - phi_state).norm(dim=-1) < (phi_goal - phi_state).norm(dim=-1)
            phi_goal = torch.where(closer[:, None], waypoint, phi_goal)
        return phi_goal

    def backward(self, obs: torch.Tensor) -> torch.Tensor:
        raise FbperlError("HILP has no backward map B; its state representation is model.features(obs)")

    @torch.no_grad()
    def features(self, obs) -> torch.Tensor:
        """phi(s): (n, d), in eval mode (switched to and back only when training: an evaluation calls this every
        step, and each switch walks every submodule)."""
        if not self.phi.training:
            return self.phi(as_tensor(obs, self.device))
        self.phi.eval()
        try:
            return self.phi(as_tensor(obs, self.device))
        finally:
            self.phi.train()

    @property
    def reward_z_depends_on_state(self) -> bool:
        return self.spec.reward_inference == "goal"

    def z_at(self, task_z: torch.Tensor, obs: torch.Tensor) -> torch.Tensor:
        """The z to act with at ``obs``: z_R itself (``regression``), or sqrt(d) normalise(phi_R - phi(s)) for
        the latent goal phi_R (``goal``); (d,) or (n, d) codes, one obs (obs_dim,) or a batch."""
        if not self.reward_z_depends_on_state:
            return task_z
        state = as_tensor(obs, self.device)
        z = self._z_toward(task_z.reshape(-1, task_z.shape[-1]), state)
        return z[0] if state.dim() == 1 and task_z.dim() == 1 else z

    def _z_toward(self, phi_goal: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        """sqrt(d) normalise(phi_goal - phi(s)) (phi_goal -> HILP-Plan's waypoint with planning): (n, d) for one
        phi_goal (1, d) or one per state (n, d), and states (obs_dim,) or (n, obs_dim)."""
        phi_state = self.features(state.reshape(-1, state.shape[-1]))
        phi_goal = phi_goal.expand(phi_state.shape[0], -1)
        return project_to_sphere(self.waypoint(phi_goal, phi_state) - phi_state)

    @torch.no_grad()
    def infer_z_from_rewards(self, next_obs, rewards, obs=None, *, terminal=None) -> torch.Tensor:
        """The task code of labelled transitions (``spec.reward_inference``), the rewards r_k first centred
        (r_k - mean r) when ``spec.reward_centering`` says so (:func:`fbperl.model.centres_rewards`):

        - ``regression``: z_R = sqrt(d) normalise(pinv(phi(s') - phi(s)) r), least squares of the rewards on phi
          differences (HILP's zero-shot inference); centred, both sides lose their means (a fit with an
          intercept), so r + c gives the z of r. A fixed z.
        - ``goal``: the latent goal phi_R = sum_k r_k+ phi(s'_k) / sum_k r_k+ over the positive (centred: above
          the mean) rewards, acted on as a goal (``z_at``: z = phi_R - phi(s) at every state). For rewards that
          mark a region to reach.
        """
        rewards_t = as_tensor(rewards, self.device).reshape(-1).float()
        centre = centres_rewards(self.spec.reward_centering, rewards_t, terminal)
        if centre:
            rewards_t = rewards_t - rewards_t.double().mean().float()
        if self.spec.reward_inference == "goal":
            weights = rewards_t.clamp_min(0)
            if not torch.isfinite(weights).all() or weights.sum() == 0:
                return torch.zeros(self.spec.z_dim, device=self.device)
            return (weights[:, None] * self.features(next_obs).float()).sum(0) / weights.sum()
        diff = self.reward_features(next_obs, obs=obs).float()
        if centre:
            diff = diff - diff.mean(0)
        z = (torch.linalg.pinv(diff) @ rewards_t[:, None]).squeeze(-1)
        if not torch.isfinite(z).all() or z.norm() == 0:
            return torch.zeros(self.spec.z_dim, device=self.device)
        return project_to_sphere(z)

    @torch.no_grad()
    def reward_features(self, next_obs, obs=None) -> torch.Tensor:
        """What a reward is inferred from: phi(s') - phi(s) (``regression``), phi(s') (``goal``)."""
        if self.spec.reward_inference == "goal":
            return self.features(next_obs)
        if obs is None:
            raise FbperlError("HILP reward inference regresses rewards on phi(s') - phi(s): pass obs=")
        return self.features(next_obs) - self.features(obs)

    @torch.no_grad()
    def infer_z_from_goal(self, goal_obs, obs=None) -> torch.Tensor:
        """z_g = sqrt(d) normalise(phi(g) - phi(s)) (phi(g) replaced by HILP-Plan's waypoint with planning);
        one (goal, state) or batches of them."""
        if obs is None:
            raise FbperlError("HILP's goal z = phi(g) - phi(s) depends on the current state: pass obs=")
        goal, state = as_tensor(goal_obs, self.device), as_tensor(obs, self.device)
        z = self._z_toward(self.features(goal.reshape(-1, goal.shape[-1])), state)
        return z[0] if goal.dim() == 1 and state.dim() == 1 else z

    @torch.no_grad()
    def goal_value(self, obs: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """HILP's own temporal value V(s, g) = -||phi(s) - phi(g)|| (higher = nearer): (n,)."""
        return hilbert_value(self.features(obs), self.features(goal))

    @classmethod
    def spec_from_dict(cls, data: dict[str, Any]) -> ModelSpec:
        """Models saved before phi had its own size keys sized it with B's (``b_hidden_dim``, ``b_layers``)."""
        arch = dict(data["arch"])
        if "hilp_phi_hidden_dim" not in arch:
            arch["hilp_phi_hidden_dim"], arch["hilp_phi_layers"] = arch["b_hidden_dim"], arch["b_layers"]
        return ModelSpec.from_dict({**data, "arch": arch})


class HILPAgent(NamedStateMixin):
    """phi (two value heads + targets), latent critic (+ target), actor, optimisers and the update."""

    def __init__(
        self,
        cfg: Config,
        obs_dim: int,
        action_dim: int,
        discrete: bool = False,
        device: str | torch.device = "cpu",
        domain: str | None = None,
        obs_stats: tuple | None = None,
    ):
        """``domain`` resolves ``b_input=goal`` (phi on the goal space) and ``f_tiles``; ``obs_stats`` = (mean,
        std) of the training observations for ``obs_norm``."""
        self.cfg = cfg
        self.device = torch.device(device)
        a = cfg.agent
        torch.manual_seed(cfg.train.seed)
        spec = ModelSpec.from_config(cfg, obs_dim, action_dim, discrete, domain=domain)
        self.model = HILPModel(spec)
        self.phi2 = build_phi(spec)  # second value head: V = mean of the two, target = their min
        if a.weight_init:
            init_weights(self.model)
            init_weights(self.phi2)
        if obs_stats is not None and cfg.arch.obs_norm:
            self.model.set_observation_statistics(*obs_stats)
            set_input_statistics(self.phi2, *obs_stats)
        self.model.to(self.device)
        self.phi2.to(self.device)
        self.target_phi1, self.target_phi2 = frozen_copy(self.model.phi), frozen_copy(self.phi2)
        self.target_forward = frozen_copy(self.model.forward_map)
        phi_params = list(self.model.phi.parameters()) + list(self.phi2.parameters())
        self.phi_optimizer = make_optimizer(a, phi_params, a.hilp.phi_lr_coef * a.lr)
        self.critic_optimizer = make_optimizer(a, self.model.forward_map.parameters(), a.lr)
        self.actor_optimizer = (
            make_optimizer(a, self.model.actor.parameters(), a.lr_actor) if self.model.actor else None
        )
        self.generator = torch.Generator(device=self.device)
        self.generator.manual_seed(cfg.train.seed + 1)
        self.step = 0
        self.start_acting_average(a.hilp.acting_average_from)

    # -- z and goals ----------------------------------------------------------------------------
    def sample_z(self, phi_diff: torch.Tensor) -> torch.Tensor:
        """Gaussian z, or the whitened phi(s') - phi(s) of a random batch transition (HILP's z mixing);
        ``phi_diff`` = phi(s') - phi(s) of the batch, (b, d)."""
        b, a = phi_diff.shape[0], self.cfg.agent
        gaussian = sample_gaussian_z(b, a.z_dim, self.generator, self.device)
        if a.mix_ratio == 0:
            return gaussian
        perm = torch.randperm(b, generator=self.generator, device=self.device)
        with torch.no_grad():
            diff = phi_diff[perm]
            inv_cov = torch.linalg.pinv(diff.T @ diff / b)
            feature_z = project_to_sphere(diff @ inv_cov)
        return mix_z(gaussian, feature_z, a.mix_ratio, self.generator)

    def sample_goals(self, batch: Batch) -> torch.Tensor:
        """Per row: a random batch state (``hilp_random_goal``), else the trajectory's future state (``future_obs``
        if the batch has it, else s')."""
        a = self.cfg.agent
        future = getattr(batch, "future_obs", None)
        goals = batch.next_obs if future is None else future
        b = len(batch)
        perm = torch.randperm(b, generator=self.generator, device=self.device)
        draw = torch.rand(b, 1, generator=self.generator, device=self.device)
        return torch.where(draw < a.hilp.random_goal, batch.obs[perm], goals)

    # -- update ---------------------------------------------------------------------------------
    def update(self, batch: Batch) -> dict[str, torch.Tensor]:
        """One update of the critic, phi and the actor; returns named scalar metrics (device tensors)."""
        with torch.no_grad():  # phi(s') - phi(s) before phi's step, shared by z mixing and the intrinsic reward
            phi_obs, phi_next = self.model.phi(torch.cat([batch.obs, batch.next_obs])).chunk(2)
            phi_diff = phi_next - phi_obs
        z = self.sample_z(phi_diff)
        metrics = self._update_critic(batch, z, phi_diff)
        metrics.update(self._update_phi(batch))
        if self.model.actor is not None:
            metrics.update(self._update_actor(batch.obs, z))
        self._update_targets()
        metrics["lr"] = torch.tensor(self.critic_optimizer.param_groups[0]["lr"])
        self.step += 1
        self.update_acting_average()
        return metrics

    def validation_loss(self, batch: Batch, generator: torch.Generator) -> dict[str, torch.Tensor]:
        """The update's loss terms on a held-out ``batch``, without an update: ``loss`` = phi's value loss
        (``phi_value_loss``), the critic's successor-feature loss and the actor's Q (``actor_q``); z, goals and
        the target noise drawn from ``generator``."""
        with validation_mode(self, generator, (self.model, self.phi2)):
            phi_obs, phi_next = self.model.phi(torch.cat([batch.obs, batch.next_obs])).chunk(2)
            phi_diff = phi_next - phi_obs
            z = self.sample_z(phi_diff)
            metrics = self._critic_terms(batch, z, phi_diff)[1]
            metrics.update(self._phi_terms(batch)[1])
            if self.model.actor is not None:
                metrics["actor_q"] = self._actor_q(batch.obs, z).mean()
        return {"loss": metrics["phi_value_loss"], **metrics}

    def _update_phi(self, batch: Batch) -> dict[str, torch.Tensor]:
        loss, metrics = self._phi_terms(batch)
        self.phi_optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.phi_optimizer.step()
        return metrics

    def _phi_terms(self, batch: Batch) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """(phi's value loss, its metrics) on ``batch``, with goals from :meth:`sample_goals`."""
        gamma = self.cfg.agent.discount
        goals = self.sample_goals(batch)
        reached = ((batch.obs - goals).norm(dim=-1) < GOAL_REACHED_EPS).float()
        reward, mask = reached - 1.0, 1.0 - reached
        with torch.no_grad():  # one forward per network over the stacked goals, s' and s
            stacked = torch.cat([goals, batch.next_obs, batch.obs])
            target_phi = [net(stacked).chunk(3) for net in (self.target_phi1, self.target_phi2)]
            next_v = [hilbert_value(phi_next, phi_goal) for phi_goal, phi_next, _ in target_phi]
            v_target = [hilbert_value(phi_obs, phi_goal) for phi_goal, _, phi_obs in target_phi]
            advantage = reward + gamma * mask * torch.minimum(*next_v) - 0.5 * (v_target[0] + v_target[1])
            q = [reward + gamma * mask * v for v in next_v]
        online = torch.cat([batch.obs, goals])
        v = [hilbert_value(*net(online).chunk(2)) for net in (self.model.phi, self.phi2)]
        loss = sum(hilbert_value_loss(advantage, qi - vi, self.cfg.agent.hilp.expectile) for qi, vi in zip(q, v))
        return loss, {
            "phi_value_loss": loss.detach(),
            "phi_v": (0.5 * (v[0] + v[1])).detach().mean(),
            "phi_advantage": advantage.mean(),
            "phi_goal_reached": reached.mean(),
        }

    def _target_forward(self, next_obs: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """F^-(s', a', z) of the head with the smaller Q (TD3 min), a' smoothed actor action or greedy: (b, d)."""
        if self.model.spec.discrete:
            b, n = next_obs.shape[0], self.model.spec.action_dim
            f = self.target_forward(*every_action(next_obs, z, n))
            f = f.view(f.shape[0], b, n, -1)  # (heads, b, n, d)
            q = (f * z[None, :, None, :]).sum(-1)  # (heads, b, n)
            best = q.min(0).values.argmax(-1)  # greedy on the min over heads
            f = f[:, torch.arange(b, device=self.device), best]  # (heads, b, d)
        else:
            a = self.cfg.agent
            next_action = self.model.actor(next_obs, z)
            noise = torch.randn(next_action.shape, generator=self.generator, device=self.device)
            next_action = losses.smoothed_target_action(next_action, noise, a.policy_noise, a.noise_clip)
            f = self.target_forward(next_obs, next_action, z)
        head = (f * z).sum(-1).argmin(0)  # (b,)
        return f[head, torch.arange(f.shape[1], device=self.device)]

    def _update_critic(self, batch: Batch, z: torch.Tensor, phi_diff: torch.Tensor) -> dict[str, torch.Tensor]:
        loss, metrics = self._critic_terms(batch, z, phi_diff)
        self.critic_optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.critic_optimizer.step()
        return metrics

    def _critic_terms(
        self, batch: Batch, z: torch.Tensor, phi_diff: torch.Tensor
    ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """(the critic's successor-feature loss, its metrics) on ``batch``."""
        with torch.no_grad():
            discount = transition_discount(batch, self.cfg.agent.discount, self.device)
            target_f = phi_diff + discount[:, None] * self._target_forward(batch.next_obs, z)
            reward = (phi_diff * z).sum(-1)
        forward = self.model.forward_values(batch.obs, batch.action, z)  # (heads, b, d)
        q = (forward * z).sum(-1)
        loss = successor_feature_loss(forward, target_f)
        return loss, {
            "critic_loss": loss.detach(),
            "q": q.detach().mean(),
            "intrinsic_reward": reward.mean(),
            "fz_abs_max": q.detach().abs().max(),
        }

    def _actor_q(self, obs: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """min_heads Q_z(s, pi(s, z)): (b,)."""
        return (self.model.forward_map(obs, self.model.actor(obs, z), z) * z).sum(-1).min(0).values

    def _update_actor(self, obs: torch.Tensor, z: torch.Tensor) -> dict[str, torch.Tensor]:
        q = self._actor_q(obs, z)
        loss = losses.actor_loss(q)
        self.actor_optimizer.zero_grad(set_to_none=True)
        loss.backward(inputs=list(self.model.actor.parameters()))  # F's weight gradients are not needed
        self.actor_optimizer.step()
        return {"actor_loss": loss.detach(), "actor_q": q.detach().mean()}

    @torch.no_grad()
    def _update_targets(self) -> None:
        pairs = [
            (self.model.forward_map, self.target_forward, self.cfg.agent.polyak),
            (self.model.phi, self.target_phi1, self.cfg.agent.hilp.phi_polyak),
            (self.phi2, self.target_phi2, self.cfg.agent.hilp.phi_polyak),
        ]
        for online, target, rate in pairs:
            torch._foreach_lerp_(list(target.parameters()), list(online.parameters()), rate)

    # -- persistence ----------------------------------------------------------------------------
    _MODULES = ("phi2", "target_phi1", "target_phi2", "target_forward")
    _OPTIMIZERS = ("phi_optimizer", "critic_optimizer", "actor_optimizer")

    def parameters_vector(self) -> torch.Tensor:
        """All trainable parameters flattened (for determinism and resume tests)."""
        return torch.cat([p.detach().reshape(-1).cpu() for m in (self.model, self.phi2) for p in m.parameters()])
