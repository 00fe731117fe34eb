"""``algo.target_kl``: SB3's approx-KL early stop of an iteration's epochs (areapo_torchrl.training.kl_early_stop)."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from test_train import TINY, _state, _without_timing, compose_config

from areapo_torchrl.training.builders import make_replay_buffer
from areapo_torchrl.training.config_validation import ConfigError, validate_config
from areapo_torchrl.training.kl_early_stop import KL_STOP_FACTOR, KLEarlyStop
from areapo_torchrl.training.loop import train


def _losses(kl: float) -> TensorDict:
    return TensorDict(kl_approx=torch.tensor(kl), batch_size=[])


def test_the_threshold_is_sb3s_one_and_a_half_target_kl():
    stop = KLEarlyStop(0.02)
    assert KL_STOP_FACTOR == 1.5 and stop.threshold == pytest.approx(0.03)
    assert not stop.exceeded(_losses(0.03)) and stop.exceeded(_losses(0.0301))


def test_no_target_kl_never_stops_and_reads_nothing():
    stop = KLEarlyStop(None)
    assert stop.threshold is None
    assert not stop.exceeded(TensorDict(batch_size=[]))  # no kl_approx needed: nothing is synced


@pytest.mark.parametrize("bad", [0.0, -0.01])
def test_a_target_kl_that_is_not_positive_is_refused(bad):
    with pytest.raises(ValueError, match=rf"target_kl must be null or a number > 0, got {bad!r}"):
        KLEarlyStop(bad)
    with pytest.raises(ConfigError, match=r"(?m)^  algo\.target_kl: must be null or a number > 0"):
        validate_config(compose_config([f"algo.target_kl={bad}"]))


def test_after_an_early_stop_the_next_batch_starts_a_fresh_epoch():
    """The loop empties the buffer on a stop: the next batch's first epoch covers all of its frames once."""
    buffer = make_replay_buffer(compose_config([]))
    buffer.extend(TensorDict(frame=torch.arange(8192), batch_size=[8192]))
    next(iter(buffer))  # a stop after the first minibatch
    buffer.empty()
    buffer.extend(TensorDict(frame=torch.arange(8192) + 10_000, batch_size=[8192]))
    epoch = torch.cat([m["frame"] for m in buffer])
    assert torch.equal(epoch.sort().values, torch.arange(8192) + 10_000)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("kl_runs")
    return {
        name: train(compose_config([*TINY, *overrides]), run_dir=root / name)
        for name, overrides in {
            "off": [],
            "loose": ["algo.target_kl=1000.0"],  # never reached
            "tight": ["algo.target_kl=1e-9"],  # reached at the second minibatch of every batch
        }.items()
    }


def test_a_target_kl_that_is_never_reached_is_the_same_run_bit_for_bit(runs):
    off, loose = runs["off"], runs["loose"]
    assert _without_timing(off.history) == _without_timing(loose.history)
    a, b = _state(off.last_checkpoint), _state(loose.last_checkpoint)
    for part in ("actor", "critic"):
        assert all(torch.equal(a[part][k], b[part][k]) for k in a[part])
    assert {h["train/kl_early_stop"] for h in off.history} == {0.0}
    assert {h["train/updates"] for h in off.history} == {2 * 4}  # epochs 2 × (256 frames / minibatch 64)


def test_a_reached_target_kl_stops_the_epochs_before_the_step(runs):
    """The first minibatch of a batch has ratio 1 (KL 0) and steps; the second sees the moved policy and stops."""
    tight = runs["tight"]
    assert [h["train/kl_early_stop"] for h in tight.history] == [1.0] * 4
    assert [h["train/updates"] for h in tight.history] == [1.0] * 4
    assert all(h["train/kl_approx"] == 0.0 for h in tight.history)  # the means are over the steps taken
    off = _state(runs["off"].last_checkpoint)["actor"]
    assert not all(torch.equal(off[k], v) for k, v in _state(tight.last_checkpoint)["actor"].items())
