"""Disturbance schedules: when each trial's resets start and which joint angles the reset PID drives towards.

``GlobalPolicyTestingControllerV2.__init__`` (docs/realaigym.md#random-resets) draws, with numpy's legacy global RNG,

    random_states = uniform(0, 2π, (10·n + 1, 4)) − π            # reset targets (q1*, q2*) ~ U[−π, π)²
    reset_times   = linspace(T/(n+1), T − T/(n+1), n) + 2·(rand(n) − 0.5)   # T = t_max: 3.75·k s ± 1 s for n = 15

:meth:`DisturbanceSchedule.official` repeats exactly this with ``np.random.RandomState(seed)`` (the global RNG is never
touched), so seed ``s`` here is ``np.random.seed(s)`` right before the official evaluator is constructed.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from areapo_torchrl.evaluation.protocol import Protocol, get_protocol

__all__ = ["DisturbanceSchedule", "check_seeds"]

_MAX_SEED = 2**32 - 1  # np.random.RandomState accepts seeds in [0, 2**32 − 1]


def check_seeds(seeds: Sequence[int] | int) -> tuple[int, ...]:
    """Seeds as a tuple of ints in [0, 2³² − 1]; an int ``n`` means ``range(n)``."""
    if isinstance(seeds, numbers.Integral) and not isinstance(seeds, bool):
        if seeds < 1:
            raise ValueError(f"a number of seeds must be >= 1, got {seeds!r}")
        return tuple(range(int(seeds)))
    if isinstance(seeds, (str, bytes)) or not isinstance(seeds, Sequence) or len(seeds) == 0:
        raise ValueError(f"seeds must be a non-empty sequence of ints (or a count), got {seeds!r}")
    for s in seeds:
        if isinstance(s, bool) or not isinstance(s, numbers.Integral) or not 0 <= s <= _MAX_SEED:
            raise ValueError(f"each seed must be an int in [0, {_MAX_SEED}], got {s!r} in {list(seeds)!r}")
    return tuple(int(s) for s in seeds)


def _nominal_times(protocol: Protocol, t_final: float | None) -> np.ndarray:
    t_max = protocol.t_final if t_final is None else float(t_final)
    if not t_max > 0:
        raise ValueError(f"t_final must be > 0, got {t_final!r}")
    n = protocol.n_disturbances
    avg = t_max / float(n + 1)
    return np.linspace(avg, t_max - avg, n)


@dataclass(frozen=True)
class DisturbanceSchedule:
    """Reset start times and PID targets for ``N`` trials.

    Attributes:
        times: ``[N, n]`` float64 scheduled reset start times [s] (``inf`` = never); a reset starts at the first
            control step with ``t >= times[i, j]`` once the previous one is over.
        targets: ``[N, m, 2]`` float64 PID targets ``(q1*, q2*)``, ``m >= n``: the j-th reset of a trial (scheduled
            or forced by a limit violation) drives towards ``targets[i, j]``. The official draw has ``m = 10·n + 1``.
        seeds: the seeds the schedule was drawn from, if any.
    """

    times: torch.Tensor
    targets: torch.Tensor
    seeds: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        times = torch.as_tensor(self.times, dtype=torch.float64)
        targets = torch.as_tensor(self.targets, dtype=torch.float64, device=times.device)
        if times.ndim != 2:
            raise ValueError(f"times must have shape [N, n], got {tuple(times.shape)}")
        if targets.ndim != 3 or targets.shape[-1] != 2 or targets.shape[0] != times.shape[0]:
            raise ValueError(f"targets must have shape [N={times.shape[0]}, m, 2], got {tuple(targets.shape)}")
        if targets.shape[1] < times.shape[1]:
            raise ValueError(f"targets needs at least one per reset time: m={targets.shape[1]} < n={times.shape[1]}")
        if times.shape[0] == 0:
            raise ValueError("a schedule needs at least one trial (N >= 1)")
        if torch.isnan(times).any() or not torch.isfinite(targets).all():
            raise ValueError("reset times must not be NaN and reset targets must be finite")
        if self.seeds is not None and len(self.seeds) != times.shape[0]:
            raise ValueError(f"got {len(self.seeds)} seeds for {times.shape[0]} trials")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "targets", targets)

    # ------------------------------------------------------------------------------------------------ constructors
    @classmethod
    def official(
        cls, seeds: Sequence[int] | int, protocol: str | Protocol = "sim_2025", *, t_final: float | None = None
    ) -> DisturbanceSchedule:
        """The official GPTC-V2 draw for each seed (``np.random.RandomState(seed)``; the global RNG is untouched).

        ``t_final`` overrides the protocol's ``t_max`` that spaces the resets (default: the protocol's 60 s).

        Example:
            >>> from areapo_torchrl.evaluation import DisturbanceSchedule
            >>> schedule = DisturbanceSchedule.official([0], "sim_2025")  # np.random.seed(0), then the wrapper
            >>> schedule.times.shape  # 15 resets per trial
            torch.Size([1, 15])
            >>> [round(t, 3) for t in schedule.times[0, :3].tolist()]  # the official evaluator's first reset times
            [3.964, 7.455, 10.818]
        """
        protocol = get_protocol(protocol)
        seeds = check_seeds(seeds)
        nominal = _nominal_times(protocol, t_final)
        times, targets = [], []
        for seed in seeds:
            rng = np.random.RandomState(seed)
            states = rng.uniform(0.0, 2 * np.pi, (protocol.n_targets, 4))
            states -= np.pi
            times.append(nominal + 2.0 * (rng.rand(protocol.n_disturbances) - 0.5))
            targets.append(states[:, :2])
        return cls(torch.from_numpy(np.stack(times)), torch.from_numpy(np.stack(targets)), seeds)

    @classmethod
    def from_torch(
        cls, seeds: Sequence[int] | int, protocol: str | Protocol = "sim_2025", *, t_final: float | None = None
    ) -> DisturbanceSchedule:
        """The same distribution as :meth:`official`, drawn per seed with ``torch.Generator().manual_seed(seed)``.

        Not the official numbers; reproducible per seed, whatever the other trials of the batch.
        """
        protocol = get_protocol(protocol)
        seeds = check_seeds(seeds)
        draws = [cls._draw(1, protocol, torch.Generator().manual_seed(s), t_final) for s in seeds]
        return cls(torch.cat([d[0] for d in draws]), torch.cat([d[1] for d in draws]), seeds)

    @classmethod
    def sample(
        cls,
        n_trials: int,
        protocol: str | Protocol = "sim_2025",
        *,
        generator: torch.Generator | None = None,
        t_final: float | None = None,
    ) -> DisturbanceSchedule:
        """``n_trials`` schedules in one torch draw (fast for thousands of trials)."""
        if isinstance(n_trials, bool) or not isinstance(n_trials, numbers.Integral) or n_trials < 1:
            raise ValueError(f"n_trials must be a positive int, got {n_trials!r}")
        return cls(*cls._draw(int(n_trials), get_protocol(protocol), generator, t_final))

    @classmethod
    def empty(cls, n_trials: int, *, n_targets: int = 0) -> DisturbanceSchedule:
        """No scheduled resets; ``n_targets`` spare targets (all 0) for limit-forced resets."""
        if isinstance(n_trials, bool) or not isinstance(n_trials, numbers.Integral) or n_trials < 1:
            raise ValueError(f"n_trials must be a positive int, got {n_trials!r}")
        return cls(
            torch.zeros(n_trials, 0, dtype=torch.float64), torch.zeros(n_trials, n_targets, 2, dtype=torch.float64)
        )

    @staticmethod
    def _draw(
        n_trials: int, protocol: Protocol, generator: torch.Generator | None, t_final: float | None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        nominal = torch.from_numpy(_nominal_times(protocol, t_final))
        targets = torch.rand(n_trials, protocol.n_targets, 2, generator=generator, dtype=torch.float64)
        jitter = torch.rand(n_trials, protocol.n_disturbances, generator=generator, dtype=torch.float64)
        return nominal + 2.0 * (jitter - 0.5), targets * (2 * math.pi) - math.pi

    # --------------------------------------------------------------------------------------------------- helpers
    def __len__(self) -> int:
        return self.times.shape[0]

    @property
    def n_disturbances(self) -> int:
        """Scheduled resets per trial (``n``)."""
        return self.times.shape[1]

    def to(self, device: torch.device | str | None) -> DisturbanceSchedule:
        """The schedule on ``device``."""
        return DisturbanceSchedule(self.times.to(device), self.targets.to(device), self.seeds)

    def select(self, trials: Sequence[int] | torch.Tensor) -> DisturbanceSchedule:
        """The sub-schedule of the given trial indices."""
        index = torch.as_tensor(trials, dtype=torch.long, device=self.times.device).reshape(-1)
        seeds = None if self.seeds is None else tuple(self.seeds[i] for i in index.tolist())
        return DisturbanceSchedule(self.times[index], self.targets[index], seeds)

    def trial(self, i: int) -> dict[str, list]:
        """Trial ``i`` as JSON-able lists: ``reset_times`` (``[n]``) and the scheduled resets' ``reset_targets``
        (``[n][2]``)."""
        n = self.n_disturbances
        return {"reset_times": self.times[i].tolist(), "reset_targets": self.targets[i, :n].tolist()}
