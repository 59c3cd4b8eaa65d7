"""From a config to a training agent, and from a saved folder to an inference model.

Both dispatch on what the files say, never on an agent's name: ``make_agent`` on the config's
``algorithm``, ``load_model`` on model.json's ``model_class``.
"""

from __future__ import annotations

from pathlib import Path

from fbperl import rundir
from fbperl.config import Config
from fbperl.errors import CheckpointError, FbperlError

# the agent modules import torch: only when an agent or a model is built, so presets stay cheap to read


def make_agent(
    cfg: Config,
    obs_dim: int,
    action_dim: int,
    discrete: bool = False,
    device: str = "cpu",
    domain: str | None = None,
    obs_stats: tuple | None = None,
):
    """The training agent of ``cfg.agent.algorithm``.

    ``domain`` resolves ``b_input=goal``; ``obs_stats`` = (mean, std) of the training observations
    for ``obs_norm`` (the statistics are part of the model).
    """
    algorithm = cfg.agent.algorithm
    if algorithm == "hilp":
        from fbperl.agents.hilp import HILPAgent

        return HILPAgent(cfg, obs_dim, action_dim, discrete=discrete, device=device, domain=domain, obs_stats=obs_stats)
    if algorithm == "psm":
        from fbperl.agents.psm import PSMAgent as agent_class
    else:
        from fbperl.agents.fb import FBAgent as agent_class
    return agent_class(cfg, obs_dim, action_dim, discrete=discrete, device=device, domain=domain, obs_stats=obs_stats)


def model_classes() -> dict:
    """model.json's "model_class" -> the inference model class that loads it."""
    from fbperl.agents.hilp import HILPModel
    from fbperl.agents.psm import PSMModel
    from fbperl.model import FBModel

    return {model.MODEL_CLASS: model for model in (FBModel, HILPModel, PSMModel)}


def load_model(directory: str | Path, device: str = "cpu"):
    """The inference model saved in ``directory`` (model.json + model.safetensors), of the class it names."""
    directory = Path(directory)
    kind = rundir.read_model_class(directory) if (directory / rundir.MODEL_JSON).is_file() else "fb"
    models = model_classes()
    if kind not in models:
        raise CheckpointError(f"{directory} holds a model of unknown class {kind!r} (known: {', '.join(models)})")
    return models[kind].load(directory, device=device)


# --checkpoint names chosen on held-out episodes without a reward: (its path, why a run may lack it)
CHOSEN_WITHOUT_REWARDS = {
    "best-val": (rundir.best_val_checkpoint_path, "no validation has run yet"),
    "best-rank": (
        rundir.best_rank_checkpoint_path,
        "no temporal_rank was logged: trained before it existed, or held-out episodes too short for ladders",
    ),
}


def load_run_model(run_dir: Path, checkpoint: str | None = None, device: str = "cpu"):
    """(inference model, run.json, config) of a run: final (``model/``), ``best`` (by return), ``best-val``
    (by validation loss) or ``best-rank`` (by held-out temporal_rank; neither uses a reward), or a step's
    checkpoint."""
    from fbperl.envs import domain_spec
    from fbperl.train import checkpoint as ckpt

    run_dir = Path(run_dir)
    info, cfg = rundir.read_run(run_dir)
    if checkpoint in (None, "final"):
        if rundir.model_dir(run_dir).is_dir():
            return load_model(rundir.model_dir(run_dir), device), info, cfg
        checkpoint = None  # unfinished run: its latest checkpoint
    if checkpoint == "best":
        path = rundir.best_checkpoint_path(run_dir)
        if not path.is_file():
            raise CheckpointError(f"{run_dir}: no best checkpoint (no evaluation has run yet)")
    elif checkpoint in CHOSEN_WITHOUT_REWARDS:
        where, missing = CHOSEN_WITHOUT_REWARDS[checkpoint]
        path = where(run_dir)
        if not info.get("validation_episodes"):
            raise CheckpointError(
                f"{run_dir}: --checkpoint {checkpoint} needs held-out validation episodes, and this "
                "run has none (train with validation_episodes=0.1, or on a dataset that declares "
                "a validation split)"
            )
        if not path.is_file():
            raise CheckpointError(f"{run_dir}: no {checkpoint} checkpoint ({missing})")
    else:
        try:
            step = None if checkpoint is None else int(checkpoint)
        except ValueError:
            raise FbperlError(
                f"--checkpoint {checkpoint!r}: use a step number, 'best', 'best-val', 'best-rank' or 'final'"
            ) from None
        path = ckpt.find_checkpoint(run_dir, step)
    spec = domain_spec(info["domain"])
    agent = make_agent(cfg, spec.obs_dim, spec.action_dim, discrete=spec.discrete, device=device, domain=info["domain"])
    agent.load_state_dict(ckpt.load_checkpoint(path)["agent"])
    return agent.acting_model.eval(), info, cfg
