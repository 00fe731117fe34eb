"""Helpers shared by the package's transforms: argument checks, the random stream of a transform, and the rows
that a partial reset touches."""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Sequence

import torch
from tensordict import TensorDictBase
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


def cast_buffer(module: torch.nn.Module, name: str, dtype: torch.dtype, device: torch.device) -> torch.Tensor:
    """``module.<name>.to(dtype, device)``, cached until the buffer changes (in place or reassigned).

    The transforms keep their constants in float64 buffers (exact in ``state_dict``) and compute in the data's
    dtype; casting them at every step costs a tensor operation each.
    """
    buffer = getattr(module, name)
    version = _version(buffer)
    cache = module.__dict__.setdefault("_cast_cache", {})
    hit = cache.get(name)
    if version is not None and hit is not None and hit[0] is buffer and hit[1:3] == (version, (dtype, device)):
        return hit[3]
    value = buffer.to(dtype=dtype, device=device)
    if version is not None:
        cache[name] = (buffer, version, (dtype, device), value)
    return value


def _version(x: torch.Tensor) -> int | None:
    """The in-place version counter of ``x``; None where there is none to trust (inference tensors, compiling)."""
    if torch.compiler.is_compiling() or x.is_inference():
        return None
    return x._version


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
        gen = self._own_generator
        if gen is None:
            # the base env's generator, looked up again only when the transform changes env
            container = self.__dict__.get("_container")
            cached = self.__dict__.get("_env_generator_of")
            if cached is None or cached[0] is not container:
                cached = self._env_generator_of = (container, env_generator(self))  # type: ignore[arg-type]
            gen = cached[1]
        if gen is not None and gen.device.type != device.type:
            raise ValueError(
                f"{type(self).__name__}: its generator is on {gen.device} but the data is on {device}; "
                "pass a generator on the env's device"
            )
        return gen


def partial_reset_rows(tensordict: TensorDictBase | None) -> torch.Tensor | None:
    """Flat batch indices of the rows a partial reset touches (``"_reset"`` in ``tensordict``), or None when every
    row is reset (no ``"_reset"`` entry, or all of it True)."""
    reset = None if tensordict is None else tensordict.get("_reset", None)
    if reset is None:
        return None
    # the reset transforms each ask for the rows of the same "_reset" tensor: computed once per reset
    # (cached on the tensor object and its in-place version counter)
    version = _version(reset)
    cached = _RESET_ROWS.get("last")
    if version is not None and cached is not None and cached[0] is reset and cached[1] == version:
        return cached[2]
    n = tensordict.batch_size.numel()
    rows = reset.reshape(n, -1).any(-1).nonzero().squeeze(1)
    rows = None if rows.numel() == n else rows
    if version is not None:
        _RESET_ROWS["last"] = (reset, version, rows)
    return rows


_RESET_ROWS: dict[str, tuple[torch.Tensor, int, torch.Tensor | None]] = {}


def apply_to_rows(
    fn: Callable[[torch.Tensor], torch.Tensor], x: torch.Tensor, rows: torch.Tensor | None
) -> torch.Tensor:
    """``fn(x)`` for a row-wise ``fn`` computed on the given flat batch ``rows`` of ``x`` [..., D] only (all rows
    when None).

    The other rows of the result are 0: placeholders. At a partial reset torchrl keeps only the reset rows of
    the reset tensordict (it merges them into the running data with ``where``), so a reset transform need not
    encode the states it draws for the other rows; at batch 4096 about 20 rows are reset per step.
    """
    if rows is None:
        return fn(x)
    flat = x.reshape(-1, x.shape[-1])
    part = fn(flat.index_select(0, rows))
    out = part.new_zeros((flat.shape[0], part.shape[-1]))
    out.index_copy_(0, rows, part)
    return out.reshape(*x.shape[:-1], part.shape[-1])
