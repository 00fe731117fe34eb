"""The shipped policies, ``pretrained:<robot>`` (``areapo_torchrl/pretrained/<robot>.pt``).

A shipped file must load with ``torch.load(weights_only=True)`` and hold a valid policy bundle under ``"policy"``,
and its policy must clearly beat the zero controller on the official protocol (seeds 0 and 1, 60 s, official
schedule). Until a robot's policy is shipped its tests skip.
"""

from __future__ import annotations

import functools
from pathlib import Path

import pytest
import torch

from areapo_torchrl.checkpoint import validate_policy_bundle
from areapo_torchrl.evaluation import available_pretrained, controllers, evaluate, load_controller
from areapo_torchrl.robots import AI_OLYMPICS_ROBOTS

SEEDS = [0, 1]
MIN_SCORE = 0.5  # mean RealAI score a shipped policy must exceed (released v3 on these seeds: ≈ 0.64 / 0.76)
MIN_MARGIN = 0.3  # ... and the zero controller's by this much (≈ 0.03 on these seeds)
RECORDED_SCORE_TOLERANCE = 0.05  # per seed: a batch of 2 trials rounds differently from the batch of 10 recorded


@functools.cache
def _zero_score(robot: str) -> float:
    return float(evaluate(load_controller("zero", robot), robot, seeds=SEEDS).mean_score)


def _pretrained_file(robot: str) -> Path:
    return controllers.PRETRAINED_DIR / f"{robot}.pt"


def _require_shipped(robot: str) -> None:
    if robot not in available_pretrained():
        pytest.skip(f"no pretrained:{robot} policy is shipped yet ({_pretrained_file(robot)} is absent)")


def _check_file_holds_a_bundle(robot: str) -> None:
    path = _pretrained_file(robot)
    data = torch.load(path, map_location="cpu", weights_only=True)
    assert isinstance(data, dict) and "policy" in data, f"{path}: expected a dict with key 'policy'"
    bundle = validate_policy_bundle(data["policy"], source=str(path))
    assert bundle["robot"] == robot


def _shipped_scores(robot: str) -> list[float]:
    return _scores_of(_pretrained_file(robot), robot)


@functools.cache  # keyed by the file, so the released-v3 stand-in below never sees a shipped file's scores
def _scores_of(path: Path, robot: str) -> list[float]:
    return [float(s) for s in evaluate(str(path), robot, seeds=SEEDS).score]


def _check_beats_the_zero_controller(robot: str) -> None:
    score = sum(_shipped_scores(robot)) / len(SEEDS)
    zero = _zero_score(robot)
    assert score > MIN_SCORE and score > zero + MIN_MARGIN, f"pretrained:{robot}: {score:.3f} (zero: {zero:.3f})"


@pytest.mark.parametrize("robot", AI_OLYMPICS_ROBOTS)
def test_shipped_file_is_a_weights_only_policy_bundle(robot):
    _require_shipped(robot)
    _check_file_holds_a_bundle(robot)


@pytest.mark.parametrize("robot", AI_OLYMPICS_ROBOTS)
def test_shipped_policy_beats_the_zero_controller(robot):
    _require_shipped(robot)
    _check_beats_the_zero_controller(robot)


@pytest.mark.parametrize("robot", AI_OLYMPICS_ROBOTS)
def test_shipped_file_records_its_training_and_reproducible_scores(robot):
    """The README's figures come from the file's own record (recipes/export_policy.py); seeds 0-1 reproduce."""
    _require_shipped(robot)
    shipped = torch.load(_pretrained_file(robot), map_location="cpu", weights_only=True)
    assert shipped["training"]["frames"] > 0 and shipped["training"]["config"]["robot"]["name"] == robot
    record = shipped["evaluation"]
    assert record["schedule"] == "official" and record["seeds"][: len(SEEDS)] == SEEDS
    recorded = dict(zip(record["seeds"], record["scores"]))
    for seed, score in zip(SEEDS, _shipped_scores(robot)):
        assert score == pytest.approx(recorded[seed], abs=RECORDED_SCORE_TOLERANCE), f"seed {seed}"


# ---------------------------------------------------------------- hardware stage: pretrained:<robot>-hardware
HARDWARE_LIMITS = {"acrobot": [0.5, 6.0], "pendubot": [6.0, 0.5]}


@pytest.mark.parametrize(
    ("robot", "name"),
    [("acrobot", "acrobot-hardware"), ("pendubot", "pendubot-hardware"), ("acrobot", "acrobot-hardware-randomized")],
)
def test_shipped_hardware_policy_drives_both_joints_and_reproduces_its_hardware_scores(robot, name):
    """``pretrained:<robot>-hardware`` (and the randomised acrobot fine-tune): a two-output bundle (the passive joint's
    motor up to 0.5 N m) trained on the hardware plant; its file records the hardware-protocol scores of seeds 0-9,
    and seeds 0-1 reproduce them."""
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
