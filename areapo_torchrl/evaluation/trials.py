"""The local evaluation engine: one batched simulation of all trials of a controller, and its per-trial result.

:func:`evaluate_trials` is :func:`areapo_torchrl.evaluation.evaluate` with ``backend="local"``; the sharded backend
(:mod:`areapo_torchrl.evaluation.sharding`) runs it once per shard.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from areapo_torchrl.evaluation.controllers import load_controller
from areapo_torchrl.evaluation.plant import EvaluationPlant
from areapo_torchrl.evaluation.protocol import Protocol, get_protocol
from areapo_torchrl.evaluation.recovery import TrialRecovery, describe_recovery, recovery_summary, trial_recovery
from areapo_torchrl.evaluation.reset_controller import FORCED_RESET_CAUSES
from areapo_torchrl.evaluation.rollout import Rollout, Trajectories, simulate
from areapo_torchrl.evaluation.schedule import DisturbanceSchedule, check_seeds
from areapo_torchrl.evaluation.score import count_swingups, uptime
from areapo_torchrl.robots import check_robot

__all__ = ["SCHEDULES", "EvaluationResult", "evaluate_trials", "make_schedule"]

SCHEDULES: tuple[str, ...] = ("official", "torch")


def make_schedule(
    schedule: str | DisturbanceSchedule, seeds: Sequence[int] | int | None, protocol: str | Protocol
) -> DisturbanceSchedule:
    """``"official"`` (numpy legacy RNG per seed), ``"torch"`` (torch generator per seed) or an explicit schedule."""
    if isinstance(schedule, DisturbanceSchedule):
        if seeds is not None and len(check_seeds(seeds)) != len(schedule):
            raise ValueError(f"got {len(check_seeds(seeds))} seeds for a schedule of {len(schedule)} trials")
        if seeds is not None and schedule.seeds is None:
            schedule = DisturbanceSchedule(schedule.times, schedule.targets, check_seeds(seeds))
        return schedule
    if schedule not in SCHEDULES:
        raise ValueError(f"unknown schedule {schedule!r}; allowed: {list(SCHEDULES)} or a DisturbanceSchedule")
    if seeds is None:
        raise ValueError(f"schedule={schedule!r} needs seeds")
    if schedule == "official":
        return DisturbanceSchedule.official(seeds, protocol)
    return DisturbanceSchedule.from_torch(seeds, protocol)


@dataclass
class EvaluationResult:
    """Per-trial figures of one evaluation (arrays of length N = number of trials).

    Attributes:
        robot, protocol: what was evaluated; ``duration`` the simulated time per trial [s].
        seeds: per-trial seeds (None where the schedule has none).
        score: uptime / duration (= the RealAI score for the official 60 s).
        uptime: time with the end effector above the goal height [s].
        n_swingups: counted swing-ups (1 s dead time).
        nonfinite_time: time of the first non-finite state (NaN if none).
        abort_time: time of the hardware protocol's safety abort (NaN if none).
        schedule: the disturbance schedule; ``reset_intervals`` the reset windows that actually ran.
        recovery: per trial, the time to be up after t = 0 and after each reset, and the time down again
            (:mod:`~areapo_torchrl.evaluation.recovery`).
        forced_resets: [N, 2] int, the resets that a limit violation forced (hardware protocol), by cause
            (:data:`~.reset_controller.FORCED_RESET_CAUSES`: the position limit |q| > 3.5π, the velocity limit
            |q̇| > 20 rad/s; a reset both force counts in both). Each costs a reset window of the policy's time
            and delays the scheduled resets after it.
        trajectories: recorded time series (``record=`` of :func:`evaluate`), else None.
        wall_time: seconds the simulation took.
    """

    robot: str
    protocol: str
    duration: float
    seeds: tuple[int, ...] | None
    score: np.ndarray
    uptime: np.ndarray
    n_swingups: np.ndarray
    nonfinite_time: np.ndarray
    abort_time: np.ndarray
    schedule: DisturbanceSchedule
    reset_intervals: list[list[tuple[float, float]]]
    recovery: list[TrialRecovery]
    forced_resets: np.ndarray
    trajectories: Trajectories | None = None
    wall_time: float = 0.0
    controller: str = field(default="")

    @property
    def mean_score(self) -> float:
        return float(np.mean(self.score))

    @property
    def std_score(self) -> float:
        return float(np.std(self.score))

    @property
    def n_trials(self) -> int:
        return len(self.score)

    @property
    def all_finite(self) -> bool:
        """No trial ever reached a non-finite state."""
        return bool(np.all(np.isnan(self.nonfinite_time)))

    @property
    def best_trial(self) -> int:
        return int(np.argmax(self.score))

    @property
    def mean_recovery_time(self) -> float:
        """Mean time to be up again after a reset [s], over the windows of all trials that recovered (NaN: none)."""
        return float(recovery_summary(self.recovery)["recovery_mean"])

    def trials(self) -> list[dict[str, Any]]:
        """Per trial ``{seed, score, uptime, n_swingups, reset_times, reset_targets, reset_intervals,
        first_swingup_time, recovery_times, time_down_after_recovery, ...}``."""
        rows = []
        for i in range(self.n_trials):
            recovery = self.recovery[i]
            row: dict[str, Any] = {
                "seed": None if self.seeds is None else self.seeds[i],
                "score": float(self.score[i]),
                "uptime": float(self.uptime[i]),
                "n_swingups": int(self.n_swingups[i]),
                **self.schedule.trial(i),
                "reset_intervals": [list(w) for w in self.reset_intervals[i]],
                "first_swingup_time": _json_float(recovery.first_swingup_time),
                "recovery_times": _json_clean(recovery.recovery_times.tolist()),
                "time_down_after_recovery": recovery.time_down_after_recovery.tolist(),
                "nonfinite_time": _json_float(self.nonfinite_time[i]),
                "forced_resets": self._forced(self.forced_resets[i]),
            }
            if not math.isnan(self.abort_time[i]):
                row["abort_time"] = float(self.abort_time[i])
            rows.append(row)
        return rows

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able summary: ``robot``, ``protocol``, ``mean_score``, ``std_score``, ``trials`` and run details
        (non-finite numbers become None)."""
        return _json_clean(
            {
                "robot": self.robot,
                "protocol": self.protocol,
                "controller": self.controller,
                "duration": self.duration,
                "n_trials": self.n_trials,
                "mean_score": self.mean_score,
                "std_score": self.std_score,
                "all_finite": self.all_finite,
                "recovery": recovery_summary(self.recovery),
                "forced_resets": self._forced(self.forced_resets.sum(0)),
                "wall_time": self.wall_time,
                "trials": self.trials(),
            }
        )

    @staticmethod
    def _forced(counts: np.ndarray) -> dict[str, int]:
        return {cause: int(n) for cause, n in zip(FORCED_RESET_CAUSES, counts)}

    def table(self) -> str:
        """A plain-text table of the trials and the mean."""
        lines = [f"{'seed':>6} {'score':>7} {'uptime [s]':>10} {'swing-ups':>9} {'recovery [s]':>12}"]
        for row, recovery in zip(self.trials(), self.recovery):
            seed = "-" if row["seed"] is None else str(row["seed"])
            flag = "  non-finite state" if row["nonfinite_time"] is not None else ""
            flag += "  safety abort" if "abort_time" in row else ""
            forced = row["forced_resets"]
            if any(forced.values()):
                flag += "  forced resets: " + ", ".join(f"{n} {cause}" for cause, n in forced.items() if n)
            rec = recovery_summary([recovery])["recovery_mean"]
            lines.append(
                f"{seed:>6} {row['score']:7.4f} {row['uptime']:10.3f} {row['n_swingups']:9d} {rec:12.3f}{flag}"
            )
        lines.append(f"{'mean':>6} {self.mean_score:7.4f}  (std {self.std_score:.4f}, {self.n_trials} trials)")
        lines.append(describe_recovery(self.recovery))
        return "\n".join(lines)


def _recovery(rollout: Rollout) -> list[TrialRecovery]:
    """:func:`~areapo_torchrl.evaluation.recovery.trial_recovery` of every trial of ``rollout``: each ends at its
    safety abort, else after its last sample."""
    up = rollout.up.cpu().numpy()
    last = float(np.nextafter(rollout.t[-1], np.inf))  # the control windows' ends are exclusive
    ends = [last if math.isnan(a) else float(a) for a in rollout.abort_time]
    return [trial_recovery(rollout.t, up[:, i], rollout.reset_intervals[i], ends[i]) for i in range(up.shape[1])]


def _json_float(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _json_clean(value: Any) -> Any:
    if isinstance(value, float):
        return _json_float(value)
    if isinstance(value, dict):
        return {k: _json_clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_clean(v) for v in value]
    return value



def evaluate_trials(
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
    plant: EvaluationPlant | None = None,
) -> EvaluationResult:
    """:func:`~areapo_torchrl.evaluation.evaluate` in this process (its arguments but the backend's): all trials in
    one batched simulation."""
    check_robot(robot)
    protocol = get_protocol(protocol)
    duration = protocol.t_final if duration is None else float(duration)
    name = ""
    if isinstance(controller, (str, Path, Mapping)):
        name = str(controller) if not isinstance(controller, Mapping) else "policy bundle"
        controller = load_controller(controller, robot, device=device, plant=protocol.plant)
    elif not callable(controller):
        raise TypeError(f"controller must be callable or a controller spec, got {type(controller).__name__}")
    else:
        name = type(controller).__name__
    schedule = make_schedule(schedule, seeds, protocol)
    if device is not None:
        schedule = schedule.to(device)
    rollout = simulate(
        controller, schedule, protocol, duration=duration, record=record, progress=progress, plant=plant
    )
    up_time = uptime(rollout.t, rollout.up).cpu().numpy()
    swingups = count_swingups(rollout.t, rollout.up, protocol.swingup_deadtime).numpy()
    return EvaluationResult(
        robot=robot,
        protocol=protocol.name,
        duration=float(duration),
        seeds=schedule.seeds,
        score=up_time / duration,
        uptime=up_time,
        n_swingups=swingups,
        nonfinite_time=rollout.nonfinite_time,
        abort_time=rollout.abort_time,
        schedule=schedule.to("cpu"),
        reset_intervals=rollout.reset_intervals,
        recovery=_recovery(rollout),
        forced_resets=rollout.forced_resets,
        trajectories=rollout.trajectories,
        wall_time=rollout.wall_time,
        controller=name,
    )
