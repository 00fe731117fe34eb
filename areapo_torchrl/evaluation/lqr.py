"""A classical baseline: LQR around the upright, linearised from our dynamics, saturated at the torque limit.

Linearisation at ``x* = (π, 0, 0, 0)``, ``τ* = 0`` with torch autograd: ``A = ∂f/∂x``, ``B = ∂f/∂τ_j`` (the actuated
joint's column). The gain solves the continuous algebraic Riccati equation (CARE)

    Aᵀ P + P A − P B R⁻¹ Bᵀ P + Q = 0,       K = R⁻¹ Bᵀ P,

with ``scipy.linalg.solve_continuous_are`` (a Schur method on the Hamiltonian pencil). The control law is
``τ_j = clip(−K·e, ±τ_max)`` with ``e = (wrap(q − q*), q̇)``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.linalg
import torch
from torch import nn

from areapo_torchrl.envs.dynamics import PlantParams, forward_dynamics
from areapo_torchrl.robots import actuated_joint, check_robot
from areapo_torchrl.transforms.functional import wrapped_state_error

__all__ = ["LQRController", "care_residual", "linearize", "solve_care"]

UPRIGHT = (np.pi, 0.0, 0.0, 0.0)


def linearize(
    plant: PlantParams, state: Sequence[float] = UPRIGHT, torque: Sequence[float] = (0.0, 0.0)
) -> tuple[np.ndarray, np.ndarray]:
    """``(A [4, 4], B [4, 2])``: the Jacobians of ``forward_dynamics`` at ``(state, torque)`` (float64 autograd)."""
    x = torch.tensor(state, dtype=torch.float64)
    u = torch.tensor(torque, dtype=torch.float64)
    a, b = torch.autograd.functional.jacobian(lambda x_, u_: forward_dynamics(x_, u_, plant), (x, u))
    return a.numpy(), b.numpy()


def care_residual(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray, p: np.ndarray) -> float:
    """``‖Aᵀ P + P A − P B R⁻¹ Bᵀ P + Q‖_max``."""
    return float(np.abs(a.T @ p + p @ a - p @ b @ np.linalg.solve(r, b.T) @ p + q).max())


def solve_care(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The stabilising solution ``P`` of the CARE (module docstring); ValueError if there is none.

    ``scipy.linalg.solve_continuous_are`` does the work; this checks the shapes and that ``A − B R⁻¹ Bᵀ P``
    is stable, and turns scipy's ``LinAlgError`` for an unstabilisable ``(A, B)`` into a ValueError.
    """
    a, b, q, r = (np.atleast_2d(np.asarray(m, dtype=np.float64)) for m in (a, b, q, r))
    n = a.shape[0]
    if a.shape != (n, n) or b.shape[0] != n or q.shape != (n, n) or r.shape != (b.shape[1],) * 2:
        raise ValueError(f"inconsistent shapes A {a.shape}, B {b.shape}, Q {q.shape}, R {r.shape}")
    try:
        p = scipy.linalg.solve_continuous_are(a, b, q, r)
    except (np.linalg.LinAlgError, ValueError) as error:
        raise ValueError(f"the CARE has no stabilising solution: (A, B) not stabilisable? ({error})") from error
    p = 0.5 * (p + p.T)
    if not np.all(np.linalg.eigvals(a - b @ np.linalg.solve(r, b.T) @ p).real < 0):
        raise ValueError("the CARE solution does not stabilise (A, B): (A, B) not stabilisable?")
    return p


class LQRController(nn.Module):
    """``τ_j = clip(−K·e, ±torque_limit)`` on the actuated joint ``j``, 0 on the other (module docstring)."""

    def __init__(self, gain: Sequence[float], robot: str, *, goal=UPRIGHT, torque_limit: float = 6.0) -> None:
        super().__init__()
        self.robot = check_robot(robot)
        self.torque_limit = float(torque_limit)
        self.register_buffer("gain", torch.as_tensor(np.asarray(gain, dtype=np.float64)).reshape(4))
        self.register_buffer("goal", torch.as_tensor(np.asarray(goal, dtype=np.float64)).reshape(4))
        selector = torch.zeros(2, dtype=torch.float64)
        selector[actuated_joint(robot)] = 1.0
        self.register_buffer("selector", selector)

    @classmethod
    def upright(
        cls,
        robot: str,
        plant: PlantParams | str = "design_C.1/model_1.1",
        *,
        q: Sequence[float] = (10.0, 10.0, 1.0, 1.0),
        r: float = 1.0,
        torque_limit: float = 6.0,
    ) -> LQRController:
        """The LQR stabiliser of the upright for ``robot`` on ``plant`` with ``Q = diag(q)``, ``R = r``."""
        check_robot(robot)
        params = PlantParams.from_preset(plant) if isinstance(plant, str) else plant
        a, b = linearize(params)
        joint = actuated_joint(robot)
        b = b[:, joint : joint + 1]
        r_matrix = np.array([[float(r)]])
        p = solve_care(a, b, np.diag(np.asarray(q, dtype=np.float64)), r_matrix)
        gain = np.linalg.solve(r_matrix, b.T @ p)[0]
        return cls(gain, robot, torque_limit=torque_limit)

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        error = wrapped_state_error(state, self.goal.to(state.dtype))
        action = -(error @ self.gain.to(state.dtype))
        action = action.clamp(-self.torque_limit, self.torque_limit)
        return action.unsqueeze(-1) * self.selector.to(state.dtype)
