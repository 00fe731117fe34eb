"""Figures of an evaluation (matplotlib through the Agg canvas; no pyplot state, no display needed).

* :func:`plot_timeseries`: the report's time-series figure of one trial: q, q̇ and τ over time, reference lines at
  ±π and 0 (angles), 0 (velocities), 0 and ±τ_limit (torques), the reset windows shaded.
* :func:`plot_scores`: the score of every trial (labelled by seed) and the mean.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = ["plot_scores", "plot_timeseries", "reset_windows"]

JOINT_COLORS = ("tab:blue", "tab:orange")
RESET_COLOR = "tab:red"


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
    ax.grid(axis="y", alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    if title:
        ax.set_title(title)
    path = Path(path)
    figure.savefig(path, dpi=110)
    return path
