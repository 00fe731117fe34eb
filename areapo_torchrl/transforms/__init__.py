"""torchrl transforms of the AR-EAPO double-pendulum MDP (one concept per module) and their pure maths.

Training order (what :func:`areapo_torchrl.envs.make_training_env` composes; in brackets: off by default):
[:class:`PlantRandomization`], [:class:`ActionDelay`], :class:`GaussianReset`, [:class:`DisturbanceReset`],
[:class:`ObservationNoise`], :class:`AngleEncoding`, :class:`VelocityNormalization`, :class:`QuadraticCostReward`,
[:class:`UptimeBonus`], [:class:`VelocityLimit`], [:class:`PositionLimit`] (both :class:`JointLimit` subclasses),
[``StepCounter``], :class:`BernoulliTruncation`, :class:`RunningObservationNorm`, ``InitTracker``. The
randomisation, the delay and the noise are the hardware stage's domain randomisation; :class:`DisturbanceReset`
starts episodes through the evaluation protocol's reset controller.
"""

from areapo_torchrl.transforms.action_delay import ActionDelay
from areapo_torchrl.transforms.angle_encoding import AngleEncoding
from areapo_torchrl.transforms.disturbance_reset import (
    DisturbanceReset,
    ResetPush,
    check_disturbance_probability,
    disturbance_burst,
)
from areapo_torchrl.transforms.gaussian_reset import RESET_PRESETS, GaussianReset, resolve_reset_std
from areapo_torchrl.transforms.joint_limit import JointLimit
from areapo_torchrl.transforms.observation_noise import ObservationNoise
from areapo_torchrl.transforms.observation_normalization import RunningObservationNorm
from areapo_torchrl.transforms.plant_randomization import (
    RANDOMIZATION_PRESETS,
    RANDOMIZED_FIELDS,
    PlantRandomization,
    check_randomization_ranges,
    check_randomization_scale,
    resolve_randomization,
)
from areapo_torchrl.transforms.position_limit import HARDWARE_POSITION_LIMIT, PositionLimit, position_violation
from areapo_torchrl.transforms.quadratic_cost_reward import REWARD_PRESETS, QuadraticCostReward
from areapo_torchrl.transforms.random_truncation import (
    P_TRUNC_ICRA2025,
    P_TRUNC_IROS2024,
    BernoulliTruncation,
)
from areapo_torchrl.transforms.uptime_bonus import UptimeBonus
from areapo_torchrl.transforms.velocity_limit import HARDWARE_VELOCITY_LIMIT, VelocityLimit, velocity_violation
from areapo_torchrl.transforms.velocity_normalization import (
    MAX_VELOCITY_V2,
    MAX_VELOCITY_V3,
    VelocityNormalization,
)

__all__ = [
    "HARDWARE_POSITION_LIMIT",
    "HARDWARE_VELOCITY_LIMIT",
    "MAX_VELOCITY_V2",
    "MAX_VELOCITY_V3",
    "P_TRUNC_ICRA2025",
    "P_TRUNC_IROS2024",
    "RANDOMIZATION_PRESETS",
    "RANDOMIZED_FIELDS",
    "RESET_PRESETS",
    "REWARD_PRESETS",
    "ActionDelay",
    "AngleEncoding",
    "BernoulliTruncation",
    "DisturbanceReset",
    "GaussianReset",
    "JointLimit",
    "ObservationNoise",
    "PlantRandomization",
    "PositionLimit",
    "QuadraticCostReward",
    "ResetPush",
    "RunningObservationNorm",
    "UptimeBonus",
    "VelocityLimit",
    "VelocityNormalization",
    "check_disturbance_probability",
    "check_randomization_ranges",
    "check_randomization_scale",
    "disturbance_burst",
    "position_violation",
    "resolve_randomization",
    "resolve_reset_std",
    "velocity_violation",
]
