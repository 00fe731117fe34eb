"""Batched, stateless torchrl environment of the RealAIGym double pendulum (acrobot, pendubot, both joints).

The physical state ``x = (q1, q2, q̇1, q̇2)`` travels in the tensordict under ``"state"`` (raw and unwrapped,
declared in both the observation and the state spec), so the env reads it back at every step: transforms
must write their features to new keys (``"observation"``) and never overwrite ``"state"``, except a reset
transform at reset time. One step is one zero-order-hold integration step of :func:`~.dynamics.step`:

    τ = S·a                 (S maps the normalised action a ∈ [−1, 1]^k onto the actuated joints, scaled by
                             their torque limits; the passive joint gets 0, or, with a passive torque limit
                             τ_p > 0, its own action entry scaled by τ_p: one action per joint)
    τ ← clip(τ, ±τ_max)     (both joints, as the official simulator)
    x' = x + dt·k(x, τ)     (RK4 or Euler)

The task is continuing: ``terminated`` is always False, ``truncated`` is False here and set by transforms
(:class:`~areapo_torchrl.transforms.BernoulliTruncation`, ``StepCounter``), ``done = terminated | truncated``.
The base reward is 0: the task reward is a transform
(:class:`~areapo_torchrl.transforms.QuadraticCostReward`), computed from ``("next", "state")`` and
``("next", "applied_torque")``, the clipped 2-joint torque that drove the step.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from areapo_torchrl.compile_once import compile_once
from areapo_torchrl.envs.dynamics import (
    PLANT_VECTOR_FIELDS,
    Plant,
    PlantBatch,
    PlantParams,
    check_integration,
    clip_torque,
    step_clipped,
)
from areapo_torchrl.robots import ACTUATED_JOINTS, ROBOTS

__all__ = [
    "ACTION_MODES",
    "ACTUATED_JOINTS",
    "ROBOTS",
    "DoublePendulumEnv",
    "NonFiniteStateError",
    "action_to_joint_torque",
    "action_to_torque_matrix",
    "advance",
    "compiled_advance",
    "per_joint_torque_limits",
    "resolve_plant",
]

#: ``"normalized"``: action a ∈ [−1, 1] on the actuated joint(s), τ = limit·a. ``"joint_torque"``: action is
#: the full 2-joint torque in N m (what the evaluation protocol's reset controller applies to both joints).
ACTION_MODES: tuple[str, ...] = ("normalized", "joint_torque")
_DTYPES = (torch.float32, torch.float64)

ActionMode = Literal["normalized", "joint_torque"]


class NonFiniteStateError(FloatingPointError):
    """A simulated state became NaN or infinite; ``indices`` holds the batch indices of the bad rows."""

    def __init__(self, message: str, indices: list[tuple[int, ...]]):
        super().__init__(message)
        self.indices = indices


def action_to_torque_matrix(
    joints: tuple[int, ...],
    plant: PlantParams,
    dtype: torch.dtype,
    device: torch.device | str | None = None,
    limits: Sequence[float] | None = None,
) -> torch.Tensor:
    """S [k, 2] with τ = a @ S for normalised actions: row i puts limit_i·a_i on joint j = joints[i], with
    limit_i = ``limits[i]`` if given, else the plant's ``torque_limit[j]``."""
    if limits is not None and len(limits) != len(joints):
        raise ValueError(f"limits must give one torque limit per action entry ({len(joints)}), got {limits!r}")
    s = torch.zeros(len(joints), 2, dtype=dtype, device=device)
    for row, joint in enumerate(joints):
        s[row, joint] = plant.torque_limit[joint] if limits is None else limits[row]
    return s


def per_joint_torque_limits(robot: str, plant: PlantParams, passive_torque_limit: float) -> tuple[float, float]:
    """(τ1_max, τ2_max) of a one-action-per-joint policy of an AI Olympics ``robot``: the plant's limit on the
    actuated joint, ``passive_torque_limit`` on the passive one (ICRA 2025 hardware: acrobot [0.5, 6], pendubot
    [6, 0.5] N m)."""
    if robot not in ACTUATED_JOINTS or len(ACTUATED_JOINTS[robot]) != 1:
        raise ValueError(f"a passive torque limit needs a robot with one passive joint (acrobot, pendubot): {robot!r}")
    limit = float(passive_torque_limit)
    if not (math.isfinite(limit) and limit >= 0):
        raise ValueError(f"passive_torque_limit must be a finite number >= 0 (N m), got {passive_torque_limit!r}")
    active = ACTUATED_JOINTS[robot][0]
    if limit > plant.torque_limit[1 - active]:
        raise ValueError(
            f"passive_torque_limit must be <= the plant's limit on the passive joint "
            f"({plant.torque_limit[1 - active]} N m), got {passive_torque_limit!r}"
        )
    return tuple(float(plant.torque_limit[j]) if j == active else limit for j in (0, 1))  # type: ignore[return-value]


def resolve_plant(plant: str | PlantParams) -> PlantParams:
    """A :class:`PlantParams` from a preset name (see ``PlantParams.presets()``) or a ``PlantParams``."""
    if isinstance(plant, PlantParams):
        return plant
    if isinstance(plant, str):
        return PlantParams.from_preset(plant)
    raise TypeError(f"plant must be a preset name {list(PlantParams.presets())} or a PlantParams, got {plant!r}")


def action_to_joint_torque(action: torch.Tensor, action_to_torque: torch.Tensor, plant: Plant) -> torch.Tensor:
    """``τ = clip(a·S, ±τ_max)`` [..., 2] for the action [..., k] and the map ``S`` [k, 2].

    ``a·S`` is a broadcast sum, bit-identical to ``a @ S`` (each output has at most one non-zero product), so
    that ``torch.compile`` can fuse it with the dynamics.
    """
    return clip_torque((action.unsqueeze(-1) * action_to_torque).sum(-2), plant)


def advance(
    state: torch.Tensor,
    action: torch.Tensor,
    action_to_torque: torch.Tensor,
    plant: Plant,
    dt: float,
    integrator: str,
    substeps: int = 1,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """One env step, pure: ``τ = clip(a·S)``, ``x' = step(x, τ)``; returns (τ, x', ``isfinite(Σ x')``).

    With ``substeps`` n > 1 the step integrates n steps of dt/n under the same τ (zero-order hold): the same
    trajectory as n control steps of dt/n that repeat the action. The hardware plant needs it at dt = 0.01 (its
    Coulomb friction is too stiff for one RK4 step: ``docs/hardware_stage.md``).

    The flag is a cheap screen (one reduction, ~5x faster than ``isfinite(x').all()`` on CPU): it is True when
    every entry is finite, unless the finite entries sum to an overflow; False always needs an exact check.
    """
    torque = action_to_joint_torque(action.to(state.dtype), action_to_torque, plant)
    next_state = step_clipped(state, torque, plant, dt, integrator, substeps)  # τ is clipped: no second clip
    return torque, next_state, torch.isfinite(next_state.sum())


def _advance_columns(
    state_columns: torch.Tensor,
    action_columns: torch.Tensor,
    action_to_torque: torch.Tensor,
    plant: Plant,
    dt: float,
    integrator: str,
    substeps: int = 1,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """:func:`advance` of the state and action given column-major, ``[4, ...]`` and ``[k, ...]``."""
    state, action = state_columns.movedim(0, -1), action_columns.movedim(0, -1)
    return advance(state, action, action_to_torque, plant, dt, integrator, substeps)


def compiled_advance(
    state: torch.Tensor,
    action: torch.Tensor,
    action_to_torque: torch.Tensor,
    plant: Plant,
    dt: float,
    integrator: str,
    substeps: int = 1,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """:func:`advance` as one ``torch.compile``-d kernel (same maths; fused, so not bit-identical to eager).

    The kernel reads the state and action column-major (one contiguous copy each, made here): inductor's CPU
    code vectorises only contiguous loads, and reading the interleaved ``[..., 4]`` rows makes the kernel
    2-3x slower at batch >= 4096 (measured with ``benchmarks/env_throughput.py``). Outputs are ``[..., 2]``,
    ``[..., 4]`` as from :func:`advance`.
    """
    columns = (state.movedim(-1, 0).contiguous(), action.movedim(-1, 0).contiguous())
    return compile_once(_advance_columns)(*columns, action_to_torque, plant, dt, integrator, substeps)


def _check_choice(name: str, value: object, allowed: Sequence[str]) -> None:
    if value not in allowed:
        raise ValueError(f"unknown {name} {value!r}; allowed: {list(allowed)}")


class DoublePendulumEnv(EnvBase):
    """Vectorised RealAIGym double pendulum (stateless: the state travels in the tensordict).

    Args:
        robot: ``"acrobot"`` (elbow actuated), ``"pendubot"`` (shoulder actuated) or ``"double_pendulum"``
            (both joints).
        plant: a preset name of :meth:`PlantParams.presets` or a :class:`PlantParams`. Default: the ICRA 2025
            simulation plant ``"design_C.1/model_1.1"`` (frictionless, ±6 N m on both joints).
        dt: integration (= control) step in seconds; default 0.002 s, the ICRA 2025 evaluation's step, so that a bare
            env steps as the official simulator does. :func:`~areapo_torchrl.envs.make_training_env` defaults to
            0.01 s instead: the training step of the authors' published code (``configs/env/icra2025.yaml``).
        integrator: ``"rk4"`` or ``"euler"``.
        substeps: n ≥ 1 integration steps of dt/n per env step, under the step's torque (default 1). The hardware
            plant's Coulomb friction needs dt/n ≤ 0.002 s with RK4 (``docs/hardware_stage.md``).
        batch_size: any shape (``()`` for a single pendulum); the env is batch-locked.
        device, dtype: where and in which precision (float32 or float64) the state lives.
        action_mode: ``"normalized"`` (default): action [..., k] ∈ [−1, 1] on the k actuated joints
            (k = 1, or 2 for ``double_pendulum``), joint torque = ``torque_limit[j]·a``, 0 on the passive one.
            ``"joint_torque"``: action [..., 2] is the full joint torque in N m for both joints (clipped to
            ±torque_limit), e.g. for a controller that also drives the passive joint.
        passive_torque_limit: τ_p ≥ 0 [N m], acrobot and pendubot in ``"normalized"`` mode only. 0 (default):
            one action, on the actuated joint. τ_p > 0: one action per joint, [..., 2] ∈ [−1, 1] in joint order,
            torque = (τ1_max, τ2_max)·a with the plant's limit on the actuated joint and τ_p on the passive one
            (the ICRA 2025 hardware controllers: 0.5 N m, i.e. [0.5, 6] acrobot, [6, 0.5] pendubot).
        initial_state: the state every reset returns before any reset transform (default: hanging at rest,
            the evaluation protocol's ``x0``); 4 numbers.
        check_finite: if True (default), a step that produces a NaN/inf state raises
            :class:`NonFiniteStateError` naming the batch indices; if False, no check is made (faster; the
            caller is responsible).
        compile_dynamics: if True, the step (torque mapping, clip, integration, finiteness test) runs as one
            ``torch.compile``-d kernel of :func:`advance` (same maths, fused; the first step of each new
            shape/dtype/plant compiles for a few seconds). False (default): eager.
        per_env_params: if True, each env has its own plant parameters, carried in the tensordict under
            ``"plant_params"`` [..., 16] (in ``dtype``, columns :data:`~.dynamics.PLANT_VECTOR_FIELDS`, stepped as a
            :class:`~.dynamics.PlantBatch` sharing ``plant``'s torque limit). A reset sets them to ``plant``'s (a
            transform such as :class:`~areapo_torchrl.transforms.PlantRandomization` then redraws them), or, with
            ``reset(td, set_state=True)``, takes ``td["plant_params"]`` where given.
        seed: seeds :attr:`generator` (the env's random stream, shared by the package's random transforms
            that were given no generator of their own); None draws a seed from torch's global RNG.

    Keys: ``"state"`` [..., 4] (raw, unwrapped), ``"applied_torque"`` [..., 2] (the clipped joint torque of
    the last step; 0 after a reset), ``"action"``, ``"reward"`` (0; see the module docstring), ``"done"``,
    ``"terminated"`` (always False), ``"truncated"``.

    ``reset(td, set_state=True)`` starts from ``td["state"]`` instead of ``initial_state`` (a reset
    transform such as :class:`~areapo_torchrl.transforms.GaussianReset` still overrides it).

    Example:
        >>> import torch
        >>> from areapo_torchrl.envs import DoublePendulumEnv
        >>> env = DoublePendulumEnv("acrobot", batch_size=[2])  # elbow actuated, dt 0.002 s
        >>> td = env.reset()  # hanging at rest
        >>> td["state"]
        tensor([[0., 0., 0., 0.],
                [0., 0., 0., 0.]])
        >>> td["action"] = torch.ones(2, 1)  # normalised action: full torque
        >>> env.step(td)["next", "applied_torque"]  # 6 N m on the elbow, none on the shoulder
        tensor([[0., 6.],
                [0., 6.]])
    """

    batch_locked = True
    _supports_set_state = True

    def __init__(
        self,
        robot: str = "acrobot",
        plant: str | PlantParams = "design_C.1/model_1.1",
        *,
        dt: float = 0.002,
        integrator: str = "rk4",
        substeps: int = 1,
        batch_size: Sequence[int] | torch.Size | int = (),
        device: torch.device | str = "cpu",
        dtype: torch.dtype = torch.float32,
        action_mode: ActionMode = "normalized",
        passive_torque_limit: float = 0.0,
        initial_state: Sequence[float] = (0.0, 0.0, 0.0, 0.0),
        check_finite: bool = True,
        compile_dynamics: bool = False,
        per_env_params: bool = False,
        seed: int | None = None,
    ):
        _check_choice("robot", robot, ROBOTS)
        check_integration(dt, integrator, substeps)
        _check_choice("action_mode", action_mode, ACTION_MODES)
        if dtype not in _DTYPES:
            raise TypeError(f"dtype must be one of {list(_DTYPES)}, got {dtype!r}")
        if isinstance(batch_size, int):
            batch_size = (batch_size,)
        batch_size = torch.Size(batch_size)
        if any(n <= 0 for n in batch_size):
            raise ValueError(f"batch_size entries must be > 0, got {tuple(batch_size)}")
        device = torch.device(device)
        super().__init__(device=device, batch_size=batch_size)
        self.robot = robot
        self.plant = resolve_plant(plant)
        self.dt = float(dt)
        self.substeps = substeps
        self.integrator = integrator
        self.dtype = dtype
        self.action_mode = action_mode
        self.check_finite = bool(check_finite)
        self.compile_dynamics = bool(compile_dynamics)
        self.per_env_params = bool(per_env_params)
        self.actuated_joints = ACTUATED_JOINTS[robot]
        if (
            isinstance(passive_torque_limit, bool)
            or not isinstance(passive_torque_limit, (int, float))
            or not (math.isfinite(passive_torque_limit) and passive_torque_limit >= 0)
        ):
            raise ValueError(f"passive_torque_limit must be a finite number >= 0 (N m), got {passive_torque_limit!r}")
        self.passive_torque_limit = float(passive_torque_limit)
        if self.passive_torque_limit > 0 and (action_mode != "normalized" or robot == "double_pendulum"):
            raise ValueError(
                f"passive_torque_limit > 0 needs action_mode='normalized' and robot 'acrobot' or 'pendubot', got "
                f"{passive_torque_limit!r} with action_mode={action_mode!r}, robot={robot!r}"
            )
        self._joint_limits = (
            per_joint_torque_limits(robot, self.plant, self.passive_torque_limit) if self.passive_torque_limit else ()
        )
        initial = torch.as_tensor(initial_state, dtype=dtype, device=device)
        if initial.shape != (4,) or not torch.isfinite(initial).all():
            raise ValueError(f"initial_state must be 4 finite numbers (q1, q2, q1dot, q2dot), got {initial_state!r}")
        self.register_buffer("initial_state", initial)
        self.register_buffer("action_to_torque", self._action_to_torque_matrix())
        self.generator = torch.Generator(device=device)
        self._make_specs()
        if seed is None:
            seed = int(torch.randint(0, 2**62, (), dtype=torch.int64).item())
        self.set_seed(seed)

    # ----------------------------------------------------------------------------------------- set-up
    @property
    def action_dim(self) -> int:
        """Last dimension of the action: 2 in ``joint_torque`` mode or with a passive torque limit, else the number
        of actuated joints."""
        return len(self.action_joints)

    @property
    def action_joints(self) -> tuple[int, ...]:
        """The joint each action entry drives: (0, 1) in ``joint_torque`` mode or with a passive torque limit, else
        the actuated joints."""
        if self.action_mode == "joint_torque" or self.passive_torque_limit > 0:
            return (0, 1)
        return self.actuated_joints

    @property
    def torque_limit(self) -> tuple[float, ...]:
        """|τ| bound of each action entry in N m (the plant's limit of the joint it drives; τ_p on a passive one)."""
        if self.passive_torque_limit > 0:
            return self._joint_limits
        return tuple(float(self.plant.torque_limit[j]) for j in self.action_joints)

    def _action_to_torque_matrix(self) -> torch.Tensor:
        """S [k, 2] with τ = a @ S: row i puts limit_i·a_i on joint ``action_joints[i]`` (N m: I)."""
        if self.action_mode == "joint_torque":
            return torch.eye(2, dtype=self.dtype, device=self.device)
        return action_to_torque_matrix(self.action_joints, self.plant, self.dtype, self.device, self.torque_limit)

    def _make_specs(self) -> None:
        bs, dev, dt = self.batch_size, self.device, self.dtype
        state = Unbounded(shape=(*bs, 4), dtype=dt, device=dev)
        self.observation_spec = Composite(
            state=state, applied_torque=Unbounded(shape=(*bs, 2), dtype=dt, device=dev), shape=bs, device=dev
        )
        self.state_spec = Composite(state=state.clone(), shape=bs, device=dev)
        if self.per_env_params:
            params = Unbounded(shape=(*bs, len(PLANT_VECTOR_FIELDS)), dtype=dt, device=dev)
            self.observation_spec["plant_params"] = params
            self.state_spec["plant_params"] = params.clone()
        if self.action_mode == "joint_torque":
            low, high = -torch.tensor(self.torque_limit), torch.tensor(self.torque_limit)
            low, high = low.expand(*bs, 2), high.expand(*bs, 2)
        else:
            low, high = -1.0, 1.0
        self.action_spec = Bounded(low=low, high=high, shape=(*bs, self.action_dim), dtype=dt, device=dev)
        self.reward_spec = Unbounded(shape=(*bs, 1), dtype=dt, device=dev)
        flag = Categorical(2, shape=(*bs, 1), dtype=torch.bool, device=dev)
        self.done_spec = Composite(done=flag, terminated=flag.clone(), truncated=flag.clone(), shape=bs, device=dev)

    def _set_seed(self, seed: int | None) -> None:
        if seed is None:
            self.generator.seed()
        else:
            self.generator.manual_seed(int(seed))

    # ------------------------------------------------------------------------------------ dynamics
    def joint_torque(self, action: torch.Tensor) -> torch.Tensor:
        """The clipped 2-joint torque [..., 2] (N m) that ``action`` [..., action_dim] applies."""
        if not isinstance(action, torch.Tensor):
            raise TypeError(f"action must be a torch.Tensor, got {type(action).__name__}")
        if action.ndim == 0 or action.shape[-1] != self.action_dim:
            raise ValueError(
                f"action must have shape [..., {self.action_dim}] for robot={self.robot!r}, "
                f"action_mode={self.action_mode!r}; got {tuple(action.shape)}"
            )
        return action_to_joint_torque(action.to(self.dtype), self.action_to_torque, self.plant)

    def _check_input(self, name: str, x: torch.Tensor, size: int) -> None:
        if x.device != self.device:
            raise ValueError(f"{name} is on device {x.device}, but the env runs on {self.device}")
        if x.shape != (*self.batch_size, size):
            raise ValueError(f"{name} must have shape {(*self.batch_size, size)}, got {tuple(x.shape)}")

    def _raise_if_non_finite(self, next_state: torch.Tensor, state: torch.Tensor, torque: torch.Tensor) -> None:
        bad = ~torch.isfinite(next_state).all(-1)
        idx = [tuple(int(i) for i in row) for row in torch.nonzero(bad)]
        if not idx:  # the screen of `advance` fired on an overflowing sum of finite entries
            return
        first = idx[0]
        raise NonFiniteStateError(
            f"non-finite state after a step at batch indices {idx[:10]}{' ...' if len(idx) > 10 else ''} "
            f"({len(idx)} of {bad.numel()}); e.g. at {first}: state {state[first].tolist()} with torque "
            f"{torque[first].tolist()} -> {next_state[first].tolist()}. Check the input state and dt",
            idx,
        )

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        state = tensordict.get("state")
        action = tensordict.get("action")
        self._check_input("state", state, 4)
        self._check_input("action", action, self.action_dim)
        run = compiled_advance if self.compile_dynamics else advance
        params = tensordict.get("plant_params") if self.per_env_params else None
        plant = self.plant if params is None else PlantBatch(params, self.plant.torque_limit)
        torque, next_state, finite = run(
            state, action, self.action_to_torque, plant, self.dt, self.integrator, self.substeps
        )
        if self.check_finite and not bool(finite):
            self._raise_if_non_finite(next_state, state, torque)
        out = self._output(next_state, torque, params)
        out.set("reward", torch.zeros((*self.batch_size, 1), dtype=self.dtype, device=self.device))
        return out

    def _reset(self, tensordict: TensorDictBase | None, set_state: bool = False, **kwargs) -> TensorDictBase:
        if kwargs:
            raise TypeError(f"unexpected reset arguments {sorted(kwargs)}")
        shape = (*self.batch_size, 4)
        if set_state:
            if tensordict is None or "state" not in tensordict.keys():
                raise ValueError('reset(set_state=True) needs a tensordict with a "state" entry')
            state = tensordict.get("state").to(self.dtype)
            self._check_input("state", state, 4)
            if not torch.isfinite(state).all():
                raise ValueError("reset(set_state=True) got a non-finite state")
            state = state.clone()
        else:
            state = self.initial_state.expand(shape).clone()
        params = None
        if self.per_env_params:
            given = tensordict.get("plant_params", None) if set_state and tensordict is not None else None
            params = self._nominal_params() if given is None else self._checked_params(given)
        torque = torch.zeros((*self.batch_size, 2), dtype=self.dtype, device=self.device)
        return self._output(state, torque, params)

    def _nominal_params(self) -> torch.Tensor:
        return PlantBatch.nominal(self.plant, self.batch_size, dtype=self.dtype, device=self.device).values

    def _checked_params(self, params: torch.Tensor) -> torch.Tensor:
        params = params.to(self.dtype)
        self._check_input("plant_params", params, len(PLANT_VECTOR_FIELDS))
        return PlantBatch(params.clone(), self.plant.torque_limit).check().values

    def _output(
        self, state: torch.Tensor, applied_torque: torch.Tensor, plant_params: torch.Tensor | None = None
    ) -> TensorDict:
        """The env's output entries: the state, the applied torque, the per-env plant parameters (if any), and
        all done flags False (continuing task)."""
        flag = torch.zeros((*self.batch_size, 1), dtype=torch.bool, device=self.device)
        out = {
            "state": state,
            "applied_torque": applied_torque,
            "done": flag,
            "terminated": flag.clone(),
            "truncated": flag.clone(),
        }
        if plant_params is not None:
            out["plant_params"] = plant_params
        return TensorDict(out, batch_size=self.batch_size, device=self.device)

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(robot={self.robot!r}, dt={self.dt}, integrator={self.integrator!r}, "
            f"substeps={self.substeps}, "
            f"batch_size={tuple(self.batch_size)}, device={self.device}, dtype={self.dtype}, "
            f"action_mode={self.action_mode!r}, passive_torque_limit={self.passive_torque_limit}, "
            f"compile_dynamics={self.compile_dynamics})"
        )
