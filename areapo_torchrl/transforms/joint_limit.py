"""A limit on the joint state of the hardware-stage protocol, as a training signal: termination, a penalty, or both.

The ICRA 2025 hardware protocol forces a reset when a joint leaves its limits (``docs/hardware_stage.md``). With a
violation ``v`` of the next state (:class:`~.velocity_limit.VelocityLimit`: max_i |q̇'_i| > v̄;
:class:`~.position_limit.PositionLimit`: max_i |q'_i| > q̄),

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

__all__ = ["JointLimit"]


class JointLimit(Transform):
    """Ends (``terminate``) and/or penalises (``penalty`` c) every step whose next state violates the limit
    (module docstring); subclasses say what a violation is (:meth:`violation`). ``truncated`` is untouched, so a
    terminated step is not bootstrapped.

    Args:
        limit: the bound > 0, in the unit of the limited quantity; default: the subclass's ``default_limit``.
        terminate: set ``terminated`` and ``done`` on a violation.
        penalty: c ≥ 0 subtracted from the reward on a violation (0: none). At least one of the two must act.
        state_key, reward_key, terminated_key, done_key: the entries it reads and writes.

    Place it after the reward transform (it edits ``("next", "reward")``). A terminated step is valued ``r − c`` with
    no bootstrap: a critic that has never seen a termination (a fine-tune of a shipped policy) can rate bad states
    below −c and teach the policy to end episodes on purpose; use a larger c or ``terminate=False`` there
    (``docs/hardware_stage.md``).
    """

    #: what is limited and its unit, for the messages, and the hardware protocol's bound
    quantity: str = "joint"
    unit: str = ""
    default_limit: float | None = None

    def __init__(
        self,
        limit: float | None = None,
        *,
        terminate: bool = True,
        penalty: float = 0.0,
        state_key: NestedKey = "state",
        reward_key: NestedKey = "reward",
        terminated_key: NestedKey = "terminated",
        done_key: NestedKey = "done",
    ):
        limit = self.default_limit if limit is None else limit
        if not (_is_number(limit) and math.isfinite(limit) and limit > 0):
            raise ValueError(f"{self.quantity} limit must be a finite number > 0 ({self.unit}), got {limit!r}")
        if not isinstance(terminate, bool):
            raise ValueError(f"terminate must be True or False, got {terminate!r}")
        if not terminate and penalty == 0:
            raise ValueError(
                f"{type(self).__name__} with terminate=False and penalty=0 does nothing; leave it out instead"
            )
        super().__init__(in_keys=[], out_keys=[])
        self.terminate = terminate
        self.set_limit(limit)
        self.set_penalty(penalty)
        self.state_key, self.reward_key = state_key, reward_key
        self.terminated_key, self.done_key = terminated_key, done_key

    def set_limit(self, limit: float) -> None:
        """Sets the bound (e.g. from a schedule over training frames): a number > 0, or +∞ for no violation at all
        (the limit switched off)."""
        if not (_is_number(limit) and limit > 0):
            raise ValueError(f"{self.quantity} limit must be a number > 0 ({self.unit}) or inf (off), got {limit!r}")
        self.limit = float(limit)

    def set_penalty(self, penalty: float) -> None:
        """Sets the penalty c ≥ 0 (e.g. from a schedule over training frames)."""
        if not (_is_number(penalty) and math.isfinite(penalty) and penalty >= 0):
            raise ValueError(f"{self.quantity}-limit penalty must be a finite number >= 0, got {penalty!r}")
        self.penalty = float(penalty)

    def violation(self, state: torch.Tensor) -> torch.Tensor:
        """[..., 1] bool: whether states [..., 4] = (q1, q2, q̇1, q̇2) violate the limit."""
        raise NotImplementedError

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        violation = self.violation(next_tensordict.get(self.state_key))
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
