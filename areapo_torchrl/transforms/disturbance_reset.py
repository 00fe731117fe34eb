"""Disturbance resets: an episode may start where the last one ended, after the evaluation protocol's reset
controller has pushed the pendulum for one reset window (docs/training.md#disturbance-resets).

The ICRA 2025 protocols never teleport the pendulum: at each scheduled reset they override the policy for
``reset_length`` seconds (0.2 s in ``sim_2025``, 1.0 s in ``hardware_2025``) with a PID on both joints towards a
random target ``q* ~ U[−π, π)²`` plus gravity compensation, and the policy then recovers from wherever that left it,
usually moving fast (docs/realaigym.md#random-resets). A training env whose resets are all drawn from
:class:`GaussianReset` never shows the policy such a state on purpose. With probability p per env and reset,
:class:`DisturbanceReset` replaces the fresh draw by the ended episode's last state ``x_T`` driven by that reset
controller at the training dt:

    e_k = q* − q_k,   u_k = clip(P + I + D, ±u_pid) − G(q_k),   x_{k+1} = step(x_k, clip(u_k, ±τ_max))

for ``k = 0 … n − 1``, ``n = round(reset_length / dt)``, with ``P = clip(Kp·e_k, ±P_max)``, ``I = Ki·Σe·dt_pid'``,
``D = Kd·(e_k − e_{k−1})/dt_pid'`` (0 for the first two steps). The PID's own dt is scaled with the control step,
``dt_pid' = dt_pid · dt / dt_protocol``, so that its gains per second are the protocol's (in ``sim_2025`` the PID
runs at 0.002 s with ``dt_pid`` = 0.001 s: ``D ≈ −2·Kd·q̇``, here too). Each burst starts with a fresh PID
history (the protocol keeps one per trial, so its first step of each reset has a derivative kick).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.envs import Transform

from areapo_torchrl.compile_once import compile_once
from areapo_torchrl.envs.dynamics import (
    Plant,
    PlantBatch,
    PlantParams,
    check_integration,
    clip_torque,
    gravity_vector,
    step_clipped,
)
from areapo_torchrl.point_pid import PIDGains, point_pid_torque
from areapo_torchrl.transforms._common import RandomTransformMixin, partial_reset_rows

__all__ = ["DisturbanceReset", "ResetPush", "burst_step", "check_disturbance_probability", "disturbance_burst"]


@dataclass(frozen=True)
class ResetPush:
    """How a protocol's reset controller pushes: its PID ``gains`` (``gains.dt`` its own dt) as called every
    ``dt`` seconds, for ``duration`` seconds. ``Protocol.reset_push()`` gives a protocol's
    (:mod:`areapo_torchrl.evaluation.protocol`)."""

    gains: PIDGains
    dt: float
    duration: float

    def __post_init__(self) -> None:
        if not isinstance(self.gains, PIDGains):
            raise TypeError(f"ResetPush.gains must be a PIDGains, got {type(self.gains).__name__}")
        for name in ("dt", "duration"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise ValueError(f"ResetPush.{name} must be a finite number > 0 (seconds), got {value!r}")

    def at(self, dt: float) -> tuple[PIDGains, int]:
        """The gains as called every ``dt`` instead (the PID's own dt scaled by ``dt / self.dt``, so that its gains
        per second stay the same) and the number of such calls in ``duration``, ``max(1, round(duration / dt))``."""
        g = self.gains
        gains = PIDGains(g.kp, g.ki, g.kd, g.dt * dt / self.dt, g.position_limit, g.torque_limit)
        return gains, max(1, round(self.duration / dt))


def check_disturbance_probability(p: float, name: str = "probability") -> float:
    """``p`` as a float; raises ValueError naming ``name`` unless it is a number in [0, 1]."""
    if isinstance(p, bool) or not isinstance(p, (int, float)) or not (0.0 <= p <= 1.0):
        raise ValueError(f"{name}: must be a probability in [0, 1] (0 = no disturbance resets), got {p!r}")
    return float(p)


def burst_step(
    state: torch.Tensor,
    error_sum: torch.Tensor,
    previous_error: torch.Tensor,
    target: torch.Tensor,
    has_derivative: torch.Tensor,
    plant: Plant,
    compensation_plant: PlantParams,
    gains: PIDGains,
    dt: float,
    integrator: str,
    substeps: int,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """One control step of the reset controller, pure: ``e = q* − q``, ``Σe += e``,
    ``x' = step(x, clip(clip(P + I + D, ±u_pid) − G(q), ±τ_max))``; returns (x', Σe, e) for the next step.
    ``has_derivative`` is a 0-dim bool tensor (a tensor, not a Python bool, so that a compiled step is one kernel for
    both values): whether ``D`` exists yet, i.e. the step has two earlier ones."""
    q = state[..., :2]
    error = target - q
    error_sum = error_sum + error
    pid = point_pid_torque(error, error_sum, previous_error, has_derivative.expand(error.shape[:-1]), gains)
    torque = clip_torque(pid - gravity_vector(q, compensation_plant), plant)
    return step_clipped(state, torque, plant, dt, integrator, substeps), error_sum, error  # `step` minus its checks


def disturbance_burst(
    state: torch.Tensor,
    target: torch.Tensor,
    plant: Plant,
    compensation_plant: PlantParams,
    gains: PIDGains,
    dt: float,
    n_steps: int,
    integrator: str = "rk4",
    substeps: int = 1,
    *,
    compile: bool = False,
) -> torch.Tensor:
    """The states [..., 4] after ``n_steps`` control steps of dt under the reset PID towards ``target`` [..., 2]
    with gravity compensation (module docstring), from ``state`` [..., 4] and a fresh PID history.

    ``plant`` integrates (one plant or a :class:`PlantBatch` per row); ``compensation_plant`` gives ``G(q)`` (the
    protocol compensates with its nominal model); ``gains.dt`` is the PID's own dt as it runs at this dt.
    ``compile=True`` runs each control step (:func:`burst_step`) as one ``torch.compile``-d kernel: the same maths,
    fused, so equal to the eager burst to round-off, not bit for bit; the first call of each plant and shape
    compiles (about 45 s on a cold cache, once per process). At a few rows an eager step is overhead-bound (the
    hardware plant's 5 substeps cost about 2 ms), so a compiled 1 s hardware burst runs 13–21× faster and the
    compile pays off after a few hundred bursts (``benchmarks/env_throughput.py --burst-only``).
    """
    check_integration(dt, integrator, substeps)
    if isinstance(n_steps, bool) or not isinstance(n_steps, int) or n_steps < 0:
        raise ValueError(f"n_steps must be an integer >= 0, got {n_steps!r}")
    if state.shape[-1:] != (4,) or target.shape != (*state.shape[:-1], 2):
        raise ValueError(
            f"state must be [..., 4] and target [..., 2] alike, got {tuple(state.shape)} and {tuple(target.shape)}"
        )
    run = compile_once(burst_step) if compile else burst_step
    x = state
    error_sum = torch.zeros_like(target)
    previous_error = torch.zeros_like(target)
    flags = [torch.tensor(flag, device=state.device) for flag in (False, True)]
    for k in range(n_steps):
        x, error_sum, previous_error = run(
            x,
            error_sum,
            previous_error,
            target,
            flags[k >= 2],
            plant,
            compensation_plant,
            gains,
            dt,
            integrator,
            substeps,
        )
    return x


class DisturbanceReset(RandomTransformMixin, Transform):
    """At a reset, with probability p per env, start from the ended episode's last state pushed by the protocol's
    reset controller for one reset window (module docstring), instead of the reset transform's fresh draw.

    Args:
        plant: the base env's plant (``env.plant``): it integrates the burst and compensates gravity; with
            per-env parameters (:class:`PlantRandomization`) the burst integrates the ended episode's plant.
        dt: the base env's control step [s].
        push: the reset controller that pushes, e.g. ``get_protocol("sim_2025").reset_push()``
            (:mod:`areapo_torchrl.evaluation.protocol`): its PID gains and limits, for its duration.
        probability: p ∈ [0, 1]; 0 draws nothing (the env is that without this transform, draw for draw).
        integrator, substeps: the base env's integration (:class:`~areapo_torchrl.envs.DoublePendulumEnv`).
        compile: run the burst's control steps as a ``torch.compile``-d kernel (:func:`disturbance_burst`), e.g.
            with the env's ``compile_dynamics``.
        state_key: the env's state entry; plant_params_key: its per-env plant parameters, if any.
        seed / generator: the transform's own random stream; without either it draws from its base env's
            ``generator`` (reseeded by ``env.set_seed``), else from torch's global RNG.

    Must follow :class:`GaussianReset` (whose draw it replaces) and precede the observation transforms. It acts at
    the resets that end episodes mid-run (partial resets, with a ``"_reset"`` entry: a collector's or a rollout's
    after a truncation), on the rows they reset, from the state the last step reached (kept by ``_step``) where
    that is finite; a burst that ends non-finite keeps the fresh draw. A full ``env.reset()`` starts afresh.

    Example:
        >>> import torch
        >>> from torchrl.envs import Compose, TransformedEnv
        >>> from areapo_torchrl.envs import DoublePendulumEnv
        >>> from areapo_torchrl.evaluation import get_protocol
        >>> from areapo_torchrl.transforms import DisturbanceReset, GaussianReset
        >>> base = DoublePendulumEnv("acrobot", dt=0.01, batch_size=[3])
        >>> push = get_protocol("sim_2025").reset_push()     # 0.2 s of PID 10/0.1/1 at 0.002 s
        >>> env = TransformedEnv(base, Compose(GaussianReset(std=0.0), DisturbanceReset(base.plant, 0.01, push, 1.0)))
        >>> td = env.step(env.reset().set("action", torch.zeros(3, 1)))  # from the draw (σ = 0), no torque
        >>> td["next", "state"].abs().max().item()           # still hanging at rest
        0.0
        >>> partial = td["next"].clone().set("_reset", torch.ones(3, 1, dtype=torch.bool))
        >>> bool((env.reset(partial)["state"] != 0).all())   # each env goes on from there, pushed for 0.2 s
        True
    """

    def __init__(
        self,
        plant: PlantParams,
        dt: float,
        push: ResetPush,
        probability: float = 0.5,
        *,
        integrator: str = "rk4",
        substeps: int = 1,
        compile: bool = False,
        state_key: NestedKey = "state",
        plant_params_key: NestedKey = "plant_params",
        seed: int | None = None,
        generator: torch.Generator | None = None,
    ):
        super().__init__(in_keys=[], out_keys=[])
        if not isinstance(plant, PlantParams):
            raise TypeError(f"plant must be a PlantParams (the base env's plant), got {type(plant).__name__}")
        check_integration(dt, integrator, substeps)
        if not isinstance(push, ResetPush):
            raise TypeError(f"push must be a ResetPush (e.g. Protocol.reset_push()), got {type(push).__name__}")
        self.plant, self.dt, self.integrator, self.substeps = plant, float(dt), integrator, substeps
        self.compile = bool(compile)
        self.push = push
        self.gains, self.n_steps = push.at(self.dt)
        self.set_probability(probability)
        self.state_key, self.plant_params_key = state_key, plant_params_key
        self.init_random_stream(seed, generator)

    def set_probability(self, p: float) -> None:
        """Sets p ∈ [0, 1], the chance that a reset is a disturbance (e.g. from a schedule, between batches)."""
        self.probability = check_disturbance_probability(p)

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        # the state (and plant) each step reaches: a partial reset's input holds only "_reset"
        self._last_step = (next_tensordict.get(self.state_key), next_tensordict.get(self.plant_params_key, None))
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        last_step, self._last_step = self.__dict__.get("_last_step"), None
        partial = tensordict is not None and "_reset" in tensordict.keys()
        if self.probability == 0 or last_step is None or not partial:
            return tensordict_reset
        previous, params = last_step
        fresh = tensordict_reset.get(self.state_key)
        flat_previous = previous.reshape(-1, 4).to(fresh.dtype)
        rows = partial_reset_rows(tensordict)
        if rows is None:
            rows = torch.arange(flat_previous.shape[0], device=fresh.device)
        generator = self.random_generator(fresh.device)
        coin = torch.rand(rows.shape, generator=generator, dtype=fresh.dtype, device=fresh.device)
        target = torch.rand((*rows.shape, 2), generator=generator, dtype=fresh.dtype, device=fresh.device)
        candidates = flat_previous.index_select(0, rows)
        chosen = (coin < self.probability) & torch.isfinite(candidates).all(-1)
        rows, target = rows[chosen], (2 * target[chosen] - 1) * math.pi  # q* ~ U[−π, π)² as GPTC-V2
        if rows.numel() == 0:
            return tensordict_reset
        plant = self.plant
        if params is not None:
            plant = PlantBatch(params.reshape(-1, params.shape[-1]).index_select(0, rows), self.plant.torque_limit)
        pushed = disturbance_burst(
            candidates[chosen],
            target,
            plant,
            self.plant,
            self.gains,
            self.dt,
            self.n_steps,
            self.integrator,
            self.substeps,
            compile=self.compile,
        )
        finite = torch.isfinite(pushed).all(-1)
        state = fresh.reshape(-1, 4).clone()
        state[rows[finite]] = pushed[finite]
        tensordict_reset.set(self.state_key, state.reshape(fresh.shape))
        return tensordict_reset

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        raise RuntimeError(f"{type(self).__name__} acts at env resets only; use it inside a TransformedEnv")

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(probability={self.probability}, gains={self.gains}, n_steps={self.n_steps}, "
            f"dt={self.dt}, compile={self.compile})"
        )
