# @package _global_
# The pendubot recipe for the ICRA 2025 hardware stage (pretrained:pendubot-hardware; docs/hardware_stage.md): the model 1.0
# plant with both motors (env=hardware2025), AR-EAPO with the authors' hardware settings and the lr annealed over
# 20-40M frames (algo=hardware2025), then 16M frames of the simulation chain's late steps (docs/results.md): τ 1.5 → 0.5
# at 40M, and at 48M the uptime bonus b = 1 with α = 1e-4, so that the reward is mostly the score's "up". Checkpoints
# are chosen on the hardware protocol.
#   python recipes/train.py +experiment=pendubot_hardware seed=0 device.num_threads=1 hydra.run.dir=<dir>
defaults:
  - override /recipe: none       # the config groups alone, not the default one-run recipe
  - override /robot: pendubot
  - override /env: hardware2025
  - override /algo: hardware2025
  - _self_

algo:
  total_frames: 56_000_000
  tau:                                # entropy temperature τ: 1.5 (Table I) → 0.5
    kind: steps
    values: [1.5, 0.5]
    at: [40_000_000]
env:
  reward:
    uptime_bonus:                     # b: r += b·1[y_ee > 0.9 (l1 + l2)], the RealAI score's "up"
      kind: steps
      values: [0.0, 1.0]
      at: [48_000_000]
    alpha:                            # the quadratic cost's weight α: 1e-3 → 1e-4
      kind: steps
      values: [1.0e-3, 1.0e-4]
      at: [48_000_000]
eval:
  protocol: hardware_2025
checkpoint:
  keep: true                          # kept/<frames>.pt every 2M frames: recipes/select_checkpoint.py chooses among them
run_name: pendubot_hardware_seed${seed}
