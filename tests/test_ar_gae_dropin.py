"""``AREntropyGAE`` inside torchrl's own losses: single-head critic at τ = 0, two critics, registry, errors."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.modules import ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import A2CLoss, ClipPPOLoss, KLPENPPOLoss
from torchrl.objectives.utils import build_value_estimator, get_value_estimator_entry
from torchrl.objectives.value import GAE

from areapo_torchrl.modules import CriticNetwork, make_critic
from areapo_torchrl.objectives import AREntropyGAE
from areapo_torchrl.objectives.ar_entropy_gae import REGISTRY_NAME

OBS_DIM, NUM_ENVS, NUM_STEPS = 3, 4, 12
LOSSES = [ClipPPOLoss, KLPENPPOLoss, A2CLoss]


def make_actor() -> ProbabilisticActor:
    net = nn.Sequential(nn.Linear(OBS_DIM, 2), NormalParamExtractor())
    return ProbabilisticActor(
        TensorDictModule(net, in_keys=["observation"], out_keys=["loc", "scale"]),
        in_keys=["loc", "scale"],
        distribution_class=TanhNormal,
        return_log_prob=True,
    )


def make_value_critic(out_key: str = "state_value", seed: int = 0) -> ValueOperator:
    torch.manual_seed(seed)
    return ValueOperator(nn.Sequential(nn.Linear(OBS_DIM, 8), nn.Tanh(), nn.Linear(8, 1)), in_keys=["observation"],
                         out_keys=[out_key])


def rollout_batch(actor: ProbabilisticActor, seed: int = 0) -> TensorDict:
    """A collector-like ``[N, T]`` batch (dims [None, "time"]): the actor's own actions and log-probs, a
    truncation mid-rollout and the last step cut, ``("next", obs)`` = the next root unless done."""
    gen = torch.Generator().manual_seed(seed)
    shape = (NUM_ENVS, NUM_STEPS)
    obs = torch.randn(*shape, OBS_DIM, generator=gen)
    final_obs = torch.randn(*shape, OBS_DIM, generator=gen)
    done = torch.zeros(*shape, 1, dtype=torch.bool)
    done[:, NUM_STEPS // 2] = True
    next_obs = torch.where(done, final_obs, torch.cat((obs[:, 1:], final_obs[:, -1:]), 1))
    td = TensorDict(
        {
            "observation": obs,
            "next": {
                "observation": next_obs,
                "reward": torch.randn(*shape, 1, generator=gen),
                "done": done.clone(),
                "terminated": torch.zeros_like(done),
                "truncated": done.clone(),
            },
        },
        batch_size=shape,
    )
    with torch.no_grad():
        actor(td)
    td.refine_names(None, "time")
    return td


def plain_gae(critic: ValueOperator, td: TensorDict, lmbda: float, gain: float) -> TensorDict:
    """torchrl's GAE with γ = 1 on the gain-centred reward: what average-reward GAE must equal."""
    centred = td.clone()
    centred["next", "reward"] = centred["next", "reward"] - gain
    return GAE(gamma=1.0, lmbda=lmbda, value_network=critic, vectorized=False)(centred)


@pytest.mark.parametrize("loss_class", LOSSES)
@pytest.mark.parametrize("attach", ["instance", "class"])
def test_single_head_critic_at_zero_tau_is_average_reward_gae_inside_torchrl_losses(loss_class, attach):
    actor, critic = make_actor(), make_value_critic()
    loss = loss_class(actor, critic)
    if attach == "instance":
        loss.make_value_estimator(AREntropyGAE(value_network=critic, tau=0.0, lmbda=0.9))
    else:
        loss.make_value_estimator(AREntropyGAE, value_network=critic, tau=0.0, lmbda=0.9)
    estimator = loss.value_estimator
    assert isinstance(estimator, AREntropyGAE)
    estimator.reward_gain.fill_(0.4)
    td = rollout_batch(actor)
    out = estimator(td.clone())
    expected = plain_gae(critic, td, lmbda=0.9, gain=0.4)
    for key in ("advantage", "value_target", "state_value", ("next", "state_value")):
        torch.testing.assert_close(out[key], expected[key], rtol=0, atol=1e-5)
    for key in ("entropy_value", "entropy_advantage", "entropy_value_target", ("next", "entropy_reward")):
        assert key not in out.keys(include_nested=True)
    assert estimator.out_keys == ["advantage", "value_target", "reward_advantage"]
    # the loss runs its estimator on a [N, T] batch without advantage and trains the critic on R_r
    losses = loss(td.clone())
    total = sum(v for k, v in losses.items() if k.startswith("loss_"))
    total.backward()
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in critic.parameters())
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in actor.parameters())


def test_gain_moves_only_the_reward_stream_without_an_entropy_value():
    critic = make_value_critic()
    estimator = AREntropyGAE(value_network=critic, tau=0.0, lmbda=0.9, gain_step_size=0.5)
    td = estimator(rollout_batch(make_actor()), update_gain=True)
    assert estimator.reward_gain.item() == pytest.approx(td["reward_advantage"].mean().item(), rel=1e-6)
    assert estimator.entropy_gain.item() == 0.0
    estimator.update_gain(td)  # also from the batch, with no entropy_advantage in it
    assert estimator.entropy_gain.item() == 0.0 and estimator.gain_trace.item() == pytest.approx(0.75)


@pytest.mark.parametrize("layout", ["two critics", "two-headed critic"])
def test_entropy_stream_inside_clip_ppo(layout):
    actor = make_actor()
    if layout == "two critics":
        critic, entropy_critic = make_value_critic(), make_value_critic("entropy_value", seed=1)
    else:
        torch.manual_seed(0)
        critic, entropy_critic = make_critic(CriticNetwork(OBS_DIM, hidden_sizes=(8,))), None
    loss = ClipPPOLoss(actor, critic)
    loss.make_value_estimator(AREntropyGAE, value_network=critic, entropy_value_network=entropy_critic, tau=1.5)
    td = rollout_batch(actor, seed=1)
    out = loss.value_estimator(td.clone())
    torch.testing.assert_close(out["advantage"], out["reward_advantage"] + out["entropy_advantage"])
    torch.testing.assert_close(out["next", "entropy_reward"], -1.5 * td["action_log_prob"].unsqueeze(-1))
    assert out["entropy_advantage"].abs().max() > 0
    loss(td.clone())["loss_objective"].backward()


def test_positive_tau_without_an_entropy_value_names_the_two_ways_to_supply_it():
    estimator = AREntropyGAE(value_network=make_value_critic(), tau=0.5)
    with pytest.raises(ValueError, match=r"tau=0.5\) needs the entropy value 'entropy_value'") as info:
        estimator(rollout_batch(make_actor()))
    message = str(info.value)
    assert "entropy_value_network=" in message and "two-headed value_network" in message
    with pytest.raises(KeyError, match="the tensordict has no 'entropy_value'"):
        td = rollout_batch(make_actor())
        td["state_value"] = td["next", "state_value"] = torch.zeros(NUM_ENVS, NUM_STEPS, 1)
        AREntropyGAE(value_network=None, tau=0.5)(td)


def test_value_network_must_be_given_and_the_message_says_how():
    loss = ClipPPOLoss(make_actor(), make_value_critic())
    with pytest.raises(TypeError, match=r"needs value_network=.*value_network=loss\.critic_network"):
        loss.make_value_estimator(AREntropyGAE, tau=0.0)


def test_registered_in_torchrl_value_estimator_registry():
    assert get_value_estimator_entry(REGISTRY_NAME).cls is AREntropyGAE
    actor, critic = make_actor(), make_value_critic()
    loss = ClipPPOLoss(actor, critic)
    estimator = build_value_estimator(loss, REGISTRY_NAME, tau=0.0, lmbda=0.9)
    assert isinstance(estimator, AREntropyGAE) and estimator.value_network is loss.critic_network
    loss.make_value_estimator(estimator)
    td = rollout_batch(actor, seed=2)
    torch.testing.assert_close(
        loss.value_estimator(td.clone())["advantage"], plain_gae(critic, td, 0.9, 0.0)["advantage"], rtol=0, atol=1e-5
    )
