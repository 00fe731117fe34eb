"""Helpers shared by the package's transforms: argument checks and the random stream of a transform."""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence

import torch
from torchrl.envs import EnvBase, Transform


def _is_number(x: object) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, bool)


def as_float_vector(name: str, value: float | Sequence[float], size: int, *, min_value: float | None = None) -> tuple:
    """``value`` (a number, broadcast, or ``size`` numbers) as floats, checked finite and ≥ min_value."""
    if isinstance(value, torch.Tensor):
        value = value.tolist()
    if _is_number(value):
        values = (value,) * size
    else:
        try:
            values = tuple(value)
        except TypeError:
            values = ()
    if len(values) != size or not all(_is_number(v) for v in values):
        raise ValueError(f"{name} must be a number or {size} numbers, got {value!r}")
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if min_value is not None and min(values) < min_value:
        raise ValueError(f"{name} must be >= {min_value:g}, got {value!r}")
    return tuple(float(v) for v in values)


def env_generator(transform: Transform) -> torch.Generator | None:
    """The ``generator`` of the innermost (base) env holding ``transform`` (e.g. DoublePendulumEnv's), if any.

    It is reseeded by ``env.set_seed(seed)``, which ``TransformedEnv`` forwards to the base env only.
    """
    env: EnvBase | None = transform.container if "_container" in transform.__dict__ else None
    while env is not None and hasattr(env, "base_env"):
        env = env.base_env
    return getattr(env, "generator", None)


class RandomTransformMixin:
    """Random stream of a transform: its own generator (``generator=`` or ``seed=``), else its base env's
    ``generator`` (reseeded by ``env.set_seed``), else torch's global RNG."""

    def init_random_stream(self, seed: int | None, generator: torch.Generator | None) -> None:
        if seed is not None and generator is not None:
            raise ValueError("pass either seed or generator, not both")
        if generator is not None and not isinstance(generator, torch.Generator):
            raise TypeError(f"generator must be a torch.Generator, got {type(generator).__name__}")
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int)):
            raise TypeError(f"seed must be an int, got {seed!r}")
        self._seed = seed
        self._own_generator = generator

    def set_seed(self, seed: int) -> None:
        """Give the transform its own stream, seeded with ``seed`` (made on the data device at first use)."""
        self.init_random_stream(seed, None)

    def random_generator(self, device: torch.device) -> torch.Generator | None:
        device = torch.device(device)
        if self._own_generator is None and self._seed is not None:
            self._own_generator = torch.Generator(device=device)
            self._own_generator.manual_seed(self._seed)
        gen = self._own_generator if self._own_generator is not None else env_generator(self)  # type: ignore[arg-type]
        if gen is not None and gen.device.type != device.type:
            raise ValueError(
                f"{type(self).__name__}: its generator is on {gen.device} but the data is on {device}; "
                "pass a generator on the env's device"
            )
        return gen
