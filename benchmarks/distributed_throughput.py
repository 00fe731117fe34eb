"""What Ray buys on this machine: collection frames/s of ``collector=ray`` against ``collector=single``, and
evaluation trials/s of ``evaluate(..., backend="ray")`` against the in-process ``evaluate``.

    python benchmarks/distributed_throughput.py [--workers 2] [--batches 4] [--rounds 3] [--seeds 8]
                                                [--duration 10] [--cpus 2]

1. Collection: the recipe's collector (``make_collector``) over the report's batch (64 envs × 128 steps = 8192
   frames) with the report's policy network, no learner: each batch is followed by ``update_policy_weights_()``,
   as in training (for Ray, the weights travel to the actors). ``frames_per_s`` = 8192 / median batch time after
   one warm-up batch. ``collector=ray`` runs ``--workers`` actors of 64 / workers envs each.
2. Evaluation: ``--seeds`` trials of ``--duration`` s of the ICRA 2025 protocol with ``pretrained:pendubot``, in one
   process vs split into ``--workers`` Ray tasks; ``trials_per_s`` = seeds / median wall time (task dispatch and
   result transfer included, the Ray start not: that is ``ray_start_s``, paid once per process; the first sharded
   evaluation also starts the task processes, ``ray_first_eval_s``).

Each compares in alternating rounds (``--rounds``; evaluation: one more, cold, round first, left out of the
medians) and reports medians, since the 2-core machine is shared. A local Ray instance with ``--cpus`` CPUs is
started once. Last stdout line: JSON with every figure and the ratios.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path

import torch

os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
PROJECT_ROOT = Path(__file__).resolve().parents[1]


def collector_config(name: str, workers: int):
    from hydra import compose, initialize_config_dir

    overrides = ["recipe=none", "logger=none", "progress_bar=false", f"collector={name}", "device.num_threads=1"]
    if name == "ray":
        overrides.append(f"collector.num_workers={workers}")
    with initialize_config_dir(config_dir=str(PROJECT_ROOT / "configs"), version_base="1.3"):
        return compose("train", overrides=overrides)


def collection_batch_times(name: str, workers: int, batches: int) -> tuple[list[float], float, int]:
    """Seconds per batch (after one warm-up batch), the set-up seconds and the frames per batch."""
    from areapo_torchrl.training.builders import make_actor_critic, make_collector, make_env

    cfg = collector_config(name, workers)
    frames_per_batch = int(cfg.algo.num_envs * cfg.algo.rollout_steps)
    start = time.perf_counter()
    env = make_env(cfg)
    actor, _ = make_actor_critic(cfg, env)
    collector = make_collector(cfg, env, actor, total_frames=(batches + 1) * frames_per_batch)
    setup = time.perf_counter() - start
    times = []
    try:
        tick = time.perf_counter()
        for data in collector:
            assert data.numel() == frames_per_batch
            with torch.no_grad():  # a stand-in for the learner's update: the weights change every batch
                for p in actor.parameters():
                    p.mul_(0.999)
            collector.update_policy_weights_()
            tock = time.perf_counter()
            times.append(tock - tick)
            tick = tock
    finally:
        collector.shutdown()
    return times[1:], setup, frames_per_batch


def evaluation_seconds(backend: str, seeds: int, duration: float, shards: int) -> float:
    from areapo_torchrl.evaluation import evaluate

    options = {"backend": backend}
    if backend == "ray":
        options["backend_options"] = {"shards": shards}
    start = time.perf_counter()
    evaluate("pretrained:pendubot", "pendubot", list(range(seeds)), duration=duration, **options)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2, help="Ray collector actors and evaluation shards")
    parser.add_argument("--batches", type=int, default=4, help="measured batches per round (after one warm-up)")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--seeds", type=int, default=8, help="evaluation trials")
    parser.add_argument("--duration", type=float, default=10.0, help="simulated seconds per trial")
    parser.add_argument("--cpus", type=int, default=2, help="CPUs of the local Ray instance")
    args = parser.parse_args()
    torch.set_num_threads(1)

    import ray

    start = time.perf_counter()
    ray.init(num_cpus=args.cpus, include_dashboard=False, log_to_driver=False)
    ray_start = time.perf_counter() - start

    batch_times = {"single": [], "ray": []}
    setups = {"single": [], "ray": []}
    eval_times = {"local": [], "ray": []}
    frames_per_batch = 0
    for round_ in range(args.rounds):
        for name in ("single", "ray"):
            times, setup, frames_per_batch = collection_batch_times(name, args.workers, args.batches)
            batch_times[name] += times
            setups[name].append(setup)
        print(
            f"collection round {round_ + 1}/{args.rounds}: s/batch single "
            f"{statistics.median(batch_times['single']):.3f}, ray {statistics.median(batch_times['ray']):.3f}",
            flush=True,
        )
    for round_ in range(args.rounds + 1):  # the first sharded round also starts the task processes (cold)
        for backend in ("local", "ray"):
            eval_times[backend].append(evaluation_seconds(backend, args.seeds, args.duration, args.workers))
        print(
            f"evaluation round {round_ + 1}/{args.rounds + 1}: s local {eval_times['local'][-1]:.2f}, "
            f"ray {eval_times['ray'][-1]:.2f}",
            flush=True,
        )
    ray.shutdown()

    fps = {name: frames_per_batch / statistics.median(t) for name, t in batch_times.items()}
    tps = {name: args.seeds / statistics.median(t[1:]) for name, t in eval_times.items()}  # warm rounds
    result = {
        "cpus": os.cpu_count(),
        "ray_cpus": args.cpus,
        "workers": args.workers,
        "frames_per_batch": frames_per_batch,
        "single_frames_per_s": round(fps["single"]),
        "ray_frames_per_s": round(fps["ray"]),
        "ray_over_single": round(fps["ray"] / fps["single"], 3),
        "single_setup_s": round(statistics.median(setups["single"]), 2),
        "ray_setup_s": round(statistics.median(setups["ray"]), 2),
        "eval_trials": args.seeds,
        "eval_duration_s": args.duration,
        "local_trials_per_s": round(tps["local"], 3),
        "ray_trials_per_s": round(tps["ray"], 3),
        "sharded_over_local": round(tps["ray"] / tps["local"], 3),
        "ray_start_s": round(ray_start, 2),
        "ray_first_eval_s": round(eval_times["ray"][0], 2),  # cold: the first tasks start their worker processes
    }
    print(
        f"collection: single {result['single_frames_per_s']} frames/s, ray ({args.workers} workers) "
        f"{result['ray_frames_per_s']} frames/s (× {result['ray_over_single']}); evaluation: in-process "
        f"{result['local_trials_per_s']} trials/s, sharded {result['ray_trials_per_s']} trials/s "
        f"(× {result['sharded_over_local']})"
    )
    print(json.dumps(result))


if __name__ == "__main__":
    main()
