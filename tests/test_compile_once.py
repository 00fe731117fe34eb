"""``compile_once``: one torch.compile per pure function and process."""

import torch

from areapo_torchrl.compile_once import compile_once
from areapo_torchrl.envs.double_pendulum import _advance_columns
from areapo_torchrl.transforms.disturbance_reset import burst_step


def _affine(x: torch.Tensor, scale: float) -> torch.Tensor:
    return scale * x + 1.0


def test_each_function_is_compiled_once_and_shared_by_all_callers():
    assert compile_once(burst_step) is compile_once(burst_step)
    assert compile_once(_advance_columns) is compile_once(_advance_columns)
    assert compile_once(burst_step) is not compile_once(_advance_columns)


def test_the_compiled_function_computes_what_the_function_does():
    x = torch.linspace(-1.0, 1.0, 7)
    torch.testing.assert_close(compile_once(_affine)(x, 3.0), _affine(x, 3.0))
