"""Joint-velocity limit of the hardware-stage protocol, as a training signal: termination, a penalty, or both.

The ICRA 2025 hardware protocol forces a reset when any |q̇_i| > 20 rad/s and aborts the run above 25 rad/s
(``docs/hardware_stage.md``). With the limit v̄, a violation of the next state is ``v = max_i |q̇'_i| > v̄`` and

    terminated ← terminated ∨ v,  done ← done ∨ v      (if ``terminate``)
    r ← r − c·1[v]                                      (if the penalty c > 0)
"""

from __future__ import annotations

import torch

from areapo_torchrl.transforms.joint_limit import JointLimit

__all__ = ["HARDWARE_VELOCITY_LIMIT", "VelocityLimit", "velocity_violation"]

#: GPTC-V2's ``vel_limit`` of the ICRA 2025 hardware stage [rad/s]: above it the protocol forces a reset
HARDWARE_VELOCITY_LIMIT = 20.0


def velocity_violation(state: torch.Tensor, limit: float) -> torch.Tensor:
    """``max(|q̇1|, |q̇2|) > limit`` [..., 1] (bool) for states [..., 4] = (q1, q2, q̇1, q̇2)."""
    return (state[..., 2:].abs() > limit).any(-1, keepdim=True)


class VelocityLimit(JointLimit):
    """Ends (``terminate``) and/or penalises (``penalty`` c) every step whose next state has a joint speed above
    ``limit`` (module docstring; the mechanics are :class:`~.joint_limit.JointLimit`'s). ``truncated`` is
    untouched, so a terminated step is not bootstrapped.

    Args:
        limit: v̄ > 0 [rad/s]; default 20, the hardware protocol's forced-reset limit.
        terminate, penalty, state_key, reward_key, terminated_key, done_key: as :class:`~.joint_limit.JointLimit`.
    """

    quantity = "velocity"
    unit = "rad/s"
    default_limit = HARDWARE_VELOCITY_LIMIT

    def violation(self, state: torch.Tensor) -> torch.Tensor:
        return velocity_violation(state, self.limit)
