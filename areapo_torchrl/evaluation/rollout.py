"""The batched simulation loop of the evaluation: N trials of the protocol at once.

Per step ``k`` (``t_k`` accumulated as ``t += dt``, like RealAIGym's ``Simulator``; 30000 steps for 60 s):

    u_k = ResetController(x_k, t_k);   u_k ← clip(u_k, ±τ_limit);   x_{k+1} = RK4(x_k, u_k)

from ``x_0 = 0`` (hanging down, at rest). The states are buffered for one simulated second and scored in bulk
(:mod:`.score`); the safety abort of the hardware protocol ends a trial at its first violating sample, which is
excluded, as ``run_experiment`` saves the samples before it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import torch
from tqdm.auto import tqdm

from areapo_torchrl.evaluation.plant import EvaluationPlant
from areapo_torchrl.evaluation.protocol import Protocol, get_protocol
from areapo_torchrl.evaluation.reset_controller import ResetController
from areapo_torchrl.evaluation.schedule import DisturbanceSchedule
from areapo_torchrl.evaluation.score import is_up

__all__ = ["Rollout", "Trajectories", "simulate", "time_grid"]

CHUNK_SECONDS = 1.0


def time_grid(duration: float, dt: float) -> np.ndarray:
    """Sample times ``[0, t_1, ..., t_K]`` with ``t_{k+1} = t_k + dt`` (accumulated) while ``t_k < duration``."""
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be a finite number > 0, got {duration!r}")
    times = [0.0]
    t = 0.0
    while t < duration:
        t += dt
        times.append(t)
    return np.asarray(times)


@dataclass
class Trajectories:
    """Recorded time series of some trials: ``t`` [K+1], ``states`` [K+1, R, 4], ``torques`` [K, R, 2] (applied,
    after the clip), ``reset_mode`` [K, R] (bool), for the batch indices ``trials`` [R]."""

    t: np.ndarray
    states: np.ndarray
    torques: np.ndarray
    reset_mode: np.ndarray
    trials: tuple[int, ...]

    def trial(self, index: int) -> dict[str, np.ndarray]:
        """The series of batch trial ``index`` as ``{"t", "states", "torques", "reset_mode"}``."""
        if index not in self.trials:
            raise ValueError(f"trial {index} was not recorded; recorded: {list(self.trials)}")
        r = self.trials.index(index)
        return {
            "t": self.t,
            "states": self.states[:, r],
            "torques": self.torques[:, r],
            "reset_mode": self.reset_mode[:, r],
        }


@dataclass
class Rollout:
    """What :func:`simulate` returns.

    Attributes:
        t: sample times [K+1].
        up: [K+1, N] bool, the goal test per sample (False after an abort and for non-finite states).
        nonfinite_time: [N] time of the first non-finite state (NaN if none).
        abort_time: [N] time of the safety violation that ended the trial (NaN if none).
        reset_intervals: per trial, the reset windows ``(t_start, t_end)``.
        n_resets: [N] resets started.
        forced_resets: [N, 2] the resets forced by the position / velocity limit before the trial's end (its
            safety abort, if any; ``ResetController.forced_reset_counts``).
        trajectories: the recorded trials, if any.
        wall_time: seconds the loop took.
    """

    t: np.ndarray
    up: torch.Tensor
    nonfinite_time: np.ndarray
    abort_time: np.ndarray
    reset_intervals: list[list[tuple[float, float]]]
    n_resets: np.ndarray
    forced_resets: np.ndarray
    trajectories: Trajectories | None
    wall_time: float


def _record_indices(record: bool | Sequence[int] | None, n_trials: int) -> list[int]:
    if record is None or record is False:
        return []
    if record is True:
        return list(range(n_trials))
    indices = [int(i) for i in record]
    bad = [i for i in indices if not 0 <= i < n_trials]
    if bad:
        raise ValueError(f"record indices {bad} are outside the batch of {n_trials} trials")
    return indices


class _Scorer:
    """Turns buffered chunks of states into ``up`` flags, first non-finite and safety-abort samples."""

    def __init__(self, protocol: Protocol, n_samples: int, n_trials: int, device: torch.device) -> None:
        self.protocol = protocol
        self.plant = protocol.plant_params()
        self.up = torch.zeros(n_samples, n_trials, dtype=torch.bool, device=device)
        never = torch.full((n_trials,), n_samples, dtype=torch.long, device=device)
        self.first_nonfinite = never.clone()
        self.first_abort = never.clone()
        self.n_samples = n_samples

    def add(self, start: int, states: torch.Tensor) -> None:
        """Score the samples ``start .. start + len(states) − 1`` (states [C, N, 4])."""
        index = torch.arange(start, start + states.shape[0], device=states.device).unsqueeze(1)
        self.first_nonfinite = self._first(index, ~torch.isfinite(states).all(-1), self.first_nonfinite)
        if self.protocol.has_safety_limits:
            p = self.protocol
            unsafe = (states[..., :2].abs() > p.safety_position_limit).any(-1) | (
                states[..., 2:].abs() > p.safety_velocity_limit
            ).any(-1)
            self.first_abort = self._first(index, unsafe, self.first_abort)
        up = is_up(states, self.plant.l, self.protocol.height) & (index < self.first_abort)
        self.up[start : start + states.shape[0]] = up

    def _first(self, index: torch.Tensor, flags: torch.Tensor, current: torch.Tensor) -> torch.Tensor:
        candidate = torch.where(flags, index, self.n_samples).amin(0)
        return torch.minimum(current, candidate)

    def times(self, first: torch.Tensor, t: np.ndarray) -> np.ndarray:
        first = first.cpu().numpy()
        return np.where(first < self.n_samples, t[np.minimum(first, self.n_samples - 1)], np.nan)


def simulate(
    controller: Callable[..., torch.Tensor],
    schedule: DisturbanceSchedule,
    protocol: str | Protocol = "sim_2025",
    *,
    duration: float | None = None,
    device: torch.device | str | None = None,
    record: bool | Sequence[int] | None = None,
    progress: bool = False,
    description: str = "evaluating",
    initial_state: torch.Tensor | None = None,
    plant: EvaluationPlant | None = None,
) -> Rollout:
    """Run ``len(schedule)`` trials of ``protocol`` around ``controller`` (batched state [N, 4] → torque [N, 2]).

    ``duration`` defaults to the protocol's ``t_final``; ``record`` (True, or batch indices) keeps the time series
    of those trials; ``progress`` shows a tqdm bar (simulated seconds per second and the running mean score);
    ``initial_state`` [N, 4] replaces the protocol's start at rest hanging down (x = 0). ``plant`` replaces the
    simulated plant (default: the protocol's), e.g. a :class:`~.plant.PerturbedPlant` with its own parameters per
    trial; the reset controller's gravity compensation and the score's kinematics stay the protocol's model.
    """
    protocol = get_protocol(protocol)
    duration = protocol.t_final if duration is None else float(duration)
    device = schedule.times.device if device is None else torch.device(device)
    t_grid = time_grid(duration, protocol.dt)
    n_steps, n_trials = len(t_grid) - 1, len(schedule)
    recorded = _record_indices(record, n_trials)
    if plant is None:
        plant = EvaluationPlant(protocol.plant_params(), protocol.dt)
    elif not isinstance(plant, EvaluationPlant):
        raise TypeError(f"plant must be an EvaluationPlant (or None: the protocol's), got {type(plant).__name__}")
    elif plant.dt != protocol.dt or getattr(plant, "n_trials", n_trials) != n_trials:
        raise ValueError(
            f"the plant steps dt={plant.dt} for {getattr(plant, 'n_trials', 'any number of')} trials; protocol "
            f"{protocol.name!r} needs dt={protocol.dt} and the schedule has {n_trials} trials"
        )
    plant.reset()
    reset_controller = ResetController(controller, schedule, protocol, device=device)
    scorer = _Scorer(protocol, n_steps + 1, n_trials, device)
    chunk = max(1, round(CHUNK_SECONDS / protocol.dt))
    state_buffer = torch.zeros(chunk + 1, 4, n_trials, dtype=torch.float64, device=device)
    if recorded:
        record_index = torch.tensor(recorded, device=device)
        torque_buffer = torch.zeros(chunk, n_trials, 2, dtype=torch.float64, device=device)
        mode_buffer = torch.zeros(chunk, n_trials, dtype=torch.bool, device=device)
        states_out = np.zeros((n_steps + 1, len(recorded), 4))
        torques_out = np.zeros((n_steps, len(recorded), 2))
        mode_out = np.zeros((n_steps, len(recorded)), dtype=bool)
    times = t_grid.tolist()
    bar = tqdm(total=round(float(t_grid[-1]), 6), unit="sim s", desc=description, disable=not progress, leave=False)
    start_time = time.perf_counter()
    if initial_state is not None:
        initial_state = torch.as_tensor(initial_state, dtype=torch.float64, device=device)
        if initial_state.shape != (n_trials, 4):
            raise ValueError(f"initial_state must have shape [{n_trials}, 4], got {tuple(initial_state.shape)}")
        state_buffer[0] = initial_state.T
    state_t = state_buffer[0].clone()  # [4, N]: the plant works on contiguous rows; controllers see state_t.T
    filled, first_sample = 1, 0  # buffer rows in use; the sample index of row 0
    with torch.inference_mode():
        for k in range(n_steps):
            torque = plant.clip(reset_controller(state_t.T, times[k]))
            if recorded:
                j = k - first_sample
                torque_buffer[j] = torque
                mode_buffer[j] = reset_controller.reset_mode
            state_t = plant.step(state_t.T, torque).T
            state_buffer[filled] = state_t
            filled += 1
            if filled == chunk + 1 or k == n_steps - 1:
                states = state_buffer[:filled].transpose(1, 2)  # [C, N, 4]
                new = slice(1 if first_sample else 0, filled)  # row 0 repeats the last sample of the previous chunk
                scorer.add(first_sample + new.start, states[new])
                if recorded:
                    rows = slice(first_sample + new.start, first_sample + filled)
                    states_out[rows] = states[new][:, record_index].cpu().numpy()
                    steps = slice(first_sample, first_sample + filled - 1)
                    torques_out[steps] = torque_buffer[: filled - 1][:, record_index].cpu().numpy()
                    mode_out[steps] = mode_buffer[: filled - 1][:, record_index].cpu().numpy()
                first_sample += filled - 1
                state_buffer[0] = state_buffer[filled - 1]
                filled = 1
                if progress:
                    bar.update(round(t_grid[first_sample] - bar.n, 6))
                    uptime = (scorer.up[: first_sample + 1].sum(0) * protocol.dt).mean().item()
                    bar.set_postfix(score=f"{uptime / duration:.3f}")
    bar.close()
    wall_time = time.perf_counter() - start_time
    trajectories = None
    if recorded:
        trajectories = Trajectories(t_grid, states_out, torques_out, mode_out, tuple(recorded))
    abort_time = scorer.times(scorer.first_abort, t_grid)
    return Rollout(
        t=t_grid,
        up=scorer.up,
        nonfinite_time=scorer.times(scorer.first_nonfinite, t_grid),
        abort_time=abort_time,
        reset_intervals=reset_controller.intervals(),
        n_resets=reset_controller.n_resets.cpu().numpy(),
        forced_resets=reset_controller.forced_reset_counts(until=abort_time),
        trajectories=trajectories,
        wall_time=wall_time,
    )
