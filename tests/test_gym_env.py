"""The gymnasium single-env view."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

from areapo_torchrl.envs import PlantParams, step
from areapo_torchrl.envs.gym_env import DoublePendulumGymEnv
from areapo_torchrl.transforms.functional import encode_observation, quadratic_cost_reward


@pytest.mark.parametrize("robot", ["acrobot", "pendubot", "double_pendulum"])
def test_passes_the_gymnasium_checker(robot):
    env = DoublePendulumGymEnv(robot, encoding="trig" if robot == "pendubot" else "realaigym")
    check_env(env, skip_render_check=True)
    assert env.action_space.shape == ((2,) if robot == "double_pendulum" else (1,))


def test_step_matches_the_functional_pieces():
    env = DoublePendulumGymEnv("acrobot", reward_r=1.0)
    obs, info = env.reset(seed=0)
    x = torch.as_tensor(info["state"])
    assert np.allclose(obs, encode_observation(x, "realaigym", 30.0).numpy(), atol=1e-7)
    obs, reward, terminated, _, info = env.step(np.array([0.5], dtype=np.float32))
    torque = torch.tensor([0.0, 3.0], dtype=torch.float64)
    x1 = step(x, torque, PlantParams.from_preset("design_C.1/model_1.1"), 0.01)
    assert np.array_equal(info["state"], x1.numpy()) and terminated is False
    goal = torch.tensor([math.pi, 0.0, 0.0, 0.0], dtype=torch.float64)
    assert reward == pytest.approx(float(quadratic_cost_reward(x1, torque, goal, (100, 100, 4, 2), 1.0, 0.001)))


def test_seeded_runs_repeat_and_episodes_truncate():
    def run(seed):
        env = DoublePendulumGymEnv("pendubot", p_trunc=0.05, max_episode_steps=40)
        env.reset(seed=seed)
        trace = []
        for _ in range(300):
            obs, reward, _, truncated, _ = env.step(np.array([0.2], dtype=np.float32))
            trace.append((obs.copy(), reward, truncated))
            if truncated:
                env.reset()
        return trace

    a, b, c = run(1), run(1), run(2)
    assert all(np.array_equal(x[0], y[0]) and x[1:] == y[1:] for x, y in zip(a, b))
    assert any(not np.array_equal(x[0], y[0]) for x, y in zip(a, c))
    assert sum(t for _, _, t in a) >= 300 // 40


def test_reset_options_and_bad_input():
    env = DoublePendulumGymEnv("acrobot")
    _, info = env.reset(options={"state": [1.0, 2.0, 3.0, 4.0]})
    assert np.array_equal(info["state"], [1.0, 2.0, 3.0, 4.0])
    with pytest.raises(ValueError, match=r"action must have shape \(1,\)"):
        env.step(np.zeros(2))
    with pytest.raises(ValueError, match="unknown robot 'cart'"):
        DoublePendulumGymEnv("cart")
    with pytest.raises(ValueError, match=r"p must be in \[0, 1\)"):
        DoublePendulumGymEnv(p_trunc=2.0)
    with pytest.raises(ValueError, match="dt must be a finite number > 0"):
        DoublePendulumGymEnv(dt=0)
