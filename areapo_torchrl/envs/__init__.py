"""Batched RealAIGym double pendulum: pure dynamics, the torchrl env, the training factory, a gym view."""

from areapo_torchrl.envs.double_pendulum import (
    ACTION_MODES,
    ACTUATED_JOINTS,
    ROBOTS,
    DoublePendulumEnv,
    NonFiniteStateError,
)
from areapo_torchrl.envs.dynamics import (
    INTEGRATORS,
    PLANT_VECTOR_FIELDS,
    PlantBatch,
    PlantParams,
    clip_torque,
    coriolis_matrix,
    end_effector_height,
    forward_dynamics,
    forward_kinematics,
    friction_vector,
    gravity_vector,
    mass_matrix,
    step,
)
from areapo_torchrl.envs.factory import make_training_env, observation_normalizer

__all__ = [
    "ACTION_MODES",
    "ACTUATED_JOINTS",
    "INTEGRATORS",
    "PLANT_VECTOR_FIELDS",
    "ROBOTS",
    "DoublePendulumEnv",
    "NonFiniteStateError",
    "PlantBatch",
    "PlantParams",
    "clip_torque",
    "coriolis_matrix",
    "end_effector_height",
    "forward_dynamics",
    "forward_kinematics",
    "friction_vector",
    "gravity_vector",
    "make_training_env",
    "mass_matrix",
    "observation_normalizer",
    "step",
]
