"""Recovery after the protocol's resets: how long a controller takes to be up again once it has the robot back.

A trial alternates control windows and reset windows. The controller has the robot from t = 0 to the first reset's
start, and from each reset's end ``t_e`` to the next reset's start (or the trial's end ``T``: its duration, or the
safety abort of the hardware protocol). For each control window ``[t_e, t_next)``:

    recovery time  t_rec  = min{ t_i ∈ [t_e, t_next) : up_i } − t_e            (NaN: not up before t_next)
    time down again       = Σ_{t_i ∈ (t_e + t_rec, t_next)} DT_i·(1 − up_i)      (DT_i = t_i − t_{i−1}; 0 if NaN)

``up_i`` is the score's goal test (docs/realaigym.md#score) and DT the score's own weights, so the uptime of a window is
its length minus ``t_rec`` minus the time down again: what a controller loses to the resets splits into how fast it
swings up and whether it stays up. The window from t = 0 (a start from rest) is reported apart from the windows after
the resets (``first_swingup_time``). docs/evaluation.md#recovery-after-the-resets.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = [
    "TrialRecovery",
    "control_windows",
    "describe_recovery",
    "pooled_recovery",
    "recovery_summary",
    "trial_recovery",
]


@dataclass(frozen=True)
class TrialRecovery:
    """One trial's control windows (see the module docstring).

    Attributes:
        first_swingup_time: ``t_rec`` of the window from t = 0 [s] (NaN: never up before the first reset or the end).
        recovery_times: [W] ``t_rec`` of the windows after each reset [s], in order (NaN: not up again in the window).
        time_down_after_recovery: [W] time down again after ``t_rec`` in those windows [s] (0 where ``t_rec`` is NaN).
    """

    first_swingup_time: float
    recovery_times: np.ndarray
    time_down_after_recovery: np.ndarray


def control_windows(reset_intervals: Sequence[tuple[float, float]], end: float) -> list[tuple[float, float]]:
    """``[(0, t_s1), (t_e1, t_s2), ..., (t_eR, end)]``: the controller's windows between the reset windows
    ``reset_intervals`` [(t_start, t_end)] (``t_end`` = ``inf`` for a reset still running at the end: no window after
    it). Windows are clipped to ``end`` and empty ones dropped, except the first."""
    windows, start = [], 0.0
    for reset_start, reset_end in reset_intervals:
        windows.append((start, min(float(reset_start), end)))
        start = float(reset_end)
    if start < end:
        windows.append((start, end))
    return [windows[0]] + [(a, b) for a, b in windows[1:] if b > a]


def _window(t: np.ndarray, dt: np.ndarray, up: np.ndarray, start: float, stop: float) -> tuple[float, float]:
    """``(t_rec, time down again)`` of the samples with ``start <= t_i < stop``."""
    first, last = np.searchsorted(t, start, side="left"), np.searchsorted(t, stop, side="left")
    hits = np.flatnonzero(up[first:last])
    if hits.size == 0:
        return math.nan, 0.0
    up_at = first + int(hits[0])
    down = ~up[up_at + 1 : last]
    return float(t[up_at] - start), float(np.sum(dt[up_at + 1 : last][down]))


def trial_recovery(
    t: np.ndarray, up: np.ndarray, reset_intervals: Sequence[tuple[float, float]], end: float
) -> TrialRecovery:
    """The recovery figures of one trial from its sample times ``t`` [K+1], goal tests ``up`` [K+1] (bool), reset
    windows ``reset_intervals`` and end time ``end`` [s] (the duration, or the abort time)."""
    t = np.asarray(t, dtype=np.float64)
    up = np.asarray(up, dtype=bool)
    if up.shape != t.shape:
        raise ValueError(f"up has shape {up.shape} but t has {t.shape}: one goal test per sample time")
    if not (math.isfinite(end) and end > 0):
        raise ValueError(f"end must be a finite time > 0, got {end!r}")
    dt = np.diff(t, prepend=0.0)
    first, *after_resets = (_window(t, dt, up, a, b) for a, b in control_windows(reset_intervals, end))
    rec = np.array([w[0] for w in after_resets], dtype=np.float64)
    down = np.array([w[1] for w in after_resets], dtype=np.float64)
    return TrialRecovery(first_swingup_time=first[0], recovery_times=rec, time_down_after_recovery=down)


def pooled_recovery(trials: Sequence[TrialRecovery]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All windows after a reset of all ``trials`` in one array each: recovery times [ΣW] and times down again [ΣW]
    (NaN kept), and the first swing-up times [N]."""
    rec = np.concatenate([np.zeros(0), *(np.asarray(r.recovery_times, dtype=np.float64) for r in trials)])
    down = np.concatenate([np.zeros(0), *(np.asarray(r.time_down_after_recovery, dtype=np.float64) for r in trials)])
    return rec, down, np.array([r.first_swingup_time for r in trials], dtype=np.float64)


def recovery_summary(trials: Sequence[TrialRecovery]) -> dict[str, float | int]:
    """Over all windows after a reset of all ``trials``: ``n_windows``, ``n_not_recovered`` (not up again before the
    next reset), the mean, median, 25th and 90th percentiles of the recovery time over the recovered windows
    (``recovery_mean`` ...), ``down_after_recovery_mean`` (per window), and ``n_first_swingups`` /
    ``first_swingup_mean``: the trials up before their first reset and their mean time from rest (NaN where there is
    nothing to average)."""
    rec, down, first = pooled_recovery(trials)
    done = rec[~np.isnan(rec)]

    def stat(values: np.ndarray, fn, *args) -> float:
        return float(fn(values, *args)) if values.size else math.nan

    return {
        "n_windows": int(rec.size),
        "n_not_recovered": int(rec.size - done.size),
        "recovery_mean": stat(done, np.mean),
        "recovery_median": stat(done, np.median),
        "recovery_p25": stat(done, np.percentile, 25),
        "recovery_p90": stat(done, np.percentile, 90),
        "down_after_recovery_mean": stat(down, np.mean),
        "n_first_swingups": int(np.sum(~np.isnan(first))),
        "first_swingup_mean": stat(first[~np.isnan(first)], np.mean),
    }


def describe_recovery(trials: Sequence[TrialRecovery]) -> str:
    """One line in words of :func:`recovery_summary` of ``trials``."""
    summary = recovery_summary(trials)
    if not summary["n_windows"]:
        return "recovery: no control window after a reset"
    first, n_first = summary["first_swingup_mean"], summary["n_first_swingups"]
    first_text = f"{first:.3f} s in {n_first} of {len(trials)} trials" if n_first else "never before the first reset"
    return (
        f"recovery after a reset: mean {summary['recovery_mean']:.3f} s, median {summary['recovery_median']:.3f} s "
        f"(p25 {summary['recovery_p25']:.3f}, p90 {summary['recovery_p90']:.3f}) over {summary['n_windows']} windows, "
        f"{summary['n_not_recovered']} not up again before the next reset; down again after it: "
        f"{summary['down_after_recovery_mean']:.3f} s per window; first swing-up from rest: {first_text}"
    )
