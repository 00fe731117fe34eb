# @package _global_
# The recipe of pretrained:acrobot-hardware-randomized (its 24M checkpoint, seed 0; docs/hardware_stage.md, "The
# randomised acrobot in 28M frames"): +experiment=acrobot_hardware_randomized on a compressed schedule, in one run.
# The lr is annealed over 8-18M frames (instead of 20-40M), the uptime bonus b = 1 and α = 1e-4 start at 18M
# (instead of 40M), and from 21M the plants are drawn at every reset from half the robustness ranges (scale 0.5:
# each parameter ±10 %, Coulomb friction ×0.75-1.5), to 28M. Checkpoints are chosen on the hardware protocol.
#   python recipes/train.py +experiment=acrobot_hardware_randomized_28m seed=0 device.num_threads=2 \
#       env.compile_dynamics=true hydra.run.dir=<dir>
defaults:
  - acrobot_hardware_randomized
  - _self_

algo:
  total_frames: 28_000_000
  lr:
    begin: 8_000_000
    until: 18_000_000
env:
  reward:
    uptime_bonus:
      at: [18_000_000]
    alpha:
      at: [18_000_000]
  randomization:
    scale:                            # s: the nominal plant (0) until 21M, then half the preset's ranges (0.5)
      values: [0.0, 0.5]
      at: [21_000_000]
checkpoint:
  interval_frames: 1_000_000          # kept/<frames>.pt every 1M frames: the choice is among 22-28M
run_name: acrobot_hardware_randomized_28m_seed${seed}
