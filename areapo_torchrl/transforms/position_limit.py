"""Joint-position limit of the hardware-stage protocol, as a training signal: termination, a penalty, or both.

The ICRA 2025 hardware protocol never wraps the angles and forces a reset when any |q_i| > 3.5π (and aborts the
run above 4π; ``docs/hardware_stage.md``). A policy that balances with the elbow one turn away from where it started
(q2 ≈ ±2π) and then swings up once more in the same direction crosses it. With the limit q̄, a violation of the next
state is ``v = max_i |q'_i| > q̄`` and

    terminated ← terminated ∨ v,  done ← done ∨ v      (if ``terminate``)
    r ← r − c·1[v]                                      (if the penalty c > 0)

The policy can only learn to avoid it if it sees the winding: the ``"trig_unwrapped"`` encoding
(:class:`~.angle_encoding.AngleEncoding`) adds ``q / 3.5π`` to the observation; :class:`~.gaussian_reset.GaussianReset`
with ``angle_limit`` starts episodes inside the limit.
"""

from __future__ import annotations

import torch

from areapo_torchrl.transforms.functional import HARDWARE_POSITION_LIMIT
from areapo_torchrl.transforms.joint_limit import JointLimit

__all__ = ["HARDWARE_POSITION_LIMIT", "PositionLimit", "position_violation"]


def position_violation(state: torch.Tensor, limit: float) -> torch.Tensor:
    """``max(|q1|, |q2|) > limit`` [..., 1] (bool) for states [..., 4] = (q1, q2, q̇1, q̇2), angles unwrapped."""
    return (state[..., :2].abs() > limit).any(-1, keepdim=True)


class PositionLimit(JointLimit):
    """Ends (``terminate``) and/or penalises (``penalty`` c) every step whose next state has an unwrapped joint angle
    beyond ``limit`` (module docstring; the mechanics are :class:`~.joint_limit.JointLimit`'s).

    Args:
        limit: q̄ > 0 [rad]; default 3.5π, the hardware protocol's forced-reset limit.
        terminate, penalty, state_key, reward_key, terminated_key, done_key: as :class:`~.joint_limit.JointLimit`.

    Example:
        >>> import math, torch
        >>> from torchrl.envs import TransformedEnv
        >>> from areapo_torchrl.envs import DoublePendulumEnv
        >>> from areapo_torchrl.transforms import PositionLimit, QuadraticCostReward
        >>> env = TransformedEnv(DoublePendulumEnv("acrobot"), QuadraticCostReward())
        >>> env = env.append_transform(PositionLimit(penalty=10.0))
        >>> td = env.reset()
        >>> td["state"] = torch.tensor([0.0, 3.5 * math.pi + 0.1, 0.0, 0.0])  # the elbow just past the limit
        >>> out = env.step(td.set("action", torch.zeros(1)))["next"]
        >>> bool(out["terminated"]), bool(out["reward"] < -10)
        (True, True)
    """

    quantity = "position"
    unit = "rad"
    default_limit = HARDWARE_POSITION_LIMIT

    def violation(self, state: torch.Tensor) -> torch.Tensor:
        return position_violation(state, self.limit)
