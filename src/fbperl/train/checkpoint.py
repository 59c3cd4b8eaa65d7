"""Atomic checkpoints with everything needed for an exact resume; keep the last K plus the best (by return,
and by validation loss).

Their names and places in a run folder are :mod:`fbperl.rundir`'s."""

from __future__ import annotations

import io
import random
from pathlib import Path
from typing import Any

import numpy as np
import torch

from fbperl.errors import CheckpointError
from fbperl.files import atomic_write_bytes
from fbperl.rundir import (  # noqa: F401
    BEST,
    BEST_VAL,
    CHECKPOINT_DIR,
    LATEST,
    best_checkpoint_path,
    best_rank_checkpoint_path,
    best_val_checkpoint_path,
    checkpoint_name,
    checkpoint_path,
    latest_checkpoint,
    step_checkpoints,
)


def rng_state() -> dict[str, Any]:
    """Python, numpy and torch global RNG states (dropout draws from torch's global generator)."""
    state = {"python": random.getstate(), "numpy": np.random.get_state(), "torch": torch.get_rng_state()}
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_rng_state(state: dict[str, Any]) -> None:
    random.setstate(state["python"])
    np.random.set_state(state["numpy"])
    torch.set_rng_state(state["torch"])
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def _serialise(payload: dict[str, Any]) -> bytes:
    buffer = io.BytesIO()
    torch.save(payload, buffer)
    return buffer.getvalue()


def save_best(run_dir: Path, payload: dict[str, Any]) -> None:
    """``best.pt``: the state at the evaluation with the highest mean reward-task score so far."""
    _save_whole(run_dir, best_checkpoint_path(run_dir), payload)


def save_best_val(run_dir: Path, payload: dict[str, Any]) -> None:
    """``best-val.pt``: the state at the evaluation step with the lowest validation loss so far (no reward used)."""
    _save_whole(run_dir, best_val_checkpoint_path(run_dir), payload)


def save_best_rank(run_dir: Path, payload: dict[str, Any]) -> None:
    """``best-rank.pt``: the state at the evaluation step with the highest held-out temporal_rank so far (no reward
    used)."""
    _save_whole(run_dir, best_rank_checkpoint_path(run_dir), payload)


def _save_whole(run_dir: Path, path: Path, payload: dict[str, Any]) -> None:
    try:
        atomic_write_bytes(path, _serialise(payload))
    except OSError as exc:
        raise CheckpointError(
            f"cannot write checkpoint {path}: {exc.strerror or exc}; the previous one is intact "
            f"(free space, then `fbperl train --resume {run_dir}`)"
        ) from exc


def save_checkpoint(run_dir: Path, step: int, payload: dict[str, Any], keep: int) -> Path:
    """Write ``step_N.pt`` (temp file + fsync + rename), point ``latest`` at it, prune old ones.

    A failure while writing (e.g. a full disk) raises and leaves every earlier checkpoint intact.
    """
    path = checkpoint_path(run_dir, step)
    directory = path.parent
    directory.mkdir(parents=True, exist_ok=True)
    try:
        atomic_write_bytes(path, _serialise(payload))
        atomic_write_bytes(directory / LATEST, path.name.encode())
    except OSError as exc:  # e.g. ENOSPC: the temp file is gone, `latest` still names the previous checkpoint
        previous = latest_checkpoint(run_dir)
        kept = f"{previous.name} is intact" if previous is not None else "no earlier checkpoint exists"
        raise CheckpointError(
            f"cannot write checkpoint {path}: {exc.strerror or exc}; {kept} "
            f"(free space, then `fbperl train --resume {run_dir}`)"
        ) from exc
    for old in step_checkpoints(run_dir)[:-keep] if keep > 0 else []:
        old.unlink(missing_ok=True)
    return path


def find_checkpoint(run_dir: Path, step: int | None) -> Path:
    """``step=None``: the latest; otherwise that step's file (or ``best``); a clear error if absent."""
    directory = Path(run_dir) / CHECKPOINT_DIR
    path = latest_checkpoint(run_dir) if step is None else checkpoint_path(run_dir, step)
    if path is None or not path.is_file():
        have = sorted(p.name for p in directory.glob("*.pt")) if directory.is_dir() else []
        raise CheckpointError(
            f"{run_dir}: no checkpoint {'' if step is None else f'for step {step} '}(have: {', '.join(have) or 'none'})"
        )
    return path


def load_checkpoint(path: Path) -> dict[str, Any]:
    try:
        return torch.load(path, map_location="cpu", weights_only=False)
    except Exception as exc:  # a truncated or foreign file: say which
        raise CheckpointError(f"cannot read checkpoint {path}: {str(exc).splitlines()[0]}") from None
