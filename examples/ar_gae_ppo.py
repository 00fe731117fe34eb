"""Average-reward GAE in a plain torchrl PPO: ``Pendulum-v1`` through ``GymEnv``, torchrl's ``ClipPPOLoss``.

The only change from a discounted PPO is the value estimator::

    loss.make_value_estimator(AREntropyGAE(value_network=critic, tau=0.0, lmbda=0.95))   # average reward
    loss.make_value_estimator(GAE(value_network=critic, gamma=0.99, lmbda=0.95))         # discounted

and one call per collected batch that moves the average-reward estimate ρ (``update_gain=True``).
With ``--continuing`` the pendulum never resets (no 200-step time limit): a continuing task, the setting
average-reward estimation is made for. Run ``python examples/ar_gae_ppo.py --help``; see docs/ar_gae_ppo.md.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass, field
from functools import partial

import gymnasium
import torch
from tensordict import TensorDictBase
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.collectors import Collector
from torchrl.envs import GymEnv, GymWrapper, RewardScaling, TransformedEnv
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE, ValueEstimatorBase
from tqdm import tqdm

from areapo_torchrl.objectives import AREntropyGAE

ESTIMATORS = ("ar_gae", "gae")
#: the gymnasium time limit is dropped by asking for one this long (no reset in any run we make)
CONTINUING_MAX_STEPS = 2**62


@dataclass
class PPOConfig:
    """Settings of the example; the same for both estimators."""

    estimator: str = "ar_gae"  # "ar_gae" (γ = 1, learned ρ) or "gae" (torchrl's discounted GAE)
    gamma: float = 0.99  # discounted GAE only
    lmbda: float = 0.8  # AREntropyGAE's default; see docs/ar_gae_ppo.md on λ and the gain step
    gain_step_size: float = 0.01  # η of the average-reward estimate ρ (ar_gae only)
    continuing: bool = False  # True: no time-limit resets
    num_envs: int = 8
    steps_per_env: int = 256  # frames per batch = num_envs · steps_per_env
    total_frames: int = 200_000
    epochs: int = 10
    minibatch_size: int = 256
    lr: float = 1e-3
    clip_epsilon: float = 0.2
    reward_scale: float = 0.1  # the same fixed scale for both estimators
    hidden: int = 64
    seed: int = 0
    progress: bool = True


@dataclass
class LearningCurve:
    """Per collected batch: frames so far, mean task reward per step (unscaled), ρ (ar_gae) and critic loss."""

    frames: list[int] = field(default_factory=list)
    mean_reward: list[float] = field(default_factory=list)
    reward_gain: list[float] = field(default_factory=list)
    critic_loss: list[float] = field(default_factory=list)
    seconds: float = 0.0


def make_env(cfg: PPOConfig) -> TransformedEnv:
    """``Pendulum-v1`` through ``GymEnv`` (``num_envs=1``) or, for several copies, a gymnasium
    ``SyncVectorEnv`` in one process (``GymEnv(num_envs=n)`` would start n subprocesses); rewards scaled."""
    kwargs = {"max_episode_steps": CONTINUING_MAX_STEPS} if cfg.continuing else {}
    if cfg.num_envs == 1:
        env = GymEnv("Pendulum-v1", **kwargs)
    else:
        make = partial(gymnasium.make, "Pendulum-v1", **kwargs)
        same_step = gymnasium.vector.AutoresetMode.SAME_STEP  # the autoreset mode GymWrapper accepts
        vector = gymnasium.vector.SyncVectorEnv([make] * cfg.num_envs, autoreset_mode=same_step)
        env = GymWrapper(vector)
    env.set_seed(cfg.seed)
    return TransformedEnv(env, RewardScaling(loc=0.0, scale=cfg.reward_scale))


def make_actor_critic(env: TransformedEnv, hidden: int) -> tuple[ProbabilisticActor, ValueOperator]:
    """A tanh-Gaussian actor and a single-head critic (``state_value``), two 64-unit tanh layers each."""
    action_spec = env.full_action_spec_unbatched["action"]
    policy_net = nn.Sequential(
        MLP(out_features=2 * action_spec.shape[-1], num_cells=[hidden, hidden], activation_class=nn.Tanh),
        NormalParamExtractor(),
    )
    actor = ProbabilisticActor(
        TensorDictModule(policy_net, in_keys=["observation"], out_keys=["loc", "scale"]),
        in_keys=["loc", "scale"],
        spec=action_spec,
        distribution_class=TanhNormal,
        distribution_kwargs={"low": action_spec.space.low, "high": action_spec.space.high},
        return_log_prob=True,
    )
    critic = ValueOperator(MLP(out_features=1, num_cells=[hidden, hidden], activation_class=nn.Tanh),
                           in_keys=["observation"])
    with torch.no_grad():  # lazy layers get their shapes here
        fake = env.fake_tensordict()
        actor(fake)
        critic(fake)
    return actor, critic


def make_estimator(cfg: PPOConfig, critic: ValueOperator) -> ValueEstimatorBase:
    """Average-reward GAE (``AREntropyGAE`` with τ = 0: no entropy stream, one critic) or torchrl's ``GAE``."""
    if cfg.estimator == "ar_gae":
        return AREntropyGAE(value_network=critic, tau=0.0, lmbda=cfg.lmbda, gain_step_size=cfg.gain_step_size)
    if cfg.estimator == "gae":
        return GAE(value_network=critic, gamma=cfg.gamma, lmbda=cfg.lmbda)
    raise ValueError(f"estimator must be one of {ESTIMATORS}, got {cfg.estimator!r}")


def estimate_advantage(estimator: ValueEstimatorBase, batch: TensorDictBase) -> None:
    """Writes ``advantage``/``value_target`` into the batch; the average-reward estimator then moves ρ once."""
    with torch.no_grad():
        if isinstance(estimator, AREntropyGAE):
            estimator(batch, update_gain=True)  # advantages with the old ρ, then one gain step
        else:
            estimator(batch)


def train(cfg: PPOConfig) -> LearningCurve:
    """PPO on ``Pendulum-v1``; returns the learning curve (one point per collected batch)."""
    torch.manual_seed(cfg.seed)
    env = make_env(cfg)
    actor, critic = make_actor_critic(env, cfg.hidden)
    loss = ClipPPOLoss(actor, critic, clip_epsilon=cfg.clip_epsilon, entropy_coeff=0.0, loss_critic_type="l2")
    loss.make_value_estimator(make_estimator(cfg, critic))
    optim = torch.optim.Adam(loss.parameters(), lr=cfg.lr)
    frames_per_batch = cfg.num_envs * cfg.steps_per_env
    collector = Collector(env, actor, frames_per_batch=frames_per_batch, total_frames=cfg.total_frames)
    curve = LearningCurve()
    start = time.perf_counter()
    bar = tqdm(total=cfg.total_frames, disable=not cfg.progress, unit="frames", desc=cfg.estimator)
    for batch in collector:  # [num_envs, steps_per_env]
        estimate_advantage(loss.value_estimator, batch)
        flat = batch.reshape(-1)
        critic_losses = []
        for _ in range(cfg.epochs):
            for index in torch.randperm(flat.numel()).split(cfg.minibatch_size):
                out = loss(flat[index])
                total = out["loss_objective"] + out["loss_critic"]
                optim.zero_grad()
                total.backward()
                nn.utils.clip_grad_norm_(loss.parameters(), 0.5)
                optim.step()
                critic_losses.append(out["loss_critic"].item())
        collector.update_policy_weights_()
        curve.frames.append((curve.frames[-1] if curve.frames else 0) + batch.numel())
        curve.mean_reward.append(batch["next", "reward"].mean().item() / cfg.reward_scale)
        gain = getattr(loss.value_estimator, "reward_gain", None)
        curve.reward_gain.append(float("nan") if gain is None else gain.item() / cfg.reward_scale)
        curve.critic_loss.append(sum(critic_losses) / len(critic_losses))
        bar.update(batch.numel())
        bar.set_postfix(reward_per_step=f"{curve.mean_reward[-1]:.3f}")
    bar.close()
    collector.shutdown()
    curve.seconds = time.perf_counter() - start
    return curve


def parse_args(argv: list[str] | None = None) -> PPOConfig:
    defaults = PPOConfig()
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--estimator", choices=ESTIMATORS, default=defaults.estimator)
    parser.add_argument("--continuing", action="store_true", help="no time-limit resets")
    parser.add_argument("--frames", type=int, default=defaults.total_frames)
    parser.add_argument("--gamma", type=float, default=defaults.gamma, help="γ of the discounted GAE")
    parser.add_argument("--lmbda", type=float, default=defaults.lmbda, help="λ of either estimator")
    parser.add_argument("--seed", type=int, default=defaults.seed)
    args = parser.parse_args(argv)
    return PPOConfig(estimator=args.estimator, continuing=args.continuing, total_frames=args.frames,
                     gamma=args.gamma, lmbda=args.lmbda, seed=args.seed)


if __name__ == "__main__":
    torch.set_num_threads(1)
    config = parse_args()
    result = train(config)
    print(f"{config.estimator}: mean reward per step {result.mean_reward[0]:.3f} (first batch) -> "
          f"{result.mean_reward[-1]:.3f} (last batch) in {result.frames[-1]} frames, {result.seconds:.0f} s")
