"""What every exploration agent offers the collection loop."""

from __future__ import annotations

import typing
from dataclasses import asdict, fields
from typing import Any

import numpy as np

from fbperl.config import coerce_value
from fbperl.errors import ConfigError


class Explorer:
    """Acts in ``n_envs`` lock-stepped environments and learns from what it sees.

    The loop calls ``begin_episode(i)`` when environment i resets, ``act(obs)`` with the stacked
    observations (B, dO) of the running environments ``env_ids``, then ``observe`` with the
    transitions those actions produced. ``state_dict`` must hold everything but the replay;
    ``refill`` rebuilds the replay from stored transitions on ``--resume``.
    """

    name = "base"
    Config: type = object
    domains: tuple[str, ...] | None = None  # the domains it can drive (None: any)

    def __init__(self, obs_dim: int, action_dim: int, seed: int, config: Any = None):
        self.obs_dim, self.action_dim = obs_dim, action_dim
        self.rng = np.random.default_rng(seed)
        self.config = config
        self.transitions_seen = 0

    def begin_episode(self, env_id: int) -> None:
        """Environment ``env_id`` starts a new episode."""

    def act(self, obs: np.ndarray, env_ids: list[int]) -> np.ndarray:
        raise NotImplementedError

    def observe(self, obs: np.ndarray, action: np.ndarray, next_obs: np.ndarray, env_ids: list[int]) -> None:
        """Transitions (B rows) just collected; learners store them and update on schedule."""
        self.transitions_seen += len(obs)

    def refill(self, obs: np.ndarray, action: np.ndarray, next_obs: np.ndarray) -> None:
        """Re-insert stored transitions into the replay after a resume."""

    def stats(self) -> dict[str, float]:
        """A few scalars for the progress bar."""
        return {}

    def state_dict(self) -> dict[str, Any]:
        return {"rng": self.rng.bit_generator.state, "transitions_seen": self.transitions_seen}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.rng.bit_generator.state = state["rng"]
        self.transitions_seen = state["transitions_seen"]


def build_config(config_type: type, overrides: dict[str, Any] | None, algo: str):
    """A ``config_type`` dataclass with ``overrides`` applied; ConfigError names unknown keys."""
    overrides = dict(overrides or {})
    valid = {f.name: f for f in fields(config_type)}
    unknown = sorted(set(overrides) - set(valid))
    if unknown:
        raise ConfigError(f"unknown {algo} collector option(s) {', '.join(unknown)}; valid: {', '.join(valid)}")
    base, hints = asdict(config_type()), typing.get_type_hints(config_type)
    for key, value in overrides.items():
        try:
            base[key] = coerce_value(key, hints[key], value)  # the agent config's strict conversion
        except ConfigError as exc:
            raise ConfigError(f"{algo} collector option {exc}") from None
    return config_type(**base)
