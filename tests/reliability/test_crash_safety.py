"""Crash safety under real SIGKILL: training, dataset collection and ExoRL import.

Each test starts the real command in a subprocess and kills it with SIGKILL at three points drawn
from a seeded RNG (early / middle / late, each with a random extra delay so the kill can land
anywhere in the loop, including inside a checkpoint or episode write). After every kill the output
is checked: it must be absent-and-refusable, complete-and-valid, or resumable; it must never be a
run or dataset that opens but is corrupt. Finally the work is resumed to completion and checked
against an uninterrupted run.
"""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

from fbperl.cli import main
from fbperl.data import Dataset
from fbperl.data.format import HEADER_BYTES, array_dtype
from fbperl.errors import DatasetError
from fbperl.train import checkpoint as ckpt
from tests.reliability.conftest import (
    assert_one_line_error,
    cli,
    import_args,
    popen_fbperl,
    stray_temp_files,
    train_args,
    tree_digest,
    write_buffer,
)

SEED = 20260110


def kill_when(proc, ready, delay: float, timeout: float = 120) -> bool:
    """SIGKILL ``proc`` ``delay`` s after ``ready()`` first holds; False if it exited before that."""
    deadline = time.monotonic() + timeout
    while not ready():
        if proc.poll() is not None:
            return False
        assert time.monotonic() < deadline, "timed out waiting for the kill point"
        time.sleep(0.005)
    time.sleep(delay)
    if proc.poll() is not None:
        return False
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL
    return True


def kill_points(total: int, seed: int = SEED, n: int = 3) -> list[tuple[int, float]]:
    """``n`` increasing (progress threshold, extra delay) pairs; for n=3: early, middle and late."""
    rng = np.random.default_rng(seed)
    if n == 3:
        fractions = [rng.uniform(0.02, 0.1), rng.uniform(0.4, 0.6), rng.uniform(0.8, 0.95)]
    else:
        fractions = sorted(rng.uniform(0.02, 0.95, n))
    return [(max(1, int(f * total)), float(rng.uniform(0.0, 0.05))) for f in fractions]


# ----------------------------------------------------------------------------- training
TRAIN_STEPS = 80
TRAIN_SETTINGS = (f"steps={TRAIN_STEPS}", "checkpoint_every=10", "keep_checkpoints=2", "deterministic=true")


def last_logged_step(run: Path) -> int:
    try:
        lines = (run / "metrics.csv").read_text().splitlines()
        return int(float(lines[-1].split(",")[0])) if len(lines) > 1 else 0
    except (OSError, ValueError, IndexError):
        return 0


def check_killed_run(run: Path) -> None:
    """What a SIGKILL may leave: every visible file is whole; the run is resumable (or finished)."""
    if not (run / "run.json").exists():  # killed before the run folder was written: start again
        return
    info = json.loads((run / "run.json").read_text())
    assert info["status"] in ("running", "finished")
    checkpoints = sorted((run / "checkpoints").glob("step_*.pt"))
    for path in checkpoints:  # atomic writes: no torn checkpoint is ever visible under its name
        assert ckpt.load_checkpoint(path)["step"] == int(path.stem.split("_")[1])
    if (run / "checkpoints" / ckpt.BEST).exists():
        ckpt.load_checkpoint(run / "checkpoints" / ckpt.BEST)
    latest = ckpt.latest_checkpoint(run)
    assert (latest is None) == (not checkpoints)
    if latest is not None:
        assert latest == checkpoints[-1] or (run / "checkpoints" / "latest").read_text() == latest.name


def state_tensors(tree, prefix=""):
    if isinstance(tree, torch.Tensor):
        yield prefix, tree
    elif isinstance(tree, dict):
        for key, value in tree.items():
            yield from state_tensors(value, f"{prefix}/{key}")
    elif isinstance(tree, (list, tuple)):
        for i, value in enumerate(tree):
            yield from state_tensors(value, f"{prefix}/{i}")


def train_with_kills(tmp_path: Path, data: Path, settings: tuple, steps: int, points, agent: str = "fb") -> int:
    """Kill a training at ``points``, resume it to the end, compare with an uninterrupted run; returns the
    number of kills that landed (a late one may find the run already finished)."""
    reference, run = tmp_path / "reference", tmp_path / "run"
    assert main(train_args(data, reference, *settings, agent=agent)) == 0

    kills = 0
    for i, (step, delay) in enumerate(points):
        argv = ["train", "--resume", run, "--no-progress"] if i else train_args(data, run, *settings, agent=agent)
        if i == 0:  # the first kill: once the first checkpoint appears
            ready = lambda: ckpt.latest_checkpoint(run) is not None  # noqa: E731
        else:
            ready = lambda step=step: last_logged_step(run) >= step  # noqa: E731
        proc = popen_fbperl(*argv)
        if not kill_when(proc, ready, delay):  # it finished first: then it must be complete
            assert proc.returncode == 0, proc.stderr.read().decode()
            break
        kills += 1
        check_killed_run(run)

    if json.loads((run / "run.json").read_text())["status"] != "finished":
        assert main(["train", "--resume", str(run), "--no-progress"]) == 0

    info = json.loads((run / "run.json").read_text())
    assert (info["status"], info["steps_done"]) == ("finished", steps)
    final = ckpt.checkpoint_name(steps)
    a = dict(state_tensors(ckpt.load_checkpoint(reference / "checkpoints" / final)["agent"]))
    b = dict(state_tensors(ckpt.load_checkpoint(run / "checkpoints" / final)["agent"]))
    assert a.keys() == b.keys()
    for key in a:
        assert torch.equal(a[key], b[key]), key
    for csv in ("metrics.csv", "eval.csv"):
        if (reference / csv).exists():
            pd.testing.assert_frame_equal(pd.read_csv(reference / csv), pd.read_csv(run / csv))

    from fbperl.evaluation_run import load_run_model

    model, _, _ = load_run_model(run)
    assert all(torch.isfinite(p).all() for p in model.parameters())
    assert not stray_temp_files(run), stray_temp_files(run)
    return kills


def test_training_killed_three_times_resumes_to_the_uninterrupted_result(tmp_path, maze_data):
    assert train_with_kills(tmp_path, maze_data, TRAIN_SETTINGS, TRAIN_STEPS, kill_points(TRAIN_STEPS)) >= 2


@pytest.mark.slow
def test_training_with_evaluations_killed_at_six_points(tmp_path, maze_data):
    """fbperl-light with evaluations (eval.csv, best.pt) and a kill anywhere, six times."""
    settings = ("steps=200", "checkpoint_every=20", "eval_every=100", "eval_episodes=1", "deterministic=true")
    points = kill_points(200, SEED + 10, n=6)
    assert train_with_kills(tmp_path, maze_data, settings, 200, points, agent="fbperl-light") >= 4


# ----------------------------------------------------------------------------- collection
COLLECT_N, COLLECT_EPISODE = 6000, 50


def progress_episodes(partial: Path) -> int:
    try:
        return json.loads((partial / "progress.json").read_text())["episodes"]
    except (OSError, ValueError, KeyError):
        return 0


def check_partial_dataset(out: Path) -> None:
    """After a kill: OUT is absent (never half-published) and OUT.partial holds what --resume needs."""
    partial = out.with_name(out.name + ".partial")
    if out.exists():  # the rename to OUT is the last step: a published dataset must be complete
        Dataset.open(out, verify=True)
        return
    with pytest.raises(DatasetError, match="holds an unfinished write" if partial.exists() else "does not exist"):
        Dataset.open(out)
    if partial.exists() and (partial / "progress.json").exists():
        progress = json.loads((partial / "progress.json").read_text())
        for name, width in progress["widths"].items():  # every episode progress.json counts is on disk
            row_bytes = int(np.prod(width, dtype=np.int64)) * array_dtype(name).itemsize
            assert (partial / f"{name}.npy").stat().st_size >= HEADER_BYTES + progress["transitions"] * row_bytes


def kill_repeatedly(argv_for, partial: Path, out: Path, points, after_kill) -> tuple[bool, int]:
    """For each (episodes, delay) point: start ``fbperl *argv_for(attempt)``, SIGKILL it once ``partial``
    holds that many episodes (plus delay), check what it left, then ``after_kill()`` if a partial folder
    is there. Returns (an attempt finished before its kill point, number of kills)."""
    kills = 0
    for i, (count, delay) in enumerate(points):
        proc = popen_fbperl(*argv_for(i))
        if not kill_when(proc, lambda count=count: progress_episodes(partial) >= count, delay):
            assert proc.returncode == 0, proc.stderr.read().decode()
            return True, kills
        kills += 1
        check_partial_dataset(out)
        if partial.exists():
            after_kill()
    return False, kills


def collect_with_kills(capsys, tmp_path: Path, argv: list[str], n: int, episode_length: int, points) -> int:
    out = tmp_path / "maze"
    partial = tmp_path / "maze.partial"
    argv = [*argv, "--transitions", str(n), "--episode-length", str(episode_length), "--out", str(out), "--quiet"]
    episodes = n // episode_length

    def refused_unchanged():  # without --resume the leftover is refused and left as it is
        before = tree_digest(partial)
        rc, err = cli(capsys, *argv)
        assert_one_line_error(rc, err, "maze.partial", "left by an interrupted run", "--resume")
        assert tree_digest(partial) == before

    finished, kills = kill_repeatedly(lambda i: [*argv, *(["--resume"] if i else [])], partial, out, points,
                                      refused_unchanged)
    if not finished:
        rc, err = cli(capsys, *argv, "--resume")
        assert rc == 0, err
    dataset = Dataset.open(out, verify=True)
    assert len(dataset) == n and dataset.meta["episodes"] == episodes
    np.testing.assert_array_equal(np.asarray(dataset.episode), np.repeat(np.arange(episodes), episode_length))
    assert dataset.tasks == ["reach_top_left"]
    assert not partial.exists()
    assert sorted(p.name for p in out.iterdir() if not p.name.endswith(".npy")) == ["meta.json"]
    return kills


def test_collection_killed_three_times_resumes_to_a_valid_dataset(capsys, tmp_path):
    argv = ["data", "collect", "--domain", "point_mass_maze", "--algo", "random", "--envs", "2"]
    assert collect_with_kills(capsys, tmp_path, argv, COLLECT_N, COLLECT_EPISODE,
                              kill_points(COLLECT_N // COLLECT_EPISODE, SEED + 1)) >= 2


@pytest.mark.slow
def test_rnd_collection_killed_at_six_points(capsys, tmp_path):
    """RND keeps networks, optimisers and a replay beside the episodes: resumes restore them."""
    fast = ["--set=seed_steps=100", "--set=batch_size=64", "--set=update_every=2", "--set=hidden=32"]
    argv = ["data", "collect", "--domain", "point_mass_maze", "--algo", "rnd", "--envs", "1", *fast]
    assert collect_with_kills(capsys, tmp_path, argv, 3000, 100, kill_points(30, SEED + 11, n=6)) >= 4


# ----------------------------------------------------------------------------- ExoRL import
IMPORT_EPISODES, IMPORT_LENGTH = 240, 20


def test_import_killed_three_times_is_refusable_then_complete(capsys, tmp_path):
    """`data import-exorl` has no --resume: after a kill OUT is absent, reruns are refused without
    --overwrite, and --overwrite redoes the import from the source files."""
    buffer = write_buffer(tmp_path / "exorl" / "point_mass_maze" / "rnd" / "buffer", IMPORT_EPISODES,
                          length=IMPORT_LENGTH)
    out, partial = tmp_path / "ds", tmp_path / "ds.partial"

    def refused_and_reported():
        rc, err = cli(capsys, *import_args(buffer, out))
        assert_one_line_error(rc, err, "ds.partial", "left by an interrupted run", "--overwrite")
        rc, err = cli(capsys, "data", "info", out)
        assert_one_line_error(rc, err, "dataset does not exist", "unfinished write")

    finished, kills = kill_repeatedly(lambda i: import_args(buffer, out, *(["--overwrite"] if i else [])), partial,
                                      out, kill_points(IMPORT_EPISODES, SEED + 2), refused_and_reported)
    if not finished:
        rc, err = cli(capsys, *import_args(buffer, out, "--overwrite"))
        assert rc == 0, err
    dataset = Dataset.open(out, verify=True)
    assert len(dataset) == IMPORT_EPISODES * IMPORT_LENGTH and dataset.meta["episodes"] == IMPORT_EPISODES
    last = np.load(sorted(buffer.glob(f"*_{IMPORT_EPISODES - 1}_{IMPORT_LENGTH}.npz"))[0])
    np.testing.assert_array_equal(dataset.next_observation[-IMPORT_LENGTH:], last["observation"][1:])
    assert not partial.exists() and not stray_temp_files(out)
    assert kills >= 2
