"""Figures of an evaluation (matplotlib through the Agg canvas; no pyplot state, no display needed).

* :func:`plot_timeseries`: the report's time-series figure of one trial: q, q̇ and τ over time, reference lines at
  ±π and 0 (angles), 0 (velocities), 0 and ±τ_limit (torques), the reset windows shaded.
* :func:`plot_scores`: the score of every trial (labelled by seed) and the mean.
* :func:`plot_recovery`: how long the controller takes to be up again after each reset (a histogram over the
  windows of all trials), with the first swing-ups from rest.
* :func:`plot_learning_curve`: evaluation score vs frames of training runs (their ``evaluations.csv``), with
  optional reference lines.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import EngFormatter, MaxNLocator

from areapo_torchrl.evaluation.evaluation_log import read_evaluation_log
from areapo_torchrl.evaluation.recovery import TrialRecovery, pooled_recovery, recovery_summary

__all__ = ["CurveSource", "plot_learning_curve", "plot_recovery", "plot_scores", "plot_timeseries", "reset_windows"]

JOINT_COLORS = ("tab:blue", "tab:orange")
RESET_COLOR = "tab:red"
REFERENCE_COLORS = ("0.2", "0.5", "tab:red", "tab:purple")

#: a learning curve: an evaluation log (csv, or a run dir holding ``evaluations.csv``) or its rows
CurveSource = str | os.PathLike | Sequence[Mapping[str, float]]


def reset_windows(t: np.ndarray, reset_mode: np.ndarray) -> list[tuple[float, float]]:
    """``(t_start, t_end)`` of each run of steps driven by the reset controller (``reset_mode`` [K], ``t`` [K+1])."""
    mode = np.concatenate(([False], np.asarray(reset_mode, dtype=bool), [False]))
    edges = np.flatnonzero(np.diff(mode.astype(np.int8)))
    return [(float(t[a]), float(t[b])) for a, b in zip(edges[::2], edges[1::2])]


def _new_figure(width: float, height: float, rows: int = 1) -> tuple[Figure, Sequence]:
    figure = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.subplots(rows, 1, sharex=True, squeeze=False)[:, 0]
    return figure, axes


def _save_with_legend(
    figure: Figure, ax, path: str | Path, title: str, *, grid: str = "y", legend: str = "upper right"
) -> Path:
    """Grid lines (``grid``: ``"y"`` or ``"both"``), the legend (at ``legend``) and the title on ``ax``; saves
    ``figure`` to ``path`` and returns it."""
    ax.grid(axis=grid, alpha=0.3)
    ax.legend(loc=legend, fontsize=8)
    if title:
        ax.set_title(title)
    path = Path(path)
    figure.savefig(path, dpi=110)
    return path


def plot_timeseries(
    t: np.ndarray,
    states: np.ndarray,
    torques: np.ndarray,
    reset_mode: np.ndarray,
    path: str | Path,
    *,
    torque_limit: float = 6.0,
    title: str = "",
) -> Path:
    """Save the time-series figure of one trial (``t`` [K+1], ``states`` [K+1, 4], ``torques`` [K, 2],
    ``reset_mode`` [K]) to ``path``; returns the path."""
    t, states, torques = np.asarray(t), np.asarray(states), np.asarray(torques)
    figure, (ax_q, ax_qd, ax_tau) = _new_figure(10, 7.5, rows=3)
    for joint in range(2):
        color = JOINT_COLORS[joint]
        ax_q.plot(t, states[:, joint], color=color, lw=0.8, label=f"q{joint + 1}")
        ax_qd.plot(t, states[:, 2 + joint], color=color, lw=0.8, label=f"q̇{joint + 1}")
        ax_tau.step(t[:-1], torques[:, joint], where="post", color=color, lw=0.8, label=f"τ{joint + 1}")
    for ax, lines in ((ax_q, (-np.pi, 0.0, np.pi)), (ax_qd, (0.0,)), (ax_tau, (-torque_limit, 0.0, torque_limit))):
        for y in lines:
            ax.axhline(y, color="0.4", lw=0.6, ls="--" if y else ":")
        for start, end in reset_windows(t, reset_mode):
            ax.axvspan(start, end, color=RESET_COLOR, alpha=0.15, lw=0)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8, ncol=2)
    ax_q.set_ylabel("angle [rad]")
    ax_qd.set_ylabel("velocity [rad/s]")
    ax_tau.set_ylabel("torque [N m]")
    ax_tau.set_xlabel("time [s] (shaded: reset controller)")
    ax_tau.set_xlim(t[0], t[-1])
    if title:
        ax_q.set_title(title)
    path = Path(path)
    figure.savefig(path, dpi=110)
    return path


def plot_scores(
    scores: Sequence[float],
    path: str | Path,
    *,
    labels: Sequence[str] | None = None,
    title: str = "",
    reference: float | None = None,
) -> Path:
    """Save a bar chart of per-trial scores (``labels``: e.g. the seeds) with the mean (and an optional
    ``reference`` line) to ``path``; returns the path."""
    scores = np.asarray(scores, dtype=np.float64)
    labels = [str(i) for i in range(len(scores))] if labels is None else [str(label) for label in labels]
    figure, (ax,) = _new_figure(max(4.0, 0.35 * len(scores) + 2.0), 3.5)
    positions = np.arange(len(scores))
    ax.bar(positions, scores, color="tab:blue", alpha=0.8)
    ax.axhline(scores.mean(), color="k", lw=1.0, label=f"mean {scores.mean():.3f} ± {scores.std():.3f}")
    if reference is not None:
        ax.axhline(reference, color="tab:red", lw=1.0, ls="--", label=f"reference {reference:.3f}")
    ax.set_xticks(positions, labels, rotation=90 if len(scores) > 20 else 0, fontsize=7 if len(scores) > 20 else 9)
    ax.set_xlabel("seed")
    ax.set_ylabel("RealAI score (uptime / duration)")
    ax.set_ylim(0, 1)
    return _save_with_legend(figure, ax, path, title)


def plot_recovery(
    recovery: Sequence[TrialRecovery], path: str | Path, *, title: str = "", bin_width: float = 0.05
) -> Path:
    """Save a histogram of the recovery times after the resets over all windows of ``recovery`` (one
    :class:`~areapo_torchrl.evaluation.recovery.TrialRecovery` per trial), the first swing-ups from rest beside them,
    the mean and median as lines and the windows that never recovered in the legend, to ``path``; returns the path."""
    if not (math.isfinite(bin_width) and bin_width > 0):
        raise ValueError(f"bin_width must be a finite number of seconds > 0, got {bin_width!r}")
    summary = recovery_summary(recovery)
    times, _, first = pooled_recovery(recovery)
    times, first = times[~np.isnan(times)], first[~np.isnan(first)]
    top = max([bin_width, *times.tolist(), *first.tolist()])
    bins = np.arange(0.0, top + 2 * bin_width, bin_width)
    figure, (ax,) = _new_figure(6.5, 3.5)
    ax.hist(times, bins=bins, color="tab:blue", alpha=0.8, label=f"after a reset ({times.size} windows)")
    if first.size:
        ax.hist(first, bins=bins, color="tab:orange", alpha=0.8, label=f"first swing-up from rest ({first.size})")
    if times.size:
        for stat, style in (("mean", "-"), ("median", "--")):
            value = summary[f"recovery_{stat}"]
            ax.axvline(value, color="k", lw=1.0, ls=style, label=f"{stat} {value:.3f} s")
    if summary["n_not_recovered"]:
        ax.plot([], [], " ", label=f"{summary['n_not_recovered']} windows not up again before the next reset")
    ax.set_xlabel("time from the controller's start to up [s]")
    ax.set_ylabel("windows")
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    return _save_with_legend(figure, ax, path, title)


def _learning_curve(label: str, source: CurveSource) -> tuple[np.ndarray, np.ndarray]:
    """``(frames, score)`` of one curve; ValueError naming the curve for rows without ``frames`` / ``score``."""
    rows = read_evaluation_log(source) if isinstance(source, str | os.PathLike) else list(source)
    if not rows:
        raise ValueError(f"learning curve {label!r} has no evaluations")
    for index, row in enumerate(rows):
        missing = [name for name in ("frames", "score") if name not in row]
        if missing:
            raise ValueError(f"learning curve {label!r}: row {index} lacks {missing}; it has {sorted(row)}")
    frames, score = (np.array([float(row[name]) for row in rows]) for name in ("frames", "score"))
    return frames, score


def _reference_value(name: str, value: float) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    if not math.isfinite(number):
        raise ValueError(f"reference line {name!r} must be a finite number, got {value!r}")
    return number


def plot_learning_curve(
    curves: Mapping[str, CurveSource],
    output: str | Path,
    *,
    title: str | None = None,
    reference_lines: Mapping[str, float] | None = None,
    from_zero: bool = True,
) -> Path:
    """Save evaluation score vs frames, one line per ``{label: source}`` with a marker at every evaluation, and a
    dashed horizontal line per ``reference_lines`` entry (e.g. ``{"released v3": 0.763}``), to ``output``. The frames
    axis starts at 0 (a whole run), or with ``from_zero=False`` at the curves' own range (e.g. a run's last part).

    A source is an evaluation log (see :mod:`areapo_torchrl.evaluation.evaluation_log`: the csv or a run dir) or
    its rows (mappings with ``frames`` and ``score``). Raises ``FileNotFoundError`` for a missing log and
    ValueError for a log or rows without ``frames`` / ``score``, no curves, or a non-finite reference value.
    Returns the path.
    """
    if not curves:
        raise ValueError("plot_learning_curve needs at least one curve, got none")
    references = {name: _reference_value(name, value) for name, value in (reference_lines or {}).items()}
    lines = {label: _learning_curve(label, source) for label, source in curves.items()}
    figure, (ax,) = _new_figure(7.0, 4.0)
    for label, (frames, score) in lines.items():
        ax.plot(frames, score, marker="o", ms=3.5, lw=1.2, label=label)
    for index, (name, value) in enumerate(references.items()):
        color = REFERENCE_COLORS[index % len(REFERENCE_COLORS)]
        ax.axhline(value, color=color, lw=1.0, ls="--", label=f"{name} ({value:.3f})")
    ax.xaxis.set_major_formatter(EngFormatter())
    if from_zero:
        ax.set_xlim(left=0)
    ax.set_xlabel("frames")
    ax.set_ylabel("evaluation score (RealAI: uptime / duration)")
    return _save_with_legend(figure, ax, output, title, grid="both", legend="best")
