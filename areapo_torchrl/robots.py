"""The robots of the RealAIGym double pendulum and the joints a controller drives (0 = shoulder, 1 = elbow).

The plant itself always takes a torque on both joints (B = I); which joint is actuated is a property of the task.
"""

from __future__ import annotations

__all__ = ["ACTUATED_JOINTS", "AI_OLYMPICS_ROBOTS", "ROBOTS", "actuated_joint", "check_robot"]

#: every robot the env simulates, with its actuated joints (``ROBOTS``: their names)
ACTUATED_JOINTS: dict[str, tuple[int, ...]] = {"acrobot": (1,), "pendubot": (0,), "double_pendulum": (0, 1)}
ROBOTS: tuple[str, ...] = tuple(ACTUATED_JOINTS)
#: the underactuated robots of the AI Olympics (one actuated joint each): what policies and evaluations are for
AI_OLYMPICS_ROBOTS: tuple[str, ...] = ("acrobot", "pendubot")


def check_robot(robot: str) -> str:
    """``robot`` if it is one of :data:`AI_OLYMPICS_ROBOTS`, else a ValueError naming the allowed ones."""
    if robot not in AI_OLYMPICS_ROBOTS:
        raise ValueError(f"unknown robot {robot!r}; allowed: {list(AI_OLYMPICS_ROBOTS)}")
    return robot


def actuated_joint(robot: str) -> int:
    """The one actuated joint of an AI Olympics robot: 1 (elbow) for the acrobot, 0 (shoulder) for the pendubot."""
    return ACTUATED_JOINTS[check_robot(robot)][0]
