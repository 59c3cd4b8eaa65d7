"""Atomic checkpoints with everything needed for an exact resume; keep the last K plus the best."""

from __future__ import annotations

import io
import random
from pathlib import Path
from typing import Any

import numpy as np
import torch

from fbperl.errors import CheckpointError
from fbperl.rundir import CHECKPOINT_DIR, atomic_write_bytes

LATEST = "latest"
BEST = "best.pt"


def checkpoint_name(step: int) -> str:
    return f"step_{step:012d}.pt"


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
    path = Path(run_dir) / CHECKPOINT_DIR / BEST
    try:
        atomic_write_bytes(path, _serialise(payload))
    except OSError as exc:
        raise CheckpointError(f"cannot write checkpoint {path}: {exc.strerror or exc}; the previous one is intact "
                              f"(free space, then `fbperl train --resume {run_dir}`)") from exc


def save_checkpoint(run_dir: Path, step: int, payload: dict[str, Any], keep: int) -> Path:
    """Write ``step_N.pt`` (temp file + fsync + rename), point ``latest`` at it, prune old ones.

    A failure while writing (e.g. a full disk) raises and leaves every earlier checkpoint intact.
    """
    directory = Path(run_dir) / CHECKPOINT_DIR
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / checkpoint_name(step)
    try:
        atomic_write_bytes(path, _serialise(payload))
        atomic_write_bytes(directory / LATEST, path.name.encode())
    except OSError as exc:  # e.g. ENOSPC: the temp file is gone, `latest` still names the previous checkpoint
        previous = latest_checkpoint(run_dir)
        kept = f"{previous.name} is intact" if previous is not None else "no earlier checkpoint exists"
        raise CheckpointError(f"cannot write checkpoint {path}: {exc.strerror or exc}; {kept} "
                              f"(free space, then `fbperl train --resume {run_dir}`)") from exc
    for old in sorted(directory.glob("step_*.pt"))[:-keep] if keep > 0 else []:
        old.unlink(missing_ok=True)
    return path


def latest_checkpoint(run_dir: Path) -> Path | None:
    """The newest complete checkpoint (``latest`` pointer, else the highest step file)."""
    directory = Path(run_dir) / CHECKPOINT_DIR
    pointer = directory / LATEST
    if pointer.is_file():
        candidate = directory / pointer.read_text().strip()
        if candidate.is_file():
            return candidate
    files = sorted(directory.glob("step_*.pt"))
    return files[-1] if files else None


def find_checkpoint(run_dir: Path, step: int | None) -> Path:
    """``step=None``: the latest; otherwise that step's file (or ``best``); a clear error if absent."""
    directory = Path(run_dir) / CHECKPOINT_DIR
    if step is None:
        path = latest_checkpoint(run_dir)
    else:
        path = directory / checkpoint_name(step)
    if path is None or not path.is_file():
        have = sorted(p.name for p in directory.glob("*.pt")) if directory.is_dir() else []
        raise CheckpointError(f"{run_dir}: no checkpoint {'' if step is None else f'for step {step} '}"
                              f"(have: {', '.join(have) or 'none'})")
    return path


def load_checkpoint(path: Path) -> dict[str, Any]:
    try:
        return torch.load(path, map_location="cpu", weights_only=False)
    except Exception as exc:  # a truncated or foreign file: say which
        raise CheckpointError(f"cannot read checkpoint {path}: {str(exc).splitlines()[0]}") from None
