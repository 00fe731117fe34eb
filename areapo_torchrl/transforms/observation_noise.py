"""Measurement noise: the policy sees ``x̃ = x + σ ⊙ ε``, ε ~ N(0, I₄) fresh at every step, never the true state."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Composite
from torchrl.envs import Transform

from areapo_torchrl.transforms._common import RandomTransformMixin, as_float_vector

__all__ = ["ObservationNoise"]


class ObservationNoise(RandomTransformMixin, Transform):
    """Writes a noisy copy of the state, ``x̃ = x + σ ⊙ ε`` with σ = (σ_q, σ_q, σ_q̇, σ_q̇), to ``out_key``.

    The true ``"state"`` is untouched (the env steps it, the reward and the limits read it); put the observation
    transforms on ``out_key`` (``AngleEncoding(in_key="measured_state")``). Noise is drawn at every step and reset.

    Args:
        angle_std: σ_q >= 0 [rad].
        velocity_std: σ_q̇ >= 0 [rad/s].
        in_key, out_key: the true state and the measured one (different keys).
        seed / generator: the transform's own random stream; without either it draws from its base env's
            ``generator`` (reseeded by ``env.set_seed``), else from torch's global RNG.
    """

    def __init__(
        self,
        angle_std: float = 0.0,
        velocity_std: float = 0.0,
        *,
        in_key: NestedKey = "state",
        out_key: NestedKey = "measured_state",
        seed: int | None = None,
        generator: torch.Generator | None = None,
    ):
        (angle_std,) = as_float_vector("observation noise angle_std", angle_std, 1, min_value=0.0)
        (velocity_std,) = as_float_vector("observation noise velocity_std", velocity_std, 1, min_value=0.0)
        if in_key == out_key:
            raise ValueError(f"out_key must differ from in_key {in_key!r}: the env reads the true state back")
        super().__init__(in_keys=[in_key], out_keys=[out_key])
        self.register_buffer(
            "std", torch.tensor([angle_std, angle_std, velocity_std, velocity_std], dtype=torch.float64)
        )
        self.init_random_stream(seed, generator)

    def measure(self, state: torch.Tensor) -> torch.Tensor:
        """``state + σ ⊙ ε`` [..., 4]."""
        noise = torch.randn(
            state.shape, generator=self.random_generator(state.device), dtype=state.dtype, device=state.device
        )
        return state + self.std.to(device=state.device, dtype=state.dtype) * noise

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        return next_tensordict.set(self.out_keys[0], self.measure(next_tensordict.get(self.in_keys[0])))

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        return self._call(tensordict_reset)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        observation_spec[self.out_keys[0]] = observation_spec[self.in_keys[0]].clone()
        return observation_spec

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        raise RuntimeError(f"{type(self).__name__} acts on env steps and resets; use it inside a TransformedEnv")

    def __repr__(self) -> str:
        s, keys = self.std.tolist(), f"{self.in_keys[0]!r} -> {self.out_keys[0]!r}"
        return f"{type(self).__name__}(angle_std={s[0]}, velocity_std={s[2]}, {keys})"
