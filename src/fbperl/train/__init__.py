"""Training runs: ``train`` starts one, ``resume`` continues one exactly where it stopped.

    from fbperl.config import resolve_config
    from fbperl.train import train
    result = train(resolve_config("fbperl-light", overrides=["net=small"]), "data/maze-rnd", "runs/maze")
"""

from __future__ import annotations

from pathlib import Path

from fbperl.config import Config, validate
from fbperl.errors import CheckpointError, FbperlError
from fbperl.train.trainer import Trainer, TrainResult

__all__ = ["TrainResult", "Trainer", "resume", "train"]


def _open_dataset(path, verify: bool = False):
    from fbperl.data import Dataset

    return Dataset.open(path, verify=verify)


def train(cfg: Config, data_path, out_dir, *, overwrite: bool = False, progress: bool = True,
          tensorboard: bool = True, wandb_project: str | None = None) -> TrainResult:
    """Validate everything first (dataset, dims, tasks), then create the run folder and train."""
    from fbperl.envs import domain_spec
    from fbperl.train.rundirs import prepare_run_dir, write_run_files
    from fbperl.train.setup import eval_tasks_for, resolve_device

    validate(cfg)
    resolve_device(cfg.train.device)
    dataset = _open_dataset(data_path)
    spec = domain_spec(dataset.domain)
    dataset.validate_for_domain(spec.name)
    if cfg.train.eval_episodes > 0:
        eval_tasks_for(dataset, dataset.domain)
    if cfg.train.dataset_subset and cfg.train.dataset_subset > len(dataset):
        raise FbperlError(f"dataset_subset={cfg.train.dataset_subset} exceeds the {len(dataset)} transitions "
                          f"of {dataset.path}")
    prepare_run_dir(Path(out_dir), overwrite)
    write_run_files(Path(out_dir), cfg, dataset)
    trainer = Trainer(cfg, dataset, Path(out_dir), progress=progress, tensorboard=tensorboard,
                      wandb_project=wandb_project)
    return trainer.run()


def resume(out_dir, *, progress: bool = True, tensorboard: bool = True,
           wandb_project: str | None = None) -> TrainResult:
    """Continue a run from its latest checkpoint, refusing a dataset that changed since."""
    from fbperl.train import checkpoint as ckpt
    from fbperl.train.rundirs import read_run, update_run_json

    out_dir = Path(out_dir)
    info, cfg = read_run(out_dir)
    if info.get("status") == "finished":
        raise FbperlError(f"{out_dir} already finished {info.get('steps_done')} updates; nothing to resume")
    dataset = _open_dataset(info["dataset_path"])
    if dataset.checksum != info["dataset_checksum"]:
        raise CheckpointError(f"cannot resume {out_dir}: the dataset at {info['dataset_path']} changed "
                              f"(checksum {dataset.checksum[:12]} != {info['dataset_checksum'][:12]})")
    trainer = Trainer(cfg, dataset, out_dir, progress=progress, tensorboard=tensorboard,
                      wandb_project=wandb_project)
    path = ckpt.latest_checkpoint(out_dir)
    if path is not None:
        trainer.restore(ckpt.load_checkpoint(path))
    else:  # killed before the first checkpoint: start over in the same folder
        trainer.metrics_log.truncate_after(0)
        trainer.eval_log.truncate_after(0)
    update_run_json(out_dir, status="running", failure=None)
    return trainer.run()
