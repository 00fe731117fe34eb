"""The functional core of AR-EAPO against plain-loop restatements of the spec's pseudocode (spec §3–5)."""

from __future__ import annotations

import math

import pytest
import torch

from areapo_torchrl.objectives.functional import (
    LOG_RATIO_MAX,
    ar_entropy_gae,
    clipped_surrogate_loss,
    entropy_reward,
    explained_variance,
    gain_step_size,
    normalize_advantage,
    update_gains,
)

DTYPE = torch.float64


def rollout(num_envs: int, num_steps: int, seed: int) -> dict[str, torch.Tensor]:
    """Random float64 rollout in torchrl layout [N, T, 1], consistent like collected data.

    Truncations and terminations happen mid-rollout and at the last step. V(s'_t) equals V(s_{t+1}) unless
    the episode ended at t, where s'_t is the true final state (its own value) and s_{t+1} a reset state.
    """
    gen = torch.Generator().manual_seed(seed)

    def randn() -> torch.Tensor:
        return torch.randn(num_envs, num_steps, 1, generator=gen, dtype=DTYPE)

    truncated = torch.rand(num_envs, num_steps, 1, generator=gen) < 0.08
    terminated = (torch.rand(num_envs, num_steps, 1, generator=gen) < 0.04) & ~truncated
    truncated[0, -1] = True  # a truncation at the last step
    terminated[1, -1], truncated[1, -1] = True, False  # a termination at the last step
    truncated[2, num_steps // 2] = True  # and surely one in the middle
    done = truncated | terminated
    data = {"reward": randn() * 2 - 1, "log_prob": randn() * 0.5, "done": done, "terminated": terminated}
    for head in ("state_value", "entropy_value"):
        value, final_value = randn() * 3, randn() * 3
        next_value = torch.cat((value[:, 1:], final_value[:, -1:]), 1)
        data[head] = value
        data[f"next_{head}"] = torch.where(done, final_value, next_value)
    return data


def sb3_style_gae(reward, value, next_value, done, terminated, gain, gamma, lmbda):
    """Spec §3 steps 1–4 as a plain loop (SB3's rollout buffer): the truncation bootstrap folded into the
    reward, m_{t+1} = 1 − episode_start_{t+1}, V(s_{t+1}) read from the next root value."""
    num_envs, num_steps = reward.shape[:2]
    advantage = torch.zeros(num_envs, num_steps, dtype=DTYPE)
    for env in range(num_envs):
        last = 0.0
        for t in reversed(range(num_steps)):
            if t == num_steps - 1:
                not_start_next, v_next = 1.0 - float(done[env, t]), float(next_value[env, t])
            else:
                not_start_next, v_next = 1.0 - float(done[env, t]), float(value[env, t + 1])
            truncated = bool(done[env, t]) and not bool(terminated[env, t])
            folded = gamma * float(next_value[env, t]) if truncated else 0.0
            r_tilde = float(reward[env, t]) - gain + folded
            delta = r_tilde + gamma * not_start_next * v_next - float(value[env, t])
            last = delta + gamma * lmbda * not_start_next * last
            advantage[env, t] = last
    advantage = advantage.unsqueeze(-1)
    return advantage, advantage + value


@pytest.mark.parametrize(
    "gains, lambdas, gammas, tau",
    [
        ((0.7, -0.3), (0.8, 0.6), (1.0, 1.0), 1.5),  # AR-EAPO (ICRA 2025 λ's)
        ((0.0, 0.0), (0.95, 0.9), (0.99, 0.9), 0.2),  # discounted EAPO
        ((-1.2, 0.4), (1.0, 0.0), (1.0, 1.0), 1.0),  # λ edge cases
    ],
)
@pytest.mark.parametrize("num_steps", [37, 128])
def test_matches_plain_loop_restatement(gains, lambdas, gammas, tau, num_steps):
    data = rollout(num_envs=6, num_steps=num_steps, seed=num_steps)
    ent = entropy_reward(data["log_prob"], tau)
    out = ar_entropy_gae(
        reward=data["reward"],
        entropy_reward=ent,
        state_value=data["state_value"],
        next_state_value=data["next_state_value"],
        entropy_value=data["entropy_value"],
        next_entropy_value=data["next_entropy_value"],
        done=data["done"],
        terminated=data["terminated"],
        reward_gain=gains[0],
        entropy_gain=gains[1],
        lmbda=lambdas[0],
        entropy_lmbda=lambdas[1],
        gamma=gammas[0],
        entropy_gamma=gammas[1],
    )
    common = {"done": data["done"], "terminated": data["terminated"]}
    adv_r, tgt_r = sb3_style_gae(
        data["reward"], data["state_value"], data["next_state_value"], **common,
        gain=gains[0], gamma=gammas[0], lmbda=lambdas[0],
    )  # fmt: skip
    adv_e, tgt_e = sb3_style_gae(
        ent, data["entropy_value"], data["next_entropy_value"], **common,
        gain=gains[1], gamma=gammas[1], lmbda=lambdas[1],
    )  # fmt: skip
    for got, expected in zip(out, (adv_r, tgt_r, adv_e, tgt_e)):
        assert got.dtype == DTYPE and got.shape == expected.shape
        torch.testing.assert_close(got, expected, rtol=0, atol=1e-10)


def test_time_dim_and_feature_layout():
    data = rollout(num_envs=4, num_steps=20, seed=3)
    kwargs = {
        "reward_gain": 0.1,
        "entropy_gain": -0.2,
        "lmbda": 0.8,
        "entropy_lmbda": 0.6,
    }
    tensors = {
        "reward": data["reward"],
        "entropy_reward": -data["log_prob"],
        "state_value": data["state_value"],
        "next_state_value": data["next_state_value"],
        "entropy_value": data["entropy_value"],
        "next_entropy_value": data["next_entropy_value"],
        "done": data["done"],
        "terminated": data["terminated"],
    }
    reference = ar_entropy_gae(**tensors, **kwargs)
    time_first = ar_entropy_gae(**{k: v.transpose(0, 1) for k, v in tensors.items()}, **kwargs, time_dim=0)
    no_feature = ar_entropy_gae(**{k: v.squeeze(-1) for k, v in tensors.items()}, **kwargs, time_dim=-1)
    for ref, tf, nf in zip(reference, time_first, no_feature):
        torch.testing.assert_close(tf.transpose(0, 1), ref, rtol=0, atol=1e-12)
        torch.testing.assert_close(nf, ref.squeeze(-1), rtol=0, atol=1e-12)


def test_reward_centring_shifts_advantages_between_cuts():
    """Â depends on ρ exactly as a reward offset: with no cut, ∂Â_t/∂ρ = −Σ_k λ^k over the remaining steps."""
    data = {k: v[:1] for k, v in rollout(num_envs=3, num_steps=10, seed=4).items()}
    done = torch.zeros_like(data["done"])
    kwargs = {
        "reward": data["reward"],
        "entropy_reward": data["reward"],
        "state_value": data["state_value"],
        "next_state_value": data["next_state_value"],
        "entropy_value": data["state_value"],
        "next_entropy_value": data["next_state_value"],
        "done": done,
        "terminated": done,
        "entropy_gain": 0.0,
        "lmbda": 0.5,
        "entropy_lmbda": 0.5,
    }
    base = ar_entropy_gae(reward_gain=0.0, **kwargs)
    shifted = ar_entropy_gae(reward_gain=1.0, **kwargs)
    expected = torch.tensor([-sum(0.5**k for k in range(10 - t)) for t in range(10)], dtype=DTYPE)
    torch.testing.assert_close((shifted.reward_advantage - base.reward_advantage).view(-1), expected)
    torch.testing.assert_close(shifted.entropy_advantage, base.entropy_advantage, rtol=0, atol=0)


def test_gain_step_sizes_follow_the_unbiased_trace():
    trace, betas = torch.zeros(()), []
    for _ in range(500):
        trace, beta = gain_step_size(trace, 0.01)
        betas.append(beta.item())
    assert betas[:5] == pytest.approx([1.0, 0.5025, 0.3367, 0.2538, 0.2040], abs=5e-5)
    assert betas[99] == pytest.approx(0.01577, abs=1e-5)
    assert betas[499] == pytest.approx(0.01007, abs=1e-5)


def test_update_gains_moves_both_gains_with_one_trace():
    adv_r = torch.tensor([[1.0, 3.0], [2.0, 6.0]])  # mean 3
    adv_e = torch.tensor([[-1.0, 0.0], [0.0, -3.0]])  # mean -1
    first = update_gains(
        reward_gain=torch.tensor(10.0),
        entropy_gain=torch.tensor(5.0),
        trace=torch.tensor(0.0),
        reward_advantage=adv_r,
        entropy_advantage=adv_e,
        step_size=0.5,
    )
    # o = 0.5, β = 1: the gains jump to ρ + mean(Â)
    assert (first.trace.item(), first.beta.item()) == (0.5, 1.0)
    assert (first.reward_gain.item(), first.entropy_gain.item()) == (13.0, 4.0)
    second = update_gains(
        reward_gain=first.reward_gain,
        entropy_gain=first.entropy_gain,
        trace=first.trace,
        reward_advantage=torch.full((3,), 1.5),
        entropy_advantage=torch.full((3,), 3.0),
        step_size=0.5,
    )
    # o = 0.75, β = 2/3
    assert second.trace.item() == pytest.approx(0.75)
    assert second.beta.item() == pytest.approx(2 / 3)
    assert second.reward_gain.item() == pytest.approx(13.0 + 1.0)
    assert second.entropy_gain.item() == pytest.approx(4.0 + 2.0)


def test_entropy_reward_is_minus_tau_log_prob():
    log_prob = torch.tensor([-1.0, 0.5, 2.0])
    torch.testing.assert_close(entropy_reward(log_prob, 1.5), torch.tensor([1.5, -0.75, -3.0]))


# ---------------------------------------------------------------------------- loss maths
def test_normalize_advantage_uses_unbiased_std_plus_eps():
    adv = torch.tensor([1.0, 2.0, 4.0, 9.0], dtype=DTYPE)
    mean = 4.0
    unbiased_std = math.sqrt(((1 - 4) ** 2 + (2 - 4) ** 2 + 0 + (9 - 4) ** 2) / 3)
    expected = (adv - mean) / (unbiased_std + 1e-8)
    torch.testing.assert_close(normalize_advantage(adv), expected, rtol=0, atol=1e-14)
    constant = normalize_advantage(torch.full((5,), 3.0))
    assert torch.all(constant == 0)  # the eps keeps a constant minibatch finite


def test_clipped_surrogate_by_hand():
    old = torch.log(torch.tensor([0.5, 0.5, 0.5, 0.5]))
    ratios = torch.tensor([1.2, 0.8, 1.01, 0.9])
    new = (old + ratios.log()).requires_grad_()
    adv = torch.tensor([1.0, 1.0, -2.0, -1.0])
    out = clipped_surrogate_loss(new, old, adv, 0.05)
    # min(r·A, clip(r)·A): 1.05, 0.8, -2.02, -0.95
    expected = -(1.05 + 0.8 - 2.02 - 0.95) / 4
    assert out.loss.item() == pytest.approx(expected, rel=1e-6)
    assert out.clip_fraction.item() == pytest.approx(0.75)
    log_r = ratios.log()
    assert out.kl_approx.item() == pytest.approx(((ratios - 1) - log_r).mean().item(), rel=1e-5)
    out.loss.backward()
    # gradient only where the unclipped branch is active: samples 1 (0.8·1 < 0.95) and 2 (1.01 inside)
    assert (new.grad != 0).tolist() == [False, True, True, False]
    with pytest.raises(ValueError, match="one shape"):
        clipped_surrogate_loss(new, old, adv.view(4, 1), 0.05)


def test_clipped_surrogate_stays_finite_where_the_ratio_would_overflow():
    # log-ratios of 200 (exp overflows float32 past ≈ 88.7) and −200, next to an ordinary sample
    old = torch.tensor([-150.0, 50.0, -1.0])
    new = torch.tensor([50.0, -150.0, -0.99]).requires_grad_()
    for adv in (torch.tensor([1.0, 1.0, 1.0]), torch.tensor([-1.0, -1.0, -1.0]), torch.tensor([0.0, 0.0, 1.0])):
        out = clipped_surrogate_loss(new, old, adv, 0.05)
        (grad,) = torch.autograd.grad(out.loss, new)
        assert torch.isfinite(out.loss) and torch.isfinite(grad).all(), adv
        assert grad[0] == 0  # past the bound the sample has no gradient
    assert math.isfinite(out.kl_approx.item()) and math.isfinite(out.mean_ratio.item())
    # at and below the bound the loss is the plain (SB3) formula
    at = torch.tensor([LOG_RATIO_MAX, 3.0, -40.0])
    plain = -torch.minimum(at.exp() * -1.0, at.exp().clamp(0.95, 1.05) * -1.0).mean()
    assert clipped_surrogate_loss(at, torch.zeros(3), torch.full((3,), -1.0), 0.05).loss == plain


def test_explained_variance():
    target = torch.tensor([1.0, 2.0, 3.0, 4.0])
    assert explained_variance(target, target).item() == 1.0
    assert explained_variance(torch.full((4,), 2.5), target).item() == pytest.approx(0.0)
    assert math.isnan(explained_variance(target, torch.ones(4)).item())


# ---------------------------------------------------------------------------- bad input
def _minimal(**overrides):
    x = torch.zeros(2, 3, 1)
    d = torch.zeros(2, 3, 1, dtype=torch.bool)
    kwargs = {
        "reward": x,
        "entropy_reward": x,
        "state_value": x,
        "next_state_value": x,
        "entropy_value": x,
        "next_entropy_value": x,
        "done": d,
        "terminated": d,
        "reward_gain": 0.0,
        "entropy_gain": 0.0,
        "lmbda": 0.8,
        "entropy_lmbda": 0.6,
    }
    kwargs.update(overrides)
    return kwargs


@pytest.mark.parametrize(
    "overrides, error, match",
    [
        ({"lmbda": 1.2}, ValueError, r"lmbda must lie in \[0, 1\], got 1.2"),
        ({"entropy_lmbda": -0.1}, ValueError, r"entropy_lmbda must lie in \[0, 1\], got -0.1"),
        ({"gamma": 1.5}, ValueError, r"gamma must lie in \[0, 1\]"),
        ({"reward": torch.zeros(2, 4, 1)}, ValueError, "one shape"),
        ({"done": torch.zeros(2, 3, 1)}, TypeError, "done must be a bool tensor"),
        ({"time_dim": 3}, ValueError, "time_dim=3"),
    ],
)
def test_ar_entropy_gae_rejects_bad_input(overrides, error, match):
    with pytest.raises(error, match=match):
        ar_entropy_gae(**_minimal(**overrides))


@pytest.mark.parametrize("eta", [0.0, -0.01, 1.5])
def test_gain_step_size_rejects_eta_outside_unit_interval(eta):
    with pytest.raises(ValueError, match=r"gain_step_size \(η\) must lie in \(0, 1\]"):
        gain_step_size(torch.zeros(()), eta)


def test_entropy_reward_rejects_negative_tau():
    with pytest.raises(ValueError, match=r"tau .* must be a finite number >= 0, got -0.5"):
        entropy_reward(torch.zeros(3), -0.5)
