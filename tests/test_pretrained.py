"""The shipped policies, ``pretrained:<robot>`` (``areapo_torchrl/pretrained/<robot>.pt``).

A shipped file must load with ``torch.load(weights_only=True)`` and hold a valid policy bundle under ``"policy"``,
record its training and its scores, and reproduce those scores on the official protocol (seeds 0 and 1, 60 s,
official schedule), far above what no control gets (the zero controller scores a few hundredths,
tests/test_evaluation_rollout.py). Until a robot's policy is shipped its tests skip.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from areapo_torchrl.checkpoint import validate_policy_bundle
from areapo_torchrl.evaluation import available_pretrained, controllers, evaluate
from areapo_torchrl.robots import AI_OLYMPICS_ROBOTS

SEEDS = [0, 1]
MIN_SCORE = 0.5  # mean RealAI score a shipped policy must exceed (released v3 on these seeds: ≈ 0.64 / 0.76)
RECORDED_SCORE_TOLERANCE = 0.05  # per seed: a batch of 2 trials rounds differently from the batch of 10 recorded


def _pretrained_file(robot: str) -> Path:
    return controllers.PRETRAINED_DIR / f"{robot}.pt"


def _require_shipped(robot: str) -> None:
    if robot not in available_pretrained():
        pytest.skip(f"no pretrained:{robot} policy is shipped yet ({_pretrained_file(robot)} is absent)")


@pytest.mark.parametrize("robot", AI_OLYMPICS_ROBOTS)
def test_shipped_file_is_a_weights_only_policy_bundle(robot):
    _require_shipped(robot)
    path = _pretrained_file(robot)
    data = torch.load(path, map_location="cpu", weights_only=True)
    assert isinstance(data, dict) and "policy" in data, f"{path}: expected a dict with key 'policy'"
    bundle = validate_policy_bundle(data["policy"], source=str(path))
    assert bundle["robot"] == robot


@pytest.mark.parametrize("robot", AI_OLYMPICS_ROBOTS)
def test_shipped_file_records_its_training_and_reproducible_scores(robot):
    """The README's figures come from the file's own record (recipes/export_policy.py); seeds 0-1 reproduce them,
    and their mean is a working swing-up's."""
    _require_shipped(robot)
    shipped = torch.load(_pretrained_file(robot), map_location="cpu", weights_only=True)
    assert shipped["training"]["frames"] > 0 and shipped["training"]["config"]["robot"]["name"] == robot
    record = shipped["evaluation"]
    assert record["schedule"] == "official" and record["seeds"][: len(SEEDS)] == SEEDS
    recorded = dict(zip(record["seeds"], record["scores"]))
    scores = [float(s) for s in evaluate(str(_pretrained_file(robot)), robot, seeds=SEEDS).score]
    for seed, score in zip(SEEDS, scores):
        assert score == pytest.approx(recorded[seed], abs=RECORDED_SCORE_TOLERANCE), f"seed {seed}"
    assert sum(scores) / len(scores) > MIN_SCORE, f"pretrained:{robot}: {scores}"


# ---------------------------------------------------------------- hardware stage: pretrained:<robot>-hardware
HARDWARE_LIMITS = {"acrobot": [0.5, 6.0], "pendubot": [6.0, 0.5]}


@pytest.mark.parametrize(
    ("robot", "name"),
    [("acrobot", "acrobot-hardware"), ("pendubot", "pendubot-hardware"), ("acrobot", "acrobot-hardware-randomized")],
)
def test_shipped_hardware_policy_drives_both_joints_and_reproduces_its_hardware_scores(robot, name):
    """``pretrained:<robot>-hardware`` (and ``pretrained:acrobot-hardware-randomized``): a two-output bundle (the
    passive joint's motor up to 0.5 N m) trained on the hardware plant; its file records the hardware-protocol scores
    of seeds 0-9, and seeds 0-1 reproduce them."""
    if name not in available_pretrained():
        pytest.skip(f"no pretrained:{name} policy is shipped yet")
    shipped = torch.load(controllers.PRETRAINED_DIR / f"{name}.pt", map_location="cpu", weights_only=True)
    bundle = validate_policy_bundle(shipped["policy"], source=name)
    assert bundle["robot"] == robot and list(bundle["torque_limits"]) == HARDWARE_LIMITS[robot]
    config = shipped["training"]["config"]
    assert config["env"]["name"] == "hardware2025" and config["eval"]["protocol"] == "hardware_2025"
    record = shipped["evaluation"]
    assert record["protocol"] == "hardware_2025" and record["seeds"] == list(range(10))
    scores = evaluate(f"pretrained:{name}", robot, seeds=SEEDS, protocol="hardware_2025").score
    for seed, score in zip(SEEDS, scores):
        assert float(score) == pytest.approx(record["scores"][seed], abs=RECORDED_SCORE_TOLERANCE), f"seed {seed}"
    assert float(scores.mean()) > MIN_SCORE  # the simulation-stage policies score 0.08 / 0.17 on this protocol
