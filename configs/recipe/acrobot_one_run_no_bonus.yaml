# @package _global_
# The acrobot one-run recipe without the uptime bonus (recipe=acrobot_one_run_no_bonus): the chain of fine-tunes of
# the acrobot shipped before the uptime-bonus run (docs/results.md: 56M frames over 8 runs) as schedules over frames,
# in the chain's order, each switch earlier than the chain made it (the chain's frame in brackets), 40M frames.
# The default acrobot recipe (configs/recipe/acrobot_one_run.yaml) is this one with the bonus from 30M; this one was
# the default until its three training seeds were compared with the bonus's (docs/training.md).
#   python recipes/train.py robot=acrobot recipe=acrobot_one_run_no_bonus seed=0 device.num_threads=1 hydra.run.dir=<dir>

algo:
  total_frames: 40_000_000
  target_kl: 0.02                    # SB3's approx-KL early stop: seed 0 collapsed at 14.7M without it
                                     #   (docs/training.md#kl-early-stop)
  tau:                               # entropy temperature τ: 1.5 (Table I) → 0.5 → 0.2 → 0.1
    kind: steps
    values: [1.5, 0.5, 0.2, 0.1]
    at: [12_000_000, 18_000_000, 24_000_000]       # chain: 16M, 24M, 36M
  lr:                                # Adam learning rate: 5e-4 (Table I) → 1.5e-4 → 5e-5 at the end
    kind: steps
    values: [5.0e-4, 1.5e-4, 5.0e-5]
    at: [30_000_000, 35_000_000]                   # chain: 44M, 48M
env:
  name: icra2025_trig                # = env=icra2025_trig: (cos q, sin q) angles, the chain's first step (a recipe,
  encoding: trig                     #   chosen by interpolation, may not override a config group, so it sets its values)
  p_trunc:                           # per-step truncation: 0.005 (mean episode 200 steps) → 0.01 (100 steps)
    kind: steps
    values: [0.005, 0.01]
    at: [28_000_000]                               # chain: 42M
checkpoint:
  keep: true                          # kept/<frames>.pt every 2M frames: recipes/select_checkpoint.py chooses among them
run_name: acrobot_one_run_no_bonus_seed${seed}
