"""Fine-tuning into a larger observation (``init_from`` with ``env.encoding`` trig → trig_unwrapped;
areapo_torchrl.training.observation_extension): the extended networks compute what the saved ones did."""

from __future__ import annotations

import pytest
import torch
from test_train import TINY, compose_config

from areapo_torchrl.checkpoint import CheckpointError, export_policy, load_checkpoint
from areapo_torchrl.training.loop import train
from areapo_torchrl.training.observation_extension import (
    extend_optimizer_state,
    extend_statistics,
    extend_tensors,
    observation_positions,
)
from areapo_torchrl.transforms.functional import encode_observation

TRIG = [*TINY, "env.encoding=trig"]


def test_the_saved_observation_lies_at_its_positions_in_the_new_one():
    state = torch.randn(50, 4, dtype=torch.float64) * torch.tensor([20.0, 20.0, 5.0, 5.0], dtype=torch.float64)
    positions = observation_positions("trig", "trig_unwrapped")
    wide = encode_observation(state, "trig_unwrapped", 20.0)
    assert torch.equal(wide[..., list(positions)], encode_observation(state, "trig", 20.0))
    assert observation_positions("realaigym", "realaigym") == (0, 1, 2, 3)


@pytest.mark.parametrize("saved, new", [("realaigym", "trig"), ("trig_unwrapped", "trig"), ("trig", "polar")])
def test_an_observation_that_does_not_contain_the_saved_one_is_refused_naming_both(saved, new):
    allowed = "allowed" if new != "polar" else "unknown angle encoding 'polar'"
    with pytest.raises(ValueError, match=allowed):
        observation_positions(saved, new)


def test_a_widened_first_layer_computes_the_saved_layer_on_the_saved_entries():
    torch.manual_seed(0)
    saved, own = torch.nn.Linear(6, 5), torch.nn.Linear(8, 5)
    positions = observation_positions("trig", "trig_unwrapped")
    own.load_state_dict(extend_tensors(saved.state_dict(), own.state_dict(), positions))
    x = torch.randn(7, 8)
    torch.testing.assert_close(own(x), saved(x[:, list(positions)]), rtol=0, atol=1e-6)
    assert torch.count_nonzero(own.weight[:, [4, 5]]) == 0
    other = {"hidden.weight": torch.ones(5, 5)}  # not an input layer: passed on as saved
    assert extend_tensors(other, {"hidden.weight": torch.ones(5, 4)}, positions)["hidden.weight"].shape == (5, 5)


def test_adam_moments_of_a_widened_weight_get_zero_columns():
    torch.manual_seed(0)
    saved = torch.nn.Linear(6, 3)
    optimizer = torch.optim.Adam(saved.parameters())
    saved(torch.randn(4, 6)).sum().backward()
    optimizer.step()
    own = torch.nn.Linear(8, 3)
    positions = observation_positions("trig", "trig_unwrapped")
    state = extend_optimizer_state(optimizer.state_dict(), own.parameters(), positions)
    weight, bias = state["state"][0], state["state"][1]
    for name in ("exp_avg", "exp_avg_sq"):
        assert weight[name].shape == (3, 8) and torch.count_nonzero(weight[name][:, [4, 5]]) == 0
        assert torch.equal(weight[name][:, list(positions)], optimizer.state_dict()["state"][0][name])
        assert torch.equal(bias[name], optimizer.state_dict()["state"][1][name])
    torch.optim.Adam(own.parameters()).load_state_dict(state)


def test_added_statistics_start_at_mean_0_variance_1():
    saved = {"mean": torch.arange(6.0), "var": torch.arange(1.0, 7.0), "count": 3.0}
    stats = extend_statistics(saved, 8, observation_positions("trig", "trig_unwrapped"))
    assert stats["mean"].tolist() == [0, 1, 2, 3, 0, 0, 4, 5] and stats["var"].tolist() == [1, 2, 3, 4, 1, 1, 5, 6]
    assert stats["count"] == 3.0
    with pytest.raises(ValueError, match="6 entries, the saved observation 4"):
        extend_statistics(saved, 6, (0, 1, 2, 3))


@pytest.fixture(scope="module")
def trig_run(tmp_path_factory):
    return train(compose_config([*TRIG, "algo.total_frames=512"]), run_dir=tmp_path_factory.mktemp("trig"))


@pytest.mark.parametrize("source", ["checkpoint", "policy file"])
def test_a_fine_tune_into_the_unwrapped_encoding_starts_from_the_same_policy(trig_run, tmp_path, source):
    start = trig_run.last_checkpoint
    if source == "policy file":
        start = export_policy(start, tmp_path / "trig.pt")
    frames = 768
    # the warm-up keeps the policy as loaded, so the file written at the end holds the extended start policy
    overrides = ["env.encoding=trig_unwrapped", f"algo.critic_warmup_until={frames}", f"algo.total_frames={frames}"]
    tuned = train(compose_config([*TINY, *overrides, f"init_from={start}"]), run_dir=tmp_path / "tuned")
    saved, state = load_checkpoint(trig_run.last_checkpoint), load_checkpoint(tuned.last_checkpoint)
    assert state["policy"]["encoding"] == "trig_unwrapped"
    old, new = saved["policy"]["state_dict"], state["policy"]["state_dict"]
    positions = list(observation_positions("trig", "trig_unwrapped"))
    assert torch.equal(new["trunk.0.weight"][:, positions], old["trunk.0.weight"])
    assert torch.count_nonzero(new["trunk.0.weight"][:, [4, 5]]) == 0
    assert all(torch.equal(new[k], v) for k, v in old.items() if k != "trunk.0.weight")
    assert state["obs_norm"]["mean"].shape == (8,) and state["obs_norm"]["count"] > saved["obs_norm"]["count"]
    if source == "checkpoint":  # the critic learnt during the warm-up, from the extended saved one
        assert state["critic"]["module.trunk.0.weight"].shape[-1] == 8


def test_a_fine_tune_into_a_smaller_observation_is_refused(tmp_path):
    unwrapped = train(
        compose_config([*TINY, "env.encoding=trig_unwrapped", "algo.total_frames=256"]), run_dir=tmp_path / "unwrapped"
    )
    back = compose_config([*TRIG, "algo.total_frames=512", f"init_from={unwrapped.last_checkpoint}"])
    with pytest.raises(CheckpointError, match=r"env\.encoding='trig_unwrapped' under env\.encoding='trig'"):
        train(back, run_dir=tmp_path / "back")
