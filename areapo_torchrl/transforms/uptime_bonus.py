"""Score-aligned reward shaping: a bonus for each step that ends with the end effector up."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.envs import Transform

from areapo_torchrl.transforms._common import as_float_vector
from areapo_torchrl.transforms.functional import uptime_bonus_reward

__all__ = ["UptimeBonus"]


class UptimeBonus(Transform):
    """``r ← r + b·1[y_ee(x_{t+1}) > h·(l1 + l2)]``, ``y_ee = −l1 cos q1 − l2 cos(q1 + q2)``.

    Adds to the ``"reward"`` already written (put it after :class:`QuadraticCostReward`), on the next state
    ``("next", "state")``. ``h = 0.9`` is the RealAI score's goal height (0.45 m for design C.1), so the bonus
    pays exactly for the uptime that the ICRA 2025 score counts. ``link_lengths`` are the plant's ``l``
    (``PlantParams.l``); ``bonus`` b ≥ 0; ``height`` h ∈ (−1, 1).

    Example:
        >>> import math, torch
        >>> from torchrl.envs import TransformedEnv
        >>> from areapo_torchrl.envs import DoublePendulumEnv
        >>> from areapo_torchrl.transforms import UptimeBonus
        >>> upright = DoublePendulumEnv("acrobot", initial_state=(math.pi, 0.0, 0.0, 0.0))
        >>> env = TransformedEnv(upright, UptimeBonus(link_lengths=(0.2, 0.3), bonus=1.0))
        >>> td = env.reset()
        >>> td["action"] = torch.zeros(1)
        >>> env.step(td)["next", "reward"]  # the end effector is above 0.9 · (l1 + l2)
        tensor([1.])
    """

    def __init__(
        self,
        link_lengths: Sequence[float],
        bonus: float = 1.0,
        height: float = 0.9,
        *,
        state_key: NestedKey = "state",
        reward_key: NestedKey = "reward",
    ):
        super().__init__(in_keys=[state_key, reward_key], out_keys=[reward_key])
        self.link_lengths = as_float_vector("uptime bonus link_lengths", link_lengths, 2, min_value=0.0)
        if sum(self.link_lengths) <= 0:
            raise ValueError(f"uptime bonus link_lengths must not both be 0, got {link_lengths!r}")
        self.set_bonus(bonus)
        self.height = as_float_vector("uptime bonus height", height, 1)[0]
        if not -1.0 < self.height < 1.0:
            raise ValueError(f"uptime bonus height must be in (-1, 1) (a fraction of l1 + l2), got {height!r}")

    def set_bonus(self, bonus: float) -> None:
        """Sets the bonus b ≥ 0 per up step (e.g. from a schedule, between batches)."""
        self.bonus = as_float_vector("uptime bonus", bonus, 1, min_value=0.0)[0]

    def bonus_reward(self, state: torch.Tensor) -> torch.Tensor:
        """``b·1[up]`` [..., 1] for states [..., 4]."""
        return uptime_bonus_reward(state, self.link_lengths, self.bonus, self.height)

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        state_key, reward_key = self.in_keys
        reward = next_tensordict.get(reward_key, None)
        if reward is None:
            raise KeyError(
                f"UptimeBonus adds to {reward_key!r}, which is not set: put it after the transform that writes "
                "the reward (QuadraticCostReward)"
            )
        next_tensordict.set(reward_key, reward + self.bonus_reward(next_tensordict.get(state_key)).to(reward.dtype))
        return next_tensordict

    forward = _call

    def __repr__(self) -> str:
        lengths = list(self.link_lengths)
        return f"{type(self).__name__}(link_lengths={lengths}, bonus={self.bonus}, height={self.height})"
