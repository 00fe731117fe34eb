"""The simulator step of the evaluation loop: ``dynamics.step`` specialised to one plant for speed.

The evaluation loop takes 30000 sequential steps per trial, so the per-step cost is dominated by the number of
operations, not by the batch size. :class:`EvaluationPlant` integrates
:func:`areapo_torchrl.envs.dynamics.joint_accelerations` on a feature-major ``[4, N]`` layout (one operation per
RK4 stage update instead of four). For small CPU batches the arithmetic runs in numpy on the tensors' memory
(zero-copy): numpy's per-operation overhead is a third of torch's, and such a loop is overhead-bound. The tests
check both back ends against ``dynamics.step`` and against the official reference vectors.

RK4 as RealAIGym's ``Simulator``: ``x ← x + dt·(k1 + 2(k2 + k3) + k4)/6``, the torque held over the step.
"""

from __future__ import annotations

from types import ModuleType

import numpy as np
import torch

from areapo_torchrl.envs.dynamics import INTEGRATORS, PlantParams, joint_accelerations

__all__ = ["BACKENDS", "EvaluationPlant"]

BACKENDS: tuple[str, ...] = ("auto", "numpy", "torch")
#: "auto" uses numpy up to this batch size on the CPU; above it torch's vectorised kernels win
NUMPY_MAX_BATCH = 2048


class EvaluationPlant:
    """Batched RK4/Euler step ``x [N, 4], τ [N, 2] → x'`` of one double-pendulum plant (B = I).

    ``step`` does not clip: call :meth:`clip` first (the simulator clips each joint to ±τ_limit). ``backend``:
    ``"numpy"`` (CPU tensors only), ``"torch"``, or ``"auto"`` (numpy for CPU batches up to ``NUMPY_MAX_BATCH``
    trials, torch otherwise).
    """

    def __init__(self, params: PlantParams, dt: float, integrator: str = "rk4", backend: str = "auto") -> None:
        if not dt > 0:
            raise ValueError(f"dt must be > 0, got {dt!r}")
        if integrator not in INTEGRATORS:
            raise ValueError(f"unknown integrator {integrator!r}; allowed: {list(INTEGRATORS)}")
        if backend not in BACKENDS:
            raise ValueError(f"unknown backend {backend!r}; allowed: {list(BACKENDS)}")
        self.backend = backend
        self.params = params
        self.dt = float(dt)
        self.integrator = integrator
        self._limits: dict[tuple[torch.device, torch.dtype], tuple[torch.Tensor, torch.Tensor]] = {}

    def clip(self, torque: torch.Tensor) -> torch.Tensor:
        """Each joint's torque clipped to ±``params.torque_limit``."""
        key = (torque.device, torque.dtype)
        if key not in self._limits:
            limit = torch.tensor(self.params.torque_limit, device=torque.device, dtype=torque.dtype)
            self._limits[key] = (-limit, limit)
        low, high = self._limits[key]
        return torch.clamp(torque, low, high)

    def derivative(self, state_t, tau1, tau2, xp: ModuleType = torch):
        """ẋᵀ = f(x, τ)ᵀ [4, N] from the transposed state ``xᵀ`` [4, N] and the torque per joint ([N] each), as
        torch tensors (``xp = torch``) or numpy arrays (``xp = numpy``)."""
        q1, q2, qd1, qd2 = state_t
        rows = (qd1, qd2, *joint_accelerations(q1, q2, qd1, qd2, tau1, tau2, self.params, xp))
        return np.array(rows) if xp is np else torch.stack(rows)  # np.array: a quarter of np.stack's overhead

    def step(self, state: torch.Tensor, torque: torch.Tensor) -> torch.Tensor:
        """One step of ``dt`` from ``state`` [N, 4] under the (already clipped) ``torque`` [N, 2].

        The arithmetic runs on ``state.T`` and the result is returned as the ``[N, 4]`` view of a contiguous
        ``[4, N]`` tensor: pass that back in (feature-major layout) and every operation runs on contiguous rows.
        """
        use_numpy = self.backend == "numpy" or (
            self.backend == "auto" and state.device.type == "cpu" and state.shape[0] <= NUMPY_MAX_BATCH
        )
        if not use_numpy:
            return self._integrate(state.T, torque[:, 0], torque[:, 1], torch).T
        if state.device.type != "cpu" or torque.device.type != "cpu":
            raise ValueError("the numpy back end needs CPU tensors; use backend='torch' (or 'auto') on other devices")
        x = state.detach().T.numpy()
        u = torque.detach().numpy()
        return torch.from_numpy(self._integrate(x, u[:, 0], u[:, 1], np)).T

    def _integrate(self, x, tau1, tau2, xp: ModuleType):
        dt = self.dt
        k1 = self.derivative(x, tau1, tau2, xp)
        if self.integrator == "euler":
            return x + dt * k1
        k2 = self.derivative(x + 0.5 * dt * k1, tau1, tau2, xp)
        k3 = self.derivative(x + 0.5 * dt * k2, tau1, tau2, xp)
        k4 = self.derivative(x + dt * k3, tau1, tau2, xp)
        return x + dt * ((k1 + 2.0 * (k2 + k3) + k4) / 6.0)
