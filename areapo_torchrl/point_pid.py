"""RealAIGym's ``PointPIDController`` law (``modulo_angles=False``, docs/realaigym.md#pid-quirks), pure: the reset
controller of the AI Olympics protocols, used by the evaluation (:class:`~areapo_torchrl.evaluation.PointPID`) and by
training resets that imitate it (:class:`~areapo_torchrl.transforms.DisturbanceReset`).

Per call, with the error ``e = q* − q`` (not wrapped):

    P = clip(Kp·e, ±P_max)
    I = Ki·Σ(all errors so far)·dt_pid
    D = Kd·(e_k − e_{k−1})/dt_pid           (0 for the first two calls ever)
    u = clip(P + I + D, ±u_max)

``dt_pid`` is the PID's own dt (0.001 s in the competition, half the 0.002 s control step).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

__all__ = ["PIDGains", "point_pid_torque"]


@dataclass(frozen=True)
class PIDGains:
    """Gains and limits of the reset PID (GPTC-V2 arguments)."""

    kp: float
    ki: float
    kd: float
    dt: float
    position_limit: float
    torque_limit: float


def point_pid_torque(
    error: torch.Tensor,
    error_sum: torch.Tensor,
    previous_error: torch.Tensor,
    has_derivative: torch.Tensor,
    gains: PIDGains,
) -> torch.Tensor:
    """``u = clip(P + I + D, ±u_max)`` [..., 2] from the current error, the error sum including it, the previous
    error, and whether a derivative term exists yet (``[...]`` bool: at least two earlier calls).

    The operations follow the official order (``(Kp e)``, ``(Ki Σe) dt``, ``(Kd Δe)/dt``, ``(P + I) + D``), so the
    result matches it to round-off.
    """
    p = (gains.kp * error).clamp(-gains.position_limit, gains.position_limit)
    i = gains.ki * error_sum * gains.dt
    d = torch.where(has_derivative.unsqueeze(-1), gains.kd * (error - previous_error) / gains.dt, 0.0)
    return (p + i + d).clamp(-gains.torque_limit, gains.torque_limit)
