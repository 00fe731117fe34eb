"""``examples/ar_gae_ppo.py`` (README "Average-reward GAE in your torchrl PPO") learns, briefly."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest
import torch

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "ar_gae_ppo.py"
README_SECTION = "### Average-reward GAE in your torchrl PPO"


@pytest.fixture(scope="module")
def example(load_script):
    pytest.importorskip("gymnasium")
    return load_script(EXAMPLE, "ar_gae_ppo_example")


def test_average_reward_gae_ppo_improves_the_pendulum(example):
    """20 batches of 1024 frames (~15 s on one core): the reward per step rises by more than 1 (from about −6),
    and the average-reward estimate ρ follows the reward (negative, finite, within the range of the batches)."""
    torch.set_num_threads(1)
    cfg = example.PPOConfig(estimator="ar_gae", num_envs=4, steps_per_env=256, total_frames=20 * 1024, progress=False)
    curve = example.train(cfg)
    assert curve.frames[-1] == cfg.total_frames and len(curve.mean_reward) == 20
    first, last = sum(curve.mean_reward[:4]) / 4, sum(curve.mean_reward[-4:]) / 4
    assert last > first + 1.0, curve.mean_reward
    assert all(math.isfinite(x) for x in curve.critic_loss + curve.reward_gain)
    assert min(curve.mean_reward) - 1.0 < curve.reward_gain[-1] < 0.0


def test_bad_estimator_name_is_named(example):
    with pytest.raises(ValueError, match=r"estimator must be one of \('ar_gae', 'gae'\), got 'td0'"):
        example.make_estimator(example.PPOConfig(estimator="td0"), critic=None)


def test_readme_snippet_runs(capsys):
    """The README section's code block, cut to 2 batches: it runs as printed and reports reward and ρ."""
    pytest.importorskip("gymnasium")
    readme = (ROOT / "README.md").read_text()
    section = readme[readme.index(README_SECTION) :]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    assert "total_frames=40_960" in code and "ClipPPOLoss" in code and "GymEnv(" in code
    torch.set_num_threads(1)
    exec(compile(code.replace("total_frames=40_960", "total_frames=2048"), "README.md", "exec"), {})
    lines = [line for line in capsys.readouterr().out.splitlines() if line.startswith("reward per step")]
    assert len(lines) == 2 and all("average-reward estimate" in line for line in lines)
