"""Scalar sinks beside the run folder's CSVs (:mod:`fbperl.rundir`): TensorBoard and W&B when asked."""

from __future__ import annotations

import logging
from pathlib import Path

from fbperl.errors import require
from fbperl.rundir import TB_DIR

log = logging.getLogger("fbperl.train")


class ScalarSinks:
    """TensorBoard (``tensorboard`` extra) and Weights & Biases (``--wandb``), both optional."""

    def __init__(self, run_dir: Path, tensorboard: bool, wandb_project: str | None, config: dict):
        self.tb = None
        self.wandb = None
        if tensorboard:
            try:
                from torch.utils.tensorboard import SummaryWriter

                self.tb = SummaryWriter(str(Path(run_dir) / TB_DIR))
            except ImportError:
                log.warning("TensorBoard events skipped: pip install 'fbperl[tensorboard]'")
        if wandb_project:
            wandb = require("wandb", "wandb", "--wandb logging")
            self.wandb = wandb.init(project=wandb_project, dir=str(run_dir), config=config,
                                    name=Path(run_dir).name, resume="allow")

    def scalars(self, step: int, values: dict[str, float], prefix: str = "train") -> None:
        if self.tb is not None:
            for key, value in values.items():
                self.tb.add_scalar(f"{prefix}/{key}", value, step)
        if self.wandb is not None:
            self.wandb.log({f"{prefix}/{k}": v for k, v in values.items()}, step=step)

    def close(self) -> None:
        if self.tb is not None:
            self.tb.close()
        if self.wandb is not None:
            self.wandb.finish()
