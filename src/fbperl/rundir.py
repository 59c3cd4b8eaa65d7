"""The run directory: its layout, and every read and write of its files (no other module opens them by name).

RUN/
  run.json          identity and status (below), rewritten atomically
  config.yaml       the fully resolved config
  env.json          git commit, package versions, host, CPU model and count (GPU name where CUDA is up),
                    command line; ``resumed``: one entry (time, step, host, CPU, commit) per resume
  metrics.csv       step, <training scalars...>   (every `log_every` updates)
  eval.csv          step, task, kind, episode, return, success   (kind: reward | goal)
  validation.csv    step, metric, value   (the agent's losses on held-out episodes, at every evaluation step)
  checkpoints/      step_000100000.pt ..., best.pt, best-val.pt (lowest validation loss), best-rank.pt
                    (highest temporal_rank), latest -> newest
                    (text file with the name)
  model/            final inference model (model.safetensors + model.json)
  tb/               TensorBoard events (optional)

run.json keys: agent, domain, dataset (name), dataset_path, dataset_checksum, dataset_transitions,
dataset_verified (false once a start or resume skipped the checksum check with --no-verify), net (size
preset), seed, steps_total, steps_done, status (running | interrupted | finished | failed | diverged),
signal (SIGTERM / SIGINT that interrupted it, else null), failure (message or null), started, updated;
validation_episodes (held-out episode ids, [] when none) and validation_transitions (their rows).
"""

from __future__ import annotations

import csv
import datetime as dt
import json
import math
import os
import platform
import socket
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

from fbperl.config import Config
from fbperl.errors import CheckpointError, FbperlError
from fbperl.files import atomic_write_bytes, atomic_write_json, remove_contents

RUN_JSON = "run.json"
CONFIG_YAML = "config.yaml"
ENV_JSON = "env.json"
METRICS_CSV = "metrics.csv"
EVAL_CSV = "eval.csv"
VALIDATION_CSV = "validation.csv"
EVALUATIONS_DIR = "evaluations"  # `fbperl eval` output: LABEL_seedK.csv (eval.csv's columns)
CHECKPOINT_DIR = "checkpoints"
LATEST = "latest"
BEST = "best.pt"
BEST_VAL = "best-val.pt"
BEST_RANK = "best-rank.pt"
MODEL_DIR = "model"
MODEL_WEIGHTS = "model.safetensors"  # the two files of a saved inference model (in model/ or anywhere)
MODEL_JSON = "model.json"
TB_DIR = "tb"

EVAL_COLUMNS = ["step", "task", "kind", "episode", "return", "success", "distance"]
VALIDATION_COLUMNS = ["step", "metric", "value"]
VALIDATION_TOTAL = "loss"  # the validation metric best-val.pt minimises (each agent's own training loss)
TEMPORAL_RANK = "temporal_rank"  # validation.csv's reward-free diagnostic of the acting model (higher = better)
GOAL_PREFIX = "goal:"  # eval.csv task of a maze goal from the task's top-left start (the thesis's goal evaluation)
GOAL_ANYWHERE_PREFIX = "goal_anywhere:"  # the same goal from rest at a uniform free position (the playground's case)
STATUSES = ("running", "interrupted", "finished", "failed", "diverged")


def is_goal_task(name: str) -> bool:
    """True for a goal-reaching evaluation entry (``goal:NAME`` or ``goal_anywhere:NAME``), not a reward task."""
    return name.startswith((GOAL_PREFIX, GOAL_ANYWHERE_PREFIX))


# -- paths ------------------------------------------------------------------------------------------
def is_run_dir(path: Path) -> bool:
    return (Path(path) / RUN_JSON).is_file()


def checkpoint_name(step: int) -> str:
    return f"step_{step:012d}.pt"


def checkpoint_path(run_dir: Path, step: int) -> Path:
    return Path(run_dir) / CHECKPOINT_DIR / checkpoint_name(step)


def best_checkpoint_path(run_dir: Path) -> Path:
    return Path(run_dir) / CHECKPOINT_DIR / BEST


def best_val_checkpoint_path(run_dir: Path) -> Path:
    return Path(run_dir) / CHECKPOINT_DIR / BEST_VAL


def best_rank_checkpoint_path(run_dir: Path) -> Path:
    return Path(run_dir) / CHECKPOINT_DIR / BEST_RANK


def step_checkpoints(run_dir: Path) -> list[Path]:
    """The run's ``step_N.pt`` files, oldest first."""
    return sorted((Path(run_dir) / CHECKPOINT_DIR).glob("step_*.pt"))


def latest_checkpoint(run_dir: Path) -> Path | None:
    """The newest complete checkpoint (``latest`` pointer, else the highest step file)."""
    pointer = Path(run_dir) / CHECKPOINT_DIR / LATEST
    if pointer.is_file():
        candidate = pointer.parent / pointer.read_text().strip()
        if candidate.is_file():
            return candidate
    files = step_checkpoints(run_dir)
    return files[-1] if files else None


def model_dir(run_dir: Path) -> Path:
    """The final inference model's folder (exists once the run finished)."""
    return Path(run_dir) / MODEL_DIR


def read_model_class(directory: Path) -> str:
    """model.json's "model_class" of a saved model ("fb" for files from before it was written)."""
    try:
        return json.loads((Path(directory) / MODEL_JSON).read_text()).get("model_class", "fb")
    except (OSError, ValueError, AttributeError) as exc:
        raise CheckpointError(f"cannot load the model in {directory}: {str(exc).splitlines()[0]}") from None


def evaluation_csv(run_dir: Path, label: str, seed: int) -> Path:
    return Path(run_dir) / EVALUATIONS_DIR / f"{label}_seed{seed}.csv"


# -- run.json and config.yaml -----------------------------------------------------------------------
PACKAGES = ("fbperl", "torch", "numpy", "mujoco", "dm-control", "rliable", "ray")


def _now() -> str:
    return dt.datetime.now(dt.UTC).isoformat(timespec="seconds")


def git_commit() -> str | None:
    """Commit of the fbperl source tree, with ``+dirty`` when it has uncommitted changes."""
    here = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=here,
            capture_output=True,
            text=True,
            timeout=5,
        ).stdout.strip()
        return commit + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return None


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo`` on Linux, else what ``platform`` says), or ``unknown``."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as fh:
            for line in fh:
                if line.lower().startswith("model name") and ":" in line:
                    return " ".join(line.split(":", 1)[1].split())
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def machine() -> dict[str, Any]:
    """Where a run computes: host, CPU model and count, and the CUDA device when torch has one up."""
    info: dict[str, Any] = {"host": socket.gethostname(), "cpu": cpu_model(), "cpu_count": os.cpu_count()}
    torch = sys.modules.get("torch")  # never imported just for this
    if torch is not None and torch.cuda.is_available():
        info["gpu"] = torch.cuda.get_device_name(torch.cuda.current_device())
    return info


def provenance() -> dict[str, Any]:
    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return {
        "git_commit": git_commit(),
        "packages": versions,
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        **machine(),
        "command": sys.argv,
    }


def record_resume(run_dir: Path, step: int) -> None:
    """Add this resume (time, step it continues from, machine, commit) to env.json's ``resumed`` list."""
    path = Path(run_dir) / ENV_JSON
    try:
        env = json.loads(path.read_text())
    except (OSError, ValueError):
        env = {}  # an older or damaged env.json: start a fresh record rather than fail the resume
    if not isinstance(env, dict):
        env = {}
    env.setdefault("resumed", []).append({"at": _now(), "step": int(step), **machine(), "git_commit": git_commit()})
    atomic_write_json(path, env)


def read_machines(run_dir: Path) -> list[str]:
    """The CPU models (and GPU names) a run computed on, first session first; [] when env.json does not say."""
    try:
        env = json.loads((Path(run_dir) / ENV_JSON).read_text())
    except (OSError, ValueError):
        return []
    if not isinstance(env, dict):
        return []
    sessions = [env, *(e for e in env.get("resumed") or [] if isinstance(e, dict))]
    found = []
    for session in sessions:
        name = " + ".join(str(session[k]) for k in ("cpu", "gpu") if session.get(k))
        if name and name not in found:
            found.append(name)
    return found


def prepare_run_dir(out_dir: Path, overwrite: bool) -> None:
    """Refuse an existing, non-empty run folder unless ``overwrite`` (then clear it).

    Its lock file (:mod:`fbperl.locks`) does not count, and ``overwrite`` keeps it: the caller holds it.
    """
    from fbperl.locks import LOCK_FILE

    out_dir = Path(out_dir)
    if out_dir.exists() and (not out_dir.is_dir() or any(p.name != LOCK_FILE for p in out_dir.iterdir())):
        if not overwrite:
            hint = " (it is a run: continue it with `fbperl train --resume`)" if (out_dir / RUN_JSON).is_file() else ""
            raise FbperlError(f"output folder {out_dir} already exists{hint}; pass --overwrite to replace it")
        if out_dir.is_dir():
            remove_contents(out_dir, keep=[LOCK_FILE])
        else:
            out_dir.unlink()


def write_run_files(out_dir: Path, cfg: Config, dataset, verified: bool = True) -> None:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(out_dir / CONFIG_YAML, cfg.to_yaml().encode())
    atomic_write_json(out_dir / ENV_JSON, provenance())
    atomic_write_json(
        out_dir / RUN_JSON,
        {
            "agent": cfg.agent_name,
            "label": cfg.train.label,
            "domain": dataset.domain,
            "dataset": dataset.name,
            "dataset_path": str(Path(dataset.path).resolve()),
            "dataset_checksum": dataset.checksum,
            "dataset_transitions": cfg.train.dataset_subset or len(dataset),
            "dataset_verified": verified,
            "net": cfg.net,
            "seed": cfg.train.seed,
            "steps_total": cfg.train.steps,
            "steps_done": 0,
            "status": "running",
            "failure": None,
            "started": _now(),
            "updated": _now(),
        },
    )


def read_run_json(run_dir: Path, error: type[FbperlError] = CheckpointError) -> dict[str, Any]:
    """run.json as a dict; ``error`` with a one-line reason when it is missing or not a JSON object."""
    path = Path(run_dir) / RUN_JSON
    if not path.is_file():
        raise error(f"{run_dir} is not a run directory (no {RUN_JSON})")
    try:
        info = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise error(f"corrupt {path}: {exc}") from None
    if not isinstance(info, dict):
        raise error(f"corrupt {path}: expected a JSON object")
    return info


def read_run_info(run_dir: Path) -> dict[str, Any] | None:
    """run.json of a run directory, or None when there is none (or it cannot be read yet)."""
    try:
        return read_run_json(run_dir)
    except CheckpointError:
        return None


def update_run_json(run_dir: Path, **changes: Any) -> None:
    data = read_run_json(run_dir)
    data.update(changes, updated=_now())
    atomic_write_json(Path(run_dir) / RUN_JSON, data)


def record_validation_split(run_dir: Path, episodes: tuple[int, ...], transitions: int) -> None:
    """run.json's ``validation_episodes`` and ``validation_transitions``; CheckpointError when it already names
    other episodes (a resume whose data or config no longer gives the split the run started with)."""
    info = read_run_json(run_dir)
    if "validation_episodes" in info:
        if list(info["validation_episodes"]) != list(episodes):
            raise CheckpointError(
                f"cannot resume {run_dir}: its held-out validation episodes would now be "
                f"{_ids(episodes)}, not the {_ids(info['validation_episodes'])} of {RUN_JSON}"
            )
        return
    update_run_json(run_dir, validation_episodes=list(episodes), validation_transitions=int(transitions))


def _ids(episodes) -> str:
    shown = ", ".join(map(str, list(episodes)[:5]))
    return f"[{shown}{', ...' if len(episodes) > 5 else ''}] ({len(episodes)} episodes)"


def read_config_data(run_dir: Path, error: type[FbperlError] = CheckpointError) -> dict[str, Any]:
    """config.yaml as a plain mapping ({} when absent or not a mapping)."""
    import yaml

    path = Path(run_dir) / CONFIG_YAML
    if not path.is_file():
        return {}
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise error(f"corrupt {path}: {str(exc).splitlines()[0]}") from None
    return data if isinstance(data, dict) else {}


def read_run(run_dir: Path) -> tuple[dict[str, Any], Config]:
    """run.json and the resolved config of an existing run, with clear errors when unusable."""
    import yaml

    run_dir = Path(run_dir)
    if not (run_dir / RUN_JSON).is_file():
        raise CheckpointError(f"{run_dir} is not a run directory (no {RUN_JSON})")
    try:
        info = json.loads((run_dir / RUN_JSON).read_text())
        cfg = Config.from_dict(yaml.safe_load((run_dir / CONFIG_YAML).read_text()))
    except (OSError, ValueError, yaml.YAMLError) as exc:
        raise CheckpointError(f"{run_dir}: unreadable run files: {str(exc).splitlines()[0]}") from None
    return info, cfg


# -- metrics.csv and eval.csv ------------------------------------------------------------------------
class CsvLog:
    """An append-only CSV (metrics.csv, eval.csv) whose columns are fixed by its first row."""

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


def read_metric(run_dir: Path, column: str) -> tuple[list[int], list[float]] | None:
    """(steps, values) of one metrics.csv column, rows with a value only; None without the file or the column."""
    path = Path(run_dir) / METRICS_CSV
    if not path.is_file():
        return None
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        if column not in (reader.fieldnames or []):
            return None
        pairs = [(int(float(row["step"])), float(row[column])) for row in reader if row.get(column) not in (None, "")]
    return [step for step, _ in pairs], [value for _, value in pairs]


def metrics_log(run_dir: Path) -> CsvLog:
    return CsvLog(Path(run_dir) / METRICS_CSV)


def eval_log(run_dir: Path) -> CsvLog:
    return CsvLog(Path(run_dir) / EVAL_CSV, EVAL_COLUMNS)


def validation_log(run_dir: Path) -> CsvLog:
    return CsvLog(Path(run_dir) / VALIDATION_CSV, VALIDATION_COLUMNS)


def validation_rows(step: int, losses: dict[str, float]) -> list[dict[str, Any]]:
    """validation.csv rows of one validation: one (step, metric, value) row per metric, in the given order."""
    return [{"step": step, "metric": metric, "value": float(value)} for metric, value in losses.items()]


def read_validation(run_dir: Path) -> dict[str, dict[int, float]]:
    """validation.csv as {metric: {step: value}} ({} without the file); a repeated (step, metric) keeps its last."""
    path = Path(run_dir) / VALIDATION_CSV
    if not path.is_file():
        return {}
    out: dict[str, dict[int, float]] = {}
    with path.open(newline="") as fh:
        for line, row in enumerate(csv.DictReader(fh), start=2):
            try:
                out.setdefault(row["metric"], {})[int(float(row["step"]))] = float(row["value"])
            except (KeyError, TypeError, ValueError):
                raise FbperlError(f"corrupt {path} line {line}: expected step,metric,value") from None
    return out


def eval_rows(step: int, rollouts: dict) -> list[dict[str, Any]]:
    """eval.csv rows of one evaluation: {task: rollouts with ``.results``} -> one row per episode."""
    return [
        {
            "step": step,
            "task": task,
            "kind": r.kind,
            "episode": r.episode,
            "return": r.ret,
            "success": r.success,
            "distance": r.distance,
        }
        for task, ro in rollouts.items()
        for r in ro.results
    ]


def write_eval_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    """A whole eval.csv-format file at once, atomically (``fbperl eval``'s output)."""
    import io

    buffer = io.StringIO(newline="")
    writer = csv.DictWriter(buffer, fieldnames=EVAL_COLUMNS, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    writer.writerows({k: _format(row.get(k)) for k in EVAL_COLUMNS} for row in rows)
    atomic_write_bytes(Path(path), buffer.getvalue().encode())
