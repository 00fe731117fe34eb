"""Training throughput of the recipe's own loop against a bare-torch bound doing the same SGD work.

    python benchmarks/train_throughput.py [--iterations 3] [--rounds 3] [--warmup 1] [--threads N] [--profile]
        [--override KEY=VALUE ...]   # e.g. --override +experiment=acrobot_hardware --override env.compile_dynamics=true

1. The recipe: ``areapo_torchrl.training.loop.train()`` (what ``recipes/train.py`` runs) with the report's shapes
   (64 envs × 128 steps, 6 epochs, minibatch 1024, networks 256/512), no logger, no evaluation, for
   ``warmup + iterations`` iterations;
   ``frames_per_s`` = 8192 / (median post-warm-up iteration time: collect + estimate + update; no evaluation
   or checkpoint in these iterations).
2. The bound: a bare-torch loop (no torchrl, no env) doing the same SGD work: the same ``PolicyNetwork`` and
   ``CriticNetwork``, 6 epochs × 8 minibatches of 1024 from a random permutation of 8192 stored samples, the
   squashed-Gaussian log-prob, clipped surrogate, normalised advantage, both critic MSEs, backward, grad-norm
   clip, (fused) Adam. ``bound_frames_per_s`` = 8192 / (median time of one such iteration).

``--override`` adds hydra overrides to the recipe's config (another env, robot or algo preset); the bound then takes
the observation and action sizes of that config's env, so the ratio stays like for like.

Recipe and bound run in alternating rounds (``--rounds``) and report medians, because the 2-core machine is
shared: a busy neighbour slows single iterations several-fold. ``wall_frames_per_s`` includes the set-up.

Last stdout line: JSON with ``frames_per_s``, ``bound_frames_per_s``, ``ratio``, ``peak_rss_mb`` (+ details:
``collect_share`` = the share of an iteration spent collecting, which the bound does not do,
``estimate_share`` = the share spent in the estimator (``AREntropyGAE``: the critic's pass over the batch and the
recursion), the one part of an iteration that could run beside the collection without changing a result, since the
critic is not updated while collecting, and
``update_ratio`` = bound time / the recipe's update time, estimator and minibatch loss included, i.e. what the
ratio would be if collection cost nothing; the line before it says the same in words).
``--profile`` prints the top of a cProfile of one recipe iteration instead.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import statistics
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

import torch

from areapo_torchrl.training.loop import train

PROJECT_ROOT = Path(__file__).resolve().parents[1]
FRAMES_PER_BATCH = 64 * 128
EPOCHS, MINIBATCH = 6, 1024


def recipe_config(iterations: int, device: str, extra: Sequence[str] = ()):
    from hydra import compose, initialize_config_dir

    # the report's configuration (recipe=none) unless the overrides choose a recipe or a preset
    chooses = any(o.startswith(("recipe=", "+experiment=")) for o in extra)
    overrides = [
        *([] if chooses else ["recipe=none"]),
        *extra,
        f"algo.total_frames={iterations * FRAMES_PER_BATCH}",
        "logger=none",
        "progress_bar=false",
        "eval.interval_frames=0",
        "eval.at_end=false",
        "checkpoint.interval_frames=0",
        f"device.name={device}",
    ]
    with initialize_config_dir(config_dir=str(PROJECT_ROOT / "configs"), version_base="1.3"):
        return compose("train", overrides=overrides)


def env_sizes(extra: Sequence[str]) -> tuple[int, int]:
    """Observation and action sizes of the recipe's env under the overrides ``extra``."""
    from areapo_torchrl.training.builders import make_env

    env = make_env(recipe_config(1, "cpu", extra), num_envs=1)
    return env.observation_spec["observation"].shape[-1], env.action_spec.shape[-1]


def run_recipe(iterations: int, warmup: int, device: str, extra: Sequence[str] = ()) -> dict[str, list[float]]:
    """Per post-warm-up iteration: total, collect and update seconds; plus the wall time of ``train()``."""
    cfg = recipe_config(warmup + iterations, device, extra)
    with tempfile.TemporaryDirectory() as run_dir:
        start = time.perf_counter()
        result = train(cfg, run_dir=run_dir)
        wall = time.perf_counter() - start
    timed = result.history[warmup:]
    return {
        "iteration": [FRAMES_PER_BATCH / m["train/frames_per_s"] for m in timed],
        "collect": [m["train/time_collect_s"] for m in timed],
        "estimate": [m["train/time_estimate_s"] for m in timed],
        "update": [m["train/time_update_s"] for m in timed],
        "wall": [wall / (warmup + iterations)],
    }


def squashed_log_prob(loc: torch.Tensor, scale: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    """SB3's squashed-Gaussian log-density of the stored action (as ``SquashedNormal``)."""
    eps = float(torch.finfo(torch.float32).eps)
    u = torch.atanh(action.clamp(-1 + eps, 1 - eps))
    log_prob = torch.distributions.Normal(loc, scale).log_prob(u) - torch.log(1 - action**2 + 1e-6)
    return log_prob.sum(-1)


def run_bound(iterations: int, warmup: int, device: str, obs_dim: int = 4, action_dim: int = 1) -> list[float]:
    """Seconds of each post-warm-up bare-torch iteration (6 epochs × 8 minibatches of 1024)."""
    from areapo_torchrl.modules.networks import CriticNetwork, PolicyNetwork

    torch.manual_seed(0)
    dev = torch.device(device)
    policy, critic = PolicyNetwork(obs_dim, action_dim).to(dev), CriticNetwork(obs_dim).to(dev)
    params = [*policy.parameters(), *critic.parameters()]
    optimizer = torch.optim.Adam(params, lr=5e-4, eps=1e-5, fused=True)  # as the recipe's make_optimizer
    n = FRAMES_PER_BATCH
    obs = torch.randn(n, obs_dim, device=dev)
    action = torch.rand(n, action_dim, device=dev) * 1.8 - 0.9
    with torch.no_grad():
        loc, scale = policy(obs)
        old_log_prob = squashed_log_prob(loc, scale, action)
    advantage, value_target, entropy_target = (torch.randn(n, 1, device=dev) for _ in range(3))

    def sgd_step(idx: torch.Tensor) -> None:
        loc, scale = policy(obs[idx])
        ratio = torch.exp(squashed_log_prob(loc, scale, action[idx]) - old_log_prob[idx]).unsqueeze(-1)
        adv = advantage[idx]
        adv = (adv - adv.mean()) / (adv.std() + 1e-8)
        surrogate = -torch.min(ratio * adv, ratio.clamp(0.95, 1.05) * adv).mean()
        value, entropy_value = critic(obs[idx])
        value_loss = (value - value_target[idx]).pow(2).mean() + 0.5 * (entropy_value - entropy_target[idx]).pow(
            2
        ).mean()
        loss = surrogate + 0.25 * value_loss
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(params, 10.0)
        optimizer.step()

    times = []
    for _ in range(warmup + iterations):
        start = time.perf_counter()
        for _ in range(EPOCHS):
            perm = torch.randperm(n, device=dev)
            for k in range(math.ceil(n / MINIBATCH)):
                sgd_step(perm[k * MINIBATCH : (k + 1) * MINIBATCH])
        if dev.type == "cuda":
            torch.cuda.synchronize()
        times.append(time.perf_counter() - start)
    return times[warmup:]


def profile_recipe(device: str, top: int, extra: Sequence[str] = ()) -> None:
    import cProfile
    import pstats

    cfg = recipe_config(3, device, extra)
    with tempfile.TemporaryDirectory() as run_dir:
        profiler = cProfile.Profile()
        profiler.enable()
        train(cfg, run_dir=run_dir)
        profiler.disable()
    pstats.Stats(profiler).sort_stats("tottime").print_stats(top)
    pstats.Stats(profiler).sort_stats("cumulative").print_stats(top)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=3, help="timed iterations per round (8192 frames)")
    parser.add_argument("--rounds", type=int, default=3, help="alternating recipe / bound rounds")
    parser.add_argument("--warmup", type=int, default=1, help="untimed iterations first")
    parser.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's)")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--profile", action="store_true", help="print a cProfile of 3 recipe iterations")
    parser.add_argument("--top", type=int, default=25)
    parser.add_argument(
        "--override", action="append", default=[], metavar="KEY=VALUE", help="a hydra override of the recipe's config"
    )
    args = parser.parse_args()
    os.environ.setdefault("WANDB_MODE", "offline")
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    if args.profile:
        profile_recipe(args.device, args.top, args.override)
        return
    # alternate recipe and bound rounds so that both see the same (shared, noisy) machine
    recipe: dict[str, list[float]] = {"iteration": [], "collect": [], "estimate": [], "update": [], "wall": []}
    bound: list[float] = []
    obs_dim, action_dim = env_sizes(args.override)
    for _ in range(args.rounds):
        for key, values in run_recipe(args.iterations, args.warmup, args.device, args.override).items():
            recipe[key] += values
        bound += run_bound(args.iterations, args.warmup, args.device, obs_dim, action_dim)
    median = statistics.median
    frames_per_s = FRAMES_PER_BATCH / median(recipe["iteration"])
    bound_frames_per_s = FRAMES_PER_BATCH / median(bound)
    report = {
        "frames_per_s": frames_per_s,
        "bound_frames_per_s": bound_frames_per_s,
        "ratio": frames_per_s / bound_frames_per_s,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "collect_s_per_iter": median(recipe["collect"]),
        "update_s_per_iter": median(recipe["update"]),
        "bound_s_per_iter": median(bound),
        "wall_frames_per_s": FRAMES_PER_BATCH / median(recipe["wall"]),
        "collect_share": median(recipe["collect"]) / median(recipe["iteration"]),
        "estimate_share": median(recipe["estimate"]) / median(recipe["iteration"]),
        "update_ratio": median(bound) / median(recipe["update"]),
        "threads": torch.get_num_threads(),
        "iterations": args.iterations * args.rounds,
        "device": args.device,
        "overrides": args.override,
    }
    print(
        f"recipe {frames_per_s:,.0f} frames/s, bound {bound_frames_per_s:,.0f} frames/s: ratio {report['ratio']:.2f} "
        f"(collection {report['collect_share']:.0%} of an iteration; update alone vs the bound "
        f"{report['update_ratio']:.2f}); the estimator, the only work that could overlap collection exactly, "
        f"{report['estimate_share']:.1%} of an iteration"
    )
    print(json.dumps({k: round(v, 4) if isinstance(v, float) else v for k, v in report.items()}))


if __name__ == "__main__":
    main()
