"""``"state"`` → ``"observation"``: encoded joint angles followed by the raw joint velocities."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Composite, Unbounded
from torchrl.envs import Transform

from areapo_torchrl.transforms._common import apply_to_rows, partial_reset_rows
from areapo_torchrl.transforms.functional import ENCODINGS, encode_angles, observation_dim

__all__ = ["AngleEncoding"]


class AngleEncoding(Transform):
    """Writes ``o = (enc(q), q̇)`` from the raw state ``x = (q1, q2, q̇1, q̇2)`` to a new key.

    ``encoding="realaigym"``: ``enc(q) = (q mod 2π − π)/π`` per joint (RealAIGym's ``state_representation=2``,
    the encoding of the authors' released policies; 0 at q = π, a jump from 1 to −1 at q = 0), o is 4-D.
    ``encoding="trig"``: ``enc(q) = (cos q1, sin q1, cos q2, sin q2)`` (continuous), o is 6-D.
    ``encoding="trig_unwrapped"``: the ``"trig"`` four and ``q / 3.5π`` (the unwrapped angles on the scale of the
    hardware protocol's position limit, :class:`PositionLimit`), o is 8-D.
    The velocities stay raw (the last two entries); :class:`VelocityNormalization` scales them, so that the
    pair equals :func:`~areapo_torchrl.transforms.functional.encode_observation`.

    The input key is read, never overwritten (the stateless env reads ``"state"`` back). At a partial reset only
    the reset rows are encoded (torchrl keeps only those rows of the reset data).

    Example:
        >>> from torchrl.envs import TransformedEnv
        >>> from areapo_torchrl.envs import DoublePendulumEnv
        >>> from areapo_torchrl.transforms import AngleEncoding
        >>> TransformedEnv(DoublePendulumEnv("acrobot"), AngleEncoding()).reset()["observation"]  # (q mod 2π − π)/π, q̇
        tensor([-1., -1.,  0.,  0.])
        >>> TransformedEnv(DoublePendulumEnv("acrobot"), AngleEncoding("trig")).reset()["observation"]
        tensor([1., 0., 1., 0., 0., 0.])
    """

    def __init__(self, encoding: str = "realaigym", in_key: NestedKey = "state", out_key: NestedKey = "observation"):
        if encoding not in ENCODINGS:
            raise ValueError(f"unknown angle encoding {encoding!r}; allowed: {list(ENCODINGS)}")
        if in_key == out_key:
            raise ValueError(f"out_key must differ from in_key {in_key!r}: the env reads the raw state back")
        super().__init__(in_keys=[in_key], out_keys=[out_key])
        self.encoding = encoding

    @property
    def out_dim(self) -> int:
        """Observation size: 4 (realaigym), 6 (trig) or 8 (trig_unwrapped)."""
        return observation_dim(self.encoding)

    def _apply_transform(self, state: torch.Tensor) -> torch.Tensor:
        if state.shape[-1:] != (4,):
            raise ValueError(f"{self.in_keys[0]!r} must have shape [..., 4] (q1, q2, q̇1, q̇2), got {tuple(state.shape)}")
        # contiguous: torch.remainder on the strided view state[..., :2] is ~4x slower on CPU (same result)
        return torch.cat((encode_angles(state[..., :2].contiguous(), self.encoding), state[..., 2:]), -1)

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        # a partial reset encodes the reset rows only (see apply_to_rows)
        state = tensordict_reset.get(self.in_keys[0])
        obs = apply_to_rows(self._apply_transform, state, partial_reset_rows(tensordict))
        tensordict_reset.set(self.out_keys[0], obs)
        return tensordict_reset

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        src = observation_spec[self.in_keys[0]]
        observation_spec[self.out_keys[0]] = Unbounded(
            shape=(*src.shape[:-1], self.out_dim), dtype=src.dtype, device=src.device
        )
        return observation_spec

    def __repr__(self) -> str:
        return f"{type(self).__name__}(encoding={self.encoding!r}, {self.in_keys[0]!r} -> {self.out_keys[0]!r})"
