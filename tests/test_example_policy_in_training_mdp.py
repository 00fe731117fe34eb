"""``examples/policy_in_training_mdp.py`` (docs/results.md): the released v3 acrobot in our Table I training MDP."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from areapo_torchrl.evaluation import load_controller

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "policy_in_training_mdp.py"


@pytest.fixture(scope="module")
def example(load_script):
    return load_script(EXAMPLE, "policy_in_training_mdp_example")


def test_released_acrobot_stays_up_in_the_training_mdp_and_its_critic_fits_its_step_and_reward(example, reference_dir):
    """The released v3 acrobot swings up from our σ = 6 resets and spends most steps up (0.63 at full size; zero
    torque: 0.02), and its critic's bias differences follow our dt = 0.01 Table I reward (slope 0.92 at full size),
    not the 5× longer sums of a 0.002 s step (slope ≈ 0.2); its torque is continuous across the encoding's jump at
    q2 = 0. Small sizes: ~5 s on one core."""
    torch.set_num_threads(1)
    path = str(reference_dir / "policies" / "ar_eapo_v3_acrobot.npz")
    controller = load_controller(path, "acrobot")
    env = example.training_mdp("acrobot", num_envs=32)
    result = example.probe(controller, env, steps=300, burn_in=200, stochastic=False)
    assert 0.45 < result.up_fraction < 0.8, result
    assert -0.45 < result.reward_per_step < -0.15, result
    critic = example.load_critic(path, controller.network.obs_dim)
    check = example.critic_check(controller, critic, "acrobot", copies=16, horizon=600)
    assert check.critic[0] == check.simulated[0] == 0.0
    assert 0.7 < check.slope < 1.2, check
    assert example.load_critic("pretrained:acrobot", 6) is None  # shipped policies carry no critic
    # the released policy bridges the encoding's jump at q2 = 0: continuous there, rising with q2 (as LQR's)
    torques = dict(zip(example.SEAM_OFFSETS, example.seam_torques(controller)))
    assert abs(torques[1e-4] - torques[-1e-4]) < 0.2 and torques[0.05] - torques[-0.05] > 2.0, torques
