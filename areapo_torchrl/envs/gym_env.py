"""A single-pendulum gymnasium view of the training MDP, for users outside TorchRL (e.g. SB3).

Same plant, observation, reward, reset and truncation as :func:`~areapo_torchrl.envs.make_training_env`,
computed with the same pure functions (float64), minus the running observation normalisation (use SB3's
``VecNormalize(norm_obs=True, norm_reward=False, clip_obs=10)`` for that). Randomness comes from gymnasium's
``self.np_random`` (seeded by ``reset(seed=...)``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import torch

from areapo_torchrl.envs.double_pendulum import ACTUATED_JOINTS, ROBOTS, action_to_torque_matrix, resolve_plant
from areapo_torchrl.envs.dynamics import PlantParams, check_integration, clip_torque, step
from areapo_torchrl.transforms import BernoulliTruncation, GaussianReset, QuadraticCostReward
from areapo_torchrl.transforms.functional import encode_observation, observation_dim
from areapo_torchrl.transforms.gaussian_reset import resolve_reset_std

__all__ = ["DoublePendulumGymEnv"]


class DoublePendulumGymEnv(gym.Env):
    """gymnasium ``Env`` of one acrobot / pendubot / double pendulum (arguments mirror ``make_training_env``).

    * observation: ``encode_observation(x, encoding, max_velocity)`` (float32, 4 or 6 entries in [−1, 1]);
      ``info["state"]`` is the raw state x (float64).
    * action: a ∈ [−1, 1]^k (k = 1, or 2 for ``double_pendulum``); joint torque = limit·a on actuated joints.
    * reward: ``−α [eᵀ Q e + R |τ|²]`` on the next state; ``terminated`` is always False; ``truncated`` with
      probability ``p_trunc`` per step or at ``max_episode_steps``.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}

    def __init__(
        self,
        robot: str = "acrobot",
        *,
        plant: str | PlantParams = "design_C.1/model_1.1",
        dt: float = 0.01,
        integrator: str = "rk4",
        reset_mean: float | Sequence[float] = (0.0, 0.0, 0.0, 0.0),
        reset_std: float | Sequence[float] | str = 6.0,
        p_trunc: float = 0.005,
        max_episode_steps: int | None = None,
        reward_alpha: float = 0.001,
        reward_q: float | Sequence[float] = (100.0, 100.0, 4.0, 2.0),
        reward_r: float = 0.0,
        goal: Sequence[float] = (math.pi, 0.0, 0.0, 0.0),
        encoding: str = "realaigym",
        max_velocity: float = 30.0,
    ):
        if robot not in ROBOTS:
            raise ValueError(f"unknown robot {robot!r}; allowed: {list(ROBOTS)}")
        check_integration(dt, integrator)
        if max_episode_steps is not None and (not isinstance(max_episode_steps, int) or max_episode_steps <= 0):
            raise ValueError(f"max_episode_steps must be None or a positive int, got {max_episode_steps!r}")
        reset_std = resolve_reset_std(reset_std)
        self.robot = robot
        self.plant = resolve_plant(plant)
        self.dt, self.integrator = float(dt), integrator
        self.encoding, self.max_velocity = encoding, float(max_velocity)
        self.max_episode_steps = max_episode_steps
        # the transforms validate the arguments and hold the maths; they are used here as plain objects
        self._reset_dist = GaussianReset(reset_mean, reset_std)
        self._reward = QuadraticCostReward(goal, reward_q, reward_r, reward_alpha)
        self.p_trunc = BernoulliTruncation(p_trunc).p
        encode_observation(torch.zeros(4), encoding, max_velocity)  # validates encoding and max_velocity
        joints = ACTUATED_JOINTS[robot]
        self._action_to_torque = action_to_torque_matrix(joints, self.plant, torch.float64)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(len(joints),), dtype=np.float32)
        dim = observation_dim(encoding)
        self.observation_space = gym.spaces.Box(-1.0, 1.0, shape=(dim,), dtype=np.float32)
        self._state = torch.zeros(4, dtype=torch.float64)
        self._steps = 0

    def _observation(self) -> np.ndarray:
        return encode_observation(self._state, self.encoding, self.max_velocity).numpy().astype(np.float32)

    def _info(self) -> dict[str, Any]:
        return {"state": self._state.numpy().copy()}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Draw x0 ~ N(reset_mean, reset_std²); ``options={"state": x0}`` starts from a given state."""
        super().reset(seed=seed)
        if options and "state" in options:
            state = torch.as_tensor(np.asarray(options["state"], dtype=np.float64))
            if state.shape != (4,) or not torch.isfinite(state).all():
                raise ValueError(f'options["state"] must be 4 finite numbers, got {options["state"]!r}')
        else:
            noise = torch.from_numpy(self.np_random.standard_normal(4))
            state = self._reset_dist.mean + self._reset_dist.std * noise
        self._state = state.clone()
        self._steps = 0
        return self._observation(), self._info()

    def step(self, action):
        a = torch.as_tensor(np.asarray(action, dtype=np.float64)).reshape(-1)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {tuple(np.shape(action))}")
        torque = clip_torque(a @ self._action_to_torque, self.plant)
        state = step(self._state, torque, self.plant, self.dt, self.integrator)
        if not torch.isfinite(state).all():
            raise FloatingPointError(f"non-finite state {state.tolist()} after a step from {self._state.tolist()}")
        self._state = state
        self._steps += 1
        reward = float(self._reward.reward(state, torque))
        truncated = bool(self.np_random.random() < self.p_trunc) or (
            self.max_episode_steps is not None and self._steps >= self.max_episode_steps
        )
        return self._observation(), reward, False, truncated, self._info()
