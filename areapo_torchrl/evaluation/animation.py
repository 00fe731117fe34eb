"""A GIF animation of a trial (matplotlib ``PillowWriter``: needs pillow, not ffmpeg)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.animation import FuncAnimation, PillowWriter
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from areapo_torchrl.envs.dynamics import PlantParams
from areapo_torchrl.evaluation.score import goal_height

__all__ = ["animate_trial"]


def animate_trial(
    t: np.ndarray,
    states: np.ndarray,
    path: str | Path,
    *,
    plant: PlantParams | None = None,
    reset_mode: np.ndarray | None = None,
    fps: int = 20,
    start: float = 0.0,
    duration: float | None = 10.0,
    height: float = 0.9,
    title: str = "",
) -> Path:
    """Save the double pendulum's motion (``t`` [K+1], ``states`` [K+1, 4]) from ``start`` for ``duration``
    simulated seconds (None: to the end) as a GIF at ``fps`` frames per simulated second; the links turn red while
    the reset controller drives them, and the dashed line is the goal height. Returns the path."""
    if not (isinstance(fps, int) and fps > 0):
        raise ValueError(f"fps must be a positive int, got {fps!r}")
    t, states = np.asarray(t), np.asarray(states)
    plant = plant or PlantParams.from_preset("design_C.1/model_1.1")
    end = t[-1] if duration is None else min(t[-1], start + duration)
    if not t[0] <= start < end:
        raise ValueError(f"start={start!r} must lie in [{t[0]}, {end}) s")
    frames = np.searchsorted(t, np.arange(start, end, 1.0 / fps))
    l1, l2 = plant.l
    q1, q12 = states[:, 0], states[:, 0] + states[:, 1]
    elbow = np.stack((l1 * np.sin(q1), -l1 * np.cos(q1)), -1)
    tip = elbow + np.stack((l2 * np.sin(q12), -l2 * np.cos(q12)), -1)
    in_reset = np.zeros(len(t), dtype=bool) if reset_mode is None else np.append(np.asarray(reset_mode, bool), False)

    figure = Figure(figsize=(4, 4), layout="constrained")
    FigureCanvasAgg(figure)
    ax = figure.subplots()
    reach = 1.1 * (l1 + l2)
    ax.set(xlim=(-reach, reach), ylim=(-reach, reach), aspect="equal", xticks=[], yticks=[])
    ax.axhline(goal_height(plant.l, height), color="tab:green", ls="--", lw=0.8)
    ax.plot([0.0], [0.0], "ks", markersize=6)
    (links,) = ax.plot([], [], "o-", lw=3, color="tab:blue", markersize=5)
    label = ax.text(0.02, 0.96, "", transform=ax.transAxes, va="top", fontsize=9)
    if title:
        ax.set_title(title, fontsize=9)

    def draw(i: int):
        links.set_data([0.0, elbow[i, 0], tip[i, 0]], [0.0, elbow[i, 1], tip[i, 1]])
        links.set_color("tab:red" if in_reset[i] else "tab:blue")
        label.set_text(f"t = {t[i]:5.2f} s")
        return links, label

    animation = FuncAnimation(figure, draw, frames=frames, blit=False)
    path = Path(path)
    animation.save(path, writer=PillowWriter(fps=fps))
    return path
