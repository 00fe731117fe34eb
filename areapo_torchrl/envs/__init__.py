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

# The training factory composes the package's transforms, and some transforms use the dynamics above: the factory's
# names load on first use (PEP 562), so that importing areapo_torchrl.transforms first works too.
_FACTORY_NAMES = ("make_training_env", "observation_normalizer")


def __getattr__(name: str):
    if name in _FACTORY_NAMES:
        from areapo_torchrl.envs import factory

        return getattr(factory, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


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
