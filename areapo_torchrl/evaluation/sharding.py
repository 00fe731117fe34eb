"""Sharded evaluation: the trials of one :func:`~areapo_torchrl.evaluation.evaluate` split over Ray tasks and merged
back into one :class:`~areapo_torchrl.evaluation.EvaluationResult`.

The driver draws the whole disturbance schedule (so shard ``k`` runs exactly the trials ``i_k .. i_{k+1} - 1`` of
the in-process evaluation, with their seeds' resets and targets); each Ray task runs the in-process ``evaluate`` on
its contiguous block of trials; :func:`merge_results` concatenates the blocks in trial order. Each trial is
simulated on its own (the batch only vectorises), so the per-seed scores equal the in-process ones. Needs the
'distributed' extra; see ``docs/distributed.md``.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from areapo_torchrl.distributed import ray_runtime
from areapo_torchrl.evaluation.protocol import Protocol, get_protocol
from areapo_torchrl.evaluation.rollout import Trajectories, _record_indices
from areapo_torchrl.evaluation.schedule import DisturbanceSchedule
from areapo_torchrl.evaluation.trials import EvaluationResult, evaluate_trials, make_schedule

__all__ = ["evaluate_sharded", "merge_results", "shard_trials"]


def shard_trials(n_trials: int, n_shards: int) -> list[range]:
    """``n_trials`` trial indices as at most ``n_shards`` contiguous, near-equal, non-empty blocks, in order."""
    if n_trials < 1 or n_shards < 1:
        raise ValueError(f"need n_trials >= 1 and n_shards >= 1, got {n_trials} and {n_shards}")
    bounds = np.linspace(0, n_trials, min(n_shards, n_trials) + 1).round().astype(int)
    return [range(a, b) for a, b in itertools.pairwise(bounds.tolist())]


def merge_results(parts: Sequence[EvaluationResult], *, wall_time: float | None = None) -> EvaluationResult:
    """One result from the results of consecutive blocks of trials (in trial order): per-trial arrays, seeds,
    schedules and reset windows concatenated; recorded trajectories re-indexed to the merged trials.
    ``wall_time`` (default: the sum of the parts') is the merged result's."""
    if not parts:
        raise ValueError("merge_results needs at least one result")
    first = parts[0]
    for part in parts[1:]:
        if (part.robot, part.protocol, part.duration) != (first.robot, first.protocol, first.duration):
            raise ValueError(
                f"cannot merge results of different evaluations: {(part.robot, part.protocol, part.duration)} "
                f"and {(first.robot, first.protocol, first.duration)} (robot, protocol, duration)"
            )
    seeds = None if any(p.seeds is None for p in parts) else tuple(s for p in parts for s in p.seeds)
    schedule = DisturbanceSchedule(
        torch.cat([p.schedule.times for p in parts]), torch.cat([p.schedule.targets for p in parts]), seeds
    )
    return EvaluationResult(
        robot=first.robot,
        protocol=first.protocol,
        duration=first.duration,
        seeds=seeds,
        score=np.concatenate([p.score for p in parts]),
        uptime=np.concatenate([p.uptime for p in parts]),
        n_swingups=np.concatenate([p.n_swingups for p in parts]),
        nonfinite_time=np.concatenate([p.nonfinite_time for p in parts]),
        abort_time=np.concatenate([p.abort_time for p in parts]),
        schedule=schedule,
        reset_intervals=[w for p in parts for w in p.reset_intervals],
        recovery=[r for p in parts for r in p.recovery],
        forced_resets=np.concatenate([p.forced_resets for p in parts]),
        trajectories=_merge_trajectories(parts),
        wall_time=float(sum(p.wall_time for p in parts) if wall_time is None else wall_time),
        controller=first.controller,
    )


def _merge_trajectories(parts: Sequence[EvaluationResult]) -> Trajectories | None:
    recorded, offset = [], 0
    for part in parts:
        if part.trajectories is not None:
            recorded.append((offset, part.trajectories))
        offset += part.n_trials
    if not recorded:
        return None
    return Trajectories(
        t=recorded[0][1].t,
        states=np.concatenate([tr.states for _, tr in recorded], axis=1),
        torques=np.concatenate([tr.torques for _, tr in recorded], axis=1),
        reset_mode=np.concatenate([tr.reset_mode for _, tr in recorded], axis=1),
        trials=tuple(start + i for start, tr in recorded for i in tr.trials),
    )


def _evaluate_shard(controller: Any, robot: str, schedule: DisturbanceSchedule, kwargs: dict[str, Any]):
    return evaluate_trials(controller, robot, schedule=schedule, **kwargs)


def evaluate_sharded(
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
    shards: int | None = None,
    num_cpus_per_shard: float = 1.0,
    ray_init_config: Mapping[str, Any] | None = None,
) -> EvaluationResult:
    """:func:`~areapo_torchrl.evaluation.evaluate` with its trials split into ``shards`` contiguous blocks, one Ray
    task each (``num_cpus_per_shard`` CPUs), merged by :func:`merge_results`. The arguments before ``shards`` are
    ``evaluate``'s; ``controller`` travels to the tasks as given (a spec such as ``"pretrained:acrobot"`` or a
    checkpoint path is loaded by each task; a callable is pickled). ``shards=None``: one per
    ``num_cpus_per_shard`` CPUs of the Ray cluster. Joins the process's Ray runtime if one is up, else starts
    ``ray.init(**ray_init_config)`` for the call (``address: auto`` joins a cluster). ``wall_time`` is the
    driver's, scheduling included."""
    if shards is not None and (isinstance(shards, bool) or not isinstance(shards, int) or shards < 1):
        raise ValueError(f"shards must be a positive integer or None, got {shards!r}")
    if not num_cpus_per_shard > 0:
        raise ValueError(f"num_cpus_per_shard must be > 0, got {num_cpus_per_shard!r}")
    protocol = get_protocol(protocol)
    full = make_schedule(schedule, seeds, protocol).to("cpu")
    recorded = _record_indices(record, len(full))
    kwargs = {"protocol": protocol, "duration": duration, "device": device}
    start = time.perf_counter()
    with ray_runtime(ray_init_config, 'evaluate(..., backend="ray")') as ray:
        if shards is None:
            shards = max(1, int(ray.cluster_resources().get("CPU", 1) // num_cpus_per_shard))
        blocks = shard_trials(len(full), shards)
        task = ray.remote(num_cpus=num_cpus_per_shard)(_evaluate_shard)
        pending = {}
        for k, block in enumerate(blocks):
            local_record = [i - block.start for i in recorded if i in block] or None
            future = task.remote(controller, robot, full.select(list(block)), {**kwargs, "record": local_record})
            pending[future] = k
        parts: list[EvaluationResult | None] = [None] * len(blocks)
        with tqdm(total=len(full), unit="trials", desc="evaluating (ray)", disable=not progress) as bar:
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                k = pending.pop(done[0])
                parts[k] = ray.get(done[0])  # a task's exception is raised here, with its traceback
                bar.update(len(blocks[k]))
    return merge_results(parts, wall_time=time.perf_counter() - start)
