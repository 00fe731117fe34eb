"""The AI Olympics 2025 (ICRA) evaluation protocol, batched: many trials at once, seed-compatible with the official
evaluator (docs/realaigym.md#icra-2025-simulation-protocol).

>>> from areapo_torchrl.evaluation import evaluate, load_controller
>>> result = evaluate(load_controller("zero", "acrobot"), "acrobot", seeds=[0, 1])   # doctest: +SKIP
>>> result.mean_score                                                                 # doctest: +SKIP
"""

from areapo_torchrl.evaluation.controllers import (
    PolicyController,
    ZeroController,
    available_pretrained,
    check_robot,
    load_controller,
)
from areapo_torchrl.evaluation.evaluator import SCHEDULES, EvaluationResult, evaluate, make_schedule
from areapo_torchrl.evaluation.lqr import LQRController, linearize, solve_care
from areapo_torchrl.evaluation.pid import PIDGains, PointPID, point_pid_torque
from areapo_torchrl.evaluation.plant import EvaluationPlant
from areapo_torchrl.evaluation.protocol import PROTOCOLS, Protocol, get_protocol
from areapo_torchrl.evaluation.realaigym import RealAIGymController
from areapo_torchrl.evaluation.recovery import TrialRecovery, recovery_summary, trial_recovery
from areapo_torchrl.evaluation.reset_controller import ResetController
from areapo_torchrl.evaluation.rollout import Rollout, Trajectories, simulate, time_grid
from areapo_torchrl.evaluation.schedule import DisturbanceSchedule
from areapo_torchrl.evaluation.score import count_swingups, goal_height, is_up, uptime

__all__ = [
    "PROTOCOLS",
    "SCHEDULES",
    "DisturbanceSchedule",
    "EvaluationPlant",
    "EvaluationResult",
    "LQRController",
    "PIDGains",
    "PointPID",
    "PolicyController",
    "Protocol",
    "RealAIGymController",
    "ResetController",
    "Rollout",
    "Trajectories",
    "TrialRecovery",
    "ZeroController",
    "available_pretrained",
    "check_robot",
    "count_swingups",
    "evaluate",
    "get_protocol",
    "goal_height",
    "is_up",
    "linearize",
    "load_controller",
    "make_schedule",
    "point_pid_torque",
    "recovery_summary",
    "simulate",
    "solve_care",
    "time_grid",
    "trial_recovery",
    "uptime",
]
