"""The training loop: sample -> update -> (log, evaluate, checkpoint), resumable exactly.

Data flows one way: dataset -> sampler -> batch -> agent.update -> metrics -> logs. Metrics stay on
the device between log steps (one host sync every ``log_every`` updates).
"""

from __future__ import annotations

import copy
import logging
import signal
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from fbperl import rundir
from fbperl.agents import make_agent
from fbperl.config import Config
from fbperl.data import Dataset, TransitionSampler
from fbperl.data.validation import split as validation_split
from fbperl.envs import domain_spec
from fbperl.errors import DivergenceError, Interrupted
from fbperl.evaluate import evaluate, goal_starts, is_goal_task, summarise
from fbperl.interrupts import StopNow, stop_requests
from fbperl.train import checkpoint as ckpt
from fbperl.train.guard import DivergenceGuard
from fbperl.train.logging import ScalarSinks, progress_postfix
from fbperl.train.setup import configure_torch, eval_tasks_for, evaluates_goals, resolve_device
from fbperl.train.validation import Validation

log = logging.getLogger("fbperl.train")


@dataclass
class TrainResult:
    out_dir: Path
    status: str  # finished | diverged
    steps_done: int
    final_scores: dict[str, float] = field(default_factory=dict)
    blowup_warnings: int = 0


def future_goal_discount(cfg: Config) -> float | None:
    """The geometric continuation of the future-state goals the agent's update reads, None if it reads none."""
    a = cfg.agent
    if a.algorithm == "hilp" and a.hilp.trajectory_goal == "future":
        return a.hilp.goal_discount
    return None


def planning_states(dataset: Dataset, n: int, seed: int) -> np.ndarray:
    """``n`` observations drawn from ``dataset`` with a fixed seed (with replacement only if it has fewer rows)."""
    rng = np.random.default_rng(seed + 30_011)
    rows = np.sort(rng.choice(len(dataset), size=n, replace=len(dataset) < n))
    return np.asarray(dataset.gather("observation", rows), dtype=np.float32)


class Trainer:
    """Owns one run: agent, sampler, logs, evaluation schedule and checkpoints."""

    def __init__(
        self,
        cfg: Config,
        dataset: Dataset,
        run_dir: Path,
        *,
        progress: bool = True,
        tensorboard: bool = True,
        wandb_project: str | None = None,
    ):
        self.cfg, self.run_dir, self.progress = cfg, Path(run_dir), progress
        t = cfg.train
        self.device = resolve_device(t.device)
        configure_torch(t, self.device)
        self.dataset = dataset.subset(t.dataset_subset, seed=t.seed) if t.dataset_subset else dataset
        self.domain = dataset.domain
        discrete = domain_spec(self.domain).discrete  # Discrete Gymnasium actions: one-hot data, index batches
        # held-out episodes (validation_episodes): never sampled, nor in the observation statistics; the
        # evaluation's z inference still reads self.dataset, as `fbperl eval` and the background helper do
        self.split = validation_split(self.dataset, t.validation_episodes, t.seed)
        training_data = self.split.train
        self.sampler = TransitionSampler(
            training_data,
            batch_size=cfg.agent.batch_size,
            seed=t.seed,
            device=self.device,
            on_device=t.data_on_device and self.device.type == "cuda",
            discrete=discrete,
            steps=cfg.agent.transition_steps,
            future_discount=future_goal_discount(cfg),
        )
        obs_stats = training_data.observation_statistics() if cfg.arch.obs_norm else None
        self.agent = make_agent(
            cfg,
            dataset.obs_dim,
            dataset.action_dim,
            discrete=discrete,
            device=self.device,
            domain=self.domain,
            obs_stats=obs_stats,
        )
        if getattr(self.agent.model.spec, "planning_states", 0):
            states = planning_states(training_data, self.agent.model.spec.planning_states, t.seed)
            for model in (self.agent.model, getattr(self.agent, "average_model", None)):  # the acting average too
                if model is not None:
                    model.set_planning_states(states)
        self.validation = (
            None
            if self.split.held_out is None
            else Validation.build(cfg, self.split.held_out, self.device, discrete, future_goal_discount(cfg))
        )
        if rundir.is_run_dir(self.run_dir):
            rundir.record_validation_split(self.run_dir, self.split.episodes, self.split.transitions)
        self.eval_tasks = eval_tasks_for(self.dataset, self.domain) if t.eval_episodes > 0 else []
        self.background = None  # eval_background: the helper process evaluating beside training
        if t.eval_background and self.eval_tasks:
            from fbperl.train.background import BackgroundEvaluator

            self.background = BackgroundEvaluator(
                dataset.path,
                subset=t.dataset_subset,
                seed=t.seed,
                threads=torch.get_num_threads(),
                evaluate_kwargs=self._evaluation_kwargs(),
            )
        self._in_flight_payload: dict | None = None  # the state at the step the helper is evaluating
        self._redo_payload: dict | None = None  # restored: a background evaluation a stop left unrecorded
        self.guard = DivergenceGuard(cfg.agent.discount, t.blowup_factor, b_reg_coef=cfg.agent.fb.b_reg_coef)
        self.regulariser_warned = False  # the regulariser warning is given once per process
        self.metrics_log = rundir.metrics_log(self.run_dir)
        self.eval_log = rundir.eval_log(self.run_dir)
        self.validation_log = rundir.validation_log(self.run_dir)
        self.sinks = ScalarSinks(self.run_dir, tensorboard, wandb_project, cfg.to_dict())
        self.step = 0
        self._checkpointed_step: int | None = None  # the step of the newest checkpoint this process wrote
        self._eval_pending = False  # a signal stopped this step's evaluation: it runs first on resume
        self._started, self._start_step = time.time(), 0
        self.best_score = -np.inf
        self.best_val = np.inf  # the lowest validation loss so far (best-val.pt's)
        self.best_rank = -np.inf  # the highest temporal_rank so far (best-rank.pt's)
        self.blowups = 0
        self._acc: dict[str, torch.Tensor] = {}
        self._acc_count = 0
        self.last_scores: dict[str, float] = {}

    # -- state -------------------------------------------------------------------------------
    def payload(self) -> dict:
        return {
            "step": self.step,
            "agent": self.agent.state_dict(),
            "sampler": self.sampler.state_dict(),
            "rng": ckpt.rng_state(),
            "guard": self.guard.state_dict(),
            "best_score": self.best_score,
            "best_val": self.best_val,
            "best_rank": self.best_rank,
            "blowups": self.blowups,
            "acc": {k: v.cpu() for k, v in self._acc.items()},
            "acc_count": self._acc_count,
            "last_scores": self.last_scores,
            "config": self.cfg.to_dict(),
            "eval_pending": self._eval_pending or self._evaluating_here(),
            "background_eval": self._unrecorded(),
        }

    def _evaluating_here(self) -> bool:
        """The helper is evaluating this very step: a resume from here redoes it like a dropped one."""
        return self.background is not None and self.background.in_flight == self.step

    def _unrecorded(self) -> dict | None:
        """The state of an earlier step whose background evaluation is not recorded yet (a resume redoes it)."""
        if self.background is None or self.background.in_flight in (None, self.step):
            return self._redo_payload
        return self._in_flight_payload

    def restore(self, payload: dict) -> None:
        self.step = payload["step"]
        self.agent.load_state_dict(payload["agent"])
        self.sampler.load_state_dict(payload["sampler"])
        ckpt.set_rng_state(payload["rng"])
        self.guard.load_state_dict(payload["guard"])
        self.best_score, self.blowups = payload["best_score"], payload["blowups"]
        self.best_val = payload.get("best_val", np.inf)
        self.best_rank = payload.get("best_rank", -np.inf)
        self._acc = {k: v.to(self.device) for k, v in payload["acc"].items()}
        self._acc_count = payload["acc_count"]
        self.last_scores = payload.get("last_scores", {})
        self._eval_pending = bool(payload.get("eval_pending", False))
        self._redo_payload = payload.get("background_eval")
        self.metrics_log.truncate_after(self.step)
        # a pending evaluation's step is validated again by the resume: its rows are written anew
        self.validation_log.truncate_after(self.step - 1 if self._eval_pending else self.step)
        if self._redo_payload is not None:  # evaluations are recorded in step order: none after it is
            self.eval_log.truncate_after(self._redo_payload["step"] - 1)
        else:
            self.eval_log.truncate_after(self.step - 1 if self._eval_pending else self.step)

    # -- loop --------------------------------------------------------------------------------
    def run(self) -> TrainResult:
        t = self.cfg.train
        bar = tqdm(
            total=t.steps,
            initial=self.step,
            disable=not self.progress,
            unit="upd",
            desc=f"{self.cfg.agent_name} {self.domain}",
            dynamic_ncols=True,
            smoothing=0.05,
        )
        self._started, self._start_step = time.time(), self.step
        # SIGINT/SIGTERM: finish the update in flight (an evaluation is dropped and redone), checkpoint, stop
        with stop_requests("the update in flight, with a checkpoint") as stop:
            try:
                if self._redo_payload is not None:  # resumed with an earlier step's evaluation unrecorded
                    self._redo_evaluation(bar, stop)
                if self._eval_pending:  # resumed from a stop during this step's evaluation
                    self._after_update(bar, stop)
                while self.step < t.steps:
                    metrics = self.agent.update(self.sampler.sample())
                    self.step += 1
                    self._accumulate(metrics)
                    bar.update(1)
                    if self.step % t.log_every == 0 or self.step == t.steps:
                        self._log(bar)
                    self._after_update(bar, stop)
            except Interrupted as exc:
                if not exc.checkpointed:  # a second signal: the checkpoint in flight was abandoned
                    self._aborted(exc)
                raise
            finally:
                bar.close()
                self.sinks.close()
                if self.background is not None:
                    self.background.close()
            self.agent.acting_model.save(rundir.model_dir(self.run_dir))
            rundir.update_run_json(self.run_dir, status="finished", steps_done=self.step, final_scores=self.last_scores)
        return TrainResult(self.run_dir, "finished", self.step, self.last_scores, self.blowups)

    def _after_update(self, bar, stop) -> None:
        """The scheduled evaluation and checkpoint of this step, then a stop if a signal asked for one."""
        t = self.cfg.train
        if self.background is not None and self.background.ready():
            self._collect_background(stop)
        evaluation_step = self.step % t.eval_every == 0 or self.step == t.steps
        if self.validation is not None and evaluation_step:
            self._validate()  # first: a stop while waiting for the helper below checkpoints this step validated
        if self.eval_tasks and evaluation_step:
            self._collect_background(stop)  # one evaluation at a time, recorded in step order
            if self.background is not None and self.step < t.steps:
                self._in_flight_payload = copy.deepcopy(self.payload())
                self.background.submit(self.step, self.agent.acting_model)
            else:
                self._eval_pending = True
                try:
                    with stop.raising():  # rollouts can take minutes: a signal drops them, resume redoes them
                        rollouts = self._rollouts(bar)
                except StopNow as exc:
                    self._stop(exc.signum)  # checkpoints this step with its evaluation marked pending
                self._eval_pending = False
                self._record_evaluation(rollouts)
        if self.step % t.checkpoint_every == 0 or self.step == t.steps:
            self._checkpoint()
        if stop.requested and self.step < t.steps:
            self._stop(stop.signum)

    def _validate(self) -> None:
        """validation.csv rows of this step, best-val.pt when its loss is the lowest so far and best-rank.pt when its
        temporal_rank is the highest so far (earliest on ties, as best-val)."""
        losses = self.validation.losses(self.agent)
        for row in rundir.validation_rows(self.step, losses):
            self.validation_log.write(row)
        self.sinks.scalars(self.step, losses, prefix="val")
        loss, rank = losses[rundir.VALIDATION_TOTAL], losses.get(rundir.TEMPORAL_RANK, np.nan)
        better_val, better_rank = loss < self.best_val, rank > self.best_rank  # loss is never NaN; NaN rank: False
        if not (better_val or better_rank):
            return
        self.best_val = loss if better_val else self.best_val
        self.best_rank = rank if better_rank else self.best_rank
        payload = dict(self.payload(), background_eval=None)  # one payload (holding the new bests) for both files
        if better_val:
            ckpt.save_best_val(self.run_dir, payload)
        if better_rank:
            ckpt.save_best_rank(self.run_dir, payload)

    def _checkpoint(self) -> None:
        ckpt.save_checkpoint(self.run_dir, self.step, self.payload(), self.cfg.train.keep_checkpoints)
        rate = (self.step - self._start_step) / max(time.time() - self._started, 1e-9)
        rundir.update_run_json(self.run_dir, steps_done=self.step, updates_per_s=round(rate, 2))
        self._checkpointed_step = self.step

    def _stop(self, signum: int) -> None:
        """Checkpoint this exact step (unless the schedule just did), mark the run interrupted, raise."""
        if self._checkpointed_step != self.step:
            self._checkpoint()
        name = signal.Signals(signum).name
        rundir.update_run_json(self.run_dir, status="interrupted", signal=name, steps_done=self.step, failure=None)
        raise Interrupted(
            signum,
            f"stopped after update {self.step}, checkpoint {ckpt.checkpoint_name(self.step)} "
            f"written; continue with `fbperl train --resume {self.run_dir}`",
            checkpointed=True,
        )

    def _aborted(self, exc: Interrupted) -> None:
        """After a second signal: run.json says so and names the step a resume starts from."""
        latest = ckpt.latest_checkpoint(self.run_dir)
        done = int(latest.stem.split("_")[1]) if latest is not None else 0
        message = (
            f"a second signal stopped it at once at update {self.step}, without a checkpoint there; "
            f"`fbperl train --resume {self.run_dir}` continues from step {done}"
        )
        rundir.update_run_json(
            self.run_dir, status="interrupted", signal=exc.signal_name, steps_done=done, failure=message
        )
        exc.args = (message,)

    def _accumulate(self, metrics: dict[str, torch.Tensor]) -> None:
        """Interval mean of every metric (max for ``*_max``), kept on the device: no host sync."""
        for key, value in metrics.items():
            value = value.detach().float().to(self.device)
            if key not in self._acc:
                self._acc[key] = value.clone()
            elif key.endswith("_max"):
                self._acc[key] = torch.maximum(self._acc[key], value)
            elif key.endswith("_last"):
                self._acc[key] = value.clone()
            else:
                self._acc[key] = self._acc[key] + value
        self._acc_count += 1

    def _log(self, bar) -> None:
        values = {
            k: float(v) if k.endswith(("_max", "_last")) else float(v) / self._acc_count for k, v in self._acc.items()
        }
        self._acc, self._acc_count = {}, 0
        verdict = self.guard.check(values)
        if verdict.nan:
            self._diverged(
                f"training diverged at update {self.step}: {verdict.nan}; the last good "
                f"checkpoint is kept in {self.run_dir / ckpt.CHECKPOINT_DIR}"
            )
        values["blowup"] = 0.0
        if verdict.blowup:
            self.blowups += 1
            values["blowup"] = 1.0
            message = f"blow-up warning at update {self.step}: {verdict.blowup}"
            log.warning(message)
            bar.set_description_str(f"{self.cfg.agent_name} {self.domain} BLOW-UP")
            if self.cfg.train.stop_on_blowup:
                self._diverged(message + " (stop_on_blowup=true)")
        if verdict.regulariser and not self.regulariser_warned:
            self.regulariser_warned = True
            log.warning(
                "at update %d the B regulariser swamps the FB loss (%s); the agent is unlikely to learn. "
                "Its exact covariance inverse inflates the implicit reward when B is near-singular; on such "
                "data train fb or fbperl-light (docs/studies/regulariser-on-narrow-data)",
                self.step,
                verdict.regulariser,
            )
        self.metrics_log.write({"step": self.step, **values})
        self.sinks.scalars(self.step, values)
        bar.set_postfix(progress_postfix(values), refresh=False)

    def _diverged(self, message: str) -> None:
        rundir.update_run_json(self.run_dir, status="diverged", failure=message)
        raise DivergenceError(message)

    def _evaluation_kwargs(self) -> dict:
        t = self.cfg.train
        return dict(
            tasks=self.eval_tasks,
            episodes=t.eval_episodes,
            seed=t.seed,
            z_states=t.z_inference_states,
            goals=evaluates_goals(self.domain),
            workers=t.eval_workers,
            goal_starts=goal_starts(t.eval_goal_starts),
            goal_episodes=t.eval_goal_episodes,
        )

    def _rollouts(self, bar) -> dict:
        bar.set_postfix_str("evaluating", refresh=True)
        return evaluate(self.agent.acting_model, self.dataset, self.domain, **self._evaluation_kwargs())

    def _collect_background(self, stop) -> None:
        """Record the helper's evaluation in flight, waiting for it; a signal while waiting stops the run
        (its checkpoint keeps that step's state, so the resume redoes the evaluation)."""
        if self.background is None or self.background.in_flight is None:
            return
        try:
            with stop.raising():
                step, rollouts = self.background.result()
        except StopNow as exc:
            self._stop(exc.signum)
        payload, self._in_flight_payload = self._in_flight_payload, None
        self._redo_payload = None
        self._record_evaluation(rollouts, step, payload)

    def _redo_evaluation(self, bar, stop) -> None:
        """After a resume: evaluate the earlier step a stop left unrecorded, from its saved state."""
        payload = self._redo_payload
        now = copy.deepcopy(self.agent.state_dict())
        self.agent.load_state_dict(payload["agent"])
        try:
            if self.background is not None:
                self._in_flight_payload = payload
                self.background.submit(payload["step"], self.agent.acting_model)
                return
            try:
                with stop.raising():
                    rollouts = self._rollouts(bar)
            except StopNow as exc:
                self.agent.load_state_dict(now)
                self._stop(exc.signum)  # the checkpoint keeps the unrecorded step's state
            self._redo_payload = None
            self._record_evaluation(rollouts, payload["step"], payload)
        finally:
            self.agent.load_state_dict(now)

    def _record_evaluation(self, rollouts: dict, step: int | None = None, payload: dict | None = None) -> None:
        """eval.csv rows, scalars and best.pt of the evaluation of ``step`` (this one by default), whose
        state is ``payload`` (the current one by default)."""
        step = self.step if step is None else step
        for row in rundir.eval_rows(step, rollouts):
            self.eval_log.write(row)
        self.last_scores = summarise(rollouts)
        self.sinks.scalars(step, self.last_scores, prefix="eval")
        # best.pt: the mean reward-task return; on goal-only evaluations (OGBench) the mean goal score
        scores = self.last_scores
        reward_scores = [v for k, v in scores.items() if not is_goal_task(k)] or list(scores.values())
        score = float(np.mean(reward_scores)) if reward_scores else -np.inf
        if score > self.best_score:
            self.best_score = score
            state = self.payload() if payload is None else dict(payload, best_score=score, last_scores=self.last_scores)
            ckpt.save_best(self.run_dir, state)
        log.debug("eval at %d: %s", step, self.last_scores)
