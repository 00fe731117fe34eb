"""Run a deployable policy as the actor of a training MDP, and check its critic against that MDP.

Two cheap diagnostics (docs/results.md, "Why the report's configuration lags on the acrobot"):

1. **The policy in the training MDP.** The policy (the authors' released ``*.npz``, a training checkpoint or
   ``pretrained:<robot>``) acts, through its own observation pipeline (``load_controller``), in the batched env that
   ``recipes/train.py`` trains in (``configs/train.yaml`` with hydra overrides, e.g. ``env=icra2025_var4``): Gaussian
   resets, random truncation, the quadratic-cost reward. After a burn-in it reports, deterministic (a = tanh μ) and
   stochastic (a = tanh u, u ~ N(μ, σ²)): the reward per step, the fraction of steps up (the RealAI score's height
   test), the median number of steps from a reset to the first up, and the mean and variance of the observation
   the policy encodes (before normalisation), beside the normalisation statistics the policy carries (for the
   released weights: the authors' running statistics over all their training).

2. **The critic against the MDP** (``--critic``; the released weights and training checkpoints hold one). From a few
   fixed start states s0 (hanging, upright, ...) the stochastic policy runs without resets for ``--horizon`` steps,
   ``--copies`` times each. If the critic learned the bias of this MDP (same step, plant and reward), then

       V_r(s0) − V_r(s_hang) ≈ E[Σ_t r_t | s0] − E[Σ_t r_t | s_hang] + E[V_r(s_H) | s0] − E[V_r(s_H) | s_hang],

   so the slope of the critic's differences on the simulated ones is near 1; a training step 5 times shorter, or
   reward weights of another scale, move it far from 1.

3. **The seam**: the torque at the upright for q2 just below and above 0, where the ``realaigym`` angle encoding
   jumps (:func:`seam_torques`).

Example (from the project root)::

    python examples/policy_in_training_mdp.py --robot acrobot \\
        --policy ../shared/reference/policies/ar_eapo_v3_acrobot.npz --critic
    python examples/policy_in_training_mdp.py --robot acrobot --policy runs/x/checkpoints/best.pt env=icra2025_var4
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from hydra import compose, initialize_config_dir
from torch import nn

from areapo_torchrl.envs import make_training_env
from areapo_torchrl.evaluation import load_controller
from areapo_torchrl.evaluation.controllers import PolicyController
from areapo_torchrl.kinematics import is_up
from areapo_torchrl.modules.networks import CriticNetwork
from areapo_torchrl.training.builders import env_kwargs
from areapo_torchrl.transforms.functional import encode_observation

__all__ = ["CriticCheck", "MDPProbe", "critic_check", "load_critic", "probe", "seam_torques", "training_mdp"]

CONFIG_DIR = Path(__file__).resolve().parents[1] / "configs"
#: start states (q1, q2, q̇1, q̇2) of the critic check; the first is the reference (hanging at rest)
START_STATES = (
    (0.0, 0.0, 0.0, 0.0),
    (math.pi, 0.0, 0.0, 0.0),
    (math.pi / 2, 0.0, 0.0, 0.0),
    (0.0, math.pi, 0.0, 0.0),
    (1.0, -2.0, 3.0, -4.0),
    (-2.5, 1.5, -5.0, 6.0),
)
#: q2 offsets [rad] around the upright of :func:`seam_torques`
SEAM_OFFSETS = (-0.05, -0.01, -1e-4, 1e-4, 0.01, 0.05)


def training_mdp(robot: str, overrides: Sequence[str] = (), *, num_envs: int, seed: int = 0):
    """The batched training env of ``configs/train.yaml``'s config groups (``recipe=none``: the report's MDP) +
    ``overrides``, without its observation normalisation: the policy's own pipeline encodes and normalises the raw
    ``"state"``."""
    with initialize_config_dir(config_dir=str(CONFIG_DIR), version_base="1.3"):
        cfg = compose("train", overrides=[f"robot={robot}", "recipe=none", *overrides])
    kwargs = env_kwargs(cfg)
    kwargs["normalize_observations"] = False
    return make_training_env(num_envs=num_envs, seed=seed, **kwargs)


def load_critic(policy: str, obs_dim: int) -> CriticNetwork | None:
    """The two-head critic stored with ``policy``: the released npz's ``critic.*`` arrays or a training checkpoint's
    ``"critic"`` state; None for files without one (shipped ``pretrained:`` policies)."""
    path = Path(policy)
    if path.suffix == ".npz" and path.is_file():
        with np.load(path, allow_pickle=False) as data:
            state = {k[len("critic.") :]: torch.from_numpy(data[k]) for k in data.files if k.startswith("critic.")}
        state = {(f"trunk.{k}" if k[0].isdigit() else k): v for k, v in state.items()}
    elif path.suffix == ".pt" and path.is_file():
        checkpoint = torch.load(path, map_location="cpu", weights_only=True)
        if "critic" not in checkpoint:
            return None
        state = {k.removeprefix("module."): v for k, v in checkpoint["critic"].items()}
    else:
        return None
    if not state:
        return None
    hidden = [state[f"trunk.{i}.weight"].shape[0] for i in (0, 2)]
    critic = CriticNetwork(obs_dim, hidden_sizes=hidden)
    critic.load_state_dict(state)
    return critic.double().eval()


def _actions(controller: PolicyController, state: torch.Tensor, stochastic: bool, generator: torch.Generator):
    """a = tanh(μ(o)) or tanh(u), u ~ N(μ(o), σ(o)²), o = the controller's observation of ``state``."""
    obs = controller.observation(state.double())
    loc, scale = controller.network(obs.to(controller.network.mean.weight.dtype))
    if stochastic:
        loc = loc + scale * torch.randn(loc.shape, generator=generator, dtype=loc.dtype)
    return torch.tanh(loc), obs


@dataclass
class MDPProbe:
    """What :func:`probe` measured (``*_se``: standard errors of the mean over the envs)."""

    stochastic: bool
    reward_per_step: float
    reward_se: float
    up_fraction: float
    up_se: float
    median_steps_to_first_up: float
    obs_mean: list[float]
    obs_var: list[float]


@torch.no_grad()
def probe(
    controller: PolicyController,
    env,
    *,
    steps: int,
    burn_in: int,
    stochastic: bool,
    seed: int = 0,
) -> MDPProbe:
    """Roll the policy out in ``env`` for ``burn_in + steps`` steps; measure the last ``steps`` (module docstring)."""
    num_envs = env.batch_size[0]
    links = tuple(float(x) for x in env.base_env.plant.l)
    generator = torch.Generator().manual_seed(seed + 1)
    td = env.reset()
    rewards, ups, observations, first_up = [], [], [], []
    age = torch.zeros(num_envs, dtype=torch.long)  # steps since the last reset
    been_up = torch.zeros(num_envs, dtype=torch.bool)
    for t in range(burn_in + steps):
        state = td["state"]
        td["action"] = _actions(controller, state, stochastic, generator)[0].to(state.dtype)
        td, root = env.step_and_maybe_reset(td)
        up = is_up(td["next", "state"].double(), links)
        age += 1
        if t >= burn_in:
            rewards.append(td["next", "reward"].reshape(num_envs).double())
            ups.append(up.double())
            observations.append(encode_observation(state.double(), controller.encoding, controller.max_velocity))
            first_up += age[up & ~been_up].tolist()
        been_up |= up
        done = td["next", "done"].reshape(num_envs)
        age[done], been_up[done] = 0, False
        td = root
    reward, up = torch.stack(rewards), torch.stack(ups)
    obs = torch.cat(observations)
    return MDPProbe(
        stochastic=stochastic,
        reward_per_step=float(reward.mean()),
        reward_se=float(reward.mean(0).std() / math.sqrt(num_envs)),
        up_fraction=float(up.mean()),
        up_se=float(up.mean(0).std() / math.sqrt(num_envs)),
        median_steps_to_first_up=float(np.median(first_up)) if first_up else float("nan"),
        obs_mean=obs.mean(0).tolist(),
        obs_var=obs.var(0, correction=0).tolist(),
    )


@dataclass
class CriticCheck:
    """What :func:`critic_check` measured, per start state (the first is the reference)."""

    critic: list[float]  # V_r(s0) − V_r(s_ref)
    simulated: list[float]  # E[Σ r + V_r(s_H) | s0] − the same from s_ref
    simulated_se: list[float]
    slope: float  # least squares of critic on simulated, with an intercept


@torch.no_grad()
def critic_check(
    controller: PolicyController,
    critic: nn.Module,
    robot: str,
    overrides: Sequence[str] = (),
    *,
    copies: int,
    horizon: int,
    seed: int = 0,
    starts: Sequence[Sequence[float]] = START_STATES,
) -> CriticCheck:
    """The critic's bias differences between ``starts`` beside Monte Carlo ones in the MDP (module docstring)."""
    env = training_mdp(robot, [*overrides, "env.p_trunc=0.0"], num_envs=len(starts) * copies, seed=seed)
    s0 = torch.tensor(starts, dtype=torch.float64).repeat_interleave(copies, 0)
    generator = torch.Generator().manual_seed(seed + 1)
    td = env.reset()
    td["state"] = s0.to(td["state"].dtype)  # the env is stateless: the state travels in the tensordict
    total = torch.zeros(s0.shape[0], dtype=torch.float64)
    for _ in range(horizon):
        td["action"] = _actions(controller, td["state"], True, generator)[0].to(td["state"].dtype)
        td, td_next = env.step_and_maybe_reset(td)
        total += td["next", "reward"].reshape(-1).double()
        td = td_next
    value_end = critic(controller.observation(td["state"].double()))[0].reshape(-1)
    returns = (total + value_end).view(len(starts), copies)
    simulated = returns.mean(1) - returns.mean(1)[0]
    simulated_se = (returns.var(1) / copies + returns.var(1)[0] / copies).sqrt()
    values = critic(controller.observation(torch.tensor(starts, dtype=torch.float64)))[0].reshape(-1)
    differences = values - values[0]
    x, y = simulated - simulated.mean(), differences - differences.mean()
    return CriticCheck(
        critic=differences.tolist(),
        simulated=simulated.tolist(),
        simulated_se=simulated_se.tolist(),
        slope=float((x * y).sum() / x.square().sum()),
    )


@torch.no_grad()
def seam_torques(controller: PolicyController, offsets: Sequence[float] = SEAM_OFFSETS) -> list[float]:
    """The deterministic torque on the actuated joint at the upright q1 = π, q̇ = 0, with q2 = each offset: the
    ``realaigym`` encoding jumps from −1 to +1 at q2 = 0, so a policy that has not learned to bridge the jump shows a
    step there (a sign(q2) law) instead of a continuous feedback."""
    states = torch.tensor([[math.pi, d, 0.0, 0.0] for d in offsets], dtype=torch.float64)
    return controller(states)[:, controller.torque_limits.argmax()].tolist()


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robot", required=True, choices=("acrobot", "pendubot"))
    parser.add_argument("--policy", required=True, help="released *.npz, checkpoint *.pt or pretrained:<robot>")
    parser.add_argument("overrides", nargs="*", help="hydra overrides of configs/train.yaml, e.g. env=icra2025_var4")
    parser.add_argument("--envs", type=int, default=128)
    parser.add_argument("--steps", type=int, default=2000, help="measured steps per env")
    parser.add_argument("--burn-in", type=int, default=1000, help="steps before measuring (resets mix)")
    parser.add_argument("--critic", action="store_true", help="also compare the stored critic with the MDP")
    parser.add_argument("--copies", type=int, default=96, help="critic check: rollouts per start state")
    parser.add_argument("--horizon", type=int, default=1500, help="critic check: steps per rollout")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)

    controller = load_controller(args.policy, args.robot)
    if not isinstance(controller, PolicyController):
        parser.error(f"--policy {args.policy!r} is no policy network (zero / lqr have nothing to probe)")
    env = training_mdp(args.robot, args.overrides, num_envs=args.envs, seed=args.seed)
    print(f"{args.policy} in the training MDP of {args.robot} {' '.join(args.overrides)} "
          f"({args.envs} envs, {args.steps} steps after {args.burn_in})")
    for stochastic in (False, True):
        result = probe(controller, env, steps=args.steps, burn_in=args.burn_in, stochastic=stochastic, seed=args.seed)
        print(f"  {'stochastic   ' if stochastic else 'deterministic'}: reward/step {result.reward_per_step:.3f} "
              f"± {result.reward_se:.3f}, up {result.up_fraction:.3f} ± {result.up_se:.3f}, "
              f"median steps to first up {result.median_steps_to_first_up:.0f}")
        mean, var = np.round(result.obs_mean, 4).tolist(), np.round(result.obs_var, 4).tolist()
        print(f"    observation mean {mean}, var {var}")
    if controller.normalize:
        print(f"  the policy's normalisation statistics: mean {np.round(controller.obs_mean.numpy(), 4).tolist()}, "
              f"var {np.round(controller.obs_var.numpy(), 4).tolist()}")
    torques = ", ".join(f"{d:+g}: {t:.3f}" for d, t in zip(SEAM_OFFSETS, seam_torques(controller)))
    print(f"  torque [N m] at the upright across q2 = 0 (q2 offset: torque): {torques}")
    if args.critic:
        critic = load_critic(args.policy, controller.network.obs_dim)
        if critic is None:
            parser.error(f"--critic: {args.policy!r} holds no critic (released *.npz and training checkpoints do)")
        check = critic_check(controller, critic, args.robot, args.overrides, copies=args.copies,
                             horizon=args.horizon, seed=args.seed)
        print("  critic check, V_r(s0) − V_r(hanging) [critic | simulated ± se]:")
        for s, c, m, e in zip(START_STATES, check.critic, check.simulated, check.simulated_se):
            print(f"    s0 = {tuple(round(v, 2) for v in s)}: {c:8.2f} | {m:8.2f} ± {e:.2f}")
        print(f"    slope of critic on simulated: {check.slope:.2f} (1 = the critic's MDP has this step and reward)")


if __name__ == "__main__":
    main()
