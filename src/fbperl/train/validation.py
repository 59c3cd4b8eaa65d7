"""A reward-free score of a checkpoint: the agent's own training losses on held-out transitions.

At every evaluation step the trainer asks :meth:`Validation.losses` for the agent's ``validation_loss`` on
the same ``validation_rows`` transitions of the held-out episodes (:mod:`fbperl.data.validation`), drawn
once with the run's seed, with the same z, goals and noise each time (a generator re-seeded per call), so
two checkpoints are compared on identical inputs. It never touches the agent's generators or weights, so
a run trains exactly as it would without it. ``loss`` is the metric best-val.pt minimises.

Beside the losses, one diagnostic of the acting model itself, ``temporal_rank``: on fixed "ladders" of the
held-out episodes — an anchor state s_t and the later states g_k = s_{t+k} of its own episode, k = 1, 2, 4, ...,
up to 256 steps — the Spearman correlation between the model's ``goal_value(s_t, g_k)`` (FB: Q of the goal's own
policy at the goal's z; HILP: -||phi(s) - phi(g)||) and -k, averaged over anchors. 1 means the model rates
nearer future states as nearer, in order; it needs no reward and no environment, and is unchanged by any
rescaling of the values (which the measure loss is not).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from scipy.stats import rankdata

from fbperl.batch import Batch
from fbperl.config import Config
from fbperl.data.dataset import Dataset
from fbperl.data.sampler import TransitionSampler
from fbperl.rundir import TEMPORAL_RANK

SEED_OFFSET = 53_011  # the validation rows' and z's generators: seed + this (+ 1)
LADDER_SEED_OFFSET = 53_017  # the ladders' anchors: seed + this
LADDERS = 128  # anchors of the temporal-rank diagnostic
LADDER_MAX_OFFSET = 256  # the farthest goal of a ladder, in steps (beyond a discount's horizon ranks are noise)
MIN_LADDER_RUNGS = 3  # offsets 1, 2, 4 at least; with fewer a rank correlation says little


@dataclass(frozen=True)
class Ladders:
    """Anchors s_t (n, obs_dim) and, for each, the goals s_{t+k} (n, K, obs_dim) at the offsets k (K,)."""

    anchors: torch.Tensor
    goals: torch.Tensor
    offsets: tuple[int, ...]

    @classmethod
    def build(cls, held_out: Dataset, seed: int, device: torch.device, n: int = LADDERS) -> Ladders | None:
        """``n`` anchors drawn with ``seed`` among the held-out episodes long enough for the longest ladder
        (offsets 1, 2, 4, ... up to LADDER_MAX_OFFSET and the longest episode); None when even the longest
        episode has room for fewer than MIN_LADDER_RUNGS offsets."""
        starts, stops = held_out.episode_bounds_in_view()
        lengths = stops - starts
        top = min(LADDER_MAX_OFFSET, int(lengths.max()) - 1)
        offsets = [2**i for i in range(int(math.log2(top)) + 1)] if top >= 1 else []
        if len(offsets) < MIN_LADDER_RUNGS:
            return None
        eligible = np.flatnonzero(lengths > offsets[-1])
        rng = np.random.default_rng(seed + LADDER_SEED_OFFSET)
        episodes = rng.choice(eligible, size=n, replace=True)
        rows = starts[episodes] + rng.integers(0, lengths[episodes] - offsets[-1])
        goal_rows = rows[:, None] + np.asarray(offsets)[None, :]
        obs = held_out.gather("observation", np.concatenate([rows, goal_rows.reshape(-1)]))
        obs = torch.as_tensor(np.asarray(obs, dtype=np.float32), device=device)
        return cls(obs[:n], obs[n:].view(n, len(offsets), -1), tuple(offsets))

    def temporal_rank(self, model) -> float:
        """Mean over anchors of Spearman(model.goal_value(s_t, s_{t+k}), -k) over the ladder's offsets (an
        anchor whose values are all equal counts 0: it ranks nothing)."""
        n, k, width = self.goals.shape
        was_training = model.training
        model.eval()
        try:
            values = model.goal_value(self.anchors.repeat_interleave(k, 0), self.goals.reshape(n * k, width))
        finally:
            model.train(was_training)
        ranks = rankdata(values.view(n, k).float().cpu().numpy(), axis=1)
        order = np.arange(k, 0, -1, dtype=float)  # ranks of -k for k increasing: k, ..., 1
        ranks, order = ranks - ranks.mean(1, keepdims=True), order - order.mean()
        spread = np.sqrt((ranks**2).sum(1) * (order**2).sum())
        rho = np.divide((ranks * order).sum(1), spread, out=np.zeros(n), where=spread > 0)
        return float(rho.mean())


class Validation:
    """Fixed held-out batches, on the training device, and the means of an agent's losses over them."""

    def __init__(self, batches: list[Batch], seed: int, device: torch.device, ladders: Ladders | None = None):
        self.batches, self.seed, self.device = batches, int(seed), torch.device(device)
        self.ladders = ladders

    @classmethod
    def build(
        cls, cfg: Config, held_out: Dataset, device: torch.device, discrete: bool, future_discount: float | None
    ) -> Validation:
        """The validation batches of ``held_out`` for ``cfg``'s agent: its batch size, K-step transitions and
        future goals, like its training batches."""
        a, t = cfg.agent, cfg.train
        sampler = TransitionSampler(
            held_out,
            batch_size=a.batch_size,
            seed=t.seed,
            device="cpu",
            discrete=discrete,
            steps=a.transition_steps,
            future_discount=future_discount,
        )
        batches = sampler.fixed_batches(t.validation_rows, a.batch_size, seed=t.seed + SEED_OFFSET)
        ladders = Ladders.build(held_out, t.seed, device)
        return cls([batch.to(device) for batch in batches], t.seed + SEED_OFFSET + 1, device, ladders)

    @property
    def rows(self) -> int:
        return sum(len(batch) for batch in self.batches)

    def losses(self, agent) -> dict[str, float]:
        """{metric: mean over the held-out rows} of ``agent.validation_loss`` (batch means weighted by rows),
        ``loss`` first, then ``temporal_rank`` of the acting model (where the held-out episodes have ladders)."""
        generator = torch.Generator(device=self.device)
        generator.manual_seed(self.seed)
        parts = [(len(batch), agent.validation_loss(batch, generator)) for batch in self.batches]
        sums: dict[str, float] = {}
        for rows, metrics in parts:
            for key, value in metrics.items():
                sums[key] = sums.get(key, 0.0) + rows * float(value)
        out = {key: value / self.rows for key, value in sums.items()}
        if self.ladders is not None:
            out[TEMPORAL_RANK] = self.ladders.temporal_rank(agent.acting_model)
        return out
