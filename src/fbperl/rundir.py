"""Layout of a run directory: the one contract between training, evaluation, report and serve.

RUN/
  run.json          identity and status (below), rewritten atomically
  config.yaml       the fully resolved config
  env.json          git commit, package versions, host, command line
  metrics.csv       step, <training scalars...>   (every `log_every` updates)
  eval.csv          step, task, kind, episode, return, success   (kind: reward | goal)
  checkpoints/      step_000100000.pt ..., best.pt, latest -> newest (text file with the name)
  model/            final inference model (model.safetensors + model.json)
  tb/               TensorBoard events (optional)

run.json keys: agent, domain, dataset (name), dataset_path, dataset_checksum, dataset_transitions,
dataset_verified (false once a start or resume skipped the checksum check with --no-verify), net (size
preset), seed, steps_total, steps_done, status (running | interrupted | finished | failed | diverged),
signal (SIGTERM / SIGINT that interrupted it, else null), failure (message or null), started, updated.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

RUN_JSON = "run.json"
CONFIG_YAML = "config.yaml"
ENV_JSON = "env.json"
METRICS_CSV = "metrics.csv"
EVAL_CSV = "eval.csv"
CHECKPOINT_DIR = "checkpoints"
MODEL_DIR = "model"
TB_DIR = "tb"

EVAL_COLUMNS = ["step", "task", "kind", "episode", "return", "success", "distance"]
GOAL_PREFIX = "goal:"  # eval.csv task of a maze goal from the task's top-left start (the thesis's goal evaluation)
GOAL_ANYWHERE_PREFIX = "goal_anywhere:"  # the same goal from rest at a uniform free position (the playground's case)


def is_goal_task(name: str) -> bool:
    """True for a goal-reaching evaluation entry (``goal:NAME`` or ``goal_anywhere:NAME``), not a reward task."""
    return name.startswith((GOAL_PREFIX, GOAL_ANYWHERE_PREFIX))
STATUSES = ("running", "interrupted", "finished", "failed", "diverged")


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write to a temp file in the same folder, fsync, then rename over ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def remove_stale_temp_files(folder: Path) -> list[Path]:
    """Delete the temp files a killed writer left in ``folder`` (``.NAME.*.tmp`` of the atomic writes
    above, ``NAME.csv.tmp`` of a CSV rewrite); only call it when no writer can be running there."""
    folder = Path(folder)
    stale = [p for pattern in (".*.tmp", "*.csv.tmp") for p in folder.glob(pattern) if p.is_file()]
    for path in stale:
        path.unlink(missing_ok=True)
    return stale


def atomic_write_json(path: Path, obj: Any) -> None:
    atomic_write_bytes(path, (json.dumps(obj, indent=2, sort_keys=True) + "\n").encode())


def read_run_json(run_dir: Path) -> dict[str, Any]:
    return json.loads((Path(run_dir) / RUN_JSON).read_text())
