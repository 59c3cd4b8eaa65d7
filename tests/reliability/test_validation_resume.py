"""Validation during training (issue 53): validation.csv rows at every evaluation step, bit-identical after a
resume; best-val.pt at the lowest validation loss and best-rank.pt at the highest temporal_rank; `fbperl eval
--checkpoint best-val` / `best-rank` and their one-line errors."""

from __future__ import annotations

import json
import shutil

import pytest
import torch

from fbperl.cli import main
from fbperl.rundir import read_validation
from fbperl.train import checkpoint as ckpt
from tests.reliability.conftest import assert_one_line_error, cli, train_args

SETTINGS = (
    "steps=40",
    "eval_every=10",
    "checkpoint_every=20",
    "keep_checkpoints=3",
    "validation_episodes=2",
    "validation_rows=128",
    "deterministic=true",
)


@pytest.fixture(scope="module")
def reference(tmp_path_factory, maze_data):
    """An uninterrupted 40-update fb run holding out 2 of the maze data's 10 episodes."""
    run = tmp_path_factory.mktemp("validation") / "reference"
    assert main(train_args(maze_data, run, *SETTINGS)) == 0
    return run


def agent_tensors(path):
    state = ckpt.load_checkpoint(path)["agent"]["model"]
    return {key: value for key, value in state.items() if isinstance(value, torch.Tensor)}


def test_a_run_records_its_held_out_episodes_and_validates_at_every_evaluation_step(reference):
    info = json.loads((reference / "run.json").read_text())
    assert len(info["validation_episodes"]) == 2 and info["validation_transitions"] == 200  # 2 episodes of 100
    rows = read_validation(reference)
    assert {"loss", "fb_loss", "fb_diag", "fb_off_diag", "ortho_loss", "actor_q", "temporal_rank"} <= set(rows)
    assert all(sorted(steps) == [10, 20, 30, 40] for steps in rows.values())
    assert rows["loss"] == rows["fb_loss"]
    best = min(rows["loss"], key=rows["loss"].get)
    payload = ckpt.load_checkpoint(reference / "checkpoints" / ckpt.BEST_VAL)
    assert payload["step"] == best and payload["best_val"] == rows["loss"][best]
    top = max(sorted(rows["temporal_rank"]), key=rows["temporal_rank"].get)  # the earliest of equal ranks
    payload = ckpt.load_checkpoint(reference / "checkpoints" / "best-rank.pt")
    assert payload["step"] == top and payload["best_rank"] == rows["temporal_rank"][top]


@pytest.mark.parametrize("pending", [False, True], ids=["killed", "evaluation-pending"])
def test_validation_rows_round_trip_through_a_resume_bit_identically(tmp_path, maze_data, reference, pending):
    """A run killed after update 30 (its latest checkpoint is 20's; validation.csv already holds rows of 30 and
    40) or stopped during step 20's evaluation, then resumed, ends with the uninterrupted run's files."""
    run = tmp_path / "run"
    assert main(train_args(maze_data, run, *SETTINGS)) == 0
    (run / "checkpoints" / "step_000000000040.pt").unlink()
    (run / "checkpoints" / "latest").write_text("step_000000000020.pt")
    shutil.rmtree(run / "model")
    if pending:  # as a signal during the rollouts of step 20 leaves it: that step is evaluated again
        payload = ckpt.load_checkpoint(run / "checkpoints" / "step_000000000020.pt")
        torch.save(dict(payload, eval_pending=True), run / "checkpoints" / "step_000000000020.pt")
    info = json.loads((run / "run.json").read_text())
    (run / "run.json").write_text(json.dumps(dict(info, status="running", steps_done=20)))
    assert main(["train", "--resume", str(run), "--no-progress"]) == 0
    assert (run / "validation.csv").read_bytes() == (reference / "validation.csv").read_bytes()
    assert (run / "metrics.csv").read_text() == (reference / "metrics.csv").read_text()
    for name in (ckpt.BEST_VAL, "best-rank.pt"):
        a, b = agent_tensors(reference / "checkpoints" / name), agent_tensors(run / "checkpoints" / name)
        assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_a_resume_whose_split_changed_is_refused(tmp_path, maze_data, reference, capsys):
    run = shutil.copytree(reference, tmp_path / "run")
    info = json.loads((run / "run.json").read_text())
    (run / "run.json").write_text(json.dumps(dict(info, status="running", validation_episodes=[0, 1, 2])))
    rc, err = cli(capsys, "train", "--resume", run, "--no-progress")
    assert_one_line_error(rc, err, "held-out validation episodes would now be", "(3 episodes)")


def test_best_val_is_the_step_of_the_lowest_validation_loss(tmp_path, maze_data, monkeypatch, capsys):
    """Hand-made losses 3, 1, 2, 1 at steps 10..40: best-val.pt is step 20's (a tie keeps the earlier); with no
    temporal_rank rows there is no best-rank.pt, and asking for it is a one-line error."""
    from fbperl.train import validation

    losses = iter([3.0, 1.0, 2.0, 1.0])
    monkeypatch.setattr(validation.Validation, "losses", lambda self, agent: {"loss": next(losses), "other": 0.0})
    run = tmp_path / "run"
    assert main(train_args(maze_data, run, *SETTINGS)) == 0
    assert read_validation(run)["loss"] == {10: 3.0, 20: 1.0, 30: 2.0, 40: 1.0}
    payload = ckpt.load_checkpoint(run / "checkpoints" / ckpt.BEST_VAL)
    assert (payload["step"], payload["best_val"]) == (20, 1.0)
    # the checkpoint `--checkpoint best-val` evaluates is that step's model
    from fbperl.agents import load_run_model

    model, _, _ = load_run_model(run, "best-val")
    saved = payload["agent"]["model"]
    assert all(torch.equal(value, saved[key]) for key, value in model.state_dict().items())
    assert not (run / "checkpoints" / "best-rank.pt").exists()
    rc, err = cli(capsys, "eval", run, "--checkpoint", "best-rank", "--episodes", "1", "--no-verify")
    assert_one_line_error(rc, err, "no best-rank checkpoint", "no temporal_rank was logged")


def test_best_val_on_a_run_without_validation_is_a_one_line_error(tmp_path, maze_data, capsys):
    run = tmp_path / "run"
    assert main(train_args(maze_data, run, "steps=10", "eval_every=10")) == 0
    assert json.loads((run / "run.json").read_text())["validation_episodes"] == []
    assert not (run / "validation.csv").exists() and not (run / "checkpoints" / ckpt.BEST_VAL).exists()
    rc, err = cli(capsys, "eval", run, "--checkpoint", "best-val", "--episodes", "1", "--no-verify")
    assert_one_line_error(rc, err, "--checkpoint best-val needs held-out validation episodes", "validation_episodes=")


def test_best_rank_is_the_step_of_the_highest_temporal_rank(tmp_path, maze_data, monkeypatch):
    """Hand-made ranks 0.1, 0.5, 0.2, 0.5 at steps 10..40: best-rank.pt is step 20's (a tie keeps the earlier),
    and `--checkpoint best-rank` loads that step's model."""
    from fbperl.agents import load_run_model
    from fbperl.train import validation

    ranks = iter([0.1, 0.5, 0.2, 0.5])
    monkeypatch.setattr(
        validation.Validation, "losses", lambda self, agent: {"loss": 1.0, "temporal_rank": next(ranks)}
    )
    run = tmp_path / "run"
    assert main(train_args(maze_data, run, *SETTINGS)) == 0
    payload = ckpt.load_checkpoint(run / "checkpoints" / "best-rank.pt")
    assert (payload["step"], payload["best_rank"]) == (20, 0.5)
    model, _, _ = load_run_model(run, "best-rank")
    saved = payload["agent"]["model"]
    assert all(torch.equal(value, saved[key]) for key, value in model.state_dict().items())
