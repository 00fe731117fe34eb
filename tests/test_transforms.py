"""The MDP transforms: encodings, velocity scaling, Gaussian reset, truncation, reward, normalisation."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import Compose, StepCounter, TransformedEnv
from torchrl.envs.utils import check_env_specs

from areapo_torchrl.envs import DoublePendulumEnv, make_training_env, observation_normalizer
from areapo_torchrl.envs.dynamics import PlantParams
from areapo_torchrl.evaluation import is_up
from areapo_torchrl.transforms import (
    RESET_PRESETS,
    AngleEncoding,
    BernoulliTruncation,
    GaussianReset,
    QuadraticCostReward,
    RunningObservationNorm,
    UptimeBonus,
    VelocityNormalization,
)
from areapo_torchrl.transforms.functional import encode_observation


def random_states(n: int, seed: int = 0, dtype=torch.float64) -> torch.Tensor:
    gen = torch.Generator().manual_seed(seed)
    return torch.cat((torch.rand(n, 2, generator=gen) * 40 - 20, torch.randn(n, 2, generator=gen) * 25), -1).to(dtype)


def const_policy(td: TensorDict) -> TensorDict:
    return td.set("action", torch.full((*td["state"].shape[:-1], 1), 0.3, dtype=td["state"].dtype))


def encode(states: torch.Tensor, encoding: str, vmax: float | None = None) -> torch.Tensor:
    td = TensorDict(state=states, batch_size=states.shape[:-1])
    td = AngleEncoding(encoding)(td)
    if vmax is not None:
        td = VelocityNormalization(vmax)(td)
    return td["observation"]


# ------------------------------------------------------------------------------ angle encoding
def test_realaigym_encoding_is_q_mod_two_pi_minus_pi_over_pi():
    x = random_states(500)
    obs = encode(x, "realaigym").numpy()
    q = x[:, :2].numpy()
    assert np.allclose(obs[:, :2], (np.mod(q, 2 * np.pi) - np.pi) / np.pi, rtol=0, atol=1e-15)
    assert np.array_equal(obs[:, 2:], x[:, 2:].numpy())  # velocities raw until VelocityNormalization
    assert obs[:, :2].min() >= -1 and obs[:, :2].max() < 1
    upright = encode(torch.tensor([[math.pi, 0.0, 0.0, 0.0]]), "realaigym")
    assert upright[0, 0] == 0 and upright[0, 1] == -1  # the goal elbow angle sits on the ±1 wrap


def test_trig_encoding():
    x = random_states(100)
    obs = encode(x, "trig")
    q1, q2 = x[:, 0], x[:, 1]
    expected = torch.stack((q1.cos(), q1.sin(), q2.cos(), q2.sin(), x[:, 2], x[:, 3]), -1)
    assert obs.shape == (100, 6) and torch.equal(obs, expected)


def test_encodings_compose_to_encode_observation_exactly():
    x = random_states(300, dtype=torch.float32)
    for encoding in ("realaigym", "trig"):
        assert torch.equal(encode(x, encoding, 20.0), encode_observation(x, encoding, 20.0))


def test_angle_encoding_in_an_env_leaves_the_state_alone():
    env = TransformedEnv(DoublePendulumEnv("acrobot", batch_size=(4,), dt=0.01), AngleEncoding("trig"))
    check_env_specs(env)
    td = env.rollout(5, const_policy)
    assert td["observation"].shape == (4, 5, 6)
    assert torch.equal(td["next", "observation"], encode(td["next", "state"], "trig"))
    assert torch.equal(td["state"][:, 1:], td["next", "state"][:, :-1])


def test_angle_encoding_bad_arguments():
    allowed = r"\['realaigym', 'trig', 'trig_unwrapped'\]"
    with pytest.raises(ValueError, match=rf"unknown angle encoding 'polar'; allowed: {allowed}"):
        AngleEncoding("polar")
    with pytest.raises(ValueError, match="out_key must differ"):
        AngleEncoding(in_key="state", out_key="state")
    with pytest.raises(ValueError, match=r"must have shape \[\.\.\., 4\]"):
        AngleEncoding()(TensorDict(state=torch.zeros(3, 2), batch_size=[3]))


# --------------------------------------------------------------------------- velocity scaling
def test_velocity_normalization_clips_and_scales_only_the_velocities():
    obs = torch.tensor([[0.5, -0.5, 10.0, -45.0], [0.1, 0.2, -30.0, 29.0]])
    out = VelocityNormalization(30.0)(TensorDict(observation=obs, batch_size=[2]))["observation"]
    assert torch.equal(out[:, :2], obs[:, :2])
    assert torch.allclose(out[:, 2:], torch.tensor([[1 / 3, -1.0], [-1.0, 29 / 30]]))


@pytest.mark.parametrize("vmax", [0.0, -20.0, math.inf, True])
def test_velocity_normalization_bad_vmax(vmax):
    with pytest.raises(ValueError, match="max_velocity must be a finite number > 0"):
        VelocityNormalization(vmax)


# ------------------------------------------------------------------------------ Gaussian reset
def _reset_env(reset: GaussianReset, n: int, seed: int = 0) -> TransformedEnv:
    return TransformedEnv(DoublePendulumEnv("acrobot", batch_size=(n,), dtype=torch.float64, seed=seed), reset)


def test_gaussian_reset_moments_per_dimension():
    mean, std = (1.0, -2.0, 0.5, 3.0), (0.1, 0.5, 2.0, 6.0)
    state = _reset_env(GaussianReset(mean, std), 40000).reset()["state"]
    n = state.shape[0]
    # 6-sigma bounds of the sample mean and the sample std
    assert torch.all((state.mean(0) - torch.tensor(mean)).abs() < 6 * torch.tensor(std) / math.sqrt(n))
    assert torch.all((state.std(0) / torch.tensor(std) - 1).abs() < 6 / math.sqrt(2 * n))


def test_gaussian_reset_zero_std_is_deterministic_and_presets():
    state = _reset_env(GaussianReset((0.1, 0.2, 0.3, 0.4), 0.0), 3).reset()["state"]
    assert torch.equal(state, torch.tensor([[0.1, 0.2, 0.3, 0.4]] * 3, dtype=torch.float64))
    assert GaussianReset.from_preset("icra2025_text").std.tolist() == [6.0] * 4
    assert GaussianReset.from_preset("icra2025_table").std.tolist() == [2.0] * 4  # variance 4.0
    assert GaussianReset.from_preset("iros2024").std.tolist() == [0.01] * 4
    assert set(RESET_PRESETS) == {"icra2025_text", "icra2025_table", "iros2024"}
    with pytest.raises(ValueError, match="unknown reset preset 'narrow'"):
        GaussianReset.from_preset("narrow")


def test_gaussian_reset_seeding():
    # draws from the base env's generator: env seed decides
    a = _reset_env(GaussianReset(), 5, seed=1).reset()["state"]
    b = _reset_env(GaussianReset(), 5, seed=1).reset()["state"]
    c = _reset_env(GaussianReset(), 5, seed=2).reset()["state"]
    assert torch.equal(a, b) and not torch.equal(a, c)
    # its own seed overrides the env's
    d = _reset_env(GaussianReset(seed=7), 5, seed=1).reset()["state"]
    e = _reset_env(GaussianReset(seed=7), 5, seed=2).reset()["state"]
    assert torch.equal(d, e) and not torch.equal(d, a)
    gen = torch.Generator().manual_seed(7)
    f = _reset_env(GaussianReset(generator=gen), 5, seed=3).reset()["state"]
    assert torch.equal(f, d)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        (dict(std=-1.0), ValueError, r"reset std must be >= 0, got -1\.0"),
        (dict(std=(1.0, 1.0, -0.5, 1.0)), ValueError, r"reset std must be >= 0"),
        (dict(std=(1.0, 1.0)), ValueError, r"reset std must be a number or 4 numbers"),
        (dict(mean=math.nan), ValueError, r"reset mean must be finite"),
        (dict(seed=1, generator=torch.Generator()), ValueError, r"either seed or generator"),
        (dict(generator=3), TypeError, r"generator must be a torch.Generator"),
    ],
)
def test_gaussian_reset_bad_arguments(kwargs, error, match):
    with pytest.raises(error, match=match):
        GaussianReset(**kwargs)


# -------------------------------------------------------------------------- Bernoulli truncation
def _truncation_env(n: int, *transforms, seed: int = 0) -> TransformedEnv:
    base = DoublePendulumEnv("acrobot", batch_size=(n,), dt=0.01, seed=seed)
    return TransformedEnv(base, Compose(GaussianReset(0.0, 0.1), *transforms))


def test_bernoulli_truncation_rate():
    p, n, steps = 0.005, 4000, 50
    env = _truncation_env(n, BernoulliTruncation(p))
    check_env_specs(env)
    td = env.rollout(steps, const_policy, break_when_any_done=False)
    count = int(td["next", "truncated"].sum())
    expected, sigma = n * steps * p, math.sqrt(n * steps * p * (1 - p))
    assert abs(count - expected) < 5 * sigma, count
    assert torch.equal(td["next", "done"], td["next", "truncated"]) and not td["next", "terminated"].any()


def test_bernoulli_truncation_mean_episode_length_is_one_over_p():
    p = 0.05
    td = _truncation_env(200, BernoulliTruncation(p)).rollout(400, const_policy, break_when_any_done=False)
    done = td["next", "done"].squeeze(-1)
    # complete episodes: the gaps between consecutive ends in each env
    lengths = torch.cat([torch.diff(torch.nonzero(row).squeeze(-1)) for row in done])
    assert lengths.numel() > 2000
    sigma = math.sqrt(1 - p) / p / math.sqrt(lengths.numel())
    assert abs(lengths.double().mean().item() - 1 / p) < 5 * sigma


@pytest.mark.parametrize("counter_first", [True, False])
def test_bernoulli_truncation_composes_with_a_step_limit(counter_first):
    transforms = [StepCounter(max_steps=30), BernoulliTruncation(0.02)]
    env = _truncation_env(300, *(transforms if counter_first else transforms[::-1]))
    check_env_specs(env)
    td = env.rollout(120, const_policy, break_when_any_done=False)
    steps = td["next", "step_count"].squeeze(-1)
    done = td["next", "done"].squeeze(-1)
    assert steps.max() == 30 and done[steps == 30].all()  # the limit always ends the episode
    early = done & (steps < 30)
    assert early.sum() > 100  # and the random truncation ends others early
    assert torch.equal(td["next", "truncated"].squeeze(-1), done)


def test_bernoulli_truncation_seeding_and_zero_p():
    runs = [
        _truncation_env(64, BernoulliTruncation(0.1), seed=s).rollout(50, const_policy, break_when_any_done=False)
        for s in (0, 0, 1)
    ]
    assert torch.equal(runs[0]["next", "done"], runs[1]["next", "done"])
    assert not torch.equal(runs[0]["next", "done"], runs[2]["next", "done"])
    own = [
        _truncation_env(64, BernoulliTruncation(0.1, seed=5), seed=s).rollout(
            50, const_policy, break_when_any_done=False
        )
        for s in (0, 1)
    ]
    assert torch.equal(own[0]["next", "done"], own[1]["next", "done"])
    never = _truncation_env(64, BernoulliTruncation(0.0)).rollout(50, const_policy, break_when_any_done=False)
    assert not never["next", "done"].any()


@pytest.mark.parametrize("p", [1.0, -0.01, 1.5, math.nan, "0.1"])
def test_bernoulli_truncation_bad_p(p):
    with pytest.raises(ValueError, match=r"truncation probability p must be in \[0, 1\)"):
        BernoulliTruncation(p)


# --------------------------------------------------------------------------------- reward
def reference_reward(state: np.ndarray, torque: np.ndarray, q=(100, 100, 4, 2), r=0.0, alpha=0.001) -> np.ndarray:
    """The released IROS code's form: Δ = (q1 mod 2π − π, wrap(q2), q̇1, q̇2), goal (π, 0, 0, 0)."""
    wrap = lambda a: np.mod(a + np.pi, 2 * np.pi) - np.pi  # noqa: E731
    delta = np.stack((np.mod(state[:, 0], 2 * np.pi) - np.pi, wrap(state[:, 1]), state[:, 2], state[:, 3]), -1)
    return -alpha * ((np.asarray(q) * delta**2).sum(-1) + r * (torque**2).sum(-1))[:, None]


@pytest.mark.parametrize("preset", ["icra2025", "iros2024"])
def test_quadratic_cost_reward_values(preset):
    x = random_states(200)
    torque = torch.randn(200, 2, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    transform = QuadraticCostReward.from_preset(preset)
    out = transform(TensorDict(state=x, applied_torque=torque, batch_size=[200]))["reward"]
    q, r = ((100, 100, 4, 2), 0.0) if preset == "icra2025" else ((50, 50, 4, 2), 1.0)
    np.testing.assert_allclose(out.numpy(), reference_reward(x.numpy(), torque.numpy(), q, r), rtol=1e-12)


def test_quadratic_cost_reward_zero_at_every_upright_copy_and_hanging_cost():
    t = QuadraticCostReward()
    upright = torch.tensor([[math.pi, 0.0, 0.0, 0.0], [3 * math.pi, -4 * math.pi, 0.0, 0.0]], dtype=torch.float64)
    assert t.reward(upright, torch.zeros(2, 2)).abs().max() < 1e-12
    hanging = t.reward(torch.zeros(1, 4, dtype=torch.float64), torch.zeros(1, 2))
    assert hanging.item() == pytest.approx(-0.001 * 100 * math.pi**2)


def test_quadratic_cost_reward_in_env_uses_the_next_state_and_the_applied_torque():
    base = DoublePendulumEnv("pendubot", batch_size=(8,), dtype=torch.float64, dt=0.01)
    env = TransformedEnv(base, Compose(GaussianReset(0.0, 1.0), QuadraticCostReward(r_weight=2.0)))
    check_env_specs(env)
    td = env.rollout(10, const_policy)
    ns, torque = (
        td["next", "state"].reshape(-1, 4).numpy(),
        td["next", "applied_torque"].reshape(-1, 2).numpy(),
    )
    np.testing.assert_allclose(td["next", "reward"].reshape(-1, 1).numpy(), reference_reward(ns, torque, r=2.0))
    assert np.allclose(torque[:, 0], 6 * 0.3) and not torque[:, 1].any()


def test_quadratic_cost_reward_bad_arguments():
    with pytest.raises(ValueError, match="reward q_weights must be >= 0"):
        QuadraticCostReward(q_weights=(1.0, -1.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="reward r_weight must be >= 0"):
        QuadraticCostReward(r_weight=-1.0)
    with pytest.raises(ValueError, match="goal must be a number or 4 numbers"):
        QuadraticCostReward(goal=(math.pi, 0.0))
    with pytest.raises(ValueError, match="unknown reward preset 'x'"):
        QuadraticCostReward.from_preset("x")


# ------------------------------------------------------------------------------- uptime bonus
ICRA_PLANT = PlantParams.from_preset("design_C.1/model_1.1")


def test_uptime_bonus_pays_b_exactly_where_the_score_counts_up():
    x = random_states(2000)
    x = torch.cat((x, torch.tensor([[math.pi, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0], [math.nan, 0.0, 0.0, 0.0]])))
    bonus = UptimeBonus(ICRA_PLANT.l, bonus=2.5).bonus_reward(x)
    up = is_up(x, ICRA_PLANT.l)
    assert 0 < up.sum() < len(x) - 3  # random states hit both sides of the threshold
    assert bonus.shape == (len(x), 1)
    assert torch.equal(bonus[:, 0], 2.5 * up.double())
    assert bonus[-3:, 0].tolist() == [2.5, 0.0, 0.0]  # upright, hanging, NaN
    # the threshold h·(l1 + l2) = 0.45 m: just above and just below it, with the second link upright
    l1, l2 = ICRA_PLANT.l
    q1 = [math.acos(-(0.45 - l2 + d) / l1) for d in (-1e-9, 1e-9)]  # −l1 cos q1 + l2 = 0.45 ∓ 1e-9
    near = torch.tensor([[a, math.pi - a, 0.0, 0.0] for a in q1], dtype=torch.float64)
    assert UptimeBonus(ICRA_PLANT.l).bonus_reward(near)[:, 0].tolist() == [0.0, 1.0]


def test_uptime_bonus_adds_to_the_quadratic_cost_in_the_training_env():
    plain = make_training_env("acrobot", 16, dtype=torch.float64, seed=3, normalize_observations=False)
    shaped = make_training_env(
        "acrobot", 16, dtype=torch.float64, seed=3, normalize_observations=False, uptime_bonus=0.7, uptime_height=0.2
    )
    check_env_specs(shaped)
    plain.set_seed(3), shaped.set_seed(3)
    a, b = (env.rollout(50, const_policy, break_when_any_done=False) for env in (plain, shaped))
    torch.testing.assert_close(a["next", "state"], b["next", "state"], rtol=0, atol=0)
    up = (-0.2 * torch.cos(b["next", "state"][..., 0]) - 0.3 * torch.cos(b["next", "state"][..., :2].sum(-1))) > 0.1
    assert 0 < up.sum() < up.numel()
    torch.testing.assert_close(b["next", "reward"], a["next", "reward"] + 0.7 * up.unsqueeze(-1).double())
    assert not any(isinstance(t, UptimeBonus) for t in plain.transform)  # b = 0: not in the composition


def test_uptime_bonus_bad_arguments():
    with pytest.raises(ValueError, match=r"uptime bonus must be >= 0, got -1"):
        UptimeBonus((0.2, 0.3), bonus=-1)
    with pytest.raises(ValueError, match=r"uptime bonus height must be in \(-1, 1\).*got 1.0"):
        UptimeBonus((0.2, 0.3), height=1.0)
    with pytest.raises(ValueError, match="uptime bonus link_lengths must be a number or 2 numbers"):
        UptimeBonus((0.2, 0.3, 0.1))
    with pytest.raises(ValueError, match=r"uptime bonus must be >= 0, got -0\.5"):
        make_training_env("acrobot", 2, uptime_bonus=-0.5)
    with pytest.raises(KeyError, match="put it after the transform that writes the reward"):
        UptimeBonus((0.2, 0.3))(TensorDict(state=torch.zeros(2, 4), batch_size=[2]))


# -------------------------------------------------------------------- running normalisation
class SB3RunningMeanStd:
    """stable_baselines3.common.running_mean_std.RunningMeanStd, in numpy (float64)."""

    def __init__(self, shape, epsilon=1e-4):
        self.mean, self.var, self.count = np.zeros(shape), np.ones(shape), epsilon

    def update(self, arr):
        batch_mean, batch_var, batch_count = np.mean(arr, axis=0), np.var(arr, axis=0), arr.shape[0]
        delta = batch_mean - self.mean
        tot = self.count + batch_count
        new_mean = self.mean + delta * batch_count / tot
        m2 = self.var * self.count + batch_var * batch_count + np.square(delta) * self.count * batch_count / tot
        self.mean, self.var, self.count = new_mean, m2 / tot, tot


def test_running_norm_matches_sb3_on_the_observations_the_policy_sees():
    env = make_training_env("acrobot", 64, p_trunc=0.1, seed=0)
    norm = observation_normalizer(env)
    ref = SB3RunningMeanStd(4)
    td = env.reset()
    ref.update(encode_observation(td["state"], "realaigym", 30.0).double().numpy())
    resets = 0
    for _ in range(150):
        td = const_policy(td)
        out, td = env.step_and_maybe_reset(td)
        done = out["next", "done"].squeeze(-1).numpy()
        resets += int(done.sum())
        seen = encode_observation(td["state"], "realaigym", 30.0).double().numpy()
        # the step's non-done observations are counted (and normalised) first, then the reset ones
        ref.update(seen[~done])
        stats_at_step = (ref.mean.copy(), ref.var.copy())
        if done.any():
            ref.update(seen[done])
    assert resets > 100  # the reset observations were part of it
    assert float(norm.count) == pytest.approx(ref.count, rel=1e-15)
    np.testing.assert_allclose(norm.mean.numpy(), ref.mean, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(norm.var.numpy(), ref.var, rtol=1e-9)
    # what the policy got: the normalised observation (reset rows with all of this step's statistics)
    assert done.any(), "pick a seed with a reset in the last step"
    mean = np.where(done[:, None], ref.mean, stats_at_step[0])
    var = np.where(done[:, None], ref.var, stats_at_step[1])
    expected = np.clip((seen - mean) / np.sqrt(var + 1e-8), -10, 10)
    np.testing.assert_allclose(td["observation"].numpy(), expected, rtol=1e-6, atol=1e-6)


def test_running_norm_freeze_unfreeze_and_forward_does_not_update():
    env = make_training_env("pendubot", 8, seed=0)
    norm = observation_normalizer(env)
    env.rollout(10, const_policy, break_when_any_done=False)
    count = float(norm.count)
    norm.freeze()
    env.rollout(10, const_policy, break_when_any_done=False)
    assert norm.frozen and float(norm.count) == count
    norm(TensorDict(observation=torch.randn(100, 4), batch_size=[100]))
    assert float(norm.count) == count
    norm.unfreeze()
    env.rollout(10, const_policy, break_when_any_done=False)
    assert float(norm.count) == pytest.approx(count + 8 + 80)  # the rollout's reset and its 10 steps


def test_running_norm_clip_and_state_dict_round_trip():
    norm = RunningObservationNorm(3, clip=2.5)
    norm.update(torch.tensor([[0.0, 1.0, 2.0], [2.0, 3.0, 4.0]]))
    fresh = RunningObservationNorm(3)
    fresh.load_state_dict(norm.state_dict())
    obs = torch.tensor([[100.0, -100.0, 1.0]])
    out = fresh(TensorDict(observation=obs, batch_size=[1]))["observation"]
    assert out[0, 0] == 2.5 and out[0, 1] == -2.5 and float(fresh.clip) == 2.5
    assert torch.equal(out, norm.normalize(obs))
    stats = norm.export_statistics()
    assert set(stats) == {"mean", "var", "count", "eps", "clip"} and stats["count"] == pytest.approx(2.0001)
    again = RunningObservationNorm(3).load_statistics(stats)
    assert torch.equal(again.normalize(obs), out)


def test_released_policy_reproduces_the_official_torques_through_the_transforms(reference_dir):
    """The authors' v3 acrobot actor on our encoding + velocity scaling + loaded statistics gives the torques
    of the official protocol run (teacher forcing over the steps driven by the policy)."""
    policy = np.load(reference_dir / "policies" / "ar_eapo_v3_acrobot.npz")
    trial = np.load(reference_dir / "protocol" / "acrobot_ar_eapo_v3_seed0.npz")
    on_policy = ~trial["reset_mode"]
    states = torch.as_tensor(trial["X"][:-1][on_policy][::7])
    norm = RunningObservationNorm(4, frozen=True).load_statistics(
        {k: policy[f"obs_norm.{k}"] for k in ("mean", "var", "eps", "clip")}
    )
    td = TensorDict(state=states, batch_size=states.shape[:1])
    for transform in (AngleEncoding("realaigym"), VelocityNormalization(float(policy["max_velocity"])), norm):
        td = transform(td)
    h = td["observation"].float().numpy()
    for layer in ("actor.0", "actor.2"):
        h = np.maximum(h @ policy[f"{layer}.weight"].T + policy[f"{layer}.bias"], 0)
    loc = h @ policy["actor.mean.weight"].T + policy["actor.mean.bias"]
    torque = np.clip(float(policy["max_torque"]) * np.tanh(loc[:, 0]), -6, 6)
    expected = trial["U"][on_policy][::7]
    assert np.abs(torque - expected[:, 1]).max() < 1e-4 and not expected[:, 0].any()


def test_running_norm_bad_arguments():
    with pytest.raises(ValueError, match=r"dim .* must be a positive int"):
        RunningObservationNorm(0)
    with pytest.raises(ValueError, match="clip must be a finite number > 0"):
        RunningObservationNorm(4, clip=-1.0)
    with pytest.raises(ValueError, match=r"must have shape \[\.\.\., 4\], got \(2, 3\)"):
        RunningObservationNorm(4).normalize(torch.zeros(2, 3))
    with pytest.raises(ValueError, match="statistics need 4 entries"):
        RunningObservationNorm(4).load_statistics({"mean": np.zeros(3), "var": np.ones(3)})
    env = DoublePendulumEnv("acrobot", batch_size=(2,))
    with pytest.raises(ValueError, match="has size 6 but the normaliser has dim=4"):
        TransformedEnv(env, Compose(AngleEncoding("trig"), RunningObservationNorm(4))).observation_spec


# ------------------------------------------------------------------------------ fast paths (same results)
def test_combine_moments_gives_the_same_bits_on_numpy_and_torch():
    from areapo_torchrl.transforms.functional import batch_moments, combine_moments, update_running_moments

    gen = torch.Generator().manual_seed(0)
    mean, var = torch.randn(6, generator=gen, dtype=torch.float64), torch.rand(6, generator=gen, dtype=torch.float64)
    batch = torch.randn(37, 6, generator=gen) * 3
    count = torch.tensor(1234.5, dtype=torch.float64)
    want = update_running_moments(mean, var, count, batch)
    batch_mean, batch_var, n_b = batch_moments(batch)
    got = combine_moments(mean.numpy(), var.numpy(), count.item(), batch_mean.numpy(), batch_var.numpy(), n_b)
    assert np.array_equal(got[0], want[0].numpy()) and np.array_equal(got[1], want[1].numpy())
    assert got[2] == want[2].item()


def test_reward_follows_its_buffers_when_they_change():
    reward = QuadraticCostReward()
    state, torque = random_states(8, dtype=torch.float32), torch.zeros(8, 2)
    before = reward.reward(state, torque)
    reward.q_weights.mul_(2.0)  # in place: the cached float32 copy must be refreshed
    doubled = QuadraticCostReward(q_weights=(200.0, 200.0, 8.0, 4.0))
    assert torch.equal(reward.reward(state, torque), doubled.reward(state, torque))
    reward.q_weights = torch.tensor((100.0, 100.0, 4.0, 2.0), dtype=torch.float64)  # replaced
    assert torch.equal(reward.reward(state, torque), before)
    reward.goal.zero_()
    assert torch.equal(reward.reward(state, torque), QuadraticCostReward(goal=(0.0,) * 4).reward(state, torque))


def test_partial_reset_rows_follow_an_in_place_change_of_the_reset_mask():
    from areapo_torchrl.transforms._common import partial_reset_rows

    td = TensorDict(_reset=torch.tensor([[True], [False], [False]]), batch_size=[3])
    assert partial_reset_rows(td).tolist() == [0]
    td.get("_reset")[2] = True  # the same tensor, new contents
    assert partial_reset_rows(td).tolist() == [0, 2]
    td.get("_reset").fill_(True)
    assert partial_reset_rows(td) is None


def test_running_norm_numpy_and_torch_update_paths_agree(monkeypatch):
    # the torch path of the moment update (used off CPU and under torch.compile) gives the numpy path's bits
    obs = random_states(50, dtype=torch.float32)
    fast, slow = RunningObservationNorm(4), RunningObservationNorm(4)
    monkeypatch.setattr(torch.compiler, "is_compiling", lambda: False)
    fast.update(obs)
    monkeypatch.setattr(torch.compiler, "is_compiling", lambda: True)
    slow.update(obs)
    for name in ("mean", "var", "count"):
        assert torch.equal(getattr(fast, name), getattr(slow, name)), name
