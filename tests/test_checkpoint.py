"""Checkpoint files: atomic writes, clear load errors, the policy bundle, RNG state round trips."""

from __future__ import annotations

import os
import pickle
import random
import stat

import numpy as np
import pytest
import torch

from areapo_torchrl.checkpoint import (
    CHECKPOINT_FORMAT_VERSION,
    CHECKPOINT_KEYS,
    CHECKPOINT_KIND,
    POLICY_BUNDLE_KEYS,
    PRETRAINED_KIND,
    CheckpointError,
    atomic_torch_save,
    capture_global_rng_state,
    export_policy,
    load_checkpoint,
    make_policy_bundle,
    restore_global_rng_state,
    save_checkpoint,
    validate_policy_bundle,
)
from areapo_torchrl.modules.networks import PolicyNetwork


def _bundle(seed: int = 0) -> dict:
    torch.manual_seed(seed)
    net = PolicyNetwork(4, hidden_sizes=(8, 8))
    stats = {
        "mean": torch.randn(4, dtype=torch.float64),
        "var": torch.rand(4, dtype=torch.float64) + 0.5,
        "count": 123.0,
        "eps": 1e-8,
        "clip": 10.0,
    }
    return make_policy_bundle(
        net, robot="pendubot", encoding="realaigym", max_velocity=30.0, max_torque=6.0, obs_norm=stats
    )


def _checkpoint_state(**changes) -> dict:
    state = {key: None for key in CHECKPOINT_KEYS}
    state.update(
        format_version=CHECKPOINT_FORMAT_VERSION,
        kind=CHECKPOINT_KIND,
        frames=8192,
        iteration=1,
        config={"seed": 0},
        actor={"w": torch.randn(3)},
        policy=_bundle(),
    )
    state.update(changes)
    return state


def test_save_then_load_round_trips_and_leaves_no_temp_file(tmp_path):
    state = _checkpoint_state()
    path = save_checkpoint(state, tmp_path / "ckpt" / "last.pt")
    assert [p.name for p in path.parent.iterdir()] == ["last.pt"]
    loaded = load_checkpoint(path)
    assert torch.equal(loaded["actor"]["w"], state["actor"]["w"])
    assert loaded["frames"] == 8192
    # the bundle survives a weights-only load unchanged and rebuilds the network
    net = PolicyNetwork(**loaded["policy"]["network"])
    net.load_state_dict(loaded["policy"]["state_dict"])
    assert torch.equal(loaded["policy"]["obs_norm"]["mean"], state["policy"]["obs_norm"]["mean"])


def test_failed_write_keeps_the_previous_file(tmp_path):
    path = atomic_torch_save({"a": torch.ones(2)}, tmp_path / "x.pt")
    with pytest.raises((AttributeError, TypeError, pickle.PicklingError)):  # a lambda cannot be pickled
        atomic_torch_save({"a": lambda: None}, path)
    assert torch.equal(torch.load(path, weights_only=True)["a"], torch.ones(2))
    assert [p.name for p in tmp_path.iterdir()] == ["x.pt"]


@pytest.mark.parametrize("umask", [0o022, 0o077])
def test_saved_files_get_the_permissions_of_a_plain_write(tmp_path, umask):
    old = os.umask(umask)
    try:
        path = atomic_torch_save({"a": torch.ones(2)}, tmp_path / "x.pt")
        plain = tmp_path / "plain"
        plain.write_bytes(b"")
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == stat.S_IMODE(plain.stat().st_mode) == 0o666 & ~umask
    assert os.umask(old) == old  # the umask is left as it was


def test_missing_file_names_the_path(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"nope\.pt"):
        load_checkpoint(tmp_path / "nope.pt")


def test_a_file_that_is_not_a_checkpoint_is_a_clear_error(tmp_path):
    path = tmp_path / "notes.pt"
    path.write_text("this is not a torch file")
    with pytest.raises(CheckpointError, match=r"notes\.pt.*not a readable torch checkpoint"):
        load_checkpoint(path)


def test_truncated_checkpoint_is_a_clear_error(tmp_path):
    path = save_checkpoint(_checkpoint_state(), tmp_path / "last.pt")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match=r"last\.pt.*corrupt, truncated"):
        load_checkpoint(path)


def test_missing_keys_are_listed(tmp_path):
    state = _checkpoint_state()
    del state["optimizer"], state["rng"]
    path = atomic_torch_save(state, tmp_path / "old.pt")  # bypasses save_checkpoint's own check
    with pytest.raises(CheckpointError, match=r"old.pt: checkpoint is missing keys \['optimizer', 'rng'\]"):
        load_checkpoint(path)
    with pytest.raises(CheckpointError, match="missing keys"):
        save_checkpoint(state, tmp_path / "refused.pt")
    assert not (tmp_path / "refused.pt").exists()


def test_incompatible_format_version_is_named(tmp_path):
    path = atomic_torch_save(_checkpoint_state(format_version=CHECKPOINT_FORMAT_VERSION + 1), tmp_path / "new.pt")
    with pytest.raises(CheckpointError, match=f"format_version {CHECKPOINT_FORMAT_VERSION + 1} is incompatible"):
        load_checkpoint(path)


def test_a_policy_only_file_cannot_resume(tmp_path):
    path = atomic_torch_save({"policy": _bundle()}, tmp_path / "pendubot.pt")
    with pytest.raises(CheckpointError, match=r"not an areapo_torchrl training checkpoint.*policy bundle"):
        load_checkpoint(path)


def test_exported_policy_file_keeps_the_bundle_and_the_training_record_only(tmp_path):
    state = _checkpoint_state(wall_time_s=12.5, best_score=0.7)
    checkpoint = save_checkpoint(state, tmp_path / "run" / "best.pt")
    evaluation = {"seeds": [0, 1], "scores": [0.5, 0.7], "mean_score": 0.6, "std_score": 0.1}
    path = export_policy(checkpoint, tmp_path / "pendubot.pt", robot="pendubot", evaluation=evaluation)
    shipped = torch.load(path, weights_only=True)
    assert set(shipped) == {"format_version", "kind", "policy", "training", "evaluation"}
    assert shipped["kind"] == PRETRAINED_KIND and shipped["evaluation"] == evaluation
    assert shipped["training"] == {
        "frames": 8192,
        "iteration": 1,
        "wall_time_s": 12.5,
        "best_score": 0.7,
        "config": {"seed": 0},
        "started_from": [],  # a checkpoint written before the lineage record: a run from scratch
    }
    torch.testing.assert_close(shipped["policy"]["state_dict"], state["policy"]["state_dict"])
    assert "actor" not in shipped and "optimizer" not in shipped
    assert list(tmp_path.glob(".*.tmp")) == []


def test_export_refuses_another_robot_and_non_checkpoints(tmp_path):
    checkpoint = save_checkpoint(_checkpoint_state(), tmp_path / "best.pt")
    with pytest.raises(CheckpointError, match=r"best.pt holds a pendubot policy, not a acrobot one"):
        export_policy(checkpoint, tmp_path / "acrobot.pt", robot="acrobot")
    with pytest.raises(CheckpointError, match=r"not an areapo_torchrl training checkpoint \(kind None\)"):
        export_policy({"policy": _bundle()}, tmp_path / "x.pt")
    assert not (tmp_path / "acrobot.pt").exists() and not (tmp_path / "x.pt").exists()


def test_policy_bundle_has_the_documented_keys_and_copies_tensors():
    torch.manual_seed(0)
    net = PolicyNetwork(4, hidden_sizes=(8, 8))
    bundle = make_policy_bundle(net, robot="acrobot", encoding="trig", max_velocity=20.0, max_torque=6.0, obs_norm=None)
    assert set(bundle) == set(POLICY_BUNDLE_KEYS) | {"torque_limits"}
    with torch.no_grad():
        net.mean.weight.add_(1.0)  # training goes on: the bundle must not change
    assert not torch.equal(bundle["state_dict"]["mean.weight"], net.mean.weight)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"format_version": 2}, "format_version 2 is not supported"),
        ({"robot": "cartpole"}, "robot must be one of"),
        ({"obs_norm": {"mean": torch.zeros(4)}}, "obs_norm is missing keys"),
    ],
)
def test_bad_policy_bundles_are_rejected(change, message):
    with pytest.raises(CheckpointError, match=message):
        validate_policy_bundle({**_bundle(), **change})
    bundle = _bundle()
    del bundle["network"]
    with pytest.raises(CheckpointError, match=r"missing keys \['network'\]"):
        validate_policy_bundle(bundle)


def test_global_rng_states_round_trip_through_a_weights_only_file(tmp_path):
    torch.manual_seed(3)
    np.random.seed(3)  # noqa: NPY002 (the legacy global RNG is what a checkpoint saves)
    random.seed(3)
    path = atomic_torch_save(capture_global_rng_state(), tmp_path / "rng.pt")
    expected = (
        torch.rand(3),
        np.random.rand(3),  # noqa: NPY002
        [random.random() for _ in range(3)],
    )
    restore_global_rng_state(torch.load(path, weights_only=True))
    got = (
        torch.rand(3),
        np.random.rand(3),  # noqa: NPY002
        [random.random() for _ in range(3)],
    )
    assert torch.equal(expected[0], got[0])
    np.testing.assert_array_equal(expected[1], got[1])
    assert expected[2] == got[2]
