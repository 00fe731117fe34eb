"""The simulator step of the evaluation loop: ``dynamics.step`` specialised to one plant for speed.

The evaluation loop takes 30000 sequential steps per trial, so the per-step cost is dominated by the number of
operations, not by the batch size. :class:`EvaluationPlant` integrates
:func:`areapo_torchrl.envs.dynamics.joint_accelerations` on a feature-major ``[4, N]`` layout (one operation per
RK4 stage update instead of four). For small CPU batches the arithmetic runs in numpy on the tensors' memory
(zero-copy): numpy's per-operation overhead is a third of torch's, and such a loop is overhead-bound. The tests
check both back ends against ``dynamics.step`` and against the official reference vectors.

RK4 as RealAIGym's ``Simulator``: ``x ← x + dt·(k1 + 2(k2 + k3) + k4)/6``, the torque held over the step.

:class:`PerturbedPlant` is the same step with its own plant parameters per trial, a torque gain and an actuation
delay (the robustness evaluation, docs/hardware_stage.md): the true plant differs from the model the controller
and the reset wrapper's gravity compensation use.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from types import ModuleType, SimpleNamespace

import numpy as np
import torch

from areapo_torchrl.envs.dynamics import PlantParams, check_integration, joint_accelerations

__all__ = ["BACKENDS", "EvaluationPlant", "PerturbedPlant"]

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
        check_integration(dt, integrator)
        if backend not in BACKENDS:
            raise ValueError(f"unknown backend {backend!r}; allowed: {list(BACKENDS)}")
        self.backend = backend
        self.params = params
        self.dt = float(dt)
        self.integrator = integrator
        self._limits: dict[tuple[torch.device, torch.dtype], tuple[torch.Tensor, torch.Tensor]] = {}

    def reset(self) -> None:
        """Start of a trial (this plant keeps no state between steps)."""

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


# the PlantParams fields PerturbedPlant keeps as per-trial vectors: one per joint, and one per plant
_JOINT_FIELDS = ("m", "l", "r", "I", "b", "cf")
_PLANT_FIELDS = ("Ir", "gr", "g")


class PerturbedPlant(EvaluationPlant):
    """:class:`EvaluationPlant` with its own parameters per trial, a torque gain and an actuation delay.

    Trial ``i`` integrates ``params[i]`` (no Python loop over trials: every parameter is a vector [N]) under the
    torque the simulator applied ``delay[i]`` control steps earlier (0 before the trial starts), scaled by
    ``torque_gain[i]``:

        τ_applied,k = g_i · clip(τ_{k − d_i}, ±τ_limit)

    ``clip`` is the simulator's (controller-side) clip, ``step`` applies delay and gain. Friction
    ``F = b·q̇ + cf·arctan(100 q̇)`` is evaluated per trial at each RK4 stage and enters as ``τ − F``, the same
    equation as :func:`~areapo_torchrl.envs.dynamics.joint_accelerations`' own friction term. All trials share
    the torque limit (it is the motor driver's, not the plant's).
    """

    def __init__(
        self,
        params: Sequence[PlantParams],
        dt: float,
        *,
        torque_gain: Sequence[float] | None = None,
        delay: Sequence[int] | None = None,
        integrator: str = "rk4",
        backend: str = "auto",
    ) -> None:
        params = list(params)
        if not params or not all(isinstance(p, PlantParams) for p in params):
            raise TypeError("params must be a non-empty sequence of PlantParams, one per trial")
        n = len(params)
        limits = {p.torque_limit for p in params}
        if len(limits) != 1:
            raise ValueError(f"all trials must share one torque limit, got {sorted(limits)}")
        gain = np.ones(n) if torque_gain is None else np.asarray(torque_gain, dtype=np.float64).reshape(-1)
        lag = np.zeros(n, dtype=np.int64) if delay is None else np.asarray(delay).reshape(-1)
        if gain.shape != (n,) or not np.all(np.isfinite(gain) & (gain > 0)):
            raise ValueError(f"torque_gain must be {n} finite numbers > 0 (one per trial), got {torque_gain!r}")
        if lag.shape != (n,) or not np.issubdtype(lag.dtype, np.integer) or np.any(lag < 0):
            raise ValueError(f"delay must be {n} ints >= 0 (control steps, one per trial), got {delay!r}")
        # the friction-free rigid body of the first trial; the per-trial vectors replace its numbers below
        super().__init__(replace(params[0], b=(0.0, 0.0), cf=(0.0, 0.0)), dt, integrator, backend)
        self.n_trials = n
        self.trial_params = tuple(params)
        self.torque_gain = gain
        self.delay = lag
        self._vectors = {  # [2, N] per joint, [N] per plant
            f: np.array([getattr(p, f) for p in params], dtype=np.float64).T for f in _JOINT_FIELDS + _PLANT_FIELDS
        }
        self._namespaces: dict[tuple, SimpleNamespace] = {}
        self._history: torch.Tensor | None = None  # the last max(delay) + 1 commands [D + 1, N, 2]
        self._gain: torch.Tensor | None = None

    def _trial_namespace(self, like) -> SimpleNamespace:
        """The per-trial parameters as ``PlantParams``-like vectors of ``like``'s kind (numpy, or torch on its
        device); ``b`` and ``cf`` are 0 there, as friction is applied by :meth:`derivative`."""
        key = ("numpy",) if isinstance(like, np.ndarray) else (like.device, like.dtype)
        if key not in self._namespaces:

            def as_kind(value: np.ndarray):
                if isinstance(like, np.ndarray):
                    return value
                return torch.as_tensor(value, device=like.device, dtype=like.dtype)

            v = {k: tuple(map(as_kind, x)) if x.ndim == 2 else as_kind(x) for k, x in self._vectors.items()}
            self._namespaces[key] = SimpleNamespace(
                **{k: v[k] for k in ("m", "l", "r", "I", "Ir", "gr", "g")},
                b=(0.0, 0.0),
                cf=(0.0, 0.0),
                friction=(v["b"], v["cf"]),
            )
        return self._namespaces[key]

    def derivative(self, state_t, tau1, tau2, xp: ModuleType = torch):
        q1, q2, qd1, qd2 = state_t
        p = self._trial_namespace(q1)
        (b1, b2), (cf1, cf2) = p.friction
        tau1 = tau1 - (b1 * qd1 + cf1 * xp.arctan(100 * qd1))
        tau2 = tau2 - (b2 * qd2 + cf2 * xp.arctan(100 * qd2))
        rows = (qd1, qd2, *joint_accelerations(q1, q2, qd1, qd2, tau1, tau2, p, xp))
        return np.array(rows) if xp is np else torch.stack(rows)

    def reset(self) -> None:
        """Start of a trial: the delay line holds zero torque."""
        self._history = None

    def step(self, state: torch.Tensor, torque: torch.Tensor) -> torch.Tensor:
        if state.shape[0] != self.n_trials:
            raise ValueError(f"this plant has {self.n_trials} trials, the state has {state.shape[0]} rows")
        # a perturbed plant may blow up: its trials' non-finite states are reported by the rollout, per trial
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            return super().step(state, self.actuate(torque))

    def actuate(self, torque: torch.Tensor) -> torch.Tensor:
        """The torque [N, 2] the motors apply this step: each trial's ``delay``-old command times its gain."""
        max_delay = int(self.delay.max())
        if max_delay:
            if self._history is None or self._history.device != torque.device:
                self._history = torque.new_zeros(max_delay + 1, *torque.shape)
            self._history = torch.cat((torque.unsqueeze(0), self._history[:-1]))
            index = torch.as_tensor(self.delay, device=torque.device)
            torque = self._history[index, torch.arange(self.n_trials, device=torque.device)]
        if np.any(self.torque_gain != 1.0):
            if self._gain is None or self._gain.device != torque.device or self._gain.dtype != torque.dtype:
                self._gain = torch.as_tensor(self.torque_gain, device=torque.device, dtype=torque.dtype).unsqueeze(1)
            torque = torque * self._gain
        return torque
