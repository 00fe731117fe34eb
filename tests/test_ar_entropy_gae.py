"""``AREntropyGAE``: keys, critic layouts, ``shifted``, the gain buffers and torchrl compatibility."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torchrl.collectors import Collector
from torchrl.objectives.value import GAE

from areapo_torchrl.envs.factory import make_training_env
from areapo_torchrl.modules import CriticNetwork, make_actor, make_critic
from areapo_torchrl.objectives import AREAPOLoss, AREntropyGAE
from areapo_torchrl.objectives.functional import ar_entropy_gae

OBS_DIM = 3


def collected_batch(
    num_envs: int = 4, num_steps: int = 16, seed: int = 0, dtype: torch.dtype = torch.float32
) -> TensorDict:
    """A collector-like [N, T] batch: truncations mid-rollout and at the last step, terminated never, dims named
    [None, "time"]; ("next", "observation") at t is "observation" at t + 1 unless truncated."""
    gen = torch.Generator().manual_seed(seed)
    shape = (num_envs, num_steps)
    obs = torch.randn(*shape, OBS_DIM, generator=gen)
    final_obs = torch.randn(*shape, OBS_DIM, generator=gen)
    truncated = torch.rand(*shape, 1, generator=gen) < 0.1
    truncated[:, -1] = True
    next_obs = torch.where(truncated, final_obs, torch.cat((obs[:, 1:], final_obs[:, -1:]), 1))
    td = TensorDict(
        {
            "observation": obs,
            "action_log_prob": torch.randn(*shape, generator=gen),
            "next": {
                "observation": next_obs,
                "reward": torch.randn(*shape, 1, generator=gen),
                "done": truncated.clone(),
                "terminated": torch.zeros_like(truncated),
                "truncated": truncated,
            },
        },
        batch_size=shape,
    ).apply(lambda x: x.to(dtype) if x.is_floating_point() else x)
    td.refine_names(None, "time")
    return td


class Head(nn.Module):
    """One head of a CriticNetwork (to give torchrl's GAE a single-output critic)."""

    def __init__(self, critic: CriticNetwork, index: int) -> None:
        super().__init__()
        self.critic, self.index = critic, index

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.critic(obs)[self.index]


def make_pair() -> tuple[CriticNetwork, TensorDictModule]:
    torch.manual_seed(0)
    net = CriticNetwork(OBS_DIM, hidden_sizes=(16, 16))
    return net, make_critic(net)


def test_equals_torchrl_gae_with_zero_tau_and_zero_gains():
    net, critic = make_pair()
    with torch.no_grad():  # V_e ≡ 0, so with τ = 0 the entropy stream vanishes
        net.entropy.weight.zero_()
        net.entropy.bias.zero_()
    td = collected_batch()
    ours = AREntropyGAE(value_network=critic, lmbda=0.9, tau=0.0)(td.clone())
    value_net = TensorDictModule(Head(net, 0), in_keys=["observation"], out_keys=["state_value"])
    theirs = GAE(gamma=1.0, lmbda=0.9, value_network=value_net, vectorized=False)(td.clone())
    for key in ("advantage", "value_target", "state_value", ("next", "state_value")):
        torch.testing.assert_close(ours[key], theirs[key], rtol=0, atol=1e-5)
    torch.testing.assert_close(ours["reward_advantage"], theirs["advantage"], rtol=0, atol=1e-5)
    assert torch.all(ours["entropy_advantage"] == 0)


def test_module_matches_the_functional_core_and_writes_every_key():
    _, critic = make_pair()
    td = collected_batch(seed=1)
    estimator = AREntropyGAE(value_network=critic, lmbda=0.8, entropy_lmbda=0.6, tau=1.5)
    estimator.reward_gain.fill_(0.3)
    estimator.entropy_gain.fill_(-0.2)
    out = estimator(td)
    with torch.no_grad():
        v, h = critic.module(td["observation"])
        v_next, h_next = critic.module(td["next", "observation"])
    ent = -1.5 * td["action_log_prob"].unsqueeze(-1)
    expected = ar_entropy_gae(
        reward=td["next", "reward"],
        entropy_reward=ent,
        state_value=v,
        next_state_value=v_next,
        entropy_value=h,
        next_entropy_value=h_next,
        done=td["next", "done"],
        terminated=td["next", "terminated"],
        reward_gain=0.3,
        entropy_gain=-0.2,
        lmbda=0.8,
        entropy_lmbda=0.6,
        time_dim=1,
    )
    torch.testing.assert_close(out["reward_advantage"], expected.reward_advantage)
    torch.testing.assert_close(out["entropy_advantage"], expected.entropy_advantage)
    torch.testing.assert_close(out["advantage"], expected.reward_advantage + expected.entropy_advantage)
    torch.testing.assert_close(out["value_target"], expected.value_target)
    torch.testing.assert_close(out["entropy_value_target"], expected.entropy_value_target)
    torch.testing.assert_close(out["next", "entropy_reward"], ent)
    torch.testing.assert_close(out["entropy_value"], h)
    torch.testing.assert_close(out["next", "entropy_value"], h_next)
    for key in estimator.out_keys:
        assert not out[key].requires_grad


def test_two_critics_and_precomputed_values_give_the_same_result():
    net, shared = make_pair()
    td = collected_batch(seed=2)
    reference = AREntropyGAE(value_network=shared)(td.clone())
    value_net = TensorDictModule(Head(net, 0), in_keys=["observation"], out_keys=["state_value"])
    entropy_net = TensorDictModule(Head(net, 1), in_keys=["observation"], out_keys=["entropy_value"])
    two = AREntropyGAE(value_network=value_net, entropy_value_network=entropy_net)(td.clone())
    precomputed = td.clone()
    for key in ("state_value", "entropy_value", ("next", "state_value"), ("next", "entropy_value")):
        precomputed.set(key, reference[key])
    from_td = AREntropyGAE(value_network=None)(precomputed.clone())

    class Boom(nn.Module):
        def forward(self, obs):
            raise AssertionError("skip_existing=True must not run the critic")

    boom = TensorDictModule(Boom(), in_keys=["observation"], out_keys=["state_value", "entropy_value"])
    reused = [
        AREntropyGAE(value_network=boom, skip_existing=True, shifted=shifted)(precomputed.clone())
        for shifted in (False, True)
    ]
    for out in (two, from_td, *reused):
        for key in ("advantage", "value_target", "entropy_value_target"):
            torch.testing.assert_close(out[key], reference[key], rtol=0, atol=1e-6)


# ----------------------------------------------------------------------------------------------- shifted
class RowCounter(nn.Module):
    """A critic that records how many observations (rows) each call evaluates."""

    def __init__(self, critic: CriticNetwork) -> None:
        super().__init__()
        self.critic, self.rows = critic, []

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        self.rows.append(obs.shape[:-1].numel())
        return self.critic(obs)


def counted_critics(net: CriticNetwork, layout: str) -> tuple[dict, list[RowCounter]]:
    """The estimator's critic kwargs for the ``"shared"`` two-head or the ``"two"``-critic layout, and the
    row counters of each network."""
    if layout == "shared":
        counter = RowCounter(net)
        critic = TensorDictModule(counter, in_keys=["observation"], out_keys=["state_value", "entropy_value"])
        return {"value_network": critic}, [counter]
    counters = [RowCounter(net), RowCounter(net)]
    value_net = TensorDictModule(Head(counters[0], 0), in_keys=["observation"], out_keys=["state_value"])
    entropy_net = TensorDictModule(Head(counters[1], 1), in_keys=["observation"], out_keys=["entropy_value"])
    return {"value_network": value_net, "entropy_value_network": entropy_net}, counters


def in_layout(td: TensorDict, layout: str) -> TensorDict:
    """An [N, T] batch as [N, T], as multi-worker [W, N/W, T], or time-first [T, N] (named "time")."""
    num_envs, num_steps = td.batch_size
    if layout == "[N, T]":
        return td
    if layout == "[W, N/W, T]":
        return td.reshape(2, num_envs // 2, num_steps).refine_names(None, None, "time")
    return td.apply(lambda x: x.transpose(0, 1), batch_size=[num_steps, num_envs], names=["time", None])


ESTIMATOR_OUTPUTS = (
    "advantage",
    "value_target",
    "entropy_value_target",
    "reward_advantage",
    "entropy_advantage",
    "state_value",
    "entropy_value",
    ("next", "state_value"),
    ("next", "entropy_value"),
)


@pytest.mark.parametrize("layout", ["[N, T]", "[W, N/W, T]", "[T, N]"])
@pytest.mark.parametrize("critic_layout", ["shared", "two"])
def test_shifted_gives_the_same_values_from_fewer_critic_rows(critic_layout, layout):
    torch.manual_seed(0)
    net = CriticNetwork(OBS_DIM, hidden_sizes=(16, 16)).double()
    td = collected_batch(num_envs=8, num_steps=32, seed=10, dtype=torch.float64)
    done = td["next", "done"].squeeze(-1)
    done[::2, -1] = False  # half the rollouts end mid-episode: their last s'_t is distinct without a done
    td["next", "truncated"] = td["next", "done"].clone()
    assert done[:, :-1].sum() >= 10 and 0 < done[:, -1].sum() < 8
    distinct_rows = int(done[:, :-1].sum()) + 8  # the done steps before the last plus every last step
    td = in_layout(td, layout)
    outputs, rows = {}, {}
    for shifted in (False, True):
        critics, counters = counted_critics(net, critic_layout)
        outputs[shifted] = AREntropyGAE(**critics, shifted=shifted)(td.clone())
        rows[shifted] = [sum(counter.rows) for counter in counters]
    for key in ESTIMATOR_OUTPUTS:
        # float64: the rows sit at other places of the critic's matmuls, so only last-bit rounding may differ
        torch.testing.assert_close(outputs[True][key], outputs[False][key], rtol=0, atol=1e-12)
    assert rows[False] == [2 * td.numel()] * len(rows[False])
    assert rows[True] == [td.numel() + distinct_rows] * len(rows[True])


def test_shifted_uses_the_functional_params_and_refuses_target_params():
    _, critic = make_pair()
    td = collected_batch(num_envs=8, num_steps=32, seed=11)
    params = TensorDict.from_module(critic).apply(lambda p: 0.5 * p)
    with_params = {
        shifted: AREntropyGAE(value_network=critic, shifted=shifted)(td.clone(), params=params)
        for shifted in (False, True)
    }
    for key in ESTIMATOR_OUTPUTS:
        torch.testing.assert_close(with_params[True][key], with_params[False][key], rtol=0, atol=1e-6)
    plain = AREntropyGAE(value_network=critic, shifted=True)(td.clone())
    assert not torch.allclose(plain["next", "state_value"], with_params[True]["next", "state_value"])
    with pytest.raises(ValueError, match="target_params"):
        AREntropyGAE(value_network=critic, shifted=True)(td.clone(), params=params, target_params=params.clone())


@pytest.mark.parametrize("workers", [1, 2])
def test_shifted_on_collected_data_matches_the_root_and_next_evaluation(workers):
    """A real collector batch (running observation normalisation, many truncations), in the single ([N, T]) and
    the multi-worker ([W, N/W, T]) layout: the layout ``shifted`` relies on holds and the values agree."""
    torch.manual_seed(0)
    env = make_training_env("pendubot", 8, p_trunc=0.2, seed=0)
    obs_dim = env.observation_spec["observation"].shape[-1]
    actor = make_actor(obs_dim, env.full_action_spec_unbatched["action"], hidden_sizes=(16,))
    critic = make_critic(obs_dim, hidden_sizes=(32, 32))
    collector = Collector(env, actor, frames_per_batch=8 * 32, total_frames=-1)
    data = next(iter(collector))
    collector.shutdown()
    if workers == 2:
        data = in_layout(data, "[W, N/W, T]")
    assert data["next", "done"].sum() > 20
    reference = AREntropyGAE(value_network=critic)(data.clone())
    shifted = AREntropyGAE(value_network=critic, shifted=True)(data.clone())
    for key in ESTIMATOR_OUTPUTS:
        torch.testing.assert_close(shifted[key], reference[key], rtol=0, atol=1e-6)


def test_gain_update_happens_only_on_request_and_after_centring():
    _, critic = make_pair()
    td = collected_batch(seed=3)
    estimator = AREntropyGAE(value_network=critic, gain_step_size=0.01)
    first = estimator(td.clone())
    assert estimator.reward_gain.item() == 0 and estimator.gain_trace.item() == 0  # plain calls never update
    updated = estimator(td.clone(), update_gain=True)
    torch.testing.assert_close(updated["advantage"], first["advantage"])  # centred with the previous gain
    # first step β = 1: the gains jump to the batch means of the component advantages
    assert estimator.reward_gain.item() == pytest.approx(first["reward_advantage"].mean().item(), rel=1e-6)
    assert estimator.entropy_gain.item() == pytest.approx(first["entropy_advantage"].mean().item(), rel=1e-6)
    assert estimator.gain_trace.item() == pytest.approx(0.01)
    second = estimator(td.clone())
    rho = estimator.reward_gain.item()
    # with the new gain, every advantage of an uncut segment moves by −ρ·Σλ^k: strictly below the old one
    assert torch.all((second["reward_advantage"] - first["reward_advantage"]) * rho < 0)
    estimator.update_gain(second)  # the explicit call: β = 0.5025
    expected = rho + 0.01 / (0.01 + 0.01 * 0.99) * second["reward_advantage"].mean().item()
    assert estimator.reward_gain.item() == pytest.approx(expected, rel=1e-5)


def test_gains_round_trip_through_state_dict():
    _, critic = make_pair()
    estimator = AREntropyGAE(value_network=critic)
    for seed in range(3):
        estimator(collected_batch(seed=seed), update_gain=True)
    state = estimator.state_dict()
    assert set(state) == {"reward_gain", "entropy_gain", "gain_trace"}
    fresh = AREntropyGAE(value_network=critic)
    fresh.load_state_dict(state)
    for name in state:
        assert getattr(fresh, name).item() == getattr(estimator, name).item() != 0
    td = collected_batch(seed=9)
    torch.testing.assert_close(fresh(td.clone())["advantage"], estimator(td.clone())["advantage"])
    # the loss carries the estimator's gains in its own state_dict
    loss = AREAPOLoss(make_actor(OBS_DIM, hidden_sizes=(8,)), critic)
    loss.make_value_estimator(estimator)
    restored = AREAPOLoss(make_actor(OBS_DIM, hidden_sizes=(8,)), critic)
    restored.make_value_estimator()
    restored.load_state_dict(loss.state_dict())
    assert restored.value_estimator.reward_gain.item() == estimator.reward_gain.item()


def test_discounted_variant_has_fixed_gains_and_equals_discounted_gae():
    net, critic = make_pair()
    with torch.no_grad():
        net.entropy.weight.zero_()
        net.entropy.bias.zero_()
    td = collected_batch(seed=4)
    estimator = AREntropyGAE(value_network=critic, gamma=0.9, lmbda=0.95, tau=0.0, gain_step_size=None)
    out = estimator(td.clone(), update_gain=True)
    assert not estimator.learns_gains and estimator.reward_gain.item() == 0 and estimator.gain_trace.item() == 0
    value_net = TensorDictModule(Head(net, 0), in_keys=["observation"], out_keys=["state_value"])
    theirs = GAE(gamma=0.9, lmbda=0.95, value_network=value_net, vectorized=False)(td.clone())
    torch.testing.assert_close(out["advantage"], theirs["advantage"], rtol=0, atol=1e-5)


def test_custom_keys():
    torch.manual_seed(0)
    net = CriticNetwork(OBS_DIM, hidden_sizes=(8,))
    critic = TensorDictModule(net, in_keys=["obs"], out_keys=["v_r", "v_e"])
    estimator = AREntropyGAE(value_network=critic)
    estimator.set_keys(
        value="v_r",
        entropy_value="v_e",
        reward="r",
        sample_log_prob="lp",
        advantage="adv",
        entropy_reward="e",
    )
    td = collected_batch(seed=5)
    td.rename_key_("observation", "obs")
    td.rename_key_(("next", "observation"), ("next", "obs"))
    td.rename_key_(("next", "reward"), ("next", "r"))
    td.rename_key_("action_log_prob", "lp")
    out = estimator(td)
    assert {"adv", "v_r", "v_e", "value_target", "entropy_value_target"} <= set(out.keys())
    assert ("next", "e") in out.keys(include_nested=True)
    with pytest.raises(KeyError, match="not found in the network out_keys"):
        estimator.set_keys(entropy_value="nope")


@pytest.mark.parametrize(
    "drop, name",
    [
        (("next", "reward"), "'reward'"),
        (("next", "terminated"), "'terminated'"),
        ("action_log_prob", "'action_log_prob'"),
        (("next", "observation"), "'observation'"),
    ],
)
def test_missing_keys_are_named(drop, name):
    _, critic = make_pair()
    td = collected_batch(seed=6)
    del td[drop]
    with pytest.raises(KeyError, match=name):
        AREntropyGAE(value_network=critic)(td)


def test_missing_precomputed_value_is_named():
    td = collected_batch(seed=7)
    td["state_value"] = td["next", "state_value"] = torch.zeros(4, 16, 1)
    with pytest.raises(KeyError, match="'entropy_value'"):
        AREntropyGAE(value_network=None)(td)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"lmbda": 1.01}, r"lmbda must lie in \[0, 1\], got 1.01"),
        ({"entropy_lmbda": -0.5}, r"entropy_lmbda must lie in \[0, 1\], got -0.5"),
        ({"gamma": 2.0}, r"gamma must lie in \[0, 1\]"),
        ({"tau": -1.0}, r"tau .* >= 0, got -1.0"),
        ({"gain_step_size": 0.0}, r"gain_step_size \(η\) must lie in \(0, 1\], got 0.0"),
        ({"gain_step_size": 1.5}, r"gain_step_size \(η\) must lie in \(0, 1\], got 1.5"),
    ],
)
def test_bad_hyperparameters_raise(kwargs, match):
    _, critic = make_pair()
    with pytest.raises(ValueError, match=match):
        AREntropyGAE(value_network=critic, **kwargs)


def test_log_prob_shape_is_checked():
    _, critic = make_pair()
    td = collected_batch(seed=8)
    td["action_log_prob"] = torch.zeros(4, 16, 2)
    with pytest.raises(ValueError, match="action_log_prob"):
        AREntropyGAE(value_network=critic)(td)
