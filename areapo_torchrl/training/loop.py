"""The AR-EAPO training loop: ``train(cfg, run_dir=None) -> TrainResult``.

``recipes/train.py`` is its hydra entry point; call ``train`` in-process with a config composed by hydra's compose
API (``configs/train.yaml``)::

    from hydra import compose, initialize_config_dir
    from areapo_torchrl.training.loop import train

    with initialize_config_dir(config_dir="/abs/path/to/configs", version_base="1.3"):
        cfg = compose("train", overrides=["+experiment=smoke", "logger=none"])
    result = train(cfg, run_dir="/tmp/run")   # result.best_score, result.history, result.last_checkpoint

One iteration (docs/training.md): 1. collect num_envs × rollout_steps frames with the sampling policy →
2. AREntropyGAE advantages with the current gains, then one gain update → 3. ``epochs`` passes of minibatches drawn
without replacement → AREAPOLoss → Adam with a global grad-norm clip (with ``algo.target_kl``, SB3's
KL early stop ends them, docs/training.md#kl-early-stop) → 4. every ``eval.interval_frames`` the
deterministic policy is evaluated (RealAI score, ICRA 2025 protocol), logged as a row of evaluations.csv, the best
kept as checkpoints/best.pt; log; checkpoint → 5. the scheduled values (Adam lr, τ, p_trunc, reward weights) for the
next batch. SIGINT or SIGTERM stops the run at the end of its iteration, after writing checkpoints/last.pt, and
prints the command that resumes it (a second SIGINT stops at once).
"""

from __future__ import annotations

import logging
import math
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from omegaconf import DictConfig
from tqdm import tqdm

from areapo_torchrl.checkpoint import CheckpointError, save_checkpoint
from areapo_torchrl.evaluation.evaluation_log import (
    EVALUATIONS_CSV,
    RUN_COLUMNS,
    EvaluationLog,
    evaluation_history,
    read_evaluation_log,
    run_dir_of_checkpoint,
)
from areapo_torchrl.training.builders import (
    make_actor_critic,
    make_collector,
    make_env,
    make_estimator,
    make_logger,
    make_loss,
    make_optimizer,
    make_replay_buffer,
)
from areapo_torchrl.training.config_validation import validate_config
from areapo_torchrl.training.evaluation import make_evaluator
from areapo_torchrl.training.gradient_step import gradient_step
from areapo_torchrl.training.kl_early_stop import KLEarlyStop
from areapo_torchrl.training.metrics import MinibatchMeans, iteration_metrics
from areapo_torchrl.training.runtime import (
    FrameSchedule,
    GracefulStop,
    RunClock,
    configure_torch,
    resolve_run_dir,
    resume_command,
    seed_everything,
)
from areapo_torchrl.training.scheduled_values import resume_may_extend, run_schedules
from areapo_torchrl.training.state import (
    RunCounters,
    TrainingParts,
    check_resume_compatible,
    load_start_state,
    policy_bundle,
    pull_worker_statistics,
    restore_training_state,
    run_lineage,
    training_state,
    warm_start_training_state,
)

log = logging.getLogger("areapo_torchrl.train")


@dataclass
class TrainResult:
    """What a run did: where it wrote, how far it got, its scores and per-iteration metrics."""

    run_dir: Path
    frames: int
    iterations: int
    best_score: float | None
    last_score: float | None
    last_checkpoint: Path | None
    best_checkpoint: Path | None
    history: list[dict[str, float]] = field(default_factory=list)
    stopped_by: str | None = None  # "SIGINT" / "SIGTERM": stopped early, after writing last_checkpoint


def train(cfg: DictConfig, run_dir: str | Path | None = None) -> TrainResult:
    """Runs the recipe for the composed config ``cfg`` (``configs/train.yaml``); returns a TrainResult."""
    validate_config(cfg)
    run_dir = resolve_run_dir(run_dir)
    configure_torch(cfg.device)
    seed_everything(cfg.seed)
    start_from = cfg.resume or cfg.init_from  # validate_config allows one of them at most
    checkpoint = load_start_state(cfg)  # a training checkpoint, or (init_from only) a shipped policy file
    if cfg.resume:
        check_resume_compatible(checkpoint["config"], cfg, cfg.resume, extendable=resume_may_extend(checkpoint))
    schedules = run_schedules(cfg, checkpoint)  # lr, τ, p_trunc, reward weights over frames (resume: the checkpoint's)

    # ---- the parts: one batched env with the training transforms, actor/critic, estimator, loss, optimiser
    env = make_env(cfg)
    actor, critic = make_actor_critic(cfg, env)
    estimator = make_estimator(cfg, critic)
    loss_module = make_loss(cfg, actor, critic, estimator)
    optimizer = make_optimizer(cfg, loss_module)
    buffer = make_replay_buffer(cfg)
    parameters = list(loss_module.parameters())
    actor_parameters = list(actor.parameters())
    kl_stop = KLEarlyStop(cfg.algo.target_kl)  # SB3's target_kl (null: off, Table I; 0.02 in the one-run recipes)
    frames_per_batch = int(cfg.algo.num_envs * cfg.algo.rollout_steps)
    done_frames, done_iterations = (0, 0) if checkpoint is None else (checkpoint["frames"], checkpoint["iteration"])
    done_frames, done_iterations = int(done_frames), int(done_iterations)
    # in batches of this run (a fine-tuned checkpoint's iterations may have had another batch size)
    remaining_iterations = math.ceil(max(cfg.algo.total_frames - done_frames, 0) / frames_per_batch)
    if remaining_iterations == 0:
        raise CheckpointError(
            f"{start_from} already holds {done_frames} frames: raise algo.total_frames "
            f"(now {cfg.algo.total_frames}) to continue it"
        )
    total_iterations = done_iterations + remaining_iterations
    remaining_frames = remaining_iterations * frames_per_batch
    # the values for the run's first frame, before the collector's first reset draws the first episodes (the env
    # was built with the largest ones, and a randomisation scale or a position limit acts at resets)
    schedules.apply(done_frames, optimizer, estimator, env)
    with GracefulStop.ignored_by_new_processes():  # a Ctrl-C of the terminal then reaches only this process
        collector = make_collector(cfg, env, actor, total_frames=remaining_frames)
    parts = TrainingParts(env, actor, critic, estimator, optimizer, buffer, collector, schedules)
    if checkpoint is None:
        counters = RunCounters()
    elif cfg.resume:
        counters = restore_training_state(checkpoint, parts)
        log.info("resumed %s at %d frames (%.0f s)", cfg.resume, counters.frames, counters.wall_time_s)
    else:
        counters = warm_start_training_state(checkpoint, parts, cfg.init_from, cfg)
        log.info("fine-tuning %s from %d frames (%.0f s)", cfg.init_from, counters.frames, counters.wall_time_s)
    started_from = run_lineage(cfg, checkpoint)  # the fine-tunes this run continues, as its checkpoints record
    clock = RunClock(counters.wall_time_s)  # the run's wall-clock seconds; a resumed run continues its checkpoint's

    # ---- around the loop: evaluation, logging, checkpoints, progress bar
    evaluator = make_evaluator(cfg)
    evaluation_log = EvaluationLog(run_dir / EVALUATIONS_CSV)
    if cfg.resume:
        _continue_learning_curve(evaluation_log, cfg, checkpoint, run_dir)
    logger = make_logger(cfg, run_dir)
    checkpoint_dir = run_dir / cfg.checkpoint.dir
    eval_schedule = FrameSchedule(int(cfg.eval.interval_frames))
    checkpoint_schedule = FrameSchedule(int(cfg.checkpoint.interval_frames))
    # a resumed run's progress bar shows its last logged score until its first evaluation
    same_evaluation = cfg.resume and not _evaluation_differences(cfg, checkpoint)
    last_score = _logged_score(evaluation_log, counters.frames) if same_evaluation else None
    result = TrainResult(run_dir, counters.frames, counters.iteration, counters.best_score, last_score, None, None)
    bar = tqdm(
        total=done_frames + remaining_frames,
        initial=counters.frames,
        unit="frames",
        unit_scale=True,
        disable=not cfg.progress_bar,
        dynamic_ncols=True,
    )

    def write_checkpoint(name: str, *copies: str) -> Path:
        """Writes the training state to ``name`` (and the same state to each of ``copies``) under checkpoint_dir."""
        pull_worker_statistics(collector, env)
        counters.wall_time_s = clock.seconds()
        state = training_state(cfg, counters, parts, started_from=started_from)
        for copy in copies:
            save_checkpoint(state, checkpoint_dir / copy)
        return save_checkpoint(state, checkpoint_dir / name)

    stop = GracefulStop().install()  # SIGINT / SIGTERM: stop after this iteration, with last.pt written
    try:
        scheduled = schedules.apply(counters.frames, optimizer, estimator, env)
        iteration_start = time.perf_counter()
        # ---- 1. collect: num_envs × rollout_steps frames, actions sampled from the policy
        for data in collector:
            collected = time.perf_counter()
            frames_before = counters.frames
            counters.frames += data.numel()
            counters.iteration += 1

            # ---- 2. AREntropyGAE: advantages centred by the current gains ρ_r, ρ_e; then one gain update
            #         (shifted: the critic runs once over the batch's distinct observations)
            data = estimator(data, update_gain=True)
            estimated = time.perf_counter()

            # ---- 3. epochs × minibatches without replacement → AREAPOLoss → Adam with grad-norm clip
            #         (a step whose gradient is not finite is skipped; with algo.target_kl, the updates of this
            #         batch end at the first minibatch whose approx-KL exceeds 1.5 · target_kl; before frame
            #         algo.critic_warmup_until only the critics are stepped)
            buffer.extend(data.reshape(-1).select(*loss_module.in_keys))
            frozen = actor_parameters if frames_before < cfg.algo.critic_warmup_until else ()  # critic warm-up
            minibatch_means = MinibatchMeans()
            for _ in range(cfg.algo.epochs):
                for minibatch in buffer:
                    losses = loss_module(minibatch)
                    if kl_stop.exceeded(losses):
                        minibatch_means.kl_stopped = True
                        break
                    loss = sum(value for key, value in losses.items() if key.startswith("loss_"))
                    if gradient_step(loss, optimizer, parameters, cfg.algo.max_grad_norm, frozen):
                        minibatch_means.add(losses)
                    else:  # a non-finite loss or gradient: the step is skipped and counted
                        minibatch_means.skipped += 1
                if minibatch_means.kl_stopped:
                    buffer.empty()  # also the sampler's unfinished epoch: the next batch starts a fresh one
                    break
            collector.update_policy_weights_()

            # ---- 4. evaluate and keep the best; log; checkpoint (and stop here after a SIGINT / SIGTERM)
            updated = time.perf_counter()
            frames_per_s = data.numel() / (updated - iteration_start)
            metrics = iteration_metrics(
                data,
                minibatch_means,
                estimator,
                frames=counters.frames,
                frames_per_s=frames_per_s,
                seconds={
                    "collect": collected - iteration_start,
                    "estimate": estimated - collected,
                    "update": updated - collected,
                },
            )
            metrics.update(scheduled)  # the values this iteration ran with: train/lr, train/tau, env/p_trunc, ...
            is_last = counters.iteration >= total_iterations
            if eval_schedule.due(frames_before, counters.frames) or (is_last and cfg.eval.at_end):
                pull_worker_statistics(collector, env)
                scores = evaluator(policy_bundle(cfg, actor, env), actor)
                metrics.update({f"eval/{k}": v for k, v in scores.items()})
                result.last_score = scores["score"]
                if counters.best_score is None or scores["score"] > counters.best_score:
                    counters.best_score = scores["score"]
                    result.best_checkpoint = write_checkpoint("best.pt")
                log.info(
                    "frames %d: eval score %.4f (best %.4f)",
                    counters.frames,
                    scores["score"],
                    counters.best_score,
                )
                evaluation_log.write(
                    frames=counters.frames, iteration=counters.iteration, wall_time_s=clock.seconds(), scores=scores
                )
            if logger is not None:
                logger.log_metrics(metrics, step=counters.frames)
            result.history.append(metrics)
            bar.update(data.numel())
            score = "-" if result.last_score is None else f"{result.last_score:.3f}"
            bar.set_postfix(fps=f"{frames_per_s:.0f}", score=score, refresh=False)
            stopping = stop.requested  # SIGINT / SIGTERM during this iteration: last.pt, then stop
            periodic = checkpoint_schedule.due(frames_before, counters.frames)
            if periodic or is_last or stopping:
                kept = [f"kept/{counters.frames}.pt"] if periodic and cfg.checkpoint.keep else []
                result.last_checkpoint = write_checkpoint("last.pt", *kept)
            if stopping:
                result.stopped_by = stopping
                break

            # ---- 5. the schedules' values for the next batch: Adam lr, τ, p_trunc, reward weights
            scheduled = schedules.apply(counters.frames, optimizer, estimator, env)
            iteration_start = time.perf_counter()
    finally:
        stop.restore()
        bar.close()
        collector.shutdown()
        if logger is not None and cfg.logger.backend == "wandb":
            logger.experiment.finish()
    result.frames, result.iterations, result.best_score = (
        counters.frames,
        counters.iteration,
        counters.best_score,
    )
    if result.stopped_by:
        print(
            f"{result.stopped_by}: stopped at {counters.frames} frames; {result.last_checkpoint} written. "
            f"Continue with:\n  {resume_command(result.last_checkpoint, run_dir)}",
            file=sys.stderr,
            flush=True,
        )
    return result


#: the evaluation settings a resumed run must share with its checkpoint's run to continue that run's learning curve
_SAME_EVALUATION = ("kind", "protocol", "duration")


def _evaluation_differences(cfg: DictConfig, checkpoint: Mapping[str, Any]) -> list[str]:
    """The ``_SAME_EVALUATION`` settings (``eval.<key>``) in which this run evaluates otherwise than the run that
    wrote ``checkpoint``."""
    theirs = checkpoint["config"].get("eval") or {}
    return [f"eval.{key}" for key in _SAME_EVALUATION if theirs.get(key) != cfg.eval.get(key)]


def _logged_score(evaluations: EvaluationLog, frames: int) -> float | None:
    """The score of the last evaluation at or before ``frames`` in ``evaluations`` (None when it has none)."""
    try:
        history = evaluation_history(read_evaluation_log(evaluations.path), frames)
    except (FileNotFoundError, ValueError):
        return None
    return history[-1]["score"] if history else None


def _continue_learning_curve(
    evaluations: EvaluationLog, cfg: DictConfig, checkpoint: Mapping[str, Any], run_dir: Path
) -> None:
    """A run resumed into a new run dir starts its evaluations.csv with the learning curve it continues: the rows, up
    to the checkpoint's frames, of the run dir that wrote the checkpoint (``evaluation_log`` module docstring).
    Nothing to do when the checkpoint is this run dir's own, when its run dir or log cannot be found, or when that
    run evaluated otherwise (``eval.kind``, ``eval.protocol``, ``eval.duration``: ``resume`` may change them, and its
    scores would then not be this run's)."""
    source = run_dir_of_checkpoint(cfg.resume)
    if source is None or source == run_dir.resolve():
        return
    differ = _evaluation_differences(cfg, checkpoint)
    if differ:
        log.info("resume: %s evaluated with other %s; this run's evaluations.csv starts empty", source, differ)
        return
    try:
        rows = read_evaluation_log(source, required=(*RUN_COLUMNS, "score"))  # the columns that inherit() needs
        history = evaluation_history(rows, int(checkpoint["frames"]))
    except ValueError as error:  # a log without rows or run columns, or a damaged one: the new log starts empty
        log.warning("resume: not continuing the learning curve of %s: %s", source, error)
        return
    if evaluations.inherit(history):
        log.info("resume: %s starts with %d evaluations of %s", evaluations.path, len(history), source)
