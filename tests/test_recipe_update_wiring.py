"""The recipe's builders hand Table I's update settings to the objects that use them (docs/results.md, "Why the
report's configuration lags on the acrobot": the update, piece by piece, against the authors' code)."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from tensordict import TensorDict

from areapo_torchrl.training.builders import (
    make_actor_critic,
    make_env,
    make_estimator,
    make_loss,
    make_optimizer,
    make_replay_buffer,
)

CONFIG_DIR = Path(__file__).resolve().parents[1] / "configs"


@pytest.fixture(scope="module")
def table_one():
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        return compose("train", overrides=["robot=acrobot", "recipe=none"])


def test_estimator_loss_and_adam_carry_the_authors_values(table_one):
    env = make_env(table_one, num_envs=2)
    actor, critic = make_actor_critic(table_one, env)
    estimator = make_estimator(table_one, critic)
    assert (estimator.gamma, estimator.entropy_gamma, estimator.lmbda, estimator.entropy_lmbda) == (1.0, 1.0, 0.8, 0.6)
    assert (estimator.tau, estimator.gain_step_size) == (1.5, 0.01)
    loss = make_loss(table_one, actor, critic, estimator)
    assert loss.value_estimator is estimator and loss.normalize_advantage and loss.advantage_eps == 1e-8
    coefficients = [float(getattr(loss, k)) for k in ("clip_epsilon", "critic_coeff", "entropy_critic_coeff")]
    assert coefficients == pytest.approx([0.05, 0.25, 0.5]) and float(loss.entropy_coeff) == 0.0
    optimizer = make_optimizer(table_one, loss)
    (group,) = optimizer.param_groups
    assert (group["lr"], group["betas"], group["eps"], group["weight_decay"]) == (5e-4, (0.9, 0.999), 1e-5, 0)
    # one Adam over the actor and the two-head critic, each parameter once (SB3: policy.parameters())
    expected = {id(p) for p in [*actor.parameters(), *critic.parameters()]}
    assert [id(p) for p in group["params"]] == list(dict.fromkeys(id(p) for p in group["params"]))
    assert {id(p) for p in group["params"]} == expected


def test_each_epoch_is_a_fresh_permutation_in_minibatches_of_1024(table_one):
    """SB3's ``RolloutBuffer.get(1024)``: 8 minibatches per epoch that cover the 8192 frames once, a new order each
    epoch, and a new batch replacing the old one."""
    buffer = make_replay_buffer(table_one)
    orders = []
    for batch in range(2):
        buffer.extend(TensorDict(frame=torch.arange(8192) + 10_000 * batch, batch_size=[8192]))
        for _ in range(table_one.algo.epochs):
            minibatches = [m["frame"] for m in buffer]
            assert [len(m) for m in minibatches] == [1024] * 8
            epoch = torch.cat(minibatches)
            assert torch.equal(epoch.sort().values, torch.arange(8192) + 10_000 * batch)
            orders.append(epoch)
    assert len({tuple(o[:16].tolist()) for o in orders}) == len(orders)  # every epoch reshuffles
