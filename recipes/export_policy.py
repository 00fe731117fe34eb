"""Ship a trained policy: training checkpoint → small policy file (``pretrained:<robot>``) with its measured scores.

    python recipes/export_policy.py outputs/<run>/checkpoints/best.pt --robot pendubot
        # evaluates on seeds 0-9 (official schedule, ICRA 2025 protocol), then writes
        # areapo_torchrl/pretrained/pendubot.pt, which load_controller("pretrained:pendubot", ...) deploys
    python recipes/export_policy.py CKPT --robot acrobot --output my_acrobot.pt --seeds 3 --threads 1
    python recipes/export_policy.py outputs/<hw run>/checkpoints/best.pt --robot acrobot --protocol hardware_2025 \
        --name acrobot-hardware      # areapo_torchrl/pretrained/acrobot-hardware.pt = pretrained:acrobot-hardware

The file holds the policy bundle, the run's frames / iterations / wall time / config, and the evaluation (seeds,
per-seed and mean ± std RealAI score); see ``areapo_torchrl.checkpoint.export_policy``. ``--seeds 0`` skips the
evaluation; ``--protocol`` picks the protocol it is measured under (``sim_2025`` by default, ``hardware_2025`` for a
hardware-stage policy). Exit status 2 on bad input (no such checkpoint, not a training checkpoint, another robot's
policy, a name that is not a plain file stem).
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Sequence
from pathlib import Path

import torch

from areapo_torchrl.checkpoint import export_policy, load_checkpoint
from areapo_torchrl.evaluation import PROTOCOLS, available_pretrained, controllers, evaluate
from areapo_torchrl.robots import AI_OLYMPICS_ROBOTS

SCHEDULE = "official"
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="export_policy.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("checkpoint", type=Path, help="a training checkpoint (recipes/train.py: checkpoints/*.pt)")
    parser.add_argument("--robot", required=True, choices=AI_OLYMPICS_ROBOTS, help="the checkpoint's robot")
    parser.add_argument("--output", type=Path, help="default: areapo_torchrl/pretrained/<name>.pt (the package's)")
    parser.add_argument(
        "--name", help="the shipped name, pretrained:<name> (default: the robot; e.g. acrobot-hardware)"
    )
    parser.add_argument(
        "--protocol", default="sim_2025", choices=sorted(PROTOCOLS), help="evaluation protocol (default sim_2025)"
    )
    parser.add_argument("--seeds", type=int, default=10, help="evaluate on seeds 0..N-1 first (0: skip; default 10)")
    parser.add_argument("--threads", type=int, help="torch threads for the evaluation (default: torch's)")
    return parser


def measure(policy: dict, robot: str, n_seeds: int, protocol: str = "sim_2025") -> dict:
    """RealAI scores of a policy bundle on seeds 0..n_seeds-1 (official schedule) under ``protocol``, as values."""
    result = evaluate(policy, robot, seeds=list(range(n_seeds)), schedule=SCHEDULE, protocol=protocol, progress=True)
    return {
        "protocol": protocol,
        "schedule": SCHEDULE,
        "seeds": list(range(n_seeds)),
        "scores": [float(s) for s in result.score],
        "mean_score": result.mean_score,
        "std_score": result.std_score,
    }


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.seeds < 0:
        print(f"error: --seeds must be >= 0 (the number of seeds to evaluate), got {args.seeds}", file=sys.stderr)
        return 2
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    name = args.name if args.name is not None else args.robot
    if not NAME_PATTERN.fullmatch(name):
        allowed = "letters, digits, '_', '.', '-'"
        print(f"error: --name must be a plain file stem ({allowed}), got {name!r}", file=sys.stderr)
        return 2
    output = args.output or controllers.PRETRAINED_DIR / f"{name}.pt"
    try:
        state = load_checkpoint(args.checkpoint)
        # the controller loader rejects another robot's policy before any simulation runs
        evaluation = measure(state["policy"], args.robot, args.seeds, args.protocol) if args.seeds else None
        export_policy(state, output, robot=args.robot, evaluation=evaluation)
    except (FileNotFoundError, ValueError) as error:  # CheckpointError is a ValueError
        print(f"error: {error}", file=sys.stderr)
        return 2
    frames = state["frames"]
    summary = (
        "not evaluated"
        if evaluation is None
        else (
            f"RealAI {evaluation['mean_score']:.3f} ± {evaluation['std_score']:.3f} on seeds 0-{args.seeds - 1}"
            f" ({args.protocol})"
        )
    )
    print(f"wrote {output} ({output.stat().st_size / 1e3:.0f} kB): {args.robot}, {frames / 1e6:.1f}M frames, {summary}")
    if output.resolve().parent == controllers.PRETRAINED_DIR.resolve():
        print(f"shipped: {', '.join(f'pretrained:{r}' for r in available_pretrained())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
