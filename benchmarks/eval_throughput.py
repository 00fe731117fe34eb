"""Throughput of the batched AI Olympics 2025 evaluation: trials of the released AR-EAPO v3 policy per second.

    python benchmarks/eval_throughput.py                      # 100 and 1000 trials of 60 s, acrobot
    python benchmarks/eval_throughput.py --sizes 10 100 --duration 10 --threads 1

Each size is one batched run of the official protocol (sim_2025, official schedules of seeds 0..N-1). The last
stdout line is JSON: {"results": [{"trials", "seconds", "trials_per_s", "steps_per_s", "mean_score"}, ...], ...}.
The official evaluator takes about 6 s per 60 s trial on this machine's CPU (docs/realaigym.md#simulator).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import torch

from areapo_torchrl.evaluation import evaluate, load_controller, time_grid

ROOT = Path(__file__).resolve().parents[1]
OFFICIAL_SECONDS_PER_TRIAL = 6.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[100, 1000], help="trials per batch")
    parser.add_argument("--robot", default="acrobot", choices=["acrobot", "pendubot"])
    parser.add_argument("--duration", type=float, default=60.0, help="simulated seconds per trial")
    parser.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's own)")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--policy", default=None, help="policy spec (default: the released v3 weights)")
    args = parser.parse_args()
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    policy = args.policy or str(ROOT.parent / "shared" / "reference" / "policies" / f"ar_eapo_v3_{args.robot}.npz")
    try:
        controller = load_controller(policy, args.robot, device=args.device)
    except ValueError as error:
        sys.exit(f"error: {error}")
    n_steps = len(time_grid(args.duration, 0.002)) - 1
    results = []
    for size in args.sizes:
        start = time.perf_counter()
        result = evaluate(controller, args.robot, list(range(size)), duration=args.duration, device=args.device)
        seconds = time.perf_counter() - start
        row = {
            "trials": size,
            "seconds": round(seconds, 3),
            "trials_per_s": round(size / seconds, 3),
            "steps_per_s": round(n_steps / seconds, 1),
            "speedup_vs_official": round(size * OFFICIAL_SECONDS_PER_TRIAL * args.duration / 60.0 / seconds, 1),
            "mean_score": round(result.mean_score, 4),
        }
        results.append(row)
        print(
            f"{size:5d} trials x {args.duration:g} s: {seconds:7.2f} s  ({row['trials_per_s']:.2f} trials/s, "
            f"{row['steps_per_s']:.0f} batched steps/s, ~{row['speedup_vs_official']}x the official evaluator), "
            f"mean score {row['mean_score']:.4f}",
            flush=True,
        )
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    print(
        json.dumps(
            {
                "benchmark": "eval_throughput",
                "robot": args.robot,
                "duration": args.duration,
                "threads": torch.get_num_threads(),
                "device": args.device,
                "load_average_1min": load,
                "results": results,
            }
        )
    )


if __name__ == "__main__":
    main()
