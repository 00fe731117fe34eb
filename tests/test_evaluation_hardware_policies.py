"""Two-output policies: the authors' hardware-stage weights, per-joint torque limits in bundles, bad policy files."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
import shipped_forced_reset
import torch
from released_policy_reference import numpy_released_policy, random_states

from areapo_torchrl.checkpoint import CheckpointError, export_policy, make_policy_bundle, validate_policy_bundle
from areapo_torchrl.evaluation import PolicyController, evaluate, load_controller
from areapo_torchrl.modules.networks import PolicyNetwork

# hardware_2025, official schedules, batch of seeds [0, 1], 60 s (measured with this repository; the 10-seed means,
# 0.5704 acrobot and 0.6995 pendubot, are in docs/hardware_stage.md)
HARDWARE_SCORES = {"acrobot": (0.5424, 0.5566), "pendubot": (0.6807, 0.7069)}
SCORE_TOLERANCE = 0.005  # per seed; the figures are 4-digit roundings of uptime / 60 at dt = 0.002


def _hardware_weights(reference_dir, robot):
    return reference_dir / "policies" / f"ar_eapo_v3hw_{robot}.npz"


@pytest.mark.parametrize(("robot", "limits", "vmax"), [("acrobot", [0.5, 6.0], 20.0), ("pendubot", [6.0, 0.5], 25.0)])
def test_hardware_weights_are_the_reference_controller(reference_dir, robot, limits, vmax):
    path = _hardware_weights(reference_dir, robot)
    controller = load_controller(str(path), robot)
    assert isinstance(controller, PolicyController)
    assert controller.action_dim == 2 and controller.torque_limits.tolist() == limits
    assert controller.max_velocity == vmax and controller.max_torque == 6.0
    states = random_states(512)
    torque = controller(states).detach()
    np.testing.assert_allclose(torque.numpy(), numpy_released_policy(path, states.numpy()), rtol=0, atol=1e-5)
    passive = limits.index(0.5)
    assert 0 < torque[:, passive].abs().max() <= 0.5  # the passive joint's motor gets a small torque
    with pytest.raises(ValueError, match=f"a {robot} policy"):
        load_controller(str(path), "pendubot" if robot == "acrobot" else "acrobot")


@pytest.mark.parametrize("robot", ["acrobot", "pendubot"])
def test_hardware_weights_score_under_the_hardware_protocol(reference_dir, robot):
    result = evaluate(str(_hardware_weights(reference_dir, robot)), robot, [0, 1], protocol="hardware_2025")
    assert result.all_finite
    assert result.score.tolist() == pytest.approx(HARDWARE_SCORES[robot], abs=SCORE_TOLERANCE)


def test_the_position_limit_forces_a_reset_of_the_shipped_acrobot():
    seeds, duration = [shipped_forced_reset.SEED], shipped_forced_reset.DURATION
    result = evaluate("pretrained:acrobot-hardware", "acrobot", seeds, protocol="hardware_2025", duration=duration)
    assert result.forced_resets.tolist() == [[1, 0]]
    assert result.trials()[0]["forced_resets"] == {"position": 1, "velocity": 0}
    assert result.to_dict()["forced_resets"] == {"position": 1, "velocity": 0}
    (*scheduled, (forced_start, forced_end)) = result.reset_intervals[0]
    assert len(scheduled) == shipped_forced_reset.SCHEDULED_BEFORE and forced_end == math.inf
    assert forced_start == pytest.approx(shipped_forced_reset.FORCED_AT)
    assert result.schedule.trial(0)["reset_times"][len(scheduled)] > duration  # the next scheduled reset was not due
    assert "forced resets: 1 position" in result.table()
    simulation = evaluate("pretrained:acrobot-hardware", "acrobot", seeds, duration=duration)
    assert simulation.forced_resets.tolist() == [[0, 0]]


def test_two_output_bundle_round_trip(reference_dir, tmp_path):
    controller = load_controller(str(_hardware_weights(reference_dir, "pendubot")), "pendubot")
    bundle = controller.to_bundle()
    assert bundle["torque_limits"] == [6.0, 0.5] and bundle["max_torque"] == 6.0 and bundle["max_velocity"] == 25.0
    assert bundle["network"]["action_dim"] == 2 and bundle["state_dict"]["mean.weight"].shape == (2, 256)
    states = random_states(128, seed=2)
    expected = controller(states)
    path = tmp_path / "hw.pt"
    torch.save({"policy": bundle}, path)  # what a checkpoint / shipped file holds
    restored = load_controller(str(path), "pendubot")
    assert restored.torque_limits.tolist() == [6.0, 0.5] and restored.max_velocity == 25.0
    torch.testing.assert_close(restored(states), expected, rtol=0, atol=0)
    loaded = torch.load(path, weights_only=True)["policy"]
    assert validate_policy_bundle(loaded)["torque_limits"] == [6.0, 0.5]


def test_a_training_style_two_action_bundle():
    """What training/state.py writes for an env with one action per joint: τ = [0.5, 6]·tanh(μ) for the acrobot."""
    torch.manual_seed(0)
    network = PolicyNetwork(6, 2, (16, 16))
    bundle = make_policy_bundle(
        network, robot="acrobot", encoding="trig", max_velocity=20.0, torque_limits=[0.5, 6.0], obs_norm=None
    )
    assert bundle["max_torque"] == 6.0
    controller = load_controller(bundle, "acrobot")
    states = random_states(64)
    obs = controller.observation(states).float()
    expected = network.deterministic_action(obs).double() * torch.tensor([0.5, 6.0], dtype=torch.float64)
    torch.testing.assert_close(controller(states), expected)
    # a one-output bundle stays valid: [0, max_torque] on the actuated joint
    kwargs = {"robot": "acrobot", "encoding": "trig", "max_velocity": 30.0, "obs_norm": None}
    one = make_policy_bundle(PolicyNetwork(6, 1, (16, 16)), max_torque=6.0, **kwargs)
    assert one["torque_limits"] == [0.0, 6.0]
    assert load_controller(one, "acrobot")(states)[:, 0].abs().max() == 0


def test_bundles_without_torque_limits_still_load():
    """Bundles written before per-joint limits (the shipped pretrained files among them) have one output."""
    network = PolicyNetwork(4, 1, (8, 8))
    old = PolicyController(network, "pendubot").to_bundle()
    del old["torque_limits"]
    controller = load_controller(old, "pendubot")
    assert controller.torque_limits.tolist() == [6.0, 0.0]
    two = PolicyController(PolicyNetwork(4, 2, (8, 8)), "pendubot", torque_limits=[6.0, 0.5]).to_bundle()
    del two["torque_limits"]
    with pytest.raises(CheckpointError, match="needs 'torque_limits'"):
        validate_policy_bundle(two)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"torque_limits": [6.0]}, "torque_limits must be 2 finite numbers"),
        ({"torque_limits": [-1.0, 6.0]}, "torque_limits must be 2 finite numbers"),
        ({"torque_limits": [0.5, 5.0]}, r"max_torque 6.0 is not max\(torque_limits\)"),
        ({"torque_limits": "six"}, "torque_limits must be 2 numbers"),
    ],
)
def test_bad_torque_limits_are_rejected(change, message):
    bundle = PolicyController(PolicyNetwork(4, 2, (8, 8)), "acrobot", torque_limits=[0.5, 6.0]).to_bundle()
    with pytest.raises(CheckpointError, match=message):
        validate_policy_bundle({**bundle, **change})


def test_bad_torque_limits_for_a_controller():
    with pytest.raises(ValueError, match="a one-output acrobot policy drives joint 2 only"):
        PolicyController(PolicyNetwork(4, 1, (8, 8)), "acrobot", torque_limits=[0.5, 6.0])
    with pytest.raises(ValueError, match="a two-output policy needs torque_limits"):
        PolicyController(PolicyNetwork(4, 2, (8, 8)), "acrobot")
    with pytest.raises(ValueError, match=r"1 output .* or 2 .* got action_dim=3"):
        PolicyController(PolicyNetwork(4, 3, (8, 8)), "acrobot", torque_limits=[1.0, 1.0])


def test_export_keeps_the_torque_limits(tmp_path):
    from areapo_torchrl.checkpoint import CHECKPOINT_KEYS, CHECKPOINT_KIND

    bundle = PolicyController(PolicyNetwork(4, 2, (8, 8)), "acrobot", torque_limits=[0.5, 6.0]).to_bundle()
    state = {key: None for key in CHECKPOINT_KEYS} | {"kind": CHECKPOINT_KIND, "policy": bundle, "format_version": 1}
    path = export_policy(state, tmp_path / "acrobot.pt", robot="acrobot")
    assert load_controller(str(path), "acrobot").torque_limits.tolist() == [0.5, 6.0]


@pytest.mark.parametrize(
    ("name", "content"),
    [
        ("pickled.npz", "pickle"),  # numpy's message was "pickled (object) data"
        ("checkpoint.npz", "torch"),  # a torch checkpoint (a zip archive, but of no arrays) saved as *.npz
        ("notes.npz", b"these are not arrays\n"),
        ("single.npz", "npy"),  # one .npy array, not an archive of named arrays
        ("garbage.pt", b"\x00\x01 not a checkpoint"),
    ],
)
def test_unreadable_policy_files_name_the_file_and_what_is_allowed(tmp_path, name, content):
    path = tmp_path / name
    if content == "pickle":
        path.write_bytes(pickle.dumps({"weights": [1.0, 2.0]}))
    elif content == "torch":
        torch.save({"weights": torch.zeros(3)}, path)
    elif content == "npy":
        with path.open("wb") as f:
            np.save(f, np.zeros(3))
    else:
        path.write_bytes(content)
    with pytest.raises(ValueError, match=str(path)) as error:
        load_controller(str(path), "acrobot")
    assert "policy=<file> must be a released AR-EAPO policy (*.npz" in str(error.value)
    assert "policy bundle under 'policy' (*.pt)" in str(error.value)
