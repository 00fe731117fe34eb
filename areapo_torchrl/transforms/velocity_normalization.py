"""Velocity part of ``"observation"``: ``clip(q̇, ±v_max)/v_max``."""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.envs import Transform

from areapo_torchrl.transforms._common import apply_to_rows, partial_reset_rows
from areapo_torchrl.transforms.functional import normalize_velocity

__all__ = ["MAX_VELOCITY_V2", "MAX_VELOCITY_V3", "VelocityNormalization"]

#: v_max of the authors' released policies: ICRA 2025 simulation stage (v3) and IROS 2024 (v2).
MAX_VELOCITY_V3 = 30.0
MAX_VELOCITY_V2 = 20.0


class VelocityNormalization(Transform):
    """``o[..., −2:] ← clip(o[..., −2:], ±v_max)/v_max`` in place on ``"observation"`` (the raw q̇ written by
    :class:`AngleEncoding`). Only the observation is clipped; the state stays raw.
    v_max = 30 for the v3 policies (:data:`MAX_VELOCITY_V3`), 20 for v2 (:data:`MAX_VELOCITY_V2`).

    Example:
        >>> from torchrl.envs import Compose, TransformedEnv
        >>> from areapo_torchrl.envs import DoublePendulumEnv
        >>> from areapo_torchrl.transforms import AngleEncoding, VelocityNormalization
        >>> base = DoublePendulumEnv("acrobot", initial_state=(0.0, 0.0, 15.0, -60.0))
        >>> env = TransformedEnv(base, Compose(AngleEncoding(), VelocityNormalization(max_velocity=30.0)))
        >>> env.reset()["observation"]  # q̇ / 30, clipped to ±1
        tensor([-1.0000, -1.0000,  0.5000, -1.0000])
    """

    def __init__(self, max_velocity: float = MAX_VELOCITY_V3, key: NestedKey = "observation"):
        if (
            isinstance(max_velocity, bool)
            or not isinstance(max_velocity, (int, float))
            or not (math.isfinite(max_velocity) and max_velocity > 0)
        ):
            raise ValueError(f"max_velocity must be a finite number > 0 (rad/s), got {max_velocity!r}")
        super().__init__(in_keys=[key], out_keys=[key])
        self.max_velocity = float(max_velocity)

    def _apply_transform(self, obs: torch.Tensor) -> torch.Tensor:
        if obs.ndim == 0 or obs.shape[-1] < 2:
            raise ValueError(f"{self.in_keys[0]!r} must end with the two joint velocities, got {tuple(obs.shape)}")
        return torch.cat((obs[..., :-2], normalize_velocity(obs[..., -2:], self.max_velocity)), -1)

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        # a partial reset scales the reset rows only (see apply_to_rows)
        key = self.in_keys[0]
        obs = apply_to_rows(self._apply_transform, tensordict_reset.get(key), partial_reset_rows(tensordict))
        tensordict_reset.set(key, obs)
        return tensordict_reset

    def __repr__(self) -> str:
        return f"{type(self).__name__}(max_velocity={self.max_velocity}, key={self.in_keys[0]!r})"
