"""Joint-velocity limit of the hardware-stage protocol, as a training signal: termination, a penalty, or both.

The ICRA 2025 hardware protocol forces a reset when any |q̇_i| > 20 rad/s and aborts the run above 25 rad/s
(``docs/hardware_stage.md``). With the limit v̄, a violation of the next state is ``v = max_i |q̇'_i| > v̄`` and

    terminated ← terminated ∨ v,  done ← done ∨ v      (if ``terminate``)
    r ← r − c·1[v]                                      (if the penalty c > 0)
"""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.envs import Transform

from areapo_torchrl.transforms._common import _is_number

__all__ = ["HARDWARE_VELOCITY_LIMIT", "VelocityLimit", "velocity_violation"]

#: GPTC-V2's ``vel_limit`` of the ICRA 2025 hardware stage [rad/s]: above it the protocol forces a reset
HARDWARE_VELOCITY_LIMIT = 20.0


def velocity_violation(state: torch.Tensor, limit: float) -> torch.Tensor:
    """``max(|q̇1|, |q̇2|) > limit`` [..., 1] (bool) for states [..., 4] = (q1, q2, q̇1, q̇2)."""
    return (state[..., 2:].abs() > limit).any(-1, keepdim=True)


class VelocityLimit(Transform):
    """Ends (``terminate``) and/or penalises (``penalty`` c) every step whose next state has a joint speed above
    ``limit`` (module docstring). ``truncated`` is untouched, so a terminated step is not bootstrapped.

    Args:
        limit: v̄ > 0 [rad/s]; default 20, the hardware protocol's forced-reset limit.
        terminate: set ``terminated`` and ``done`` on a violation.
        penalty: c ≥ 0 subtracted from the reward on a violation (0: none). At least one of the two must act.
        state_key, reward_key, terminated_key, done_key: the entries it reads and writes.

    Place it after the reward transform (it edits ``("next", "reward")``). A terminated step is valued ``r − c`` with
    no bootstrap: a critic that has never seen a termination (a fine-tune of a shipped policy) can rate bad states
    below −c and teach the policy to end episodes on purpose; use a larger c or ``terminate=False`` there
    (``docs/hardware_stage.md``).
    """

    def __init__(
        self,
        limit: float = HARDWARE_VELOCITY_LIMIT,
        *,
        terminate: bool = True,
        penalty: float = 0.0,
        state_key: NestedKey = "state",
        reward_key: NestedKey = "reward",
        terminated_key: NestedKey = "terminated",
        done_key: NestedKey = "done",
    ):
        if not (_is_number(limit) and math.isfinite(limit) and limit > 0):
            raise ValueError(f"velocity limit must be a finite number > 0 (rad/s), got {limit!r}")
        if not isinstance(terminate, bool):
            raise ValueError(f"terminate must be True or False, got {terminate!r}")
        if not (_is_number(penalty) and math.isfinite(penalty) and penalty >= 0):
            raise ValueError(f"velocity-limit penalty must be a finite number >= 0, got {penalty!r}")
        if not terminate and penalty == 0:
            raise ValueError("VelocityLimit with terminate=False and penalty=0 does nothing; leave it out instead")
        super().__init__(in_keys=[], out_keys=[])
        self.limit, self.terminate, self.penalty = float(limit), terminate, float(penalty)
        self.state_key, self.reward_key = state_key, reward_key
        self.terminated_key, self.done_key = terminated_key, done_key

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        violation = velocity_violation(next_tensordict.get(self.state_key), self.limit)
        if self.penalty:
            reward = next_tensordict.get(self.reward_key)
            next_tensordict.set(self.reward_key, reward - self.penalty * violation.to(reward.dtype))
        if self.terminate:
            next_tensordict.set(self.terminated_key, next_tensordict.get(self.terminated_key) | violation)
            next_tensordict.set(self.done_key, next_tensordict.get(self.done_key) | violation)
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        return tensordict_reset

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        raise RuntimeError(f"{type(self).__name__} acts on env steps only; use it inside a TransformedEnv")

    def __repr__(self) -> str:
        return f"{type(self).__name__}(limit={self.limit}, terminate={self.terminate}, penalty={self.penalty})"
