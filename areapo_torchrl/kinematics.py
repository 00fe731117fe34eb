"""Forward kinematics of the double pendulum that the score and the rewards read, given only the link lengths.

A leaf module (torch only), so that the plant (:mod:`areapo_torchrl.envs.dynamics`), the RealAI score and the
reward transforms share one formula without importing one another.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

__all__ = ["end_effector_height", "goal_height", "is_up"]


def end_effector_height(state: torch.Tensor, link_lengths: Sequence[float]) -> torch.Tensor:
    """``y_ee = −l1 cos q1 − l2 cos(q1 + q2)`` [...] from a state [..., 4] or joint angles [..., 2].

    ``q`` is measured from hanging down (RealAIGym's convention), so y_ee = l1 + l2 upright and −(l1 + l2) hanging.
    """
    if not isinstance(state, torch.Tensor) or state.ndim == 0 or state.shape[-1] not in (2, 4):
        shape = tuple(state.shape) if isinstance(state, torch.Tensor) else type(state).__name__
        raise ValueError(f"state must have shape [..., 4] (or joint angles [..., 2]), got {shape}")
    l1, l2 = link_lengths
    q1, q12 = state[..., 0], state[..., 0] + state[..., 1]
    return -l1 * torch.cos(q1) - l2 * torch.cos(q12)


def goal_height(link_lengths: Sequence[float], height: float = 0.9) -> float:
    """The goal threshold ``h·(l1 + l2)`` [m] (0.45 m for design C.1, h = 0.9)."""
    return height * (link_lengths[0] + link_lengths[1])


def is_up(state: torch.Tensor, link_lengths: Sequence[float], height: float = 0.9) -> torch.Tensor:
    """``y_ee > h·(l1 + l2)`` [...] (the RealAI score's "up", h = 0.9: 0.45 m for design C.1), False where the
    state is not finite (as ``NaN > h`` is in the official code)."""
    above = end_effector_height(state, link_lengths) > goal_height(link_lengths, height)
    return above & torch.isfinite(state).all(-1)
