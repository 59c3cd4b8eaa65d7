"""Uniform random exploration: a_t ~ U[-1, 1]^dA, i.i.d. per step, or held for ``hold`` steps.

``hold=1`` is ExoRL's random baseline. On the point-mass maze i.i.d. actions average out: a
200-step episode moves the mass about 0.02 m (the maze is 0.6 m across), so the data is a set of
local jitters. Holding each draw for ``hold`` steps keeps the actions uniform over the box while the
mass builds up speed (measured over 200 steps from random starts: hold 1 -> 0.021 m, 10 -> 0.057 m,
25 -> 0.073 m, 50 -> 0.114 m displacement; velocity spread x1, x2.7, x3.6, x4.0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fbperl.data.collect.base import Explorer
from fbperl.errors import ConfigError


@dataclass
class RandomConfig:
    hold: int = 1  # steps each uniform draw is repeated for (per environment; 1 = i.i.d. per step)


class RandomExplorer(Explorer):
    name = "random"
    Config = RandomConfig

    def __init__(self, obs_dim: int, action_dim: int, seed: int, config: RandomConfig | None = None):
        super().__init__(obs_dim, action_dim, seed, config or RandomConfig())
        if self.config.hold < 1:
            raise ConfigError(f"random collector option hold={self.config.hold}: must be at least 1")
        self._held: dict[int, tuple[np.ndarray, int]] = {}  # env id -> (action, steps left)

    def begin_episode(self, env_id: int) -> None:
        self._held.pop(env_id, None)

    def act(self, obs: np.ndarray, env_ids: list[int]) -> np.ndarray:
        if self.config.hold == 1:  # the historic stream: one draw of (B, dA) per step
            return self.rng.uniform(-1.0, 1.0, size=(len(obs), self.action_dim)).astype(np.float32)
        actions = np.empty((len(obs), self.action_dim), dtype=np.float32)
        for row, env_id in enumerate(env_ids):
            action, left = self._held.get(env_id, (None, 0))
            if left == 0:
                action, left = self.rng.uniform(-1.0, 1.0, size=self.action_dim).astype(np.float32), self.config.hold
            actions[row] = action
            self._held[env_id] = (action, left - 1)
        return actions

    def state_dict(self) -> dict:
        return {**super().state_dict(), "held": {int(k): (v[0].tolist(), int(v[1])) for k, v in self._held.items()}}

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self._held = {int(k): (np.asarray(a, np.float32), int(left)) for k, (a, left) in state.get("held", {}).items()}
