"""Training with ``eval.protocol=hardware_2025``: the periodic evaluation runs the hardware protocol on a policy
bundle that carries the env's per-joint torque limits and velocity scaling, and best.pt is chosen by it."""

from __future__ import annotations

from pathlib import Path

import pytest
import shipped_forced_reset
import torch
from hydra import compose, initialize_config_dir

from areapo_torchrl.checkpoint import load_checkpoint
from areapo_torchrl.evaluation import PolicyController, evaluate, load_controller
from areapo_torchrl.evaluation.evaluation_log import read_evaluation_log
from areapo_torchrl.training.evaluation import RealAIEvaluator, make_evaluator
from areapo_torchrl.training.loop import train

PROJECT_ROOT = Path(__file__).resolve().parents[1]
CONFIG_DIR = PROJECT_ROOT / "configs"
HARDWARE_EVAL = ["eval.kind=realai", "eval.protocol=hardware_2025", "eval.seeds=[0,1]", "eval.duration=2.0"]
TINY = [
    "+experiment=smoke",
    "logger=none",
    "progress_bar=false",
    "algo.num_envs=8",
    "algo.rollout_steps=32",
    "algo.minibatch_size=64",
    "algo.total_frames=512",
    "eval.interval_frames=256",
    "checkpoint.interval_frames=0",
]


def _config(overrides):
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        return compose("train", overrides=overrides)


def _hardware_env_available() -> bool:
    return (CONFIG_DIR / "env" / "hardware2025.yaml").is_file()


@pytest.mark.parametrize(
    ("env", "robot", "torque_limits", "max_velocity", "action_dim"),
    [("hardware2025", "acrobot", [0.5, 6.0], 20.0, 2), ("icra2025", "pendubot", [6.0, 0.0], 30.0, 1)],
)
def test_smoke_training_keeps_the_best_checkpoint_by_the_hardware_protocol(
    tmp_path, env, robot, torque_limits, max_velocity, action_dim
):
    if env == "hardware2025" and not _hardware_env_available():
        pytest.skip("configs/env/hardware2025.yaml is not there yet")
    cfg = _config([*TINY, *HARDWARE_EVAL, f"env={env}", f"robot={robot}"])
    evaluator = make_evaluator(cfg)
    assert isinstance(evaluator, RealAIEvaluator) and evaluator.kwargs["protocol"] == "hardware_2025"
    result = train(cfg, run_dir=tmp_path / "run")
    rows = read_evaluation_log(tmp_path / "run")
    assert [r["frames"] for r in rows] == [256, 512]
    best = load_checkpoint(result.best_checkpoint)
    bundle = best["policy"]
    assert bundle["torque_limits"] == torque_limits and bundle["max_velocity"] == max_velocity
    assert bundle["network"]["action_dim"] == action_dim
    controller = load_controller(str(result.best_checkpoint), robot)
    assert isinstance(controller, PolicyController) and controller.torque_limits.tolist() == torque_limits
    # best.pt's recorded score is the hardware protocol's score of its own bundle
    again = evaluate(bundle, robot, [0, 1], protocol="hardware_2025", duration=2.0)
    assert best["best_score"] == max(r["score"] for r in rows) == pytest.approx(again.mean_score, abs=1e-12)


def test_the_training_evaluator_runs_a_two_output_policy_under_the_hardware_protocol(reference_dir):
    """The authors' hardware weights through the training loop's evaluator: the hardware protocol's score, not the
    simulation protocol's (10 s of seed 0)."""
    weights = reference_dir / "policies" / "ar_eapo_v3hw_acrobot.npz"
    bundle = load_controller(str(weights), "acrobot").to_bundle()
    overrides = [*TINY, "eval.kind=realai", "eval.seeds=[0]", "eval.duration=10.0", "robot=acrobot"]
    scores = {
        protocol: make_evaluator(_config([*overrides, f"eval.protocol={protocol}"]))(bundle, None)["score"]
        for protocol in ("hardware_2025", "sim_2025")
    }
    expected = evaluate(str(weights), "acrobot", [0], protocol="hardware_2025", duration=10.0).mean_score
    assert scores["hardware_2025"] == pytest.approx(expected, abs=1e-12) and expected > 0.1
    assert scores["sim_2025"] != scores["hardware_2025"]
    assert torch.isfinite(torch.tensor(list(scores.values()))).all()


def test_the_training_evaluator_counts_the_resets_a_limit_forced():
    """The shipped acrobot passes the position limit once (``shipped_forced_reset``: the seed and when):
    the training evaluator logs it per trial beside the score, and the simulation protocol has no such limit."""
    bundle = load_controller("pretrained:acrobot-hardware", "acrobot").to_bundle()
    overrides = [*TINY, "eval.kind=realai", f"eval.seeds=[{shipped_forced_reset.SEED}]", "robot=acrobot",
                 f"eval.duration={shipped_forced_reset.DURATION}"]
    hardware = make_evaluator(_config([*overrides, "eval.protocol=hardware_2025"]))(bundle, None)
    simulation = make_evaluator(_config([*overrides, "eval.protocol=sim_2025"]))(bundle, None)
    assert (hardware["forced_position"], hardware["forced_velocity"]) == (1.0, 0.0)
    assert (simulation["forced_position"], simulation["forced_velocity"]) == (0.0, 0.0)
