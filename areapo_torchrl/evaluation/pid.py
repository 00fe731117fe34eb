"""RealAIGym's ``PointPIDController`` with ``modulo_angles=False`` (docs/realaigym.md#pid-quirks), batched over trials:
the law of :func:`~areapo_torchrl.point_pid.point_pid_torque` with each trial's error history, which is never cleared
(the integral runs over all resets of a trial and each reset starts with a derivative kick).
"""

from __future__ import annotations

import torch

from areapo_torchrl.point_pid import PIDGains, point_pid_torque

__all__ = ["PIDGains", "PointPID", "point_pid_torque"]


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
