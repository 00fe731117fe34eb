"""The training env's transforms give bit-for-bit the results of the reference code (commit 2aac0df).

``tests/data/transforms_reference.pt`` holds fixed-seed rollouts of ``make_training_env`` recorded by
``tests/data/make_transforms_reference.py`` with the code of commit 2aac0df (before the transforms were made
faster); the same rollouts with today's code must match every entry exactly (values, dtypes, shapes and key set),
and so must the running normaliser's statistics.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
import torch
from torchrl.envs.utils import check_env_specs

DATA = Path(__file__).parent / "data"
EPS64 = torch.finfo(torch.float64).eps
FLOAT64_ULPS = 16  # float64 tolerance, in units of eps (relative, and absolute for values near 0)


def _load_recorder():
    spec = importlib.util.spec_from_file_location("make_transforms_reference", DATA / "make_transforms_reference.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


recorder = _load_recorder()


@pytest.fixture(scope="module")
def reference() -> dict[str, dict[str, torch.Tensor]]:
    return torch.load(DATA / "transforms_reference.pt", weights_only=True)


def test_reference_has_every_scenario(reference):
    assert sorted(reference) == sorted(recorder.SCENARIOS)


@pytest.mark.parametrize("name", sorted(recorder.SCENARIOS))
def test_rollout_is_bit_identical_to_the_reference(reference, name):
    """Every entry exactly, except that a float64 entry may differ by a few ulps: ATen's float64 ``sin``/``cos``
    kernels give different last bits on different CPUs for some inputs, and the CPU capability does not tell which
    (seen on an AVX2 AMD EPYC and on an AVX-512 Zen 5 EPYC, against the AVX-512 recording machine: at most 1.5e-15
    relative). float32 entries and the integer and boolean ones must match exactly on every CPU."""
    torch.set_num_threads(1)
    got, want = recorder.rollout(recorder.SCENARIOS[name]), reference[name]
    assert sorted(got) == sorted(want)
    for key, expected in want.items():
        value = got[key]
        assert value.dtype == expected.dtype and value.shape == expected.shape, key
        if torch.equal(value, expected):
            continue
        diff = (value != expected).nonzero()
        where = f"{name}: {key!r} differs from the reference at {len(diff)} entries, first {diff[0]}"
        if value.dtype != torch.float64:
            raise AssertionError(where)
        torch.testing.assert_close(value, expected, rtol=FLOAT64_ULPS * EPS64, atol=FLOAT64_ULPS * EPS64, msg=where)


@pytest.mark.parametrize("name", ["acrobot_trig", "pendubot_realaigym", "double_pendulum_trig_iros"])
def test_scenario_env_specs(name):
    from areapo_torchrl.envs import make_training_env

    options = dict(recorder.SCENARIOS[name])
    check_env_specs(make_training_env(options.pop("robot"), recorder.BATCH, seed=0, **options))
