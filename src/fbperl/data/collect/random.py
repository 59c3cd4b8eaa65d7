"""Uniform random exploration: a_t ~ U[-1, 1]^dA, i.i.d. per step."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fbperl.data.collect.base import Explorer


@dataclass
class RandomConfig:
    """The random collector has nothing to tune."""


class RandomExplorer(Explorer):
    name = "random"
    Config = RandomConfig

    def act(self, obs: np.ndarray, env_ids: list[int]) -> np.ndarray:
        return self.rng.uniform(-1.0, 1.0, size=(len(obs), self.action_dim)).astype(np.float32)
