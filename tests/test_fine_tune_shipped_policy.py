"""``init_from=pretrained:<name>`` (or a shipped policy file): fine-tuning a shipped policy, whose file holds no
critic, with ``algo.critic_warmup_until`` (areapo_torchrl.training.state, .gradient_step)."""

from __future__ import annotations

import pytest
import torch
from test_train import TINY, compose_config

from areapo_torchrl.checkpoint import CheckpointError, load_checkpoint, load_policy_file
from areapo_torchrl.evaluation.controllers import PRETRAINED_DIR
from areapo_torchrl.training.config_validation import ConfigError, validate_config
from areapo_torchrl.training.gradient_step import gradient_step
from areapo_torchrl.training.loop import train

SHIPPED = PRETRAINED_DIR / "acrobot-hardware.pt"
HARDWARE = ["robot=acrobot", "env=hardware2025", "algo=hardware2025", "init_from=pretrained:acrobot-hardware"]


@pytest.fixture(scope="module")
def shipped() -> dict:
    return load_policy_file(SHIPPED)


def _run(tmp_path, name: str, frames: int, *overrides: str):
    return train(compose_config([*TINY, *HARDWARE, f"algo.total_frames={frames}", *overrides]), run_dir=tmp_path / name)


def test_during_the_warm_up_only_the_critic_learns(shipped, tmp_path):
    start = shipped["training"]["frames"]
    run = _run(tmp_path, "warm", start + 512, f"algo.critic_warmup_until={start + 512}")
    state = load_checkpoint(run.last_checkpoint)
    # counts on from the shipped run's frames, in this run's batches of 256 (not the shipped run's 8192)
    assert (run.frames, run.iterations) == (start + 512, shipped["training"]["iteration"] + 2)
    policy = state["policy"]["state_dict"]
    assert all(torch.equal(policy[k], v) for k, v in shipped["policy"]["state_dict"].items())
    assert [h["train/kl_approx"] for h in run.history] == [0.0, 0.0]  # the sampling policy never moved
    assert len(state["optimizer"]["state"]) == len(state["critic"]) == 8  # Adam's moments: the critic's tensors only
    assert state["estimator"]["gain_trace"] > 0


def test_after_the_warm_up_the_policy_learns_too(shipped, tmp_path):
    start = shipped["training"]["frames"]
    run = _run(tmp_path, "after", start + 512, f"algo.critic_warmup_until={start + 256}")
    assert run.history[0]["train/kl_approx"] == 0.0 and run.history[1]["train/kl_approx"] > 0.0
    policy = load_checkpoint(run.last_checkpoint)["policy"]["state_dict"]
    assert not torch.equal(policy["mean.weight"], shipped["policy"]["state_dict"]["mean.weight"])


def test_a_policy_that_does_not_fit_the_config_is_refused_naming_what_differs(shipped, tmp_path):
    frames = shipped["training"]["frames"] + 1_000_000  # more than the shipped file holds: a fine-tune of it
    overrides = [*TINY, "robot=acrobot", "init_from=pretrained:acrobot-hardware", f"algo.total_frames={frames}"]
    with pytest.raises(CheckpointError, match=r"cannot fine-tune the policy in .*acrobot-hardware") as info:
        train(compose_config(overrides), run_dir=tmp_path / "sim_env")
    differ = [line.split(":")[0].strip() for line in str(info.value).splitlines()[1:]]
    assert differ == ["encoding", "max_velocity", "torque_limits", "network"]  # the robot is the same
    assert "torque_limits: [0.5, 6.0] in pretrained:acrobot-hardware, [0.0, 6.0] in this config" in str(info.value)


def test_an_unknown_pretrained_name_fails_at_start_up():
    with pytest.raises(ConfigError, match=r"(?m)^  init_from: must be null, an existing checkpoint or policy file, "
                       r"or one of \[.*'pretrained:acrobot-hardware'"):
        validate_config(compose_config(["init_from=pretrained:cartpole"]))
    with pytest.raises(ConfigError, match=r"(?m)^  algo\.critic_warmup_until: "):
        validate_config(compose_config(["algo.critic_warmup_until=-1"]))


def test_frozen_parameters_keep_their_values_and_get_no_adam_moments():
    torch.manual_seed(0)
    frozen, free = torch.nn.Linear(3, 2), torch.nn.Linear(2, 1)
    optimizer = torch.optim.Adam([*frozen.parameters(), *free.parameters()], lr=0.1)
    before = [p.detach().clone() for p in frozen.parameters()]
    loss = free(frozen(torch.ones(4, 3))).sum()
    assert gradient_step(loss, optimizer, [*frozen.parameters(), *free.parameters()], 10.0, frozen.parameters())
    assert all(torch.equal(b, p) for b, p in zip(before, frozen.parameters()))
    assert set(optimizer.state) == set(free.parameters())
