"""The RealAI score of the ICRA 2025 protocol (docs/realaigym.md#score; RealAIGym's ``analysis/leaderboard.py``).

    up_i      ⇔ y_ee(x_i) = −l1 cos q1 − l2 cos(q1 + q2) > h·(l1 + l2)      (h = 0.9; no velocity condition)
    uptime    = Σ_i DT_i·up_i,  DT = diff(T, prepend=0)                     (the initial sample has DT = 0)
    score     = uptime / t_final
    #swingups = rising edges of up at T_i with T_i − T_last_counted > deadtime (1 s; T_last starts at −deadtime)

A non-finite state is never up (``NaN > h`` is False in the official code too). ``is_up`` and ``goal_height`` are
:mod:`areapo_torchrl.kinematics`' (one function each, taking the link lengths ``(l1, l2)``, e.g. ``plant.l``), which
the reward transforms share.
"""

from __future__ import annotations

import numpy as np
import torch

from areapo_torchrl.kinematics import goal_height, is_up

__all__ = ["count_swingups", "goal_height", "is_up", "uptime"]


def uptime(t: torch.Tensor | np.ndarray, up: torch.Tensor | np.ndarray) -> torch.Tensor:
    """``Σ_i DT_i·up_i`` [...] for sample times ``t`` [K] and ``up`` [K, ...] (bool)."""
    t = torch.as_tensor(t, dtype=torch.float64)
    up = torch.as_tensor(up)
    if up.shape[0] != t.shape[0]:
        raise ValueError(f"up has {up.shape[0]} samples but t has {t.shape[0]}")
    dt = torch.diff(t, prepend=t.new_zeros(1)).to(up.device)
    return (dt.reshape(-1, *([1] * (up.ndim - 1))) * up).sum(0)


def count_swingups(t: torch.Tensor | np.ndarray, up: torch.Tensor | np.ndarray, deadtime: float = 1.0) -> torch.Tensor:
    """Number of swing-ups [...] (module docstring) for sample times ``t`` [K] and ``up`` [K, ...] (bool)."""
    t_np = np.asarray(torch.as_tensor(t, dtype=torch.float64).cpu())
    up_t = torch.as_tensor(up)
    up_np = np.asarray(up_t.cpu()).reshape(up_t.shape[0], -1)
    previous = np.zeros_like(up_np)
    previous[1:] = up_np[:-1]
    steps, trials = np.nonzero(up_np & ~previous)
    counts = np.zeros(up_np.shape[1], dtype=np.int64)
    last = np.full(up_np.shape[1], -float(deadtime))
    for step, trial in zip(steps[np.argsort(trials, kind="stable")], np.sort(trials, kind="stable")):
        if t_np[step] - last[trial] > deadtime:
            counts[trial] += 1
            last[trial] = t_np[step]
    return torch.from_numpy(counts.reshape(up_t.shape[1:]))
