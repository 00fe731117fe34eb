"""Pure tensor functions of AR-EAPO (docs/algorithm.md#estimator): the two GAEs and the gain update.

Shapes and done/terminated semantics are those of torchrl's ``generalized_advantage_estimate``: every tensor
is ``[*B, T, *F]`` with the time dimension at ``time_dim``; ``done`` (terminated or truncated) cuts the
λ-trace, ``terminated`` removes the bootstrap. A truncated step therefore bootstraps from V(s'_t), the value
of the true final observation: SB3's reward-folding trick (docs/algorithm.md#estimator, step 1) without touching the
reward.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import torch

Scalar = float | torch.Tensor


class ARAdvantages(NamedTuple):
    """Output of :func:`ar_entropy_gae` (all shaped like ``reward``).

    reward_advantage (Â_r), value_target (R_r = Â_r + V_r), entropy_advantage (Â_e) and
    entropy_value_target (R_e = Â_e + V_e).
    """

    reward_advantage: torch.Tensor
    value_target: torch.Tensor
    entropy_advantage: torch.Tensor
    entropy_value_target: torch.Tensor


class GainUpdate(NamedTuple):
    """Output of :func:`update_gains`: the new ρ_r, ρ_e, trace o, and the step β = η / o that was used."""

    reward_gain: torch.Tensor
    entropy_gain: torch.Tensor
    trace: torch.Tensor
    beta: torch.Tensor


def _as_float(name: str, value: Scalar) -> float:
    if isinstance(value, torch.Tensor):
        if value.numel() != 1:
            raise ValueError(f"{name} must be a scalar, got a tensor of shape {tuple(value.shape)}")
        value = value.item()
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    return float(value)


def check_unit_interval(name: str, value: Scalar) -> float:
    """Returns ``value`` as a float after checking 0 ≤ value ≤ 1 (λ, γ); raises ValueError otherwise."""
    value = _as_float(name, value)
    if not 0.0 <= value <= 1.0:
        raise ValueError(f"{name} must lie in [0, 1], got {value!r}")
    return value


def check_temperature(value: Scalar) -> float:
    """Returns τ as a float after checking τ ≥ 0 (finite); raises ValueError otherwise."""
    value = _as_float("tau", value)
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f"tau (the entropy temperature τ) must be a finite number >= 0, got {value!r}")
    return value


def check_gain_step_size(value: Scalar) -> float:
    """Returns η as a float after checking 0 < η ≤ 1; raises ValueError otherwise."""
    value = _as_float("gain_step_size", value)
    if not 0.0 < value <= 1.0:
        raise ValueError(f"gain_step_size (η) must lie in (0, 1], got {value!r}")
    return value


def entropy_reward(log_prob: torch.Tensor, tau: Scalar) -> torch.Tensor:
    """e_t = −τ·log π_old(a_t|s_t): the entropy reward of the sampled action (τ folded in,
    docs/algorithm.md#objective)."""
    return -check_temperature(tau) * log_prob


def ar_entropy_gae(
    *,
    reward: torch.Tensor,
    entropy_reward: torch.Tensor,
    state_value: torch.Tensor,
    next_state_value: torch.Tensor,
    entropy_value: torch.Tensor,
    next_entropy_value: torch.Tensor,
    done: torch.Tensor,
    terminated: torch.Tensor,
    reward_gain: Scalar,
    entropy_gain: Scalar,
    lmbda: Scalar,
    entropy_lmbda: Scalar,
    gamma: Scalar = 1.0,
    entropy_gamma: Scalar = 1.0,
    time_dim: int = -2,
) -> ARAdvantages:
    """Reward GAE and entropy GAE on gain-centred rewards (docs/algorithm.md#estimator, steps 2–4).

    With m_t = 1 − done_t and k_t = 1 − terminated_t, for the reward stream (the entropy stream is the same
    with e, ρ_e, V_e, γ_e, λ_e)::

        δ_t = (r_t − ρ_r) + γ·k_t·V_r(s'_t) − V_r(s_t)
        Â_t = δ_t + γ·λ·m_t·Â_{t+1}        (Â after the last step = 0)
        R_t = Â_t + V_r(s_t)

    Average-reward AR-EAPO is γ = γ_e = 1 with the learned gains ρ_r, ρ_e; the discounted EAPO variant is
    γ, γ_e < 1 with zero gains. ``done`` must be True where ``terminated`` is.

    Args (keyword only): ``reward`` r, ``entropy_reward`` e = −τ log π_old, the four value tensors (V(s_t)
    and V(s'_t) of both heads), ``done`` and ``terminated`` (bool), all of one shape ``[*B, T, *F]``; the
    gains ρ_r, ρ_e (scalars or tensors broadcastable to that shape, treated as constants); λ, λ_e, γ, γ_e in
    [0, 1]; ``time_dim`` the time dimension of the tensors.

    The recursion is an exact backward loop in the dtype of the values (float64 in, float64 exact, unlike
    torchrl's kernels, which form the discount in float32 or cut the geometric kernel at 1e−7); both streams
    share one loop over T.
    """
    lmbda = check_unit_interval("lmbda", lmbda)
    entropy_lmbda = check_unit_interval("entropy_lmbda", entropy_lmbda)
    gamma = check_unit_interval("gamma", gamma)
    entropy_gamma = check_unit_interval("entropy_gamma", entropy_gamma)
    tensors = {
        "reward": reward,
        "entropy_reward": entropy_reward,
        "state_value": state_value,
        "next_state_value": next_state_value,
        "entropy_value": entropy_value,
        "next_entropy_value": next_entropy_value,
        "done": done,
        "terminated": terminated,
    }
    shapes = {name: tuple(t.shape) for name, t in tensors.items()}
    if len(set(shapes.values())) != 1:
        raise ValueError(f"ar_entropy_gae needs tensors of one shape [*B, T, *F], got {shapes}")
    for name in ("done", "terminated"):
        if tensors[name].dtype != torch.bool:
            raise TypeError(f"{name} must be a bool tensor, got {tensors[name].dtype}")
    if reward.ndim < 1 or not -reward.ndim <= time_dim < reward.ndim:
        raise ValueError(f"time_dim={time_dim} is out of range for tensors of shape {tuple(reward.shape)}")

    # Layout: the two streams stacked on dim 0, time last, everything else flattened: [2, N, T].
    time_dim = time_dim % reward.ndim
    moved_shape = reward.movedim(time_dim, -1).shape
    num_steps = moved_shape[-1]

    def rows(x: torch.Tensor) -> torch.Tensor:
        return x.movedim(time_dim, -1).reshape(-1, num_steps)

    def streams(r_like: torch.Tensor, e_like: torch.Tensor) -> torch.Tensor:
        return torch.stack((rows(r_like), rows(e_like)))

    value = streams(state_value, entropy_value)
    dtype, device = value.dtype, value.device

    def per_stream(r_const: float, e_const: float) -> torch.Tensor:
        return torch.tensor((r_const, e_const), dtype=dtype, device=device).view(2, 1, 1)

    centred = streams(reward - reward_gain, entropy_reward - entropy_gain)
    bootstrap = per_stream(gamma, entropy_gamma) * rows(~terminated).to(dtype)
    delta = centred + bootstrap * streams(next_state_value, next_entropy_value) - value
    # time-major for the recursion: rows of 2N contiguous entries per step
    not_done_time_major = rows(~done).t().contiguous().to(dtype)
    discount = per_stream(gamma * lmbda, entropy_gamma * entropy_lmbda).view(1, 2, 1) * not_done_time_major[:, None]
    # 2-D transposes ([2N, T] <-> [T, 2N]) are much faster in torch than the equivalent 3-D permutes
    delta_time_major = delta.reshape(-1, num_steps).t().contiguous().view(num_steps, 2, -1)
    advantage = _reverse_discounted_sum(delta_time_major, discount).view(num_steps, -1).t().contiguous()
    advantage = advantage.view_as(value)
    target = advantage + value

    def unrows(x: torch.Tensor) -> torch.Tensor:
        return x.reshape(moved_shape).movedim(-1, time_dim)

    return ARAdvantages(unrows(advantage[0]), unrows(target[0]), unrows(advantage[1]), unrows(target[1]))


def _reverse_discounted_sum(delta: torch.Tensor, discount: torch.Tensor) -> torch.Tensor:
    """x_t = δ_t + c_t·x_{t+1} over dim 0 (time first, rows contiguous), with x_T = 0."""
    running = delta[-1]
    out = [running]
    for t in range(delta.shape[0] - 2, -1, -1):
        running = torch.addcmul(delta[t], discount[t], running)
        out.append(running)
    out.reverse()
    return torch.stack(out, 0)


def gain_step_size(trace: torch.Tensor, step_size: Scalar) -> tuple[torch.Tensor, torch.Tensor]:
    """Bias-corrected constant step (Sutton & Barto, section 2.5; docs/algorithm.md#gain-update): o ← o + η(1 − o), β
    = η / o. Returns (o, β).

    From o = 0 this gives β = 1, 0.5025, 0.3367, 0.2538, ... → η for η = 0.01.

    Example:
        >>> import torch
        >>> from areapo_torchrl.objectives.functional import gain_step_size
        >>> trace, betas = torch.tensor(0.0), []
        >>> for _ in range(3):
        ...     trace, beta = gain_step_size(trace, 0.01)
        ...     betas.append(round(float(beta), 4))
        >>> betas
        [1.0, 0.5025, 0.3367]
    """
    step_size = check_gain_step_size(step_size)
    trace = trace + step_size * (1 - trace)
    return trace, step_size / trace


def update_gains(
    *,
    reward_gain: torch.Tensor,
    entropy_gain: torch.Tensor,
    trace: torch.Tensor,
    reward_advantage: torch.Tensor,
    entropy_advantage: torch.Tensor,
    step_size: Scalar,
) -> GainUpdate:
    """Gain update after the advantages of a batch are formed (docs/algorithm.md#gain-update)::

        o ← o + η(1 − o);  β = η / o;  ρ_r ← ρ_r + β·mean(Â_r);  ρ_e ← ρ_e + β·mean(Â_e)

    One trace o is shared by both gains; the means run over every entry of the batch.
    """
    trace, beta = gain_step_size(trace, step_size)
    reward_gain = reward_gain + beta * reward_advantage.mean().to(reward_gain)
    entropy_gain = entropy_gain + beta * entropy_advantage.mean().to(entropy_gain)
    return GainUpdate(reward_gain, entropy_gain, trace, beta)


class SurrogateLoss(NamedTuple):
    """Output of :func:`clipped_surrogate_loss`: the loss (with grad) and detached diagnostics."""

    loss: torch.Tensor
    clip_fraction: torch.Tensor
    kl_approx: torch.Tensor
    mean_ratio: torch.Tensor


def normalize_advantage(advantage: torch.Tensor, eps: float = 1e-8) -> torch.Tensor:
    """Â ← (Â − mean Â) / (std Â + eps) over all entries, unbiased std (docs/algorithm.md#loss, SB3's minibatch
    rule)."""
    if advantage.numel() < 2:
        raise ValueError(f"normalize_advantage needs at least 2 entries, got {advantage.numel()}")
    return (advantage - advantage.mean()) / (advantage.std() + eps)


#: Upper bound of the log-ratio ``log π_θ − log π_old`` in :func:`clipped_surrogate_loss` (e²⁰ ≈ 4.9e8).
LOG_RATIO_MAX = 20.0


def clipped_surrogate_loss(
    log_prob: torch.Tensor, old_log_prob: torch.Tensor, advantage: torch.Tensor, clip_epsilon: Scalar
) -> SurrogateLoss:
    """PPO's clipped surrogate (docs/algorithm.md#loss), all tensors of one shape::

        ratio = exp(log π_θ(a|s) − log π_old(a|s))
        L_clip = −mean(min(ratio·Â, clip(ratio, 1 − ε, 1 + ε)·Â))

    Diagnostics as SB3 logs them: clip fraction mean(|ratio − 1| > ε) and approx-KL
    mean((ratio − 1) − log ratio).

    The log-ratio is clamped to at most :data:`LOG_RATIO_MAX` (ratio ≤ e²⁰ ≈ 4.9e8) before ``exp``: beyond it
    float32 ``exp`` soon overflows to inf, and inf times the zero gradient of the unselected branch of ``min``
    is NaN, which the grad-norm clip spreads to every weight. Below the bound (every ratio PPO ever keeps
    unclipped) the loss equals SB3's exactly; above it the sample's gradient is zero.
    """
    if not (log_prob.shape == old_log_prob.shape == advantage.shape):
        raise ValueError(
            "clipped_surrogate_loss needs tensors of one shape, got log_prob "
            f"{tuple(log_prob.shape)}, old_log_prob {tuple(old_log_prob.shape)}, "
            f"advantage {tuple(advantage.shape)}"
        )
    log_ratio = (log_prob - old_log_prob).clamp_max(LOG_RATIO_MAX)
    ratio = log_ratio.exp()
    clipped = ratio.clamp(1 - clip_epsilon, 1 + clip_epsilon)
    loss = -torch.minimum(ratio * advantage, clipped * advantage).mean()
    with torch.no_grad():
        clip_fraction = ((ratio - 1).abs() > clip_epsilon).to(ratio.dtype).mean()
        kl_approx = ((ratio - 1) - log_ratio).mean()
        mean_ratio = ratio.mean()
    return SurrogateLoss(loss, clip_fraction, kl_approx, mean_ratio)


@torch.no_grad()
def explained_variance(prediction: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """1 − Var[target − prediction] / Var[target] (NaN where Var[target] = 0, as SB3)."""
    target_var = target.var(correction=0)
    ratio = (target - prediction).var(correction=0) / target_var
    return torch.where(target_var > 0, 1 - ratio, torch.full_like(ratio, float("nan")))
