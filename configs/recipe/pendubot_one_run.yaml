# @package _global_
# The pendubot recipe of the shipped pretrained:pendubot in ONE run from scratch, 40M frames: the hand-driven chain of
# fine-tunes (docs/results.md: 54M frames over 7 runs) as schedules over frames, in the chain's order, each switch
# earlier than the chain made it (the chain's frame in brackets), and the lr 5e-5 of the chain's last branch
# (docs/results.md#ablations: every evaluation above 0.80). docs/training.md.
# The default recipe of pendubot runs (configs/train.yaml: recipe=${robot}_one_run); recipe=none leaves the
# config groups alone (the report's Table I).
#   python recipes/train.py seed=0 device.num_threads=1 hydra.run.dir=<dir>

algo:
  total_frames: 40_000_000
  target_kl: 0.02                    # SB3's approx-KL early stop: seed 0 collapsed at 13.15M without it, as the acrobot's
                                     #   did at 14.7M (docs/training.md#kl-early-stop)
  tau:                               # entropy temperature τ: 1.5 (Table I) → 0.5 (τ = 0.2 did not help, twice)
    kind: steps
    values: [1.5, 0.5]
    at: [6_000_000]                                # chain: 10M (its best trig checkpoint was at 6M)
  lr:                                # Adam learning rate: 5e-4 (Table I) → 1.5e-4 → 5e-5 at the end
    kind: steps
    values: [5.0e-4, 1.5e-4, 5.0e-5]
    at: [30_000_000, 36_000_000]                   # chain: 40M (and the 50M branch to 5e-5)
env:
  name: icra2025_trig                # = env=icra2025_trig: (cos q, sin q) angles, the chain's first step (a recipe,
  encoding: trig                     #   chosen by interpolation, may not override a config group, so it sets its values)
  p_trunc:                           # per-step truncation: 0.005 → 0.01 → 0.02 (mean episode 200 → 100 → 50 steps)
    kind: steps
    values: [0.005, 0.01, 0.02]
    at: [20_000_000, 26_000_000]                   # chain: 26M, 34M
  reward:
    uptime_bonus:                    # b per step with the end effector above the score's 0.45 m: 0 → 1
      kind: steps
      values: [0.0, 1.0]
      at: [14_000_000]                             # chain: 20M
    alpha:                           # quadratic-cost weight α: 1e-3 → 1e-4 (the bonus dominates)
      kind: steps
      values: [1.0e-3, 1.0e-4]
      at: [18_000_000]                             # chain: 24M
checkpoint:
  keep: true                          # kept/<frames>.pt every 2M frames: recipes/select_checkpoint.py chooses among them
run_name: pendubot_one_run_seed${seed}
