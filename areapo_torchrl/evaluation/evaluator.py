"""``evaluate``: the protocol's RealAI score of a controller over a set of seeds, as one batched simulation in this
process (:func:`~areapo_torchrl.evaluation.trials.evaluate_trials`) or sharded over Ray tasks
(:func:`~areapo_torchrl.evaluation.sharding.evaluate_sharded`)."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import torch

from areapo_torchrl.evaluation.plant import EvaluationPlant
from areapo_torchrl.evaluation.protocol import Protocol
from areapo_torchrl.evaluation.schedule import DisturbanceSchedule
from areapo_torchrl.evaluation.trials import SCHEDULES, EvaluationResult, evaluate_trials, make_schedule

__all__ = ["BACKENDS", "SCHEDULES", "EvaluationResult", "evaluate", "make_schedule"]

BACKENDS: tuple[str, ...] = ("local", "ray")  # in-process, or sharded over Ray tasks (evaluation/sharding.py)


def evaluate(
    controller: Callable[..., torch.Tensor] | str | Path | Mapping[str, Any],
    robot: str,
    seeds: Sequence[int] | int | None = None,
    *,
    schedule: str | DisturbanceSchedule = "official",
    protocol: str | Protocol = "sim_2025",
    duration: float | None = None,
    device: torch.device | str | None = None,
    progress: bool = False,
    record: bool | Sequence[int] | None = None,
    backend: str = "local",
    backend_options: Mapping[str, Any] | None = None,
    plant: EvaluationPlant | None = None,
) -> EvaluationResult:
    """Score ``controller`` on ``robot`` under ``protocol`` for each seed, all trials in one batch.

    ``controller`` is a batched callable (state [N, 4] → torque [N, 2]) or a spec for :func:`load_controller`.
    ``schedule``: ``"official"`` (seed s = the official evaluator after ``np.random.seed(s)``), ``"torch"``, or a
    :class:`DisturbanceSchedule` (then ``seeds`` is optional). ``duration`` (default: the protocol's 60 s) shortens
    or lengthens the trials; the resets stay where the 60 s protocol puts them, and ``score = uptime / duration``.
    ``record`` (True or trial indices) keeps their time series in ``result.trajectories``. ``plant`` replaces the
    simulated plant (see :func:`~.rollout.simulate`; the robustness evaluation's per-trial perturbed plants).
    ``backend="ray"`` splits the trials over Ray tasks and merges their results (the same per-seed scores;
    ``backend_options``: ``shards``, ``num_cpus_per_shard``, ``ray_init_config`` of
    :func:`~areapo_torchrl.evaluation.sharding.evaluate_sharded`; docs/distributed.md).

    Example:
        >>> from areapo_torchrl.evaluation import evaluate
        >>> result = evaluate("pretrained:pendubot", "pendubot", seeds=[0, 1], duration=1.0)  # 1 s of each 60 s trial
        >>> result.n_swingups
        array([1, 1])
        >>> round(result.mean_score, 2)  # uptime / duration
        0.4
    """
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; allowed: {list(BACKENDS)}")
    if plant is not None and backend != "local":
        raise ValueError(f"plant= needs backend='local' (one process holds the per-trial plant), got {backend!r}")
    trial_options = {
        "schedule": schedule,
        "protocol": protocol,
        "duration": duration,
        "device": device,
        "progress": progress,
        "record": record,
    }
    if backend == "ray":
        from areapo_torchrl.evaluation.sharding import evaluate_sharded

        return evaluate_sharded(controller, robot, seeds, **trial_options, **dict(backend_options or {}))
    if backend_options:
        raise ValueError(f"backend_options are for backend='ray', got {dict(backend_options)!r} with backend='local'")
    return evaluate_trials(controller, robot, seeds, **trial_options, plant=plant)
