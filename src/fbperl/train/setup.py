"""Device, threads and precision settings, and which tasks a run evaluates."""

from __future__ import annotations

import logging

import torch

from fbperl.agents.fb import compile_mode
from fbperl.config import TrainConfig, validate_for_device
from fbperl.errors import ConfigError, DatasetError

log = logging.getLogger("fbperl.train")


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ConfigError("device=cuda but no CUDA device is available (this torch build: "
                          f"{torch.__version__}); use device=cpu or device=auto")
    return torch.device(name)


def physical_cores() -> int:
    import psutil

    return psutil.cpu_count(logical=False) or psutil.cpu_count() or 1


def auto_threads(net: str) -> int:
    """Physical cores for real sizes; 1 for the ``demo`` size, whose GEMMs are too small to split.

    Splitting tiny GEMMs costs more in OpenMP synchronisation than it saves, and on a busy
    machine spinning threads make it many times slower (measured: 50 ms vs > 1 s per update).
    """
    return 1 if net == "demo" else physical_cores()


def configure_torch(t: TrainConfig, device: torch.device, net: str = "thesis") -> dict[str, object]:
    """Threads, TF32, determinism and compile settings for one run; logs (INFO) and returns the effective ones.

    CPU: ``threads`` intra-op threads (``threads=0``: :func:`auto_threads`); TF32, ``data_on_device`` and
    CUDA graphs do not apply (``cuda_graphs=true`` is refused). CUDA: TF32 matrix products and
    convolutions when ``tf32`` (the default), the dataset resident on the GPU when ``data_on_device``
    (the default). ``compile`` stays off by default everywhere: it pays only after minutes of compilation.
    """
    validate_for_device(t, device.type)
    settings: dict[str, object] = {"device": str(device)}
    if device.type == "cpu":
        torch.set_num_threads(t.threads or auto_threads(net))
        settings["threads"] = torch.get_num_threads()
    if device.type == "cuda":
        torch.backends.cuda.matmul.allow_tf32 = t.tf32
        torch.backends.cudnn.allow_tf32 = t.tf32
        settings.update(gpu=torch.cuda.get_device_name(device), tf32=t.tf32, data_on_device=t.data_on_device)
    if t.deterministic:
        torch.use_deterministic_algorithms(True, warn_only=True)
    if t.compile and t.deterministic:
        # compiled dropout then draws its masks from torch's generator, as eager does (slower)
        import torch._inductor.config as inductor_config

        inductor_config.fallback_random = True
    settings.update(autocast=t.autocast, compile=(compile_mode(t, device) or "default") if t.compile else False,
                    cuda_graphs=t.cuda_graphs, deterministic=t.deterministic)
    log.info("torch settings: %s", ", ".join(f"{k}={v}" for k, v in settings.items()))
    return settings


def verify_dataset(dataset, progress: bool = True) -> None:
    """Re-hash every array of ``dataset`` against its meta.json before a run reads it (streaming, with
    a progress bar on a terminal for large datasets); DatasetError naming the array on a mismatch."""
    from fbperl.data.dataset import verify_checksums

    try:
        verify_checksums(dataset.path, dataset.meta, finite=False, progress=None if progress else False)
    except DatasetError as exc:
        raise DatasetError(f"{exc}; the data changed after it was written: restore or re-create the dataset "
                           "(--no-verify skips this check)") from None


def evaluates_goals(domain: str) -> bool:
    """Whether a run's zero-shot evaluation also reaches goals (the maze's, from ``eval_goal_starts``)."""
    return domain == "point_mass_maze"


def eval_tasks_for(dataset, domain: str) -> list[str]:
    """Every task of the domain whose rewards the dataset holds (z inference needs labelled states)."""
    from fbperl.envs import list_tasks

    tasks = [task for task in list_tasks(domain) if task in dataset.tasks]
    missing = [task for task in list_tasks(domain) if task not in dataset.tasks]
    if not tasks:
        raise DatasetError(
            f"{dataset.path}: no task rewards relabelled, so zero-shot evaluation cannot infer z; run "
            f"`fbperl data relabel {dataset.path} {' '.join(f'--task {t}' for t in list_tasks(domain))}` "
            "(or train with eval_episodes=0)")
    if missing:
        log.warning("not evaluating %s: not relabelled in %s", ", ".join(missing), dataset.path)
    return tasks
