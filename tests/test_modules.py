"""Networks (docs/algorithm.md#networks; the submodule names the released weights map onto) and the SB3-compatible
squashed Gaussian."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded
from torchrl.envs import ExplorationType, set_exploration_type
from torchrl.modules import TanhNormal

from areapo_torchrl.modules import (
    CriticNetwork,
    PolicyNetwork,
    SquashedNormal,
    inverse_softplus,
    make_actor,
    make_critic,
)

F32_EPS = float(np.finfo(np.float32).eps)


def sb3_squashed_log_prob(action: np.ndarray, loc: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """SB3 SquashedDiagGaussianDistribution.log_prob(actions), from docs/algorithm.md#networks (float64 numpy)."""
    u = np.arctanh(np.clip(action, -1.0 + F32_EPS, 1.0 - F32_EPS))
    normal = -((u - loc) ** 2) / (2 * scale**2) - np.log(scale) - 0.5 * math.log(2 * math.pi)
    return normal.sum(-1) - np.log(1 - action**2 + 1e-6).sum(-1)


def singular_values(weight: torch.Tensor) -> torch.Tensor:
    return torch.linalg.svdvals(weight.detach().double())


# ---------------------------------------------------------------------------- networks
def test_policy_network_layout_and_config_round_trip():
    net = PolicyNetwork(4)
    assert [name for name, _ in net.named_children()] == ["trunk", "mean", "std"]
    assert list(net.state_dict()) == [
        "trunk.0.weight",
        "trunk.0.bias",
        "trunk.2.weight",
        "trunk.2.bias",
        "mean.weight",
        "mean.bias",
        "std.weight",
        "std.bias",
    ]
    assert isinstance(net.trunk[1], torch.nn.ReLU) and isinstance(net.trunk[3], torch.nn.ReLU)
    assert net.trunk[0].weight.shape == (256, 4) and net.trunk[2].weight.shape == (256, 256)
    config = json.loads(json.dumps(net.config()))
    assert config == {
        "obs_dim": 4,
        "action_dim": 1,
        "hidden_sizes": [256, 256],
        "activation": "relu",
        "log_std_init": 0.5,
    }
    rebuilt = PolicyNetwork(**config)
    rebuilt.load_state_dict(net.state_dict())
    obs = torch.randn(7, 4)
    for a, b in zip(net(obs), rebuilt(obs)):
        torch.testing.assert_close(a, b, rtol=0, atol=0)


def test_policy_network_init_follows_spec():
    torch.manual_seed(0)
    net = PolicyNetwork(4, log_std_init=0.5)
    for layer in (net.trunk[0], net.trunk[2]):
        torch.testing.assert_close(
            singular_values(layer.weight),
            torch.full((4 if layer is net.trunk[0] else 256,), 2.0).sqrt().double(),
            atol=1e-5,
            rtol=0,
        )
        assert torch.all(layer.bias == 0)
    torch.testing.assert_close(singular_values(net.mean.weight), torch.tensor([0.01], dtype=torch.float64))
    assert torch.all(net.mean.bias == 0)
    weight_std = net.std.weight.std().item()
    assert 0.007 < weight_std < 0.013, weight_std
    expected_bias = math.log(math.expm1(math.exp(0.5)))
    assert net.std.bias.item() == pytest.approx(expected_bias, rel=1e-6)
    _, scale = net(torch.randn(512, 4))
    # the std head's tiny weights leave σ ≈ exp(log_std_init) everywhere
    torch.testing.assert_close(scale, torch.full_like(scale, math.exp(0.5)), rtol=0.05, atol=0)


def test_policy_scale_is_clamped_like_sb3():
    net = PolicyNetwork(3, hidden_sizes=(8,))
    with torch.no_grad():
        net.std.weight.zero_()
        net.std.bias.fill_(50.0)
        assert net(torch.zeros(2, 3))[1].max().item() == pytest.approx(math.exp(2.0), rel=1e-6)
        net.std.bias.fill_(-200.0)
        assert net(torch.zeros(2, 3))[1].min().item() == pytest.approx(math.exp(-20.0), rel=1e-4)


def test_critic_network_layout_and_init():
    torch.manual_seed(1)
    net = CriticNetwork(4)
    assert [name for name, _ in net.named_children()] == ["trunk", "value", "entropy"]
    assert list(net.state_dict()) == [
        "trunk.0.weight",
        "trunk.0.bias",
        "trunk.2.weight",
        "trunk.2.bias",
        "value.weight",
        "value.bias",
        "entropy.weight",
        "entropy.bias",
    ]
    assert net.trunk[2].weight.shape == (512, 512)
    for head in (net.value, net.entropy):
        torch.testing.assert_close(singular_values(head.weight), torch.tensor([1.0], dtype=torch.float64))
        assert torch.all(head.bias == 0)
    v_r, v_e = net(torch.randn(5, 4))
    assert v_r.shape == v_e.shape == (5, 1)
    assert not torch.allclose(v_r, v_e)
    assert CriticNetwork(**json.loads(json.dumps(net.config()))).trunk[0].weight.shape == (512, 4)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"hidden_sizes": ()}, "hidden_sizes"),
        ({"hidden_sizes": (64, 0)}, "hidden_sizes"),
        ({"activation": "sigmoidish"}, "activation"),
        ({"log_std_init": 5.0}, "log_std_init"),
    ],
)
def test_policy_network_rejects_bad_config(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PolicyNetwork(4, **kwargs)


def test_inverse_softplus():
    for y in (1e-3, 0.5, math.exp(0.5), 30.0):
        assert torch.nn.functional.softplus(torch.tensor(inverse_softplus(y), dtype=torch.float64)).item() == (
            pytest.approx(y, rel=1e-12)
        )
    with pytest.raises(ValueError, match="y > 0"):
        inverse_softplus(0.0)


def npz_to_state_dict(arrays: np.lib.npyio.NpzFile, prefix: str) -> dict[str, torch.Tensor]:
    """The 1:1 key map onto the released weights: <prefix>.0/.2 -> trunk.0/.2, <prefix>.<head> -> <head>."""
    out = {}
    for key in arrays.files:
        if key.startswith(prefix + "."):
            name = key.removeprefix(prefix + ".")
            out[f"trunk.{name}" if name[0].isdigit() else name] = torch.from_numpy(arrays[key])
    return out


def test_released_weights_load_one_to_one(reference_dir):
    arrays = np.load(reference_dir / "policies" / "ar_eapo_v3_acrobot.npz")
    policy, critic = PolicyNetwork(4), CriticNetwork(4)
    policy.load_state_dict(npz_to_state_dict(arrays, "actor"))  # strict: every key maps
    critic.load_state_dict(npz_to_state_dict(arrays, "critic"))
    obs = np.random.default_rng(0).normal(size=(16, 4)).astype(np.float32)

    def relu_mlp(prefix: str, x: np.ndarray) -> np.ndarray:
        for i in (0, 2):
            x = np.maximum(x @ arrays[f"{prefix}.{i}.weight"].T + arrays[f"{prefix}.{i}.bias"], 0)
        return x

    h = relu_mlp("actor", obs)
    expected_action = np.tanh(h @ arrays["actor.mean.weight"].T + arrays["actor.mean.bias"])
    action = policy.deterministic_action(torch.from_numpy(obs)).detach().numpy()
    np.testing.assert_allclose(action, expected_action, rtol=1e-5, atol=1e-6)
    hc = relu_mlp("critic", obs)
    v_r, v_e = critic(torch.from_numpy(obs))
    np.testing.assert_allclose(
        v_r.detach().numpy(), hc @ arrays["critic.value.weight"].T + arrays["critic.value.bias"], rtol=1e-4
    )
    np.testing.assert_allclose(
        v_e.detach().numpy(),
        hc @ arrays["critic.entropy.weight"].T + arrays["critic.entropy.bias"],
        rtol=1e-4,
    )


# ---------------------------------------------------------------------------- distribution
def test_squashed_normal_log_prob_matches_sb3_including_saturation():
    gen = torch.Generator().manual_seed(2)
    loc = torch.randn(64, 2, generator=gen, dtype=torch.float64)
    scale = torch.rand(64, 2, generator=gen, dtype=torch.float64) + 0.2
    action = torch.rand(64, 2, generator=gen, dtype=torch.float64) * 2 - 1
    action[:4] = torch.tensor([[1.0, -1.0], [-1.0, 1.0], [0.9999999, 0.0], [1.0, 1.0]], dtype=torch.float64)
    got = SquashedNormal(loc, scale).log_prob(action)
    expected = sb3_squashed_log_prob(action.numpy(), loc.numpy(), scale.numpy())
    assert got.shape == (64,)
    np.testing.assert_allclose(got.numpy(), expected, rtol=1e-12, atol=1e-10)
    assert torch.isfinite(got).all()


def test_squashed_normal_agrees_with_tanh_normal_away_from_saturation():
    loc, scale = torch.tensor([[0.3], [-0.5]]), torch.tensor([[0.7], [1.2]])
    action = torch.tensor([[0.2], [-0.6]])
    ours = SquashedNormal(loc, scale).log_prob(action)
    theirs = TanhNormal(loc, scale).log_prob(action)
    torch.testing.assert_close(ours, theirs, atol=1e-4, rtol=0)
    assert not torch.equal(ours, theirs)  # the 1e-6 Jacobian term makes a (small) difference


def test_squashed_normal_bounds_density_and_samples():
    loc, scale = torch.tensor([[0.4]], dtype=torch.float64), torch.tensor([[0.6]], dtype=torch.float64)
    low, high = torch.tensor([-2.0], dtype=torch.float64), torch.tensor([3.0], dtype=torch.float64)
    dist = SquashedNormal(loc, scale, low=low, high=high)
    grid = torch.linspace(-2.0, 3.0, 200_001, dtype=torch.float64)[1:-1].view(-1, 1, 1)
    density = dist.log_prob(grid).exp().view(-1)
    mass = torch.trapezoid(density, grid.view(-1)).item()
    assert mass == pytest.approx(1.0, abs=2e-3)  # the Jacobian of the affine map is included
    samples = dist.sample((2000,))
    assert samples.shape == (2000, 1, 1)
    assert samples.min() > -2.0 and samples.max() < 3.0
    torch.testing.assert_close(dist.deterministic_sample, 0.5 + 2.5 * torch.tanh(loc))
    loc_grad = loc.clone().requires_grad_()
    SquashedNormal(loc_grad, scale).rsample().sum().backward()
    assert loc_grad.grad is not None and loc_grad.grad.abs().sum() > 0
    with pytest.raises(ValueError, match="high > low"):
        SquashedNormal(loc, scale, low=1.0, high=1.0)


# ---------------------------------------------------------------------------- builders
@pytest.mark.parametrize("log_prob", ["sb3", "torchrl"])
def test_make_actor_writes_torchrl_keys(log_prob):
    torch.manual_seed(3)
    actor = make_actor(4, log_prob=log_prob)
    td = actor(TensorDict(observation=torch.randn(32, 4), batch_size=[32]))
    for key in ("loc", "scale", "action", "action_log_prob"):
        assert key in td.keys()
    assert td["action"].shape == (32, 1) and td["action_log_prob"].shape == (32,)
    assert td["action"].abs().max() < 1
    dist = actor.get_dist(td)
    assert isinstance(dist, SquashedNormal if log_prob == "sb3" else TanhNormal)
    torch.testing.assert_close(dist.log_prob(td["action"]), td["action_log_prob"])
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        det = actor(TensorDict(observation=td["observation"], batch_size=[32]))
    torch.testing.assert_close(det["action"], torch.tanh(det["loc"]))


def test_make_actor_scales_to_the_action_spec_and_checks_it():
    spec = Bounded(low=-2.0, high=2.0, shape=(1,))
    policy = PolicyNetwork(3, hidden_sizes=(16,))
    actor = make_actor(policy, spec)
    assert actor.module[0].module is policy
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        td = actor(TensorDict(observation=torch.randn(8, 3), batch_size=[8]))
    torch.testing.assert_close(td["action"], 2 * torch.tanh(td["loc"]))
    with pytest.raises(ValueError, match="action_dim"):
        make_actor(policy, Bounded(low=-1.0, high=1.0, shape=(2,)))
    with pytest.raises(ValueError, match="log_prob"):
        make_actor(3, log_prob="sb2")


def test_make_critic_writes_both_heads():
    critic = make_critic(4, hidden_sizes=(32, 32))
    td = critic(TensorDict(observation=torch.randn(6, 4), batch_size=[6]))
    assert td["state_value"].shape == td["entropy_value"].shape == (6, 1)
    assert critic.out_keys == ["state_value", "entropy_value"]
