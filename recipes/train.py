"""Train an AR-EAPO policy for the RealAIGym acrobot / pendubot.

    python recipes/train.py                         # our best recipe in one run: the pendubot's (40M frames)
    python recipes/train.py robot=acrobot           # the acrobot's
    python recipes/train.py recipe=none             # the ICRA 2025 report's configuration (Table I, 30M frames)
    python recipes/train.py +experiment=smoke       # end-to-end in < 1 min on 2 CPU cores
    python recipes/train.py --multirun seed=1,2,3   # a seed sweep
    python recipes/train.py --multirun seed=1,2,3 hydra/launcher=ray_sweep   # its jobs at once, on Ray
    python recipes/train.py recipe=none collector=ray   # collection on Ray actors (docs/distributed.md)
    python recipes/train.py resume=outputs/<run>/checkpoints/last.pt   # continue a run
    python recipes/train.py recipe=none init_from=<ckpt> env=icra2025_var4 algo.total_frames=40_000_000  # fine-tune
    python recipes/train.py +experiment=acrobot_hardware   # the ICRA 2025 hardware stage (docs/hardware_stage.md)

The loop is ``areapo_torchrl.training.loop.train`` (import it from there to run it in-process; ``train`` and
``TrainResult`` are re-exported here for code that loaded them from this file). One iteration: collect
num_envs × rollout_steps frames with the sampling policy → AREntropyGAE advantages with the current gains, then one
gain update → `epochs` passes of minibatches drawn without replacement → AREAPOLoss → Adam with a global grad-norm
clip → the scheduled values (Adam lr, τ, p_trunc, reward weights) for the next batch. Every `eval.interval_frames`
the deterministic policy is evaluated (RealAI score, ICRA 2025 protocol), logged as a row of evaluations.csv, and
the best one is kept as checkpoints/best.pt. Ctrl-C or SIGTERM stops the run at the end of its iteration, after
writing checkpoints/last.pt, and prints the command that resumes it (a second Ctrl-C stops at once).
"""

from __future__ import annotations

import os
import sys

import hydra
from omegaconf import DictConfig

from areapo_torchrl.training.loop import TrainResult, train
from areapo_torchrl.training.runtime import GracefulStop

__all__ = ["TrainResult", "main", "train"]

# hydra/launcher=ray_sweep starts Ray before train() runs: no usage-statistics report (nothing tries the network)
os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")


@hydra.main(config_path="../configs", config_name="train", version_base="1.3")
def main(cfg: DictConfig) -> float | None:
    """Hydra entry point; returns the best evaluation score (for sweepers). A run stopped by SIGINT / SIGTERM
    exits with the shell's code for that signal (130 / 143) once its last.pt is written."""
    result = train(cfg)
    if result.stopped_by:
        sys.exit(GracefulStop.exit_code_of(result.stopped_by))
    return result.best_score


if __name__ == "__main__":
    main()
