"""One ``torch.compile`` of a pure function per process, shared by every env and transform that runs it."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, TypeVar, cast

import torch

FunctionT = TypeVar("FunctionT", bound=Callable[..., Any])


def compile_once(function: FunctionT) -> FunctionT:
    """``torch.compile(function)``, built on the first call for ``function`` and returned from then on.

    One compiled object serves all callers, so dynamo's cache is shared: it specialises the function per value of
    its non-tensor arguments (plant, gains, dt, integrator) and per dtype, and compiles a shape-generic kernel after
    the second batch shape it sees. Compilation itself is lazy: nothing is traced until the result is called.
    """
    return cast(FunctionT, _compile(function))


@functools.cache
def _compile(function: Callable[..., Any]) -> Callable[..., Any]:
    return torch.compile(function)
