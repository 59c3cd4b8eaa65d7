"""Creating and updating self-describing run directories (layout in :mod:`fbperl.rundir`)."""

from __future__ import annotations

import datetime as dt
import platform
import shutil
import socket
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

from fbperl.config import Config
from fbperl.errors import CheckpointError, FbperlError
from fbperl.rundir import CONFIG_YAML, ENV_JSON, RUN_JSON, atomic_write_bytes, atomic_write_json, read_run_json

PACKAGES = ("fbperl", "torch", "numpy", "mujoco", "dm-control", "rliable", "ray")


def _now() -> str:
    return dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds")


def git_commit() -> str | None:
    """Commit of the fbperl source tree, with ``+dirty`` when it has uncommitted changes."""
    here = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True,
                                timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                               capture_output=True, text=True, timeout=5).stdout.strip()
        return commit + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return None


def provenance() -> dict[str, Any]:
    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return {"git_commit": git_commit(), "packages": versions, "python": sys.version.split()[0],
            "platform": platform.platform(), "host": socket.gethostname(), "command": sys.argv}


def prepare_run_dir(out_dir: Path, overwrite: bool) -> None:
    """Refuse an existing, non-empty run folder unless ``overwrite`` (then clear it)."""
    out_dir = Path(out_dir)
    if out_dir.exists() and (not out_dir.is_dir() or any(out_dir.iterdir())):
        if not overwrite:
            hint = " (it is a run: continue it with `fbperl train --resume`)" if (out_dir / RUN_JSON).is_file() else ""
            raise FbperlError(f"output folder {out_dir} already exists{hint}; pass --overwrite to replace it")
        if out_dir.is_dir():
            shutil.rmtree(out_dir)
        else:
            out_dir.unlink()


def write_run_files(out_dir: Path, cfg: Config, dataset, verified: bool = True) -> None:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(out_dir / CONFIG_YAML, cfg.to_yaml().encode())
    atomic_write_json(out_dir / ENV_JSON, provenance())
    atomic_write_json(out_dir / RUN_JSON, {
        "agent": cfg.agent_name, "label": cfg.train.label, "domain": dataset.domain, "dataset": dataset.name,
        "dataset_path": str(Path(dataset.path).resolve()), "dataset_checksum": dataset.checksum,
        "dataset_transitions": cfg.train.dataset_subset or len(dataset), "dataset_verified": verified, "net": cfg.net,
        "seed": cfg.train.seed, "steps_total": cfg.train.steps, "steps_done": 0, "status": "running",
        "failure": None, "started": _now(), "updated": _now(),
    })


def update_run_json(run_dir: Path, **changes: Any) -> None:
    data = read_run_json(run_dir)
    data.update(changes, updated=_now())
    atomic_write_json(Path(run_dir) / RUN_JSON, data)


def read_run(run_dir: Path) -> tuple[dict[str, Any], Config]:
    """run.json and the resolved config of an existing run, with clear errors when unusable."""
    import yaml

    run_dir = Path(run_dir)
    if not (run_dir / RUN_JSON).is_file():
        raise CheckpointError(f"{run_dir} is not a run directory (no {RUN_JSON})")
    try:
        info = read_run_json(run_dir)
        cfg = Config.from_dict(yaml.safe_load((run_dir / CONFIG_YAML).read_text()))
    except (OSError, ValueError, yaml.YAMLError) as exc:
        raise CheckpointError(f"{run_dir}: unreadable run files: {str(exc).splitlines()[0]}") from None
    return info, cfg
