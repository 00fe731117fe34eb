"""Pure observation, normalisation and reward maths shared by the transforms and the deployed controllers.

Tensors in, tensors out, batched over any leading dimensions. The transforms in this package wrap these
functions for torchrl; the evaluation controllers call them directly, so a policy sees exactly the same
observation in training and at evaluation.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch

from areapo_torchrl.kinematics import is_up

__all__ = [
    "ENCODINGS",
    "HARDWARE_POSITION_LIMIT",
    "batch_moments",
    "combine_moments",
    "encode_angles",
    "encode_observation",
    "fold_angles",
    "normalize_observation",
    "normalize_velocity",
    "observation_dim",
    "quadratic_cost_reward",
    "update_running_moments",
    "uptime_bonus_reward",
    "wrap_angle_realaigym",
    "wrap_to_pi",
    "wrapped_state_error",
]

#: Angle encodings: ``"realaigym"`` is ``(q mod 2π − π)/π`` per joint (the RealAIGym gym env's
#: ``state_representation=2``, needed to run the authors' released policies; it jumps by 2 at ``q = 0``, which
#: for ``q2`` is the goal); ``"trig"`` is ``(cos q1, sin q1, cos q2, sin q2)`` (continuous); ``"trig_unwrapped"`` is
#: ``"trig"`` followed by the unwrapped angles on the scale of the hardware protocol's position limit,
#: ``(q1, q2) / 3.5π``: the winding that the other two hide, which decides when |q| > 3.5π forces a reset.
ENCODINGS: tuple[str, ...] = ("realaigym", "trig", "trig_unwrapped")

TWO_PI = 2 * math.pi

#: GPTC-V2's ``pos_limit`` of the ICRA 2025 hardware stage [rad]: any |q_i| above it forces a reset (angles are
#: never wrapped there); the scale of the ``"trig_unwrapped"`` encoding's unwrapped angles
HARDWARE_POSITION_LIMIT = 3.5 * math.pi


def _check_encoding(encoding: str) -> None:
    if encoding not in ENCODINGS:
        raise ValueError(f"unknown angle encoding {encoding!r}; allowed: {list(ENCODINGS)}")


def wrap_to_pi(x: torch.Tensor) -> torch.Tensor:
    """Wrap angles to [−π, π)."""
    return torch.remainder(x + math.pi, TWO_PI) - math.pi


def fold_angles(q: torch.Tensor, limit: float) -> torch.Tensor:
    """``q`` moved by whole turns to within ±``limit`` where it lies beyond: ``q − sign(q)·2π·⌈(|q| − limit)/2π⌉``
    (``limit`` ≥ π, so the result is in [−limit, limit]); angles inside are returned as they are."""
    turns = torch.ceil((q.abs() - limit).clamp(min=0) / TWO_PI)
    return q - torch.sign(q) * TWO_PI * turns


def wrap_angle_realaigym(q: torch.Tensor) -> torch.Tensor:
    """RealAIGym's angle scaling ``(q mod 2π − π)/π`` ∈ [−1, 1): 0 at q = π (upright), ±1 at q = 0."""
    return (torch.remainder(q, TWO_PI) - math.pi) / math.pi


def encode_angles(q: torch.Tensor, encoding: str = "realaigym") -> torch.Tensor:
    """Encode the joint angles ``q`` [..., 2] as [..., 2] (``"realaigym"``), [..., 4] (``"trig"``) or [..., 6]
    (``"trig_unwrapped"``: the ``"trig"`` four, then ``q / 3.5π``)."""
    _check_encoding(encoding)
    if encoding == "realaigym":
        return wrap_angle_realaigym(q)
    trig = torch.stack((torch.cos(q), torch.sin(q)), -1).flatten(-2)  # [..., 2 joints, (cos, sin)] row-major
    if encoding == "trig":
        return trig
    return torch.cat((trig, q / HARDWARE_POSITION_LIMIT), -1)


def normalize_velocity(qd: torch.Tensor, max_velocity: float) -> torch.Tensor:
    """``clip(q̇, ±v_max)/v_max`` ∈ [−1, 1]."""
    if not max_velocity > 0:
        raise ValueError(f"max_velocity must be > 0, got {max_velocity!r}")
    return qd.clamp(-max_velocity, max_velocity) / max_velocity


def observation_dim(encoding: str) -> int:
    """Size of :func:`encode_observation`'s output: 4 for ``"realaigym"``, 6 for ``"trig"``, 8 for
    ``"trig_unwrapped"``."""
    _check_encoding(encoding)
    return {"realaigym": 4, "trig": 6, "trig_unwrapped": 8}[encoding]


def encode_observation(state: torch.Tensor, encoding: str = "realaigym", max_velocity: float = 30.0) -> torch.Tensor:
    """The policy observation of a raw state ``(q1, q2, q̇1, q̇2)`` [..., 4].

    Encoded angles (:func:`encode_angles`), then normalised velocities (:func:`normalize_velocity`).
    """
    if state.ndim == 0 or state.shape[-1] != 4:
        raise ValueError(f"state must have shape [..., 4] (q1, q2, q1dot, q2dot), got {tuple(state.shape)}")
    angles = encode_angles(state[..., :2].contiguous(), encoding)  # contiguous: much faster elementwise kernels
    return torch.cat((angles, normalize_velocity(state[..., 2:], max_velocity)), -1)


def normalize_observation(
    obs: torch.Tensor, mean: torch.Tensor, var: torch.Tensor, eps: float = 1e-8, clip: float = 10.0
) -> torch.Tensor:
    """SB3 ``VecNormalize``: ``clip((o − μ)/sqrt(σ² + ε), ±clip)``."""
    return ((obs - mean) / torch.sqrt(var + eps)).clamp(-clip, clip)


def batch_moments(batch: torch.Tensor, dtype: torch.dtype = torch.float64) -> tuple[torch.Tensor, torch.Tensor, int]:
    """(μ_b, σ²_b, n_b) of ``batch`` [..., D] flattened over its leading dims, in ``dtype``: the mean, the
    population variance (two-pass, as numpy's var; much faster than ``Tensor.var`` here) and the row count."""
    flat = batch.reshape(-1, batch.shape[-1]).to(dtype)
    batch_mean = flat.mean(0)
    return batch_mean, (flat - batch_mean).square_().mean(0), flat.shape[0]


def combine_moments(mean, var, count, batch_mean, batch_var, n_b: int):
    """The exact parallel update of :func:`update_running_moments` from the batch moments (μ_b, σ²_b, n_b).

    Written with arithmetic operators only, so that it runs on tensors, numpy arrays or floats with the same
    IEEE results (the transform runs its D-vector maths in numpy on CPU: one call per operation instead of a
    torch dispatch each). ``count`` and the returned count are numbers or 0-d arrays/tensors.
    """
    total = count + n_b
    delta = batch_mean - mean
    # n_b/n' as torch evaluates ``int / tensor``: the reciprocal, then the product (the same bits everywhere)
    new_mean = mean + delta * ((1.0 / total) * n_b)
    m2 = var * count + batch_var * n_b + delta * delta * count * n_b / total
    return new_mean, m2 / total, total


def update_running_moments(
    mean: torch.Tensor, var: torch.Tensor, count: torch.Tensor | float, batch: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Exact parallel update of cumulative mean and (population) variance (SB3 ``RunningMeanStd.update``).

    With the batch moments (μ_b, σ²_b, n_b) of ``batch`` [..., D] (flattened over its leading dims;
    :func:`batch_moments`): ``δ = μ_b − μ``, ``n' = n + n_b``, ``μ' = μ + δ n_b/n'``,
    ``σ²' = (σ² n + σ²_b n_b + δ² n n_b/n')/n'`` (:func:`combine_moments`). SB3 starts the count at 1e-4.
    """
    count = torch.as_tensor(count, dtype=mean.dtype, device=mean.device)
    if batch.reshape(-1, batch.shape[-1]).shape[0] == 0:
        return mean, var, count
    batch_mean, batch_var, n_b = batch_moments(batch, mean.dtype)
    return combine_moments(mean, var, count, batch_mean, batch_var, n_b)


def wrapped_state_error(state: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
    """``e = (wrap(q − g_q), q̇ − g_q̇)`` [..., 4] with angle differences wrapped to [−π, π)."""
    err = state - goal
    err[..., :2] = wrap_to_pi(err[..., :2].contiguous())  # a contiguous copy wraps ~4× faster than the strided view
    return err


def quadratic_cost_reward(
    state: torch.Tensor,
    torque: torch.Tensor,
    goal: torch.Tensor,
    q_weights: torch.Tensor | Sequence[float],
    r_weight: float,
    alpha: float,
) -> torch.Tensor:
    """``r = −α [eᵀ Q e + R·|τ|²]`` [..., 1] with ``e`` from :func:`wrapped_state_error` and diagonal ``Q``.

    ``torque`` [..., k] is the applied torque (the actuated joint's, or both joints'); ICRA 2025 uses
    α = 0.001, Q = diag(100, 100, 4, 2), R = 0, g = (π, 0, 0, 0).
    """
    q_weights = torch.as_tensor(q_weights, dtype=state.dtype, device=state.device)
    err = wrapped_state_error(state, goal)
    cost = (q_weights * err.square()).sum(-1, keepdim=True)
    if r_weight:
        cost = cost + r_weight * torque.to(state.dtype).square().sum(-1, keepdim=True)
    return -alpha * cost


def uptime_bonus_reward(
    state: torch.Tensor, link_lengths: Sequence[float], bonus: float, height: float = 0.9
) -> torch.Tensor:
    """``b·1[y_ee > h·(l1 + l2)]`` [..., 1]: the RealAI score's "up" indicator (h = 0.9), scaled by ``bonus`` b.

    The ICRA 2025 score is the fraction of time up, with no velocity term; the quadratic cost also pays for
    velocity, which this bonus does not.
    """
    return bonus * is_up(state, link_lengths, height).unsqueeze(-1).to(state.dtype)
