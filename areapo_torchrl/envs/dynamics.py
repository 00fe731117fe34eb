"""Double-pendulum rigid-body dynamics of the RealAIGym plant, as pure batched torch functions.

The equations follow ``double_pendulum/model/plant.py`` (``DoublePendulumPlant``) and ``docs/text/dynamics.rst``
of RealAIGym. Angles are measured from the free-hanging position (``q = 0`` hangs down, ``q1 = π, q2 = 0`` is
upright) and ``q2`` is relative to link 1. The state is ``x = (q1, q2, q̇1, q̇2)``.

    ẋ = [ q̇ ;  M(q)⁻¹ ( B·τ − C(q, q̇)·q̇ + G(q) − F(q̇) ) ],     B = I (as in the official plant)

    M11 = I1 + I2 + m2 l1² + 2 m2 l1 r2 cos q2 + gr² Ir + Ir
    M12 = M21 = I2 + m2 l1 r2 cos q2 − gr Ir
    M22 = I2 + gr² Ir
    C   = [[−2 m2 l1 r2 sin q2 · q̇2, −m2 l1 r2 sin q2 · q̇2], [m2 l1 r2 sin q2 · q̇1, 0]]
    G1  = −m1 g r1 sin q1 − m2 g (l1 sin q1 + r2 sin(q1 + q2)),   G2 = −m2 g r2 sin(q1 + q2)
    F_i = b_i q̇_i + cf_i arctan(100 q̇_i)

Every function takes tensors with arbitrary leading (batch) dimensions, in float32 or float64, on any device,
and is differentiable. On small CPU batches (up to ``NUMPY_MAX_ROWS`` envs) that autograd need not see,
:func:`step` runs its arithmetic in numpy on the tensors' memory, with the same bits (``docs/env_speed.md``).
Torque is the full 2-joint vector ``τ = (τ1, τ2)``: which joint is actuated is a property of the task (acrobot:
elbow, pendubot: shoulder), not of the plant.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass, fields, replace
from types import ModuleType
from typing import Any, Literal, NamedTuple

import numpy as np
import torch

from areapo_torchrl import kinematics

__all__ = [
    "INTEGRATORS",
    "PLANT_VECTOR_FIELDS",
    "PlantBatch",
    "PlantParams",
    "check_integration",
    "coriolis_matrix",
    "end_effector_height",
    "fold_plant",
    "forward_dynamics",
    "forward_kinematics",
    "friction_vector",
    "gravity_vector",
    "joint_accelerations",
    "mass_matrix",
    "step",
    "step_clipped",
]

Integrator = Literal["rk4", "euler"]
INTEGRATORS: tuple[str, ...] = ("rk4", "euler")

Pair = tuple[float, float]


@dataclass(frozen=True)
class PlantParams:
    """Physical parameters of the double pendulum (RealAIGym ``model_parameters`` names).

    Attributes:
        m: link masses (m1, m2) [kg].
        l: link lengths (l1, l2) [m].
        r: distances of the centres of mass from the joints (r1, r2) [m].
        I: link inertias about their joints (I1, I2) [kg m²].
        Ir: motor rotor inertia [kg m²].
        gr: gear ratio.
        b: viscous damping (b1, b2) [N m s].
        cf: Coulomb friction (cf1, cf2) [N m].
        g: gravity [m/s²].
        torque_limit: per-joint torque clip applied by the simulator (τ1_max, τ2_max) [N m].
        torque_gain: k > 0, the motors apply k·τ (B = k·I); 1 for every identified plant (a model error to
            randomise, see :class:`PlantBatch`).
    """

    m: Pair
    l: Pair
    r: Pair
    I: Pair
    Ir: float = 0.0
    gr: float = 1.0
    b: Pair = (0.0, 0.0)
    cf: Pair = (0.0, 0.0)
    g: float = 9.81
    torque_limit: Pair = (6.0, 6.0)
    torque_gain: float = 1.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            values = value if isinstance(value, tuple) else (value,)
            if isinstance(value, tuple) and len(value) != 2:
                raise ValueError(f"PlantParams.{f.name} must have 2 entries (one per joint), got {value!r}")
            if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
                raise ValueError(f"PlantParams.{f.name} must be finite numbers, got {value!r}")
        for name in ("m", "l", "I"):
            if min(getattr(self, name)) <= 0:
                raise ValueError(f"PlantParams.{name} must be > 0, got {getattr(self, name)!r}")
        for name in ("r", "b", "cf", "torque_limit"):
            if min(getattr(self, name)) < 0:
                raise ValueError(f"PlantParams.{name} must be >= 0, got {getattr(self, name)!r}")
        if self.Ir < 0:
            raise ValueError(f"PlantParams.Ir must be >= 0, got {self.Ir!r}")
        if self.torque_gain <= 0:
            raise ValueError(f"PlantParams.torque_gain must be > 0, got {self.torque_gain!r}")

    @classmethod
    def presets(cls) -> tuple[str, ...]:
        """Names accepted by :meth:`from_preset`."""
        return tuple(_PRESETS)

    @classmethod
    def from_preset(cls, name: str, **overrides: float | Pair) -> PlantParams:
        """A RealAIGym identified parameter set, with ``overrides`` applied (e.g. ``torque_limit=(6, 6)``).

        ``"design_C.1/model_1.1"`` is the ICRA 2025 simulation plant (Ir, b and cf zeroed, as in
        ``leaderboard/*/simulation_v3/sim_parameters.py``); ``"design_C.1/model_1.0"`` is the hardware-stage plant
        with motor inertia, damping and Coulomb friction. Both clip ±6 N m on both joints (``mpar_nolim``).
        """
        try:
            params = _PRESETS[name]
        except KeyError:
            raise ValueError(f"unknown plant preset {name!r}; allowed: {sorted(_PRESETS)}") from None
        return replace(params, **overrides)

    def as_vector(self) -> tuple[float, ...]:
        """(m1, m2, l1, l2, r1, r2, I1, I2, Ir, gr, b1, b2, cf1, cf2, g), the reference vectors' ``params`` order."""
        return (*self.m, *self.l, *self.r, *self.I, self.Ir, self.gr, *self.b, *self.cf, self.g)

    def as_batch_vector(self) -> tuple[float, ...]:
        """The :data:`PLANT_VECTOR_FIELDS` row of this plant: :meth:`as_vector` and the torque gain."""
        return (*self.as_vector(), self.torque_gain)


#: the columns of a :class:`PlantBatch` (``PlantParams.as_vector`` order, then the torque gain)
PLANT_VECTOR_FIELDS: tuple[str, ...] = (
    "m1", "m2", "l1", "l2", "r1", "r2", "I1", "I2", "Ir", "gr", "b1", "b2", "cf1", "cf2", "g", "torque_gain",
)  # fmt: skip
_PAIR_COLUMNS = {"m": 0, "l": 2, "r": 4, "I": 6, "b": 10, "cf": 12}
_SCALAR_COLUMNS = {"Ir": 8, "gr": 9, "g": 14, "torque_gain": 15}
# allowed values per column, as PlantParams checks them: > 0, or >= 0
_POSITIVE_COLUMNS = ("m1", "m2", "l1", "l2", "I1", "I2", "gr", "torque_gain")


@dataclass(frozen=True, eq=False)
class PlantBatch:
    """Per-env plant parameters: ``values`` [*B, 16] (columns :data:`PLANT_VECTOR_FIELDS`; float32 or float64),
    with one torque limit shared by all (the motor driver's clip, not the plant's).

    Every function of this module accepts it where it accepts a :class:`PlantParams`; the constants are folded
    from the columns in float64 (as Python folds a ``PlantParams``' floats) and cast to the state's dtype, so env
    ``i`` of a batch steps bit for bit as ``PlantParams`` ``batch.params(i)`` does (for float32 values, the plant of
    the float32-rounded numbers). The fields (``m``, ``l``, ``r``, ``I``, ``b``, ``cf``: pairs of
    [*B] columns; ``Ir``, ``gr``, ``g``, ``torque_gain``: [*B]) read like ``PlantParams``'. Values are not
    checked on construction (the env builds one per step); :meth:`check` does.
    """

    values: torch.Tensor
    torque_limit: Pair = (6.0, 6.0)

    def __post_init__(self) -> None:
        _check_last_dim("PlantBatch.values", self.values, len(PLANT_VECTOR_FIELDS))

    @classmethod
    def from_params(
        cls, params: Sequence[PlantParams], *, dtype: torch.dtype = torch.float64, device: torch.device | str = "cpu"
    ) -> PlantBatch:
        """One row per ``PlantParams`` (all with one torque limit)."""
        params = list(params)
        if not params or not all(isinstance(p, PlantParams) for p in params):
            raise TypeError("params must be a non-empty sequence of PlantParams")
        limits = {p.torque_limit for p in params}
        if len(limits) != 1:
            raise ValueError(f"all plants of a PlantBatch share one torque limit, got {sorted(limits)}")
        values = torch.tensor([p.as_batch_vector() for p in params], dtype=dtype, device=device)
        return cls(values, params[0].torque_limit)

    @classmethod
    def nominal(
        cls,
        p: PlantParams,
        batch_shape: Sequence[int] = (),
        *,
        dtype: torch.dtype = torch.float64,
        device: torch.device | str = "cpu",
    ) -> PlantBatch:
        """``p`` repeated over ``batch_shape``."""
        row = torch.tensor(p.as_batch_vector(), dtype=dtype, device=device)
        return cls(row.expand(*batch_shape, row.numel()).clone(), p.torque_limit)

    @property
    def batch_shape(self) -> torch.Size:
        return self.values.shape[:-1]

    def __getattr__(self, name: str) -> Any:
        if name in _PAIR_COLUMNS:
            i = _PAIR_COLUMNS[name]
            return self.values[..., i], self.values[..., i + 1]
        if name in _SCALAR_COLUMNS:
            return self.values[..., _SCALAR_COLUMNS[name]]
        raise AttributeError(name)

    def params(self, index: int | tuple[int, ...]) -> PlantParams:
        """Row ``index`` as a :class:`PlantParams` (raises ValueError where the row is not a valid plant)."""
        row = [float(v) for v in self.values[index].reshape(-1).tolist()]
        if len(row) != len(PLANT_VECTOR_FIELDS):
            raise ValueError(f"index {index!r} does not pick one row of a batch of shape {tuple(self.batch_shape)}")
        v = dict(zip(PLANT_VECTOR_FIELDS, row))
        pair = lambda a, b: (v[a], v[b])  # noqa: E731
        return PlantParams(
            m=pair("m1", "m2"), l=pair("l1", "l2"), r=pair("r1", "r2"), I=pair("I1", "I2"), Ir=v["Ir"], gr=v["gr"],
            b=pair("b1", "b2"), cf=pair("cf1", "cf2"), g=v["g"], torque_limit=self.torque_limit,
            torque_gain=v["torque_gain"],
        )  # fmt: skip

    def check(self) -> PlantBatch:
        """Raises ValueError naming the first bad column (non-finite; m, l, I, gr, torque_gain <= 0; other
        columns < 0) and the rows where it is bad; returns ``self``."""
        for j, name in enumerate(PLANT_VECTOR_FIELDS):
            column = self.values[..., j]
            positive = name in _POSITIVE_COLUMNS
            bad = ~torch.isfinite(column) | ((column <= 0) if positive else (column < 0))
            if bad.any():
                rows = [tuple(int(i) for i in r) for r in torch.nonzero(bad)][:5]
                raise ValueError(
                    f"plant parameter {name} must be a finite number {'> 0' if positive else '>= 0'}; "
                    f"got {column[bad].reshape(-1)[:5].tolist()} at batch indices {rows}"
                )
        return self


Plant = PlantParams | PlantBatch


_DESIGN_C1 = dict(
    m=(0.5234602302310271, 0.6255677234174437),
    l=(0.2, 0.3),
    r=(0.2, 0.25569305436052964),
    I=(0.031887199591513114, 0.05086984812807257),
    gr=6.0,
    g=9.81,
    torque_limit=(6.0, 6.0),
)
_PRESETS: dict[str, PlantParams] = {
    "design_C.1/model_1.1": PlantParams(**_DESIGN_C1, Ir=0.0, b=(0.0, 0.0), cf=(0.0, 0.0)),
    "design_C.1/model_1.0": PlantParams(
        **_DESIGN_C1, Ir=6.287203962819607e-05, b=(0.001, 0.001), cf=(0.16, 0.12)
    ),
}


def _check_last_dim(name: str, x: torch.Tensor, size: int) -> None:
    if not isinstance(x, torch.Tensor):
        raise TypeError(f"{name} must be a torch.Tensor, got {type(x).__name__}")
    if x.ndim == 0 or x.shape[-1] != size:
        raise ValueError(f"{name} must have shape [..., {size}], got {tuple(x.shape)}")


def _is_zero(x: object) -> bool:
    """A Python/numpy scalar 0 (a term the plant does not have); tensors and arrays are never "zero" here."""
    return isinstance(x, numbers.Real) and x == 0


def _is_one(x: object) -> bool:
    return isinstance(x, numbers.Real) and x == 1


class _Folded(NamedTuple):
    """The plant's constants as they enter the equations (folded once; floats, or per-env tensors [*B]).

    M11 = m11_0 + m11_cos·cos q2, M12 = m12_0 + m12_cos·cos q2, M22 = m22, h = m12_cos·sin q2,
    G1 = g1·sin q1 − g2·sin(q1 + q2), G2 = −g2·sin(q1 + q2), F_i = b_i q̇_i + cf_i arctan(100 q̇_i), B = gain·I.
    """

    m11_0: Any
    m11_cos: Any
    m12_0: Any
    m12_cos: Any
    m22: Any
    g1: Any
    g2: Any
    b: tuple[Any, Any]
    cf: tuple[Any, Any]
    gain: Any
    torque_limit: Pair | None = None
    coulomb_slope: Any = 100.0  # the 100 of arctan(100 q̇_i)


class _Columns:
    """The fields of a :class:`PlantBatch` read from its values transposed to ``[16, *B]`` (contiguous rows)."""

    def __init__(self, batch: PlantBatch) -> None:
        self.rows = batch.values.to(torch.float64).movedim(-1, 0).contiguous()

    def __getattr__(self, name: str) -> Any:
        if name in _PAIR_COLUMNS:
            i = _PAIR_COLUMNS[name]
            return self.rows[i], self.rows[i + 1]
        if name in _SCALAR_COLUMNS:
            return self.rows[_SCALAR_COLUMNS[name]]
        raise AttributeError(name)


def fold_plant(p: Plant, like: torch.Tensor | None = None) -> _Folded:
    """The plant's constants folded once (e.g. for the substeps of one env step); every function of this module
    takes the result where it takes ``p``. For a :class:`PlantBatch`, ``like`` (a state) gives the dtype and
    device the folded constants are cast to."""
    return _fold(p, like)


def _fold(p: Plant | _Folded, like: torch.Tensor | None = None) -> _Folded:
    """The folded constants of ``p``: a :class:`PlantParams` (floats: the expressions below, in float64 as
    Python evaluates them), a :class:`PlantBatch` (the same expressions on its float64 columns, then cast to
    ``like``'s dtype and device), or any object with the same fields (used as it is)."""
    if isinstance(p, _Folded):
        return p
    if isinstance(p, PlantParams):  # frozen: fold once per instance (the evaluation loop folds at every stage)
        cached = p.__dict__.get("_folded")
        if cached is None:
            cached = _fold_fields(p)
            object.__setattr__(p, "_folded", cached)
        return cached
    return _fold_fields(p, like)


def _fold_fields(p: Any, like: torch.Tensor | None = None) -> _Folded:
    src = _Columns(p) if isinstance(p, PlantBatch) else p
    (m1, m2), (l1, _), (r1, r2), (I1, I2) = src.m, src.l, src.r, src.I
    gr, Ir, g = src.gr, src.Ir, src.g
    folded = _Folded(
        I1 + I2 + m2 * l1**2 + gr**2 * Ir + Ir,
        2 * m2 * l1 * r2,
        I2 - gr * Ir,
        m2 * l1 * r2,
        I2 + gr**2 * Ir,
        -((m1 * r1 + m2 * l1) * g),
        m2 * g * r2,
        tuple(src.b),
        tuple(src.cf),
        getattr(src, "torque_gain", 1.0),
        getattr(p, "torque_limit", None),
    )
    if isinstance(p, PlantBatch) and like is not None:
        flat = (*folded[:7], *folded.b, *folded.cf, folded.gain)
        cast = torch.stack(flat).to(dtype=like.dtype, device=like.device).unbind(0)
        folded = _Folded(*cast[:7], cast[7:9], cast[9:11], cast[11], p.torque_limit)
    return folded


def _mass_entries(q2, c: _Folded, xp: ModuleType = torch):
    """(M11, M12, M22): M is symmetric and depends on q2 only; M22 is a constant."""
    cos2 = xp.cos(q2)
    return c.m11_0 + c.m11_cos * cos2, c.m12_0 + c.m12_cos * cos2, c.m22


def _gravity_entries(q1, q2, c: _Folded, xp: ModuleType = torch):
    """(G1, G2) = (−(m1 r1 + m2 l1) g sin q1 − m2 g r2 sin(q1 + q2), −m2 g r2 sin(q1 + q2))."""
    link2 = c.g2 * xp.sin(q1 + q2)
    return c.g1 * xp.sin(q1) - link2, -link2


def _coriolis_factor(q2, c: _Folded, xp: ModuleType = torch):
    """h = m2 l1 r2 sin q2, so that C = [[−2h q̇2, −h q̇2], [h q̇1, 0]]."""
    return c.m12_cos * xp.sin(q2)


def mass_matrix(q: torch.Tensor, p: Plant) -> torch.Tensor:
    """M(q) [..., 2, 2] from the joint angles ``q`` [..., 2]."""
    _check_last_dim("q", q, 2)
    m11, m12, m22 = _mass_entries(q[..., 1], _fold(p, q))
    m22 = torch.full_like(m11, m22) if isinstance(m22, numbers.Real) else torch.broadcast_to(m22, m11.shape)
    return torch.stack((torch.stack((m11, m12), -1), torch.stack((m12, m22), -1)), -2)


def coriolis_matrix(q: torch.Tensor, qd: torch.Tensor, p: Plant) -> torch.Tensor:
    """C(q, q̇) [..., 2, 2]."""
    _check_last_dim("q", q, 2)
    _check_last_dim("qd", qd, 2)
    h = _coriolis_factor(q[..., 1], _fold(p, q))
    qd1, qd2 = qd[..., 0], qd[..., 1]
    return torch.stack(
        (torch.stack((-2 * h * qd2, -h * qd2), -1), torch.stack((h * qd1, torch.zeros_like(h)), -1)), -2
    )


def gravity_vector(q: torch.Tensor, p: Plant) -> torch.Tensor:
    """G(q) [..., 2] (it enters ẍ with a plus sign: M q̈ = τ − C q̇ + G − F)."""
    _check_last_dim("q", q, 2)
    return torch.stack(_gravity_entries(q[..., 0], q[..., 1], _fold(p, q)), -1)


def _friction_entry(qd_i, joint: int, c: _Folded, xp: ModuleType = torch):
    """F_i = b_i q̇_i + cf_i arctan(100 q̇_i), or None where joint i has neither term (skips the work)."""
    b, cf = c.b[joint], c.cf[joint]
    if _is_zero(b) and _is_zero(cf):
        return None
    viscous = b * qd_i
    return viscous if _is_zero(cf) else viscous + cf * xp.arctan(c.coulomb_slope * qd_i)


def friction_vector(qd: torch.Tensor, p: Plant) -> torch.Tensor:
    """F(q̇) [..., 2] = b·q̇ + cf·arctan(100 q̇) (viscous plus smooth Coulomb friction)."""
    _check_last_dim("qd", qd, 2)
    c = _fold(p, qd)
    entries = [_friction_entry(qd[..., i], i, c) for i in range(2)]
    shape = qd.shape[:-1]
    return torch.stack([torch.zeros(shape).to(qd) if f is None else torch.broadcast_to(f, shape) for f in entries], -1)


def joint_accelerations(q1, q2, qd1, qd2, tau1, tau2, p: Plant | _Folded, xp: ModuleType = torch):
    """q̈ = M⁻¹ (B τ − C q̇ + G − F) per component, with no 2×2 tensors (a short chain of elementwise ops).

    ``(C q̇)1 = −h q̇2 (2 q̇1 + q̇2)``, ``(C q̇)2 = h q̇1²``; M⁻¹ by the 2×2 adjugate; B = gain·I (the identity for a
    :class:`PlantParams` with ``torque_gain`` 1). The arguments are same-shaped torch tensors (``xp=torch``) or
    numpy arrays (``xp=numpy``, whose per-operation overhead is lower for tiny batches); friction terms are
    skipped where the plant has none. ``p`` may hold per-env parameters (:class:`PlantBatch`).
    """
    c = _fold(p, q2 if isinstance(q2, torch.Tensor) else None)
    if not _is_one(c.gain):
        tau1, tau2 = tau1 * c.gain, tau2 * c.gain
    m11, m12, m22 = _mass_entries(q2, c, xp)
    link2 = c.g2 * xp.sin(q1 + q2)  # G2 = −link2, G1 = g1 sin q1 − link2 (as _gravity_entries, one negation less)
    h = _coriolis_factor(q2, c, xp)
    rhs1 = tau1 + h * qd2 * (qd1 + qd1 + qd2) + (c.g1 * xp.sin(q1) - link2)
    rhs2 = tau2 - h * qd1 * qd1 - link2
    f1, f2 = _friction_entry(qd1, 0, c, xp), _friction_entry(qd2, 1, c, xp)
    if f1 is not None:
        rhs1 = rhs1 - f1
    if f2 is not None:
        rhs2 = rhs2 - f2
    det = m11 * m22 - m12 * m12
    return (m22 * rhs1 - m12 * rhs2) / det, (m11 * rhs2 - m12 * rhs1) / det


def forward_dynamics(state: torch.Tensor, torque: torch.Tensor, p: Plant) -> torch.Tensor:
    """ẋ = f(x, τ) = (q̇, M⁻¹(τ − C q̇ + G − F)) [..., 4] for the state [..., 4] and joint torque [..., 2] (no clip)."""
    _check_last_dim("state", state, 4)
    _check_last_dim("torque", torque, 2)
    q1, q2, qd1, qd2 = state.unbind(-1)
    qdd1, qdd2 = joint_accelerations(q1, q2, qd1, qd2, *torque.unbind(-1), p)
    return torch.stack((qd1, qd2, qdd1, qdd2), -1)


def clip_torque(torque: torch.Tensor, p: Plant | _Folded) -> torch.Tensor:
    """Clip each joint's torque to ±``p.torque_limit`` (what the official simulator applies)."""
    _check_last_dim("torque", torque, 2)
    limit = torque.new_tensor(p.torque_limit)
    return torch.maximum(torch.minimum(torque, limit), -limit)


def check_integration(dt: float, integrator: str = "rk4", substeps: int = 1) -> float:
    """``dt`` as a float, after checking the integration settings that :func:`step` takes: ``dt`` a finite number
    > 0 (seconds), ``integrator`` one of :data:`INTEGRATORS`, ``substeps`` an integer ≥ 1. A bad one raises a
    ``ValueError`` that names it, its value and what is allowed."""
    if isinstance(dt, bool) or not isinstance(dt, numbers.Real) or not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a finite number > 0 (seconds), got {dt!r}")
    if integrator not in INTEGRATORS:
        raise ValueError(f"unknown integrator {integrator!r}; allowed: {list(INTEGRATORS)}")
    if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
        raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
    return float(dt)


def step(
    state: torch.Tensor,
    torque: torch.Tensor,
    p: Plant,
    dt: float,
    integrator: Integrator = "rk4",
    substeps: int = 1,
) -> torch.Tensor:
    """One zero-order-hold integration step ``x ← x + dt·k`` after clipping τ to ±torque limit on both joints.

    ``p`` is one plant (:class:`PlantParams`) or one per env (:class:`PlantBatch` [*B]); the plant's constants
    are folded once per step, and a torque gain k ≠ 1 scales the clipped torque once (B = k·I). With
    ``substeps`` n > 1, n such steps of dt/n under the same τ.

    RK4: ``k = (k1 + 2(k2 + k3) + k4)/6`` with ``k1 = f(x)``, ``k2 = f(x + dt/2·k1)``, ``k3 = f(x + dt/2·k2)``,
    ``k4 = f(x + dt·k3)``; Euler: ``k = f(x)`` (``Simulator.step`` of RealAIGym).
    """
    check_integration(dt, integrator, substeps)
    _check_last_dim("state", state, 4)
    torque = clip_torque(torque, p)
    # the state, torque and per-env plant broadcast; the rows of step_clipped need one batch shape
    shape = torch.broadcast_shapes(
        state.shape[:-1], torque.shape[:-1], *((p.batch_shape,) if isinstance(p, PlantBatch) else ())
    )
    if state.shape[:-1] != shape:
        state = state.expand(*shape, 4)
    if torque.shape[:-1] != shape:
        torque = torque.expand(*shape, 2)
    return step_clipped(state, torque, p, dt, integrator, substeps)


def step_clipped(
    state: torch.Tensor, torque: torch.Tensor, p: Plant | _Folded, dt: float, integrator: str, substeps: int = 1
) -> torch.Tensor:
    """:func:`step` of a torque already clipped (no argument checks): the env's inner loop.

    The stages work on the state as rows ``[4, *B]`` (a transposed view, no copy): each stage's state is one
    ``x + h·k`` on all four rows, each ``k`` one ``stack`` of its rows, and the RK4 sum runs on whole ``[4, *B]``
    tensors. The plant's float constants and the step sizes enter as 0-dim tensors of the state's dtype
    (cached): a Python number costs a scalar-wrapping dispatch in every operation, a 0-dim tensor does not,
    and both round the same (the constant is cast to the state's dtype first). Every entry goes through the
    same IEEE operations in the same order as the per-component formulas above, so the result does not
    depend on this layout bit for bit (``docs/env_speed.md``). Eager on small CPU batches, the same operations run
    in numpy on the tensors' memory (zero-copy; :func:`_runs_in_numpy`): a small batch is overhead-bound, and a
    numpy operation costs about a third of a torch dispatch. The transcendental functions stay torch's
    (:class:`_TorchTranscendentals`), so the bits are again the same (tested).
    """
    plant = _fold(p, state)
    h = dt / substeps
    sizes = (0.5 * h, h, 6.0)  # the stage step, the full step and the RK4 divisor
    if _runs_in_numpy(state, torque, plant):
        dtype = np.dtype(str(state.dtype).removeprefix("torch."))
        plant, sizes = _numpy_constants(plant, dtype), tuple(map(dtype.type, sizes))
        x, u = np.moveaxis(state.detach().numpy(), -1, 0), torque.detach().numpy()
        with np.errstate(all="ignore"):  # as torch: an overflow or 0/0 gives inf/nan silently (the env screens them)
            x = _integrate_substeps(x, u[..., 0], u[..., 1], plant, sizes, integrator, substeps, np)
        return torch.from_numpy(np.ascontiguousarray(np.moveaxis(x, 0, -1)))
    if not torch.compiler.is_compiling():
        plant, sizes = _tensor_constants(plant, state), _constants(sizes, state)
    x = _integrate_substeps(state.movedim(-1, 0), *torque.unbind(-1), plant, sizes, integrator, substeps, torch)
    return x.movedim(0, -1).contiguous()


def _integrate_substeps(x, tau1, tau2, plant: _Folded, sizes, integrator: str, substeps: int, xp: ModuleType) -> Any:
    """``substeps`` steps of the state rows ``x`` [4, *B] under one torque, scaled by a gain ≠ 1 once."""
    if not _is_one(plant.gain):
        tau1, tau2 = tau1 * plant.gain, tau2 * plant.gain
        plant = plant._replace(gain=1.0)
    for _ in range(substeps):
        x = _integrate_rows(x, tau1, tau2, plant, *sizes, integrator, xp)
    return x


#: :func:`step_clipped` runs its arithmetic in numpy on CPU batches of up to this many envs (``state[..., 0]``
#: entries); above it torch's kernels may use several threads. Set it to 0 to always use torch.
NUMPY_MAX_ROWS = 16384


def _runs_in_numpy(state: torch.Tensor, torque: torch.Tensor, plant: _Folded) -> bool:
    """Whether :func:`step_clipped` takes its numpy path: eager, CPU, a batch of at most ``NUMPY_MAX_ROWS``, one
    dtype, and nothing that autograd must see."""
    if torch.compiler.is_compiling() or state.device.type != "cpu" or torque.device.type != "cpu":
        return False
    if state.ndim < 2 or state.dtype not in _NUMPY_DTYPES or torque.dtype != state.dtype:
        return False
    if state.numel() > 4 * NUMPY_MAX_ROWS:
        return False
    per_env = [v for v in _constant_values(plant) if isinstance(v, torch.Tensor)]
    if any(v.device.type != "cpu" or v.dtype != state.dtype for v in per_env):
        return False
    return not (torch.is_grad_enabled() and any(t.requires_grad for t in (state, torque, *per_env)))


_NUMPY_DTYPES = (torch.float32, torch.float64)


def _constant_values(c: _Folded) -> tuple:
    return (*c[:7], *c.b, *c.cf, c.gain, c.coulomb_slope)


class _TorchTranscendentals:
    """``sin``, ``cos`` and ``arctan`` of numpy arrays, computed by torch's kernels on the arrays' memory (no
    copy in or out). numpy's own float32 ``sin``/``cos`` round differently from torch's; its ``+ − × ÷`` do not
    (correctly rounded), so the numpy path keeps every bit of the torch path."""

    @staticmethod
    def sin(a: Any) -> Any:
        return torch.sin(torch.from_numpy(a)).numpy()

    @staticmethod
    def cos(a: Any) -> Any:
        return torch.cos(torch.from_numpy(a)).numpy()

    @staticmethod
    def arctan(a: Any) -> Any:
        return torch.arctan(torch.from_numpy(a)).numpy()


def _numpy_constants(c: _Folded, dtype: np.dtype) -> _Folded:
    """``c`` for the numpy path: floats as numpy scalars of ``dtype`` (cast first, as the torch path's 0-dim
    tensors), per-env tensors as numpy views; zeros and ones stay Python numbers (a term the plant lacks is
    skipped, a unit torque gain applies nothing)."""

    def cast(v: Any) -> Any:
        if isinstance(v, torch.Tensor):
            return v.detach().numpy()
        return v if _is_zero(v) or _is_one(v) else dtype.type(v)

    flat = [cast(v) for v in _constant_values(c)]
    named = dict(zip(c._fields[:7], flat[:7]))
    return c._replace(**named, b=tuple(flat[7:9]), cf=tuple(flat[9:11]), gain=flat[11], coulomb_slope=flat[12])


def _integrate_rows(x, tau1, tau2, plant: _Folded, half, full, six, integrator: str, xp: ModuleType = torch) -> Any:
    """One RK4 (or Euler) step of the state rows ``x`` [4, *B]; returns the next rows [4, *B]. ``xp=numpy``:
    ``x`` and the rest are numpy arrays (:func:`step_clipped`'s numpy path)."""
    stack, funcs = (np.stack, _TorchTranscendentals) if xp is np else (torch.stack, torch)

    def f(xs):  # ẋ at the rows xs, as rows
        q1, q2, w1, w2 = xs
        return stack((w1, w2, *joint_accelerations(q1, q2, w1, w2, tau1, tau2, plant, funcs)))

    k = f(x)
    if integrator != "euler":
        k2 = f(x + half * k)
        k3 = f(x + half * k2)
        k4 = f(x + full * k3)
        k23 = k2 + k3
        k = (k + (k23 + k23) + k4) / six
    return x + full * k


_CONSTANTS: dict[tuple, tuple[torch.Tensor, ...]] = {}


def _constants(values: tuple[float, ...], like: torch.Tensor) -> tuple[torch.Tensor, ...]:
    """``values`` as 0-dim tensors of ``like``'s dtype and device (cached; a few entries per plant and dt)."""
    key = (values, like.dtype, like.device)
    cached = _CONSTANTS.get(key)
    if cached is None:
        if len(_CONSTANTS) >= 256:
            _CONSTANTS.clear()
        cached = tuple(torch.tensor(v, dtype=like.dtype, device=like.device) for v in values)
        _CONSTANTS[key] = cached
    return cached


def _tensor_constants(c: _Folded, like: torch.Tensor) -> _Folded:
    """``c`` with its float constants as 0-dim tensors (see :func:`step_clipped`); zeros stay Python zeros (a
    friction term the plant lacks is skipped), per-env tensors stay as they are."""
    flat = (*c[:7], *c.b, *c.cf, c.coulomb_slope)
    floats = tuple(v for v in flat if isinstance(v, numbers.Real) and not _is_zero(v))
    if not floats:
        return c
    it = iter(_constants(floats, like))
    out = [next(it) if isinstance(v, numbers.Real) and not _is_zero(v) else v for v in flat]
    return c._replace(
        **dict(zip(c._fields[:7], out[:7])), b=tuple(out[7:9]), cf=tuple(out[9:11]), coulomb_slope=out[11]
    )


def forward_kinematics(q: torch.Tensor, p: PlantParams) -> tuple[torch.Tensor, torch.Tensor]:
    """Elbow and end-effector positions ``(x, y)`` [..., 2] with the base at the origin and y pointing up.

    ``ee1 = (l1 sin q1, −l1 cos q1)``, ``ee2 = ee1 + (l2 sin(q1 + q2), −l2 cos(q1 + q2))``.
    """
    _check_last_dim("q", q, 2)
    l1, l2 = p.l
    q1, q12 = q[..., 0], q[..., 0] + q[..., 1]
    elbow = torch.stack((l1 * torch.sin(q1), -l1 * torch.cos(q1)), -1)
    ee = elbow + torch.stack((l2 * torch.sin(q12), -l2 * torch.cos(q12)), -1)
    return elbow, ee


def end_effector_height(state: torch.Tensor, p: PlantParams) -> torch.Tensor:
    """y_ee = −l1 cos q1 − l2 cos(q1 + q2) [...], from a state [..., 4] or joint angles [..., 2]."""
    return kinematics.end_effector_height(state, p.l)
