"""Read a dataset folder (see ``fbperl.data.format``): memory-mapped arrays, never a full copy.

A ``Dataset`` is either a whole folder or a *subset* of one: the same memory maps seen through
a sorted index array of rows, so a 100k subset of a 10M dataset costs 800 kB, not gigabytes.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

from fbperl.data.format import (
    CORE_ARRAYS,
    FORMAT_NAME,
    FORMAT_VERSION,
    META_JSON,
    PARTIAL_SUFFIX,
    array_dtype,
    check_npy_file,
    dataset_checksum,
    hash_file_data,
    reward_array_name,
)
from fbperl.errors import DatasetError


class IndexedArray:
    """Rows ``base[index]`` of a memory-mapped array, gathered only when indexed."""

    def __init__(self, base: np.ndarray, index: np.ndarray):
        self.base, self.index = base, index

    @property
    def shape(self) -> tuple[int, ...]:
        return (len(self.index), *self.base.shape[1:])

    @property
    def dtype(self) -> np.dtype:
        return self.base.dtype

    @property
    def ndim(self) -> int:
        return self.base.ndim

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, rows) -> np.ndarray:
        return self.base[self.index[rows]]

    def __array__(self, dtype=None, copy=None) -> np.ndarray:
        out = self.base[self.index]
        return out if dtype is None else out.astype(dtype, copy=False)


class Dataset:
    """Transitions (s, a, s') of one domain with their physics states and reward columns."""

    def __init__(
        self,
        path: Path,
        meta: dict[str, Any],
        arrays: dict[str, np.ndarray],
        index: np.ndarray | None = None,
        name: str | None = None,
        checksum: str | None = None,
    ):
        self.path, self.meta = Path(path), meta
        self._arrays, self._index = arrays, index
        self.name = name or self.path.name
        self.checksum = checksum or meta.get("checksum") or dataset_checksum(meta["arrays"])

    # ----------------------------------------------------------------- opening
    @classmethod
    def open(cls, path: str | Path, verify: bool = False) -> Dataset:
        """Memory-map every array of the folder; ``verify`` also re-hashes them against meta.json."""
        path = Path(path)
        meta = read_meta(path)
        for name in CORE_ARRAYS:
            if name not in meta["arrays"]:
                raise DatasetError(f"{path / META_JSON}: lists no {name!r} array")
        for task in meta.get("tasks", {}):
            if reward_array_name(task) not in meta["arrays"]:
                raise DatasetError(f"{path / META_JSON}: task {task!r} has no {reward_array_name(task)!r} array")
        check_array_shapes(path / META_JSON, meta)
        arrays = {}
        for name, info in meta["arrays"].items():
            file = path / info["file"]
            dtype, shape = np.dtype(info["dtype"]), tuple(info["shape"])
            offset = check_npy_file(file, dtype, shape)
            arrays[name] = np.memmap(file, dtype=dtype, mode="r", offset=offset, shape=shape)
        if verify:
            verify_checksums(path, meta)
        from fbperl.envs.reward_functions import register_recorded_tasks

        register_recorded_tasks(meta["domain"], meta.get("tasks", {}))  # its reward-function tasks (by import path)
        return cls(path, meta, arrays)

    # ----------------------------------------------------------------- sizes and names
    def __len__(self) -> int:
        return len(self._index) if self._index is not None else int(self.meta["transitions"])

    def __repr__(self) -> str:
        return f"Dataset({self.name!r}, domain={self.domain!r}, transitions={len(self)}, tasks={self.tasks})"

    @property
    def domain(self) -> str:
        return self.meta["domain"]

    @property
    def obs_dim(self) -> int:
        return int(self.meta["obs_dim"])

    @property
    def action_dim(self) -> int:
        return int(self.meta["action_dim"])

    @property
    def physics_dim(self) -> int:
        return int(self.meta["physics_dim"])

    @property
    def tasks(self) -> list[str]:
        """Names of the tasks whose reward column is stored, sorted."""
        return sorted(self.meta.get("tasks", {}))

    @property
    def validation_episodes(self) -> tuple[int, ...]:
        """Episode ids its maker set aside for validation (meta.json ``validation_episodes``; OGBench's -val
        file), sorted; empty when it declares none."""
        ids = self.meta.get("validation_episodes") or []
        if not isinstance(ids, list) or not all(_is_int(i) and i >= 0 for i in ids):
            raise DatasetError(f"{self.path / META_JSON}: validation_episodes must be a list of episode ids")
        return tuple(sorted(set(ids)))

    @property
    def index(self) -> np.ndarray | None:
        """Rows of the folder this dataset sees (None: all of them, in order)."""
        return self._index

    # ----------------------------------------------------------------- arrays
    def array(self, name: str) -> np.ndarray | IndexedArray:
        """The named array: a read-only memmap, or an ``IndexedArray`` view for a subset."""
        if name not in self._arrays:
            raise DatasetError(f"{self.path}: has no array {name!r}")
        base = self._arrays[name]
        return base if self._index is None else IndexedArray(base, self._index)

    def gather(self, name: str, rows: np.ndarray) -> np.ndarray:
        """``array(name)[rows]`` as an in-memory array; ``rows`` are this dataset's row numbers."""
        if name not in self._arrays:
            raise DatasetError(f"{self.path}: has no array {name!r}")
        rows = np.asarray(rows)
        return self._arrays[name][rows if self._index is None else self._index[rows]]

    observation = property(lambda self: self.array("observation"))
    action = property(lambda self: self.array("action"))
    next_observation = property(lambda self: self.array("next_observation"))
    physics = property(lambda self: self.array("physics"))
    episode = property(lambda self: self.array("episode"))
    discount = property(lambda self: self.array("discount"))

    def reward(self, task: str) -> np.ndarray:
        """(N,) float32 reward column of ``task`` (a memmap; a gathered copy for a subset)."""
        if task not in self.tasks:
            have = f" (relabelled: {', '.join(self.tasks)})" if self.tasks else ""
            raise DatasetError(
                f"{self.path}: no rewards for task {task!r}{have}; run `fbperl data relabel {self.path} --task {task}`"
            )
        base = self._arrays[reward_array_name(task)]
        return base if self._index is None else base[self._index]

    def observation_statistics(self, chunk: int = 1 << 18) -> tuple[np.ndarray, np.ndarray]:
        """Per-dimension (mean, std) of this dataset's observations, float64 accumulated in chunks.

        What ``obs_norm`` freezes into a model: streaming, so a 10M-row dataset is never loaded whole.
        """
        source = self.array("observation")
        n = len(source)
        if n == 0:
            raise DatasetError(f"{self.path}: no observations to compute statistics from")
        total = np.zeros(self.obs_dim)
        squares = np.zeros(self.obs_dim)
        for start in range(0, n, chunk):
            block = np.asarray(source[start : start + chunk], dtype=np.float64)
            total += block.sum(0)
            squares += np.square(block).sum(0)
        mean = total / n
        std = np.sqrt(np.maximum(squares / n - np.square(mean), 0.0))
        if not (np.isfinite(mean).all() and np.isfinite(std).all()):
            raise DatasetError(f"{self.path}: observations hold non-finite values; cannot normalise them")
        return mean.astype(np.float32), std.astype(np.float32)

    # ----------------------------------------------------------------- subsets and checks
    def episode_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(start, stop) rows of each episode of the folder (episodes are contiguous runs)."""
        episode = self._arrays["episode"]
        change = np.flatnonzero(np.diff(episode)) + 1
        starts = np.concatenate([[0], change]).astype(np.int64)
        stops = np.concatenate([change, [len(episode)]]).astype(np.int64)
        return starts, stops

    def subset(self, n_transitions: int, seed: int = 0) -> Dataset:
        """Whole episodes, drawn in a seeded random order until at least ``n_transitions`` rows.

        The result is a view (sorted row index over the same memmaps); its length is
        ``n_transitions`` rounded up to the end of the last episode drawn.
        """
        if n_transitions <= 0 or n_transitions > len(self):
            raise DatasetError(f"{self.path}: cannot take a subset of {n_transitions} from {len(self)} transitions")
        starts, stops = self.episode_bounds_in_view()
        order = np.random.default_rng(seed).permutation(len(starts))
        lengths = (stops - starts)[order]
        count = int(np.searchsorted(np.cumsum(lengths), n_transitions) + 1)
        chosen = np.sort(order[:count])
        local = np.concatenate([np.arange(starts[e], stops[e]) for e in chosen])
        index = local if self._index is None else self._index[local]
        token = hashlib.sha256(self.checksum.encode() + np.ascontiguousarray(index).data).hexdigest()
        return Dataset(
            self.path,
            self.meta,
            self._arrays,
            index=index,
            name=f"{self.name}-subset{n_transitions}-seed{seed}",
            checksum=token,
        )

    def episode_ids(self) -> np.ndarray:
        """The id of each episode this dataset sees, in row order (one entry per contiguous run of rows)."""
        starts, _ = self.episode_bounds_in_view()
        return np.asarray(self.gather("episode", starts), dtype=np.int64).reshape(-1)

    def select_episodes(self, episode_ids, keep: bool = True) -> Dataset:
        """A view of the rows of the episodes ``episode_ids`` (``keep``), or of every other episode (not ``keep``)."""
        starts, stops = self.episode_bounds_in_view()
        chosen = np.isin(self.episode_ids(), np.asarray(list(episode_ids), dtype=np.int64)) == keep
        if not chosen.any():
            raise DatasetError(f"{self.path}: selecting episodes leaves no rows")
        local = np.concatenate([np.arange(starts[e], stops[e]) for e in np.flatnonzero(chosen)])
        index = local if self._index is None else self._index[local]
        token = hashlib.sha256(self.checksum.encode() + np.ascontiguousarray(index).data).hexdigest()
        return Dataset(self.path, self.meta, self._arrays, index=index, name=self.name, checksum=token)

    def episode_bounds_in_view(self) -> tuple[np.ndarray, np.ndarray]:
        """(start, stop) rows of each episode this dataset sees, as its own row numbers (for ``gather``)."""
        if self._index is None:
            return self.episode_bounds()
        episode = self._arrays["episode"][self._index]
        change = np.flatnonzero(np.diff(episode)) + 1
        return np.concatenate([[0], change]), np.concatenate([change, [len(episode)]])

    def validate_for_domain(self, domain: str, obs_dim: int | None = None, action_dim: int | None = None) -> None:
        """DatasetError unless this dataset was made for ``domain`` with its dimensions."""
        if obs_dim is None or action_dim is None:
            from fbperl.envs import domain_spec

            spec = domain_spec(domain)
            obs_dim, action_dim = spec.obs_dim, spec.action_dim
        if (self.obs_dim, self.action_dim) != (obs_dim, action_dim):
            raise DatasetError(
                f"{self.path}: has obs/action dims ({self.obs_dim}, {self.action_dim}) but domain {domain!r} "
                f"needs ({obs_dim}, {action_dim})"
            )
        if self.domain != domain:
            raise DatasetError(f"{self.path}: was made for domain {self.domain!r}, not {domain!r}")


def check_finite_columns(
    dataset: Dataset, names=("observation", "action", "next_observation", "discount"), chunk_rows: int = 1 << 20
) -> None:
    """DatasetError naming the array and first row holding NaN/Inf (chunked: memory stays ~one chunk)."""
    for name in names:
        base = dataset._arrays[name]
        for start in range(0, len(base), chunk_rows):
            chunk = np.asarray(base[start : start + chunk_rows])
            finite = np.isfinite(chunk.reshape(len(chunk), -1)).all(axis=1)
            if not finite.all():
                row = start + int(np.argmin(finite))
                raise DatasetError(
                    f"{dataset.path / dataset.meta['arrays'][name]['file']}: {name} has NaN/Inf "
                    f"values (first at row {row}); training on it would diverge"
                )


def check_task_names(domain: str, tasks: list[str]) -> list[str]:
    """``tasks`` without duplicates; UnknownNameError (listing the valid ones) for a task not in ``domain``."""
    from fbperl.envs import list_tasks
    from fbperl.errors import UnknownNameError

    valid = list_tasks(domain)
    for task in tasks:
        if task not in valid:
            raise UnknownNameError(f"task of domain {domain!r}", task, valid)
    return list(dict.fromkeys(tasks))


def read_meta(path: Path) -> dict[str, Any]:
    """Parse and sanity-check ``meta.json`` of a dataset folder."""
    if not path.exists():
        partial = path.with_name(path.name + PARTIAL_SUFFIX)
        hint = (
            f" ({partial} holds an unfinished write: `data collect` continues it with --resume, "
            f"any writer restarts it with --overwrite)"
            if partial.exists()
            else ""
        )
        raise DatasetError(f"{path}: dataset does not exist{hint}")
    file = path / META_JSON
    try:
        meta = json.loads(file.read_text())
    except FileNotFoundError:
        raise DatasetError(f"{file}: missing; {path} is not an fbperl dataset") from None
    except (OSError, ValueError) as exc:
        raise DatasetError(f"{file}: unreadable ({exc})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT_NAME:
        found = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
        raise DatasetError(f"{file}: not an fbperl dataset (format {found!r})")
    version = meta.get("format_version", 0)
    if not _is_int(version):
        raise DatasetError(f"{file}: format_version {version!r} is not an integer")
    if version > FORMAT_VERSION:
        raise DatasetError(f"{file}: format version {meta['format_version']} is newer than this fbperl reads")
    for key in ("domain", "transitions", "arrays", "obs_dim", "action_dim", "physics_dim"):
        if key not in meta:
            raise DatasetError(f"{file}: missing key {key!r}")
    _check_meta_types(file, meta)
    return meta


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _check_meta_types(file: Path, meta: dict[str, Any]) -> None:
    """DatasetError naming the key when a meta.json value has the wrong type (a hand-edited or foreign file)."""
    if not isinstance(meta["domain"], str):
        raise DatasetError(f"{file}: domain {meta['domain']!r} is not a string")
    for key in ("transitions", "obs_dim", "action_dim", "physics_dim"):
        if not _is_int(meta[key]) or meta[key] < 0:
            raise DatasetError(f"{file}: {key} {meta[key]!r} is not a non-negative integer")
    for key in ("tasks", "versions"):
        if not isinstance(meta.get(key, {}), dict):
            raise DatasetError(f"{file}: {key} must be a mapping, not {type(meta[key]).__name__}")
    if not isinstance(meta.get("checksum", ""), str):
        raise DatasetError(f"{file}: checksum {meta['checksum']!r} is not a string")
    if not isinstance(meta["arrays"], dict):
        raise DatasetError(f"{file}: arrays must be a mapping of name to file, not {type(meta['arrays']).__name__}")
    for name, info in meta["arrays"].items():
        where = f"{file}: array {name!r}"
        if not isinstance(info, dict):
            raise DatasetError(f"{where} must be a mapping, not {type(info).__name__}")
        for key in ("file", "dtype", "shape", "sha256"):
            if key not in info:
                raise DatasetError(f"{where} has no {key!r}")
        if not isinstance(info["file"], str) or not info["file"] or Path(info["file"]).name != info["file"]:
            raise DatasetError(f"{where}: file {info['file']!r} is not a file name inside the dataset folder")
        if not isinstance(info["sha256"], str):
            raise DatasetError(f"{where}: sha256 {info['sha256']!r} is not a string")
        shape = info["shape"]
        if not isinstance(shape, list) or not all(_is_int(n) and n >= 0 for n in shape):
            raise DatasetError(f"{where}: shape {shape!r} is not a list of non-negative integers")
        try:
            dtype = np.dtype(info["dtype"]) if isinstance(info["dtype"], str) else None
        except (TypeError, ValueError, SyntaxError):
            dtype = None
        if dtype is None or dtype != array_dtype(name):
            raise DatasetError(f"{where}: dtype {info['dtype']!r} should be {array_dtype(name).str!r}")


def check_array_shapes(file: Path, meta: dict[str, Any]) -> None:
    """Every array has ``transitions`` rows and the widths meta.json gives (obs/action/physics dims)."""
    n = meta["transitions"]
    if n == 0:
        raise DatasetError(f"{file}: holds no transitions")
    widths = {
        "observation": [meta["obs_dim"]],
        "next_observation": [meta["obs_dim"]],
        "action": [meta["action_dim"]],
        "physics": [meta["physics_dim"]],
    }
    for name, info in meta["arrays"].items():
        expected = [n, *widths.get(name, [])]
        if info["shape"] != expected:
            raise DatasetError(
                f"{file}: array {name!r} has shape {tuple(info['shape'])}, but transitions={n} and "
                f"obs_dim/action_dim/physics_dim={meta['obs_dim']}/{meta['action_dim']}/"
                f"{meta['physics_dim']} need {tuple(expected)}"
            )


# Below this size the check takes well under a second: no progress bar.
VERIFY_BAR_BYTES = 256 << 20


def verify_checksums(
    path: Path, meta: dict[str, Any], *, finite: bool = True, progress: bool | None = False
) -> dict[str, str]:
    """Re-hash every array (streaming); DatasetError naming the array on the first mismatch or,
    when ``finite``, non-finite value. ``progress`` None shows a bar on a terminal for large datasets."""
    from fbperl.data.progress import progress_bar

    files = {name: Path(path) / info["file"] for name, info in meta["arrays"].items()}
    total = sum(file.stat().st_size for file in files.values() if file.is_file())
    show = False if total < VERIFY_BAR_BYTES else progress
    results = {}
    with progress_bar(
        progress=show, total=total, unit="B", unit_scale=True, unit_divisor=1024, desc=f"verify {Path(path).name}"
    ) as bar:
        for name, info in meta["arrays"].items():
            file = files[name]
            sha, all_finite = hash_file_data(file, np.dtype(info["dtype"]), finite=finite, on_bytes=bar.update)
            if sha != info["sha256"]:
                raise DatasetError(
                    f"{file}: checksum mismatch in array {name!r} (stored {info['sha256'][:12]}…, found {sha[:12]}…)"
                )
            if not all_finite:
                raise DatasetError(f"{file}: contains NaN/Inf values")
            results[name] = sha
    return results
