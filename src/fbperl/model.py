"""The inference-time model: F, B, actor, z inference and ``act(obs, z)``; nothing about training.

Usable on its own::

    model = FBModel.load("runs/maze/model")
    z = model.infer_z_from_goal(goal_obs)
    action = model.act(obs, z)
"""

from __future__ import annotations

import copy
import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from fbperl.config import NetworkConfig, network_config
from fbperl.errors import CheckpointError, ConfigError, FbperlError
from fbperl.nets import Actor, BackwardMLP, BackwardTransformer, ForwardMLP, ForwardTransformer
from fbperl.nets.inputs import set_input_statistics, with_input, with_tiles
from fbperl.nets.mlp import project_to_sphere
from fbperl.rundir import MODEL_JSON, MODEL_WEIGHTS, read_model_class

MAX_TILE_FEATURES = 65_536  # tilings x cells^(goal dimensions): the width of a tile one-hot (f_tiles)


@dataclass
class ModelSpec:
    """Everything needed to rebuild an FBModel: dimensions and the network config."""

    obs_dim: int
    action_dim: int  # number of actions when discrete
    z_dim: int
    q_heads: int
    discrete: bool
    arch: NetworkConfig
    discrete_policy: str = "argmax"
    softmax_temperature: float = 0.1
    reward_inference: str = "regression"  # HILP only: how reward labels become a task (agent key hilp_reward_inference)
    # agent key reward_centering; "off" for model.json files saved before it existed, so they infer the z they did
    reward_centering: str = "off"
    planning_recursions: int = 0  # HILP only: test-time waypoint recursions (hilp_planning_recursions)
    planning_states: int = 0  # HILP only: stored waypoint candidates (hilp_planning_states when planning is on)
    planning_knns: int = 50
    b_input_indices: list[int] | None = None  # B sees obs[..., indices] (arch.b_input=goal); None: all of obs
    f_tile_indices: list[int] | None = None  # F and the actor read a tile coding of obs[..., indices] (arch.f_tiles)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_config(cls, cfg, obs_dim: int, action_dim: int, discrete: bool, domain: str | None = None) -> ModelSpec:
        """The spec an agent's config implies for a domain's dimensions (``domain``: for ``b_input=goal``)."""
        a, n = cfg.agent, cfg.arch
        b_indices = (
            None
            if n.b_input == "observation"
            else goal_space_indices(domain, obs_dim, "b_input=goal", "use b_input=observation")
        )
        tile_indices = tiled_indices(domain, obs_dim, "f", n.f_tiles, n.f_tilings)
        h = a.hilp
        return cls(
            obs_dim=obs_dim,
            action_dim=action_dim,
            z_dim=a.z_dim,
            q_heads=a.q_heads,
            discrete=discrete,
            arch=copy.deepcopy(cfg.arch),
            discrete_policy=a.fb.discrete_policy,
            softmax_temperature=a.fb.softmax_temperature,
            reward_inference=h.reward_inference,
            reward_centering=a.reward_centering,
            planning_recursions=h.planning_recursions,
            planning_states=h.planning_states if h.planning_recursions else 0,
            planning_knns=h.planning_knns,
            b_input_indices=b_indices,
            f_tile_indices=tile_indices,
        )

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ModelSpec:
        data = dict(data)
        # older model.json files: removed switches checked and dropped (a B on tiles fails on arch.b_tiles)
        data["arch"] = network_config(data["arch"])
        data.pop("b_tile_indices", None)
        return cls(**data)


def tiled_indices(domain: str | None, obs_dim: int, prefix: str, cells: int, tilings: int) -> list[int] | None:
    """The observation indices the ``{prefix}_tiles`` option codes (the goal space), None when it is off."""
    if not cells:
        return None
    indices = goal_space_indices(domain, obs_dim, f"{prefix}_tiles", f"set {prefix}_tiles=0")
    features = tilings * cells ** len(indices)
    if features > MAX_TILE_FEATURES:
        raise ConfigError(
            f"{prefix}_tiles={cells} with {prefix}_tilings={tilings} on a {len(indices)}-dimensional "
            f"goal space gives {features} one-hot features (at most {MAX_TILE_FEATURES}); "
            "use fewer cells"
        )
    return indices


def goal_space_indices(domain: str | None, obs_dim: int, option: str, off: str) -> list[int]:
    """The observation indices of ``domain``'s goal space (the maze: position x, y), for the option that
    reads it (``b_input=goal``, ``f_tiles``); ``off`` says in the error how to do without one."""
    from fbperl.envs.domains import domain_spec

    if domain is None:
        raise ConfigError(f"{option} needs the dataset's domain (its goal space)")
    spec = domain_spec(domain)
    if spec.goal_indices is None:
        raise ConfigError(f"{option}: domain {domain!r} defines no goal space; {off}")
    if spec.obs_dim != obs_dim:
        raise ConfigError(
            f"{option}: domain {domain!r} observations have {spec.obs_dim} dimensions, the data {obs_dim}"
        )
    return list(spec.goal_indices)


def with_f_inputs(make, spec: ModelSpec) -> nn.Module:
    """A network on F's and the actor's observation input: normalised (``obs_norm``), then with a tile coding of
    its goal space appended (``f_tiles``)."""
    a = spec.arch
    make = with_tiles(make, spec.f_tile_indices, a.f_tiles, a.f_tilings, a.f_tile_extent)
    return with_input(make, spec.obs_dim, normalise=a.obs_norm)


def build_forward(spec: ModelSpec) -> nn.Module:
    a = spec.arch
    if a.f_arch == "mlp":

        def make(obs_dim):
            return ForwardMLP(
                obs_dim,
                spec.action_dim,
                spec.z_dim,
                a.preprocessor_hidden_dim,
                a.preprocessor_feature_dim,
                a.f_hidden_dim,
                a.f_layers,
                spec.q_heads,
            )
    else:

        def make(obs_dim):
            return ForwardTransformer(
                obs_dim,
                spec.action_dim,
                spec.z_dim,
                a.preprocessor_hidden_dim,
                a.preprocessor_feature_dim,
                a.f_hidden_dim,
                a.f_layers,
                a.f_heads,
                a.f_dropout,
                tokens=a.f_tokens,
                heads=spec.q_heads,
            )

    return with_f_inputs(make, spec)


def build_backward(spec: ModelSpec) -> nn.Module:
    a = spec.arch
    if a.b_arch == "mlp":

        def make(obs_dim):
            return BackwardMLP(obs_dim, spec.z_dim, a.b_hidden_dim, a.b_layers)
    else:

        def make(obs_dim):
            return BackwardTransformer(obs_dim, spec.z_dim, a.b_hidden_dim, a.b_layers, a.b_heads, a.b_dropout)

    return with_input(make, spec.obs_dim, spec.b_input_indices, a.obs_norm)


def build_actor(spec: ModelSpec) -> nn.Module | None:
    if spec.discrete:
        return None  # the policy is argmax_a F(s, a, z)^T z
    a = spec.arch

    def make(obs_dim):
        return Actor(
            obs_dim,
            spec.action_dim,
            spec.z_dim,
            a.preprocessor_hidden_dim,
            a.preprocessor_feature_dim,
            a.actor_hidden_dim,
        )

    return with_f_inputs(make, spec)


class FBModel(nn.Module):
    """Forward map F(s, a, z), backward map B(s'), policy pi(s, z)."""

    def __init__(self, spec: ModelSpec):
        super().__init__()
        self.spec = spec
        self.forward_map = build_forward(spec)
        self.backward_map = build_backward(spec)
        self.actor = build_actor(spec)

    @property
    def device(self) -> torch.device:
        """Where the parameters are; remembered until they move (``_apply``: ``.to``, ``.cpu``, ``.cuda``, ...),
        since a rollout asks every step and ``parameters()`` walks every submodule."""
        try:
            return self.__dict__["_device"]
        except KeyError:
            device = self.__dict__["_device"] = next(self.parameters()).device
            return device

    def _apply(self, fn, *args, **kwargs):
        self.__dict__.pop("_device", None)
        return super()._apply(fn, *args, **kwargs)

    def set_observation_statistics(self, mean, std) -> None:
        """Freeze the training data's observation statistics into every normalised input (``obs_norm``)."""
        set_input_statistics(self, mean, std)

    # -- representation ---------------------------------------------------------------------
    def encode_action(self, action: torch.Tensor) -> torch.Tensor:
        """Discrete actions enter F one-hot; continuous ones as they are."""
        if self.spec.discrete:
            return nn.functional.one_hot(action.long(), self.spec.action_dim).float()
        return action

    def forward_values(self, obs: torch.Tensor, action: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """F(s, a, z): (heads, b, d)."""
        return self.forward_map(obs, self.encode_action(action), z)

    def q_values(self, obs: torch.Tensor, action: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """Q_z(s, a) = min_heads F(s, a, z)^T z: (b,)."""
        return (self.forward_values(obs, action, z) * z).sum(-1).amin(0)  # amin: no argmin indices (fast)

    def all_action_q_values(
        self, obs: torch.Tensor, z: torch.Tensor, forward_map: nn.Module | None = None
    ) -> torch.Tensor:
        """Discrete domains: F(s, a, z)^T z for every action, min over heads: (b, n_actions)."""
        forward_map = forward_map or self.forward_map
        b, n = obs.shape[0], self.spec.action_dim
        obs_rep, actions, z_rep = every_action(obs, z, n)
        return (forward_map(obs_rep, actions, z_rep) * z_rep).sum(-1).amin(0).view(b, n)

    def backward(self, obs: torch.Tensor) -> torch.Tensor:
        """B(s'): (b, d), on the sphere of radius sqrt(d)."""
        return self.backward_map(obs)

    # -- acting -----------------------------------------------------------------------------
    def policy(self, obs: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """pi(s, z): tanh actor output, or argmax_a Q_z(s, a) in discrete domains."""
        if self.spec.discrete:
            return self.all_action_q_values(obs, z).argmax(-1)
        return self.actor(obs, z)

    @torch.no_grad()
    def act(self, obs, z):
        """Greedy action for ``obs`` (one state or a batch) and ``z``; numpy in -> numpy out."""
        as_numpy = isinstance(obs, np.ndarray)
        obs_t = as_tensor(obs, self.device)
        z_t = as_tensor(z, self.device)
        single = obs_t.dim() == 1
        if single:
            obs_t = obs_t.unsqueeze(0)
        if z_t.dim() == 1:
            z_t = z_t.expand(obs_t.shape[0], -1)
        if self.training:  # toggling train/eval walks every module: only when needed
            self.eval()
            action = self.policy(obs_t, z_t)
            self.train()
        else:
            action = self.policy(obs_t, z_t)
        if single:
            action = action[0]
        return action.cpu().numpy() if as_numpy else action

    def policy_for(self, z=None, *, goal=None, rewards=None, action_space=None):
        """A plain callable policy (numpy observation in, action out) for ``z``, a ``goal`` or
        ``rewards=(next_observations, rewards)``: :func:`fbperl.policy.policy_for` on this model."""
        from fbperl.policy import policy_for

        return policy_for(self, z, goal=goal, rewards=rewards, action_space=action_space)

    # -- z inference ------------------------------------------------------------------------
    goal_z_depends_on_state = False  # HILP's goal z = phi(g) - phi(s) does; FB's B(g) does not
    reward_z_depends_on_state = False  # HILP with hilp_reward_inference=goal: the reward task is a latent goal

    def z_at(self, task_z: torch.Tensor, obs: torch.Tensor) -> torch.Tensor:
        """The z to act with at ``obs`` for the task code ``infer_z_from_rewards`` returned: FB's z itself."""
        return task_z

    @torch.no_grad()
    def infer_z_from_rewards(self, next_obs, rewards, obs=None, chunk: int = 4096, *, terminal=None) -> torch.Tensor:
        """z_R = sqrt(d) normalise(sum_k (r_k - c) B(s_k)) over labelled next states s_k, c = mean_k r_k when
        ``spec.reward_centering`` centres them (:func:`centres_rewards`; ``terminal``: the transitions' terminal
        flags, for its ``auto``), else 0; ``obs`` unused by FB. Any r -> k r with k > 0 gives the same z (the
        normalisation), k < 0 gives -z: the task of minimising r."""
        obs_t = as_tensor(next_obs, self.device)
        rewards_t = as_tensor(rewards, self.device).reshape(-1)
        if centres_rewards(self.spec.reward_centering, rewards_t, terminal):
            rewards_t = rewards_t - rewards_t.double().mean().to(rewards_t.dtype)
        total = torch.zeros(self.spec.z_dim, device=self.device)
        for start in range(0, obs_t.shape[0], chunk):
            b = self._eval_backward(obs_t[start : start + chunk])
            total += (rewards_t[start : start + chunk, None] * b).sum(0)
        if not torch.isfinite(total).all() or total.norm() == 0:
            return torch.zeros_like(total)  # all-zero rewards: every z is equally good
        return project_to_sphere(total)

    @torch.no_grad()
    def reward_features(self, next_obs, obs=None, chunk: int = 4096) -> torch.Tensor:
        """The features reward inference weighs, one row per labelled transition: B(s') ((n, d); PSM: phi(s'))."""
        obs_t = as_tensor(next_obs, self.device)
        parts = [self._eval_backward(obs_t[start : start + chunk]) for start in range(0, obs_t.shape[0], chunk)]
        return torch.cat(parts) if parts else torch.zeros(0, self.spec.z_dim, device=self.device)

    def reward_fit(self, next_obs, rewards, obs=None) -> float:
        """The share of the labelled rewards' variance that their least-squares fit on [features, 1] explains
        (R^2, :func:`reward_fit`; features: :meth:`reward_features`): near 1, the learnt features can express
        the reward; below :data:`REWARD_FIT_WARNING`, no z can. NaN for constant rewards."""
        return reward_fit(self.reward_features(next_obs, obs=obs), rewards)

    @torch.no_grad()
    def infer_z_from_goal(self, goal_obs, obs=None) -> torch.Tensor:
        """z_g = sqrt(d) normalise(B(s_g)); one goal (obs_dim,) or a batch (n, obs_dim); ``obs`` unused by FB."""
        goal = as_tensor(goal_obs, self.device)
        single = goal.dim() == 1
        z = self._eval_backward(goal.unsqueeze(0) if single else goal)
        return z[0] if single else z

    @torch.no_grad()
    def goal_value(self, obs: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """How near the model rates each ``goal`` from its ``obs``, higher = nearer: Q_z(s, pi(s, z_g)) with z_g
        the goal's z (FB: the discounted successor measure of the goal under the goal's own policy, up to B's
        scale); batches (n, obs_dim) -> (n,). The held-out temporal-rank diagnostic ranks goals by it."""
        z = self.infer_z_from_goal(goal, obs=obs)
        return self.q_values(obs, self.policy(obs, z), z)

    def _eval_backward(self, obs: torch.Tensor) -> torch.Tensor:
        if not self.backward_map.training:
            return self.backward_map(obs)
        self.backward_map.eval()
        out = self.backward_map(obs)
        self.backward_map.train()
        return out

    # -- persistence ------------------------------------------------------------------------
    MODEL_CLASS = "fb"  # model.json's "model_class": the class :func:`fbperl.agents.load_model` rebuilds

    def save(self, directory: str | Path) -> None:
        """Write ``model.safetensors`` + ``model.json`` atomically into ``directory``."""
        from safetensors.torch import save as save_tensors

        from fbperl.files import atomic_write_bytes, atomic_write_json

        directory = Path(directory)
        state = {k: v.detach().cpu().contiguous() for k, v in self.state_dict().items()}
        atomic_write_bytes(directory / MODEL_WEIGHTS, save_tensors(state))
        atomic_write_json(
            directory / MODEL_JSON, {"format": 1, "model_class": self.MODEL_CLASS, "spec": self.spec.to_dict()}
        )

    @classmethod
    def spec_from_dict(cls, data: dict[str, Any]) -> ModelSpec:
        """The spec of a model.json (a subclass may upgrade older files)."""
        return ModelSpec.from_dict(data)

    @classmethod
    def load(cls, directory: str | Path, device: str | torch.device = "cpu") -> FBModel:
        from safetensors.torch import load_file

        directory = Path(directory)
        if not (directory / MODEL_JSON).is_file() or not (directory / MODEL_WEIGHTS).is_file():
            raise CheckpointError(f"{directory} holds no saved model ({MODEL_JSON} + {MODEL_WEIGHTS})")
        kind = read_model_class(directory)
        if kind != cls.MODEL_CLASS and cls is not FBModel:  # FBModel reads any model whose networks it has
            raise CheckpointError(f"{directory} holds a {kind.upper()} model, not a {cls.MODEL_CLASS.upper()} one")
        try:
            spec = cls.spec_from_dict(json.loads((directory / MODEL_JSON).read_text())["spec"])
            model = cls(spec)
            model.load_state_dict(load_file(directory / MODEL_WEIGHTS))
        except Exception as exc:  # safetensors' SafetensorError derives from Exception only
            raise CheckpointError(f"cannot load the model in {directory}: {str(exc).splitlines()[0]}") from None
        return model.to(device).eval()


# Below this R^2 a reward is mostly outside the span of the learnt features and its z stands for its projection,
# another reward: every measured reward that low scored no better than random actions, so fbperl eval and serve
# warn (docs/studies/reward-inference-checks). Independent noise scores about d / n: keep n >= 20 d labelled states.
REWARD_FIT_WARNING = 0.1


def centres_rewards(setting: str, rewards: torch.Tensor, terminal=None) -> bool:
    """Whether reward inference subtracts the labelled rewards' mean (``reward_centering``). ``auto``: yes,
    unless a labelled transition is terminal (``terminal``: flags, None = unknown), where r + c is another
    task (CartPole's constant reward is all of its signal), or the rewards are constant (centred, nothing
    would be left)."""
    if setting in ("on", "off"):
        return setting == "on"
    if setting != "auto":
        raise ConfigError(f"reward_centering={setting!r}: choose one of auto, on, off")
    if terminal is not None and bool(torch.as_tensor(terminal).any()):
        return False
    return rewards.numel() > 1 and bool((rewards != rewards[0]).any())


def reward_fit(features, rewards) -> float:
    """R^2 of the least-squares fit of ``rewards`` (n,) on [``features`` (n, d), 1]: 1 - residual / total sum
    of squares about the mean, in float64. The constant column makes it the same for r, r + c and k r
    (k != 0). NaN when the rewards are constant (nothing to explain). Noise has an expected R^2 of
    about d / n, the floor of a small labelled set."""
    x = np.asarray(features.detach().cpu() if isinstance(features, torch.Tensor) else features, dtype=np.float64)
    y = np.asarray(rewards.detach().cpu() if isinstance(rewards, torch.Tensor) else rewards, dtype=np.float64)
    y = y.reshape(-1)
    if x.ndim != 2 or x.shape[0] != y.shape[0]:
        raise FbperlError(f"reward_fit: {y.shape[0]} rewards for features of shape {tuple(x.shape)}")
    if y.size < 2 or np.ptp(y) == 0 or not np.isfinite(y).all() or not np.isfinite(x).all():
        return float("nan")
    y = y - y.mean()
    total = float(y @ y)
    x = x - x.mean(0)
    coef, *_ = np.linalg.lstsq(x, y, rcond=None)
    residual = y - x @ coef
    return float(min(1.0, max(0.0, 1.0 - float(residual @ residual) / total)))


def every_action(obs: torch.Tensor, z: torch.Tensor, n: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Each state with each of ``n`` one-hot actions, state-major: row i * n + k is (s_i, e_k, z_i)."""
    actions = torch.eye(n, device=obs.device).repeat(obs.shape[0], 1)
    return obs.repeat_interleave(n, 0), actions, z.repeat_interleave(n, 0)


def sample_gaussian_z(n: int, z_dim: int, generator: torch.Generator, device: torch.device) -> torch.Tensor:
    """z ~ N(0, I_d), projected to the sphere of radius sqrt(d)."""
    return project_to_sphere(torch.randn(n, z_dim, generator=generator, device=device))


def sample_training_z(
    backward_map: nn.Module, next_obs: torch.Tensor, z_dim: int, mix_ratio: float, generator: torch.Generator
) -> torch.Tensor:
    """Training z of the FB family: Gaussian on the sqrt(d) sphere or, with probability ``mix_ratio`` per
    sample, ``backward_map`` of a random batch state (the batch's next states, permuted)."""
    gaussian, perm, use_backward = draw_training_z(next_obs.shape[0], z_dim, mix_ratio, generator, next_obs.device)
    if perm is None:
        return gaussian
    with torch.no_grad():
        backward_z = backward_map(next_obs[perm])
    return torch.where(use_backward, backward_z, gaussian)


def draw_training_z(n: int, z_dim: int, mix_ratio: float, generator: torch.Generator, device: torch.device):
    """The random draws of :func:`sample_training_z`, in its order: (Gaussian z, permutation, mask).

    Row i of the training z is B(s'_perm(i)) where the mask is true, else the Gaussian; ``perm`` and the
    mask are None when ``mix_ratio`` is 0. A caller that already computes B(s') for the whole batch can
    form z as ``torch.where(mask, B(s')[perm], gaussian)`` without a second B forward.
    """
    gaussian = sample_gaussian_z(n, z_dim, generator, device)
    if mix_ratio == 0:
        return gaussian, None, None
    perm = torch.randperm(n, generator=generator, device=device)
    use_backward = torch.rand(n, 1, generator=generator, device=device) < mix_ratio
    return gaussian, perm, use_backward


def mix_z(
    gaussian_z: torch.Tensor, backward_z: torch.Tensor, mix_ratio: float, generator: torch.Generator
) -> torch.Tensor:
    """Per sample, with probability ``mix_ratio`` use B(s_random) instead of the Gaussian z."""
    use_backward = torch.rand(gaussian_z.shape[0], 1, generator=generator, device=gaussian_z.device) < mix_ratio
    return torch.where(use_backward, backward_z, gaussian_z)


def as_tensor(x, device: torch.device) -> torch.Tensor:
    if isinstance(x, torch.Tensor):
        return x.to(device)
    array = np.asarray(x, dtype=np.float32)
    if not array.flags.writeable:  # a memory-mapped dataset column: torch warns on (and never writes) read-only memory
        array = array.copy()
    return torch.as_tensor(array, device=device)
