"""``AREAPOLoss`` against a hand restatement of docs/algorithm.md#loss, gradients, estimator wiring and bad input."""

from __future__ import annotations

import math

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn

from areapo_torchrl.modules import CriticNetwork, PolicyNetwork, make_actor, make_critic
from areapo_torchrl.objectives import AREAPOLoss, AREntropyGAE

OBS_DIM, BATCH = 4, 64


def sb3_gaussian_log_prob(action, loc, scale):
    eps = torch.finfo(torch.float32).eps
    u = torch.atanh(action.clamp(-1 + eps, 1 - eps))
    normal = -((u - loc) ** 2) / (2 * scale**2) - scale.log() - 0.5 * math.log(2 * math.pi)
    return normal.sum(-1) - torch.log(1 - action**2 + 1e-6).sum(-1)


def setup(seed: int = 0):
    torch.manual_seed(seed)
    policy = PolicyNetwork(OBS_DIM, hidden_sizes=(32, 32))
    critic_net = CriticNetwork(OBS_DIM, hidden_sizes=(32, 32))
    actor, critic = make_actor(policy), make_critic(critic_net)
    obs = torch.randn(BATCH, OBS_DIM)
    with torch.no_grad():
        td = actor(TensorDict(observation=obs, batch_size=[BATCH]))
        # perturb the policy so the ratio differs from 1 and some samples clip
        for p in policy.parameters():
            p.add_(0.05 * torch.randn_like(p))
    td["advantage"] = torch.randn(BATCH, 1) * 3 + 1
    td["value_target"] = torch.randn(BATCH, 1) * 5
    td["entropy_value_target"] = torch.randn(BATCH, 1)
    return policy, critic_net, actor, critic, td


def test_loss_matches_the_spec_restated_by_hand():
    policy, critic_net, actor, critic, td = setup()
    loss = AREAPOLoss(actor, critic)
    out = loss(td.clone())
    with torch.no_grad():
        loc, scale = policy(td["observation"])
        log_prob = sb3_gaussian_log_prob(td["action"], loc, scale)
        ratio = (log_prob - td["action_log_prob"]).exp()
        adv = td["advantage"].view(-1)
        adv = (adv - adv.mean()) / (adv.std() + 1e-8)
        surrogate = -torch.minimum(ratio * adv, ratio.clamp(0.95, 1.05) * adv).mean()
        v_r, v_e = critic_net(td["observation"])
        loss_v = 0.25 * ((v_r - td["value_target"]) ** 2).mean()
        loss_e = 0.25 * 0.5 * ((v_e - td["entropy_value_target"]) ** 2).mean()
    assert 0 < out["clip_fraction"].item() < 1  # the test exercises both branches of the clip
    torch.testing.assert_close(out["loss_objective"], surrogate, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(out["loss_critic"], loss_v, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(out["loss_entropy_critic"], loss_e, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(out["entropy"], -log_prob.mean(), rtol=1e-5, atol=1e-6)
    expected_kl = ((ratio - 1) - ratio.log()).mean()
    torch.testing.assert_close(out["kl_approx"], expected_kl, rtol=1e-4, atol=1e-7)
    assert "loss_entropy" not in out.keys()  # no entropy bonus by default
    ev = 1 - (td["value_target"] - v_r).var() / td["value_target"].var()
    torch.testing.assert_close(out["explained_variance"], ev, rtol=1e-5, atol=1e-6)


def test_entropy_bonus_and_disabled_normalisation():
    _, _, actor, critic, td = setup(1)
    plain = AREAPOLoss(actor, critic, normalize_advantage=False, entropy_coeff=0.01)(td.clone())
    torch.testing.assert_close(plain["loss_entropy"], -0.01 * plain["entropy"])
    normalised = AREAPOLoss(actor, critic, entropy_coeff=0.01)(td.clone())
    assert not torch.allclose(plain["loss_objective"], normalised["loss_objective"])


def test_gradients_reach_actor_and_both_critic_heads_but_not_targets():
    policy, critic_net, actor, critic, td = setup(2)
    targets = {k: td[k].clone().requires_grad_() for k in ("advantage", "value_target", "entropy_value_target")}
    batch = td.clone()
    for key, value in targets.items():
        batch[key] = value
    out = AREAPOLoss(actor, critic)(batch)
    total = sum(value for key, value in out.items() if key.startswith("loss_"))
    total.backward()
    for name, param in [*policy.named_parameters(), *critic_net.named_parameters()]:
        assert param.grad is not None and param.grad.abs().sum() > 0, name
    for key, value in targets.items():
        assert value.grad is None, key
    # each critic loss moves only its own head
    critic_net.zero_grad()
    AREAPOLoss(actor, critic)(td.clone())["loss_entropy_critic"].backward()
    assert critic_net.value.weight.grad is None or torch.all(critic_net.value.weight.grad == 0)
    assert critic_net.entropy.weight.grad.abs().sum() > 0


def test_default_estimator_is_ar_entropy_gae_and_never_updates_gains():
    _, _, actor, critic, _ = setup(3)
    loss = AREAPOLoss(actor, critic)
    assert isinstance(loss.value_estimator, AREntropyGAE)
    assert loss.value_estimator.value_network is critic
    loss.make_value_estimator(tau=0.3, lmbda=0.9)
    assert (loss.value_estimator.tau, loss.value_estimator.lmbda, loss.value_estimator.entropy_lmbda) == (
        0.3,
        0.9,
        0.6,
    )
    # a [N, T] batch without advantage: the loss runs the estimator itself, without a gain step
    gen = torch.Generator().manual_seed(0)
    obs = torch.randn(4, 8, OBS_DIM, generator=gen)
    with torch.no_grad():
        data = actor(TensorDict(observation=obs, batch_size=[4, 8]))
    data["next"] = TensorDict(
        observation=torch.randn(4, 8, OBS_DIM, generator=gen),
        reward=torch.randn(4, 8, 1, generator=gen),
        done=torch.zeros(4, 8, 1, dtype=torch.bool),
        terminated=torch.zeros(4, 8, 1, dtype=torch.bool),
        batch_size=[4, 8],
    )
    out = loss(data)
    assert "advantage" not in data.keys()  # the caller's tensordict is left alone
    assert loss.value_estimator.gain_trace.item() == 0
    assert out["reward_gain"].item() == 0 and "entropy_reward" in out.keys()
    loss.value_estimator(data, update_gain=True)
    assert loss(data)["reward_gain"].item() == loss.value_estimator.reward_gain.item() != 0


def test_two_critic_layout():
    _, _, actor, _, td = setup(4)
    value = TensorDictModule(nn.Linear(OBS_DIM, 1), in_keys=["observation"], out_keys=["state_value"])
    entropy = TensorDictModule(nn.Linear(OBS_DIM, 1), in_keys=["observation"], out_keys=["entropy_value"])
    loss = AREAPOLoss(actor, value, entropy)
    assert loss.value_estimator.entropy_value_network is entropy
    out = loss(td.clone())
    out["loss_entropy_critic"].backward()
    assert entropy.module.weight.grad.abs().sum() > 0 and value.module.weight.grad is None


def test_set_keys_reach_the_estimator():
    _, _, actor, critic, _ = setup(5)
    loss = AREAPOLoss(actor, critic)
    loss.set_keys(reward="task_reward", advantage="adv")
    assert loss.value_estimator.tensor_keys.reward == "task_reward"
    assert loss.value_estimator.tensor_keys.advantage == "adv"


def test_bad_input_is_reported():
    _, _, actor, critic, td = setup(6)
    loss = AREAPOLoss(actor, critic)
    batch = td.clone()
    del batch["value_target"]
    with pytest.raises(KeyError, match="'value_target'"):
        loss(batch)
    batch = td.clone()
    batch["action_log_prob"] = batch["action_log_prob"].clone().requires_grad_()
    with pytest.raises(ValueError, match="requires grad"):
        loss(batch)
    batch = td.clone()
    batch["entropy_value_target"] = torch.zeros(BATCH, 2)
    with pytest.raises(ValueError, match="'entropy_value'"):
        loss(batch)
    for kwargs, match in [
        ({"clip_epsilon": 0.0}, r"clip_epsilon \(ε\) must lie in \(0, 1\)"),
        ({"critic_coeff": -1.0}, "critic_coeff must be a finite number >= 0"),
        ({"entropy_critic_coeff": float("nan")}, "entropy_critic_coeff"),
    ]:
        with pytest.raises(ValueError, match=match):
            AREAPOLoss(actor, critic, **kwargs)
    with pytest.raises(TypeError, match="get_dist"):
        AREAPOLoss(critic, critic)
    with pytest.raises(NotImplementedError, match="entropy_value_target"):
        loss.make_value_estimator("GAE")
