"""Average-reward GAE vs discounted GAE, same PPO, on the continuing ``Pendulum-v1`` (no time-limit resets).

One command reproduces the README figure and table (about 2 min of one core per run, 6 runs)::

    OMP_NUM_THREADS=1 python examples/ar_gae_vs_gae.py

Each run is the PPO of ``examples/ar_gae_ppo.py``; only the value estimator differs: ``AREntropyGAE`` with
τ = 0 (γ = 1, learned average reward ρ) or torchrl's ``GAE`` (γ = 0.99). The curve is the mean task reward per
step of each collected batch (the average reward of the sampling policy, the objective of a continuing task).
Each run's curve is saved in ``--runs-dir`` as it finishes (finished runs are reused); ``--jobs`` runs several
at once. The figure and a summary (with every curve) go to ``<out>/ar_gae_vs_gae_pendulum.png`` and ``.json``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import multiprocessing
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ar_gae_ppo import PPOConfig, train

LABELS = {"ar_gae": "average-reward GAE (AREntropyGAE, τ = 0)", "gae": "discounted GAE (torchrl GAE, γ = {gamma})"}
NAME = "ar_gae_vs_gae_pendulum"


def run_key(estimator: str, seed: int) -> str:
    return f"{estimator}/seed{seed}"


def run_one(cfg: PPOConfig, runs_dir: Path) -> dict:
    """One training run, cached as ``runs_dir/<estimator>_seed<k>.json`` (reused when its config matches)."""
    path = runs_dir / f"{cfg.estimator}_seed{cfg.seed}.json"
    if path.exists():
        cached = json.loads(path.read_text())
        if cached["config"] == dataclasses.asdict(cfg):
            return cached
    torch.set_num_threads(1)
    curve = train(cfg)
    result = {"config": dataclasses.asdict(cfg), **dataclasses.asdict(curve)}
    runs_dir.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(result))
    tmp.replace(path)
    print(f"{run_key(cfg.estimator, cfg.seed)}: last-batch reward/step {curve.mean_reward[-1]:.3f}, "
          f"{curve.seconds:.0f} s", flush=True)
    return result


def run_all(
    estimators: list[str], seeds: list[int], frames: int, gamma: float, lmbda: float, runs_dir: Path, jobs: int
) -> dict:
    """Every (estimator, seed) run, ``jobs`` at a time (separate processes)."""
    configs = [
        PPOConfig(estimator=e, continuing=True, total_frames=frames, gamma=gamma, lmbda=lmbda, seed=s, progress=False)
        for s in seeds
        for e in estimators
    ]
    args = [(cfg, runs_dir) for cfg in configs]
    if jobs > 1:
        with multiprocessing.get_context("spawn").Pool(jobs) as pool:
            outs = pool.starmap(run_one, args)
    else:
        outs = [run_one(*a) for a in args]
    return {run_key(cfg.estimator, cfg.seed): out for cfg, out in zip(configs, outs)}


def summarise(results: dict, estimators: list[str], seeds: list[int], tail: float = 0.2) -> list[dict]:
    """Per estimator over seeds: mean ± std of the reward per step over the last ``tail`` of training, and of
    the whole curve's mean (area under the learning curve, per frame)."""
    rows = []
    for estimator in estimators:
        finals, areas = [], []
        for seed in seeds:
            reward = np.asarray(results[run_key(estimator, seed)]["mean_reward"])
            finals.append(reward[-max(1, round(tail * len(reward))) :].mean())
            areas.append(reward.mean())
        rows.append({
            "estimator": estimator,
            "final": (float(np.mean(finals)), float(np.std(finals))),
            "area": (float(np.mean(areas)), float(np.std(areas))),
            "per_seed_final": [float(f) for f in finals],
        })
    return rows


def plot(results: dict, estimators: list[str], seeds: list[int], gamma: float, path: Path) -> None:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for estimator, color in zip(estimators, ("tab:blue", "tab:orange")):
        curves = [results[run_key(estimator, s)] for s in seeds]
        frames = np.asarray(curves[0]["frames"])
        rewards = np.stack([c["mean_reward"] for c in curves])
        for r in rewards:
            ax.plot(frames, r, color=color, alpha=0.25, lw=0.8)
        ax.plot(frames, rewards.mean(0), color=color, lw=2, label=LABELS[estimator].format(gamma=gamma))
    ax.set_xlabel("environment frames")
    ax.set_ylabel("mean reward per step (batch)")
    ax.set_title(f"PPO on continuing Pendulum-v1 (no resets), {len(seeds)} seeds (thin) and mean (thick)")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--frames", type=int, default=163_840, help="frames per run (80 batches of 2048)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--estimators", nargs="+", default=["ar_gae", "gae"], choices=["ar_gae", "gae"])
    parser.add_argument("--gamma", type=float, default=0.99, help="γ of the discounted GAE")
    parser.add_argument("--lmbda", type=float, default=PPOConfig.lmbda, help="λ of both estimators")
    parser.add_argument("--jobs", type=int, default=1, help="runs at once (one process each)")
    parser.add_argument("--runs-dir", type=Path, default=Path("/tmp/ar_gae_vs_gae_runs"))
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "docs" / "figures")
    args = parser.parse_args(argv)
    results = run_all(args.estimators, args.seeds, args.frames, args.gamma, args.lmbda, args.runs_dir, args.jobs)
    args.out.mkdir(parents=True, exist_ok=True)
    plot(results, args.estimators, args.seeds, args.gamma, args.out / f"{NAME}.png")
    rows = summarise(results, args.estimators, args.seeds)
    summary = {"rows": rows, "runs": results}  # runs: config, curve and wall seconds of each run
    (args.out / f"{NAME}.json").write_text(json.dumps(summary, indent=1))
    print("| value estimator | reward/step, last 20 % of training | reward/step, whole run | per seed (last 20 %) |")
    print("|---|---|---|---|")
    for row in rows:
        per_seed = ", ".join(f"{f:.3f}" for f in row["per_seed_final"])
        print(f"| {LABELS[row['estimator']].format(gamma=args.gamma)} | {row['final'][0]:.3f} ± {row['final'][1]:.3f} "
              f"| {row['area'][0]:.3f} ± {row['area'][1]:.3f} | {per_seed} |")


if __name__ == "__main__":
    main()
