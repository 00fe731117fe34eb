"""A policy's RealAI scores on a set of seeds: what choosing a checkpoint (:mod:`.checkpoint_selection`) and the
seed study (:mod:`.seed_study`) share.

Both score a policy bundle on **selection seeds** (default 0–9: choices may be made on them) and on **held-out
seeds** (default 10–19: reported, never chosen on), under a protocol's official schedules, one batched evaluation per
seed set (:func:`score_on_seeds`). Every std is the population std (ddof :data:`STD_DDOF`), as
``EvaluationResult.std_score``.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from areapo_torchrl.evaluation.evaluator import evaluate
from areapo_torchrl.evaluation.protocol import get_protocol
from areapo_torchrl.evaluation.reset_controller import FORCED_RESET_CAUSES
from areapo_torchrl.evaluation.schedule import check_seeds

__all__ = ["STD_DDOF", "SeedScores", "check_duration", "check_seed_sets", "score_on_seeds", "seed_range"]

#: ddof of every std of the selection and the seed study (the population std, as ``EvaluationResult.std_score``)
STD_DDOF = 0


def check_seed_sets(
    selection: Sequence[int] | int, held_out: Sequence[int] | int
) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """Both seed sets as tuples (:func:`~.schedule.check_seeds`); ValueError if they share a seed or repeat one."""
    selection, held_out = check_seeds(selection), check_seeds(held_out)
    for name, seeds in (("selection_seeds", selection), ("held_out_seeds", held_out)):
        if len(set(seeds)) != len(seeds):
            raise ValueError(f"{name} must not repeat a seed, got {list(seeds)}")
    shared = sorted(set(selection) & set(held_out))
    if shared:
        raise ValueError(
            f"held_out_seeds {list(held_out)} and selection_seeds {list(selection)} share the seeds {shared}; "
            "held-out seeds must never be chosen on: use disjoint sets (default 0-9 and 10-19)"
        )
    return selection, held_out


@dataclass(frozen=True)
class SeedScores:
    """The RealAI scores of one policy on a set of seeds (official schedules), its non-finite trials, and the resets
    that the protocol's limits forced, summed over the seeds (by cause: :data:`.reset_controller.FORCED_RESET_CAUSES`,
    position and velocity; None: not counted, as in files written before they were)."""

    seeds: tuple[int, ...]
    scores: tuple[float, ...]
    n_nonfinite: int = 0
    forced_resets: tuple[int, int] | None = None

    @property
    def mean(self) -> float:
        return float(np.mean(self.scores))

    @property
    def std(self) -> float:
        return float(np.std(self.scores, ddof=STD_DDOF))

    def to_dict(self) -> dict[str, Any]:
        return {
            "seeds": list(self.seeds),
            "scores": list(self.scores),
            "mean": self.mean,
            "std": self.std,
            "n_nonfinite": self.n_nonfinite,
            "forced_resets": None if self.forced_resets is None else dict(zip(FORCED_RESET_CAUSES, self.forced_resets)),
        }

    @classmethod
    def from_dict(cls, entry: Mapping[str, Any]) -> SeedScores:
        """A :meth:`to_dict` read back (``mean`` and ``std`` are computed again from ``scores``; a file written before
        forced resets were counted reads as not counted)."""
        forced = entry.get("forced_resets")
        if forced is not None:
            forced = tuple(int(forced[cause]) for cause in FORCED_RESET_CAUSES)
        return cls(tuple(int(s) for s in entry["seeds"]), tuple(float(s) for s in entry["scores"]),
                   int(entry["n_nonfinite"]), forced)


def check_duration(duration: float | None, protocol: str) -> float:
    """``duration`` in seconds as a float (None: ``protocol``'s trial length); ValueError unless a finite number > 0."""
    if duration is None:
        return float(get_protocol(protocol).t_final)
    is_number = isinstance(duration, numbers.Real) and not isinstance(duration, bool)
    if not (is_number and math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be a number of seconds > 0 (or None: the protocol's), got {duration!r}")
    return float(duration)


def score_on_seeds(
    policy: Mapping[str, Any],
    robot: str,
    seeds: Sequence[int],
    protocol: str,
    duration: float,
    device: str | None = None,
    progress: bool = False,
    backend: str = "local",
    backend_options: Mapping[str, Any] | None = None,
) -> SeedScores:
    """The RealAI scores of a policy bundle on ``seeds`` (official schedules), one batched evaluation
    (``backend="ray"``: split over Ray tasks, the same per-seed scores; :func:`~.evaluator.evaluate`)."""
    result = evaluate(
        policy,
        robot,
        seeds,
        protocol=protocol,
        duration=duration,
        device=device,
        progress=progress,
        backend=backend,
        backend_options=backend_options,
    )
    n_nonfinite = int(np.count_nonzero(~np.isnan(result.nonfinite_time)))
    forced = tuple(int(n) for n in result.forced_resets.sum(axis=0))
    return SeedScores(tuple(seeds), tuple(float(s) for s in result.score), n_nonfinite, forced)


def seed_range(seeds: Sequence[int]) -> str:
    """``10–19`` for consecutive seeds, else ``0, 3, 5``."""
    seeds = list(seeds)
    if len(seeds) > 1 and seeds == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"{seeds[0]}–{seeds[-1]}"
    return ", ".join(str(s) for s in seeds)
