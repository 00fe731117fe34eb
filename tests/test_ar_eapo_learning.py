"""A short AR-EAPO run on a toy continuing control task: the average reward must rise and ρ_r track it.

The task (``DriftEnv``): x' = clip(x + 0.3·a, ±2), r = −1 − x'², never terminated, truncated with
probability 0.05 per step (reset x ~ U(−2, 2)). The random policy earns about −2.3 per step; steering x to 0
earns about −1.2 under resets and about −1 without them. The constant −1 makes a gain that is not learned
(ρ stuck at 0) or one updated with the wrong sign (ρ runs away) visible; a wrong advantage sign makes the
reward fall. (Each of these mutations was checked to fail this test.)
"""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.collectors import Collector
from torchrl.data import Bounded, Categorical, Composite, LazyTensorStorage, TensorDictReplayBuffer, Unbounded
from torchrl.data.replay_buffers import SamplerWithoutReplacement
from torchrl.envs import EnvBase, InitTracker, TransformedEnv

from areapo_torchrl.modules import make_actor, make_critic
from areapo_torchrl.objectives import AREAPOLoss

STEP, LIMIT, P_TRUNC = 0.3, 2.0, 0.05


class DriftEnv(EnvBase):
    """Batched 1-D point that the action pushes; the state is the observation x / 2 (stateless pattern)."""

    batch_locked = True

    def __init__(self, num_envs: int, p_trunc: float = P_TRUNC, seed: int = 0) -> None:
        super().__init__(batch_size=(num_envs,))
        self.p_trunc = p_trunc
        obs = Unbounded(shape=(num_envs, 1))
        self.observation_spec = Composite(observation=obs, shape=(num_envs,))
        self.state_spec = Composite(observation=obs.clone(), shape=(num_envs,))
        self.action_spec = Bounded(low=-1.0, high=1.0, shape=(num_envs, 1))
        self.reward_spec = Unbounded(shape=(num_envs, 1))
        flag = Categorical(2, shape=(num_envs, 1), dtype=torch.bool)
        self.done_spec = Composite(done=flag, terminated=flag.clone(), truncated=flag.clone(), shape=(num_envs,))
        self.set_seed(seed)

    def _set_seed(self, seed: int | None) -> None:
        self.rng = torch.Generator().manual_seed(0 if seed is None else seed)

    def _reset(self, tensordict: TensorDictBase | None, **kwargs) -> TensorDictBase:
        x = (torch.rand(*self.batch_size, 1, generator=self.rng) * 2 - 1) * LIMIT
        false = torch.zeros(*self.batch_size, 1, dtype=torch.bool)
        return TensorDict(
            observation=x / LIMIT,
            done=false,
            terminated=false.clone(),
            truncated=false.clone(),
            batch_size=self.batch_size,
        )

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        x = tensordict["observation"] * LIMIT + STEP * tensordict["action"].clamp(-1, 1)
        x = x.clamp(-LIMIT, LIMIT)
        truncated = torch.rand(*self.batch_size, 1, generator=self.rng) < self.p_trunc
        return TensorDict(
            observation=x / LIMIT,
            reward=-1.0 - x**2,
            done=truncated.clone(),
            terminated=torch.zeros_like(truncated),
            truncated=truncated,
            batch_size=self.batch_size,
        )


def no_reset_average_reward(actor, num_envs: int = 64, burn_in: int = 60, steps: int = 200) -> float:
    """ρ of the continuing chain (what the gain estimates): run the stochastic policy without truncations."""
    env = TransformedEnv(DriftEnv(num_envs, p_trunc=0.0, seed=123), InitTracker())
    with torch.no_grad():
        rollout = env.rollout(burn_in + steps, actor, break_when_any_done=False)
    return rollout["next", "reward"][:, burn_in:].mean().item()


@pytest.mark.slow
def test_ar_eapo_learns_a_continuing_task_and_its_gain_tracks_the_average_reward():
    torch.manual_seed(0)
    num_envs, num_steps, iterations = 64, 64, 25
    env = TransformedEnv(DriftEnv(num_envs, seed=0), InitTracker())
    actor = make_actor(1, hidden_sizes=(64, 64), log_std_init=0.0)
    critic = make_critic(1, hidden_sizes=(64, 64))
    loss = AREAPOLoss(actor, critic)  # ICRA 2025 defaults: ε 0.05, vf 0.25, c2 0.5, no entropy bonus
    loss.make_value_estimator(tau=0.2)  # λ 0.8, λ_e 0.6, η 0.01
    estimator = loss.value_estimator
    optim = torch.optim.Adam(loss.parameters(), lr=1e-3, eps=1e-5)
    frames = num_envs * num_steps
    collector = Collector(env, actor, frames_per_batch=frames, total_frames=frames * iterations)
    buffer = TensorDictReplayBuffer(
        storage=LazyTensorStorage(frames), sampler=SamplerWithoutReplacement(), batch_size=1024
    )
    mean_rewards, entropy_rewards = [], []
    for data in collector:
        estimator(data, update_gain=True)  # once per collected batch
        mean_rewards.append(data["next", "reward"].mean().item())
        entropy_rewards.append(data["next", "entropy_reward"].mean().item())
        buffer.extend(data.reshape(-1))
        for _ in range(4):
            for batch in buffer:
                out = loss(batch)
                total = out["loss_objective"] + out["loss_critic"] + out["loss_entropy_critic"]
                optim.zero_grad()
                total.backward()
                torch.nn.utils.clip_grad_norm_(loss.parameters(), 10.0)
                optim.step()
        collector.update_policy_weights_()
    collector.shutdown()

    initial, final = sum(mean_rewards[:2]) / 2, sum(mean_rewards[-3:]) / 3
    assert final > initial + 0.5, (initial, final, mean_rewards)
    rho_star = no_reset_average_reward(actor)
    assert abs(estimator.reward_gain.item() - rho_star) < 0.3, (estimator.reward_gain.item(), rho_star)
    assert abs(estimator.entropy_gain.item() - entropy_rewards[-1]) < 0.3, (
        estimator.entropy_gain.item(),
        entropy_rewards[-1],
    )
