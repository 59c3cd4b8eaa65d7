"""Run logs: append-only CSVs (cut back to a checkpoint on resume), TensorBoard and W&B when asked."""

from __future__ import annotations

import csv
import logging
import math
from pathlib import Path
from typing import Any

from fbperl.errors import require

log = logging.getLogger("fbperl.train")


class CsvLog:
    """A CSV whose columns are fixed by the first row; later rows may only use those columns."""

    def __init__(self, path: Path, columns: list[str] | None = None):
        self.path = Path(path)
        self.columns = columns
        if self.path.is_file() and self.path.stat().st_size:
            with self.path.open() as fh:
                self.columns = next(csv.reader(fh))

    def write(self, row: dict[str, Any]) -> None:
        new = not self.path.is_file() or self.path.stat().st_size == 0
        if self.columns is None:
            self.columns = list(row)
        with self.path.open("a", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=self.columns, extrasaction="ignore")
            if new:
                writer.writeheader()
            writer.writerow({k: _format(row.get(k)) for k in self.columns})
            fh.flush()

    def truncate_after(self, step: int) -> None:
        """Drop rows with step > ``step``: they were written after the checkpoint we resume from."""
        if not self.path.is_file():
            return
        with self.path.open(newline="") as fh:
            rows = list(csv.reader(fh))
        if not rows:
            return
        header, body = rows[0], rows[1:]
        keep = [r for r in body if r and int(float(r[0])) <= step]
        tmp = self.path.with_suffix(".csv.tmp")
        with tmp.open("w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(header)
            writer.writerows(keep)
        tmp.replace(self.path)


def _format(value: Any) -> Any:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    return value


class ScalarSinks:
    """TensorBoard (``tensorboard`` extra) and Weights & Biases (``--wandb``), both optional."""

    def __init__(self, run_dir: Path, tensorboard: bool, wandb_project: str | None, config: dict):
        self.tb = None
        self.wandb = None
        if tensorboard:
            try:
                from torch.utils.tensorboard import SummaryWriter

                self.tb = SummaryWriter(str(Path(run_dir) / "tb"))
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
