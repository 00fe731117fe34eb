"""Reset distribution: ``x0 ~ N(μ, diag(σ²))`` per state dimension."""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.envs import Transform

from areapo_torchrl.transforms._common import RandomTransformMixin, _is_number, as_float_vector, cast_buffer
from areapo_torchrl.transforms.functional import fold_angles

__all__ = ["RESET_PRESETS", "GaussianReset", "check_angle_limit", "resolve_reset_std"]

#: Named reset distributions (mean, std) around the hanging position x = 0:
#: ``icra2025_text`` — the ICRA 2025 report's text, σ = 6.0; ``icra2025_table`` — its Table I, "reset noise
#: variance 4.0", i.e. σ = 2.0; ``iros2024`` — the released IROS 2024 ``environment.py``, x0 = 0.01·N(0, I).
RESET_PRESETS: dict[str, tuple[tuple[float, ...], float]] = {
    "icra2025_text": ((0.0, 0.0, 0.0, 0.0), 6.0),
    "icra2025_table": ((0.0, 0.0, 0.0, 0.0), math.sqrt(4.0)),
    "iros2024": ((0.0, 0.0, 0.0, 0.0), 0.01),
}


def check_angle_limit(value: float | None, name: str) -> float | None:
    """``value`` as a float (None passes): a bound on unwrapped angles that episodes start inside, so ≥ π (rad)
    and finite; anything else is a ValueError naming ``name``."""
    if value is None:
        return None
    if not (_is_number(value) and math.pi <= value < math.inf):
        raise ValueError(
            f"{name} must be None or a finite number >= π (rad: episodes start inside it), got {value!r}"
        )
    return float(value)


def resolve_reset_std(std: float | Sequence[float] | str) -> float | Sequence[float]:
    """σ as given, or the σ of a :data:`RESET_PRESETS` name."""
    if not isinstance(std, str):
        return std
    if std not in RESET_PRESETS:
        raise ValueError(f"unknown reset preset {std!r}; allowed: {sorted(RESET_PRESETS)} or a number")
    return RESET_PRESETS[std][1]


class GaussianReset(RandomTransformMixin, Transform):
    """At every reset, overwrite ``"state"`` with ``x0 = μ + σ ⊙ ε``, ε ~ N(0, I₄) (angles are not wrapped).

    With ``angle_limit`` q̄, each drawn angle beyond ±q̄ is moved by whole turns to inside it,
    ``q ← q − sign(q)·2π·⌈(|q| − q̄)/2π⌉``: the same physical state (everything but the ``"trig_unwrapped"``
    encoding and :class:`~.position_limit.PositionLimit` sees angles modulo 2π), so the draw and the random stream
    do not change, but no episode starts beyond the position limit.

    Args:
        mean: μ, 4 numbers (or one, broadcast); default hanging at rest.
        std: σ ≥ 0, 4 numbers or one; default 6.0 (ICRA 2025 text). See :data:`RESET_PRESETS` and
            :meth:`from_preset` for the published choices.
        angle_limit: q̄ ≥ π [rad] or None (default: angles as drawn).
        state_key: the env's state entry.
        seed / generator: the transform's own random stream; without either it draws from its base env's
            ``generator`` (so ``env.set_seed`` reseeds it), or from torch's global RNG for other envs.

    Must precede the observation transforms in a ``Compose`` so they see the new state. Partial resets
    draw for the whole batch and keep the rows flagged by ``"_reset"`` (torchrl merges them).
    Only for the stateless :class:`~areapo_torchrl.envs.DoublePendulumEnv` (whose state is in the tensordict).

    Example:
        >>> from torchrl.envs import TransformedEnv
        >>> from areapo_torchrl.envs import DoublePendulumEnv
        >>> from areapo_torchrl.transforms import GaussianReset
        >>> reset = GaussianReset(std=6.0, seed=0)  # the ICRA 2025 report's σ = 6 around hanging at rest
        >>> env = TransformedEnv(DoublePendulumEnv("acrobot", batch_size=[4]), reset)
        >>> env.reset()["state"].shape
        torch.Size([4, 4])
        >>> GaussianReset.from_preset("iros2024").std  # the 2024 code's tiny reset noise
        tensor([0.0100, 0.0100, 0.0100, 0.0100], dtype=torch.float64)
    """

    def __init__(
        self,
        mean: float | Sequence[float] = 0.0,
        std: float | Sequence[float] = 6.0,
        *,
        angle_limit: float | None = None,
        state_key: NestedKey = "state",
        seed: int | None = None,
        generator: torch.Generator | None = None,
    ):
        super().__init__(in_keys=[], out_keys=[])
        self.state_key = state_key
        self.set_angle_limit(angle_limit)
        self.register_buffer("mean", torch.tensor(as_float_vector("reset mean", mean, 4), dtype=torch.float64))
        self.register_buffer(
            "std", torch.tensor(as_float_vector("reset std", std, 4, min_value=0.0), dtype=torch.float64)
        )
        self.init_random_stream(seed, generator)

    def set_angle_limit(self, angle_limit: float | None) -> None:
        """Sets q̄ (e.g. from the position limit's schedule over training frames); None or +∞: angles as drawn."""
        self.angle_limit = None if angle_limit == math.inf else check_angle_limit(angle_limit, "angle_limit")

    @classmethod
    def from_preset(cls, name: str, **kwargs) -> GaussianReset:
        """A reset from :data:`RESET_PRESETS` (``"icra2025_text"``, ``"icra2025_table"``, ``"iros2024"``)."""
        if name not in RESET_PRESETS:
            raise ValueError(f"unknown reset preset {name!r}; allowed: {sorted(RESET_PRESETS)}")
        mean, std = RESET_PRESETS[name]
        return cls(mean, std, **kwargs)

    def sample(self, shape: Sequence[int], dtype: torch.dtype, device: torch.device) -> torch.Tensor:
        """Draw states [*shape, 4] from N(μ, diag(σ²))."""
        noise = torch.randn((*shape, 4), generator=self.random_generator(device), dtype=dtype, device=device)
        state = cast_buffer(self, "mean", dtype, device) + cast_buffer(self, "std", dtype, device) * noise
        if self.angle_limit is not None:
            state[..., :2] = fold_angles(state[..., :2], self.angle_limit)
        return state

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        state = tensordict_reset.get(self.state_key)
        tensordict_reset.set(self.state_key, self.sample(state.shape[:-1], state.dtype, state.device))
        return tensordict_reset

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        raise RuntimeError(f"{type(self).__name__} acts at env resets only; use it inside a TransformedEnv")

    def __repr__(self) -> str:
        limit = "" if self.angle_limit is None else f", angle_limit={self.angle_limit}"
        return f"{type(self).__name__}(mean={self.mean.tolist()}, std={self.std.tolist()}{limit})"
