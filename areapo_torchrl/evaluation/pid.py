"""RealAIGym's ``PointPIDController`` with ``modulo_angles=False`` (docs/realaigym.md#pid-quirks), batched over trials.

Per call, with the error ``e = q* − q`` (not wrapped) appended to the error history:

    P = clip(Kp·e, ±P_max)
    I = Ki·Σ(all errors so far)·dt_pid
    D = Kd·(e_k − e_{k−1})/dt_pid           (0 for the first two calls ever)
    u = clip(P + I + D, ±u_max)

``dt_pid`` is the PID's own dt (0.001 s in the competition, half the 0.002 s control step), and the history is never
cleared: the integral runs over all resets of a trial and each reset starts with a derivative kick.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

__all__ = ["PIDGains", "PointPID", "point_pid_torque"]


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


class PointPID:
    """Batched stateful point PID on both joints: ``set_goal`` per trial, call with the joint angles ``q`` [N, 2].

    Only the rows in ``active`` (default: all) take part in a call: their error enters the history; the other rows
    are left untouched and their output is meaningless.
    """

    def __init__(self, gains: PIDGains, n_trials: int, *, device=None, dtype: torch.dtype = torch.float64) -> None:
        self.gains = gains
        self.n_trials = n_trials
        self.device = torch.device(device) if device is not None else torch.device("cpu")
        self.dtype = dtype
        self.reset()

    def reset(self) -> None:
        """Clear the goal and the error history of every trial."""
        zeros = torch.zeros(self.n_trials, 2, device=self.device, dtype=self.dtype)
        self.goal = zeros.clone()
        self.error_sum = zeros.clone()
        self.previous_error = zeros.clone()
        self.n_calls = torch.zeros(self.n_trials, dtype=torch.long, device=self.device)

    def set_goal(self, trials: torch.Tensor, goal: torch.Tensor) -> None:
        """Set the target angles ``goal`` [k, 2] of the trials selected by ``trials`` (bool mask [N] or indices [k])."""
        self.goal[trials] = goal.to(self.dtype)

    def __call__(self, q: torch.Tensor, active: torch.Tensor | None = None) -> torch.Tensor:
        error = self.goal - q
        has_derivative = self.n_calls >= 2
        if active is None:
            self.error_sum = self.error_sum + error
            u = point_pid_torque(error, self.error_sum, self.previous_error, has_derivative, self.gains)
            self.previous_error = error
            self.n_calls = self.n_calls + 1
            return u
        rows = active.unsqueeze(-1)
        self.error_sum = torch.where(rows, self.error_sum + error, self.error_sum)
        u = point_pid_torque(error, self.error_sum, self.previous_error, has_derivative, self.gains)
        self.previous_error = torch.where(rows, error, self.previous_error)
        self.n_calls = self.n_calls + active
        return u
