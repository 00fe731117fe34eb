# @package _global_
# The late-limit acrobot hardware recipe (+experiment=acrobot_hardware_late_limit: the position limit learnt from
# 40M) continued to 60M on plants drawn at every reset from half the robustness evaluation's ranges (each parameter
# ±10 %, Coulomb friction ×0.75-1.5) from 48M, in one run (docs/hardware_stage.md, "Half-width plants after the late
# limit"). The shipped pretrained:acrobot-hardware is this preset's 57M checkpoint (training seed 0;
# docs/hardware_stage.md, "The late limit and half-width plants in one command"). The file shipped before it ran the
# same recipe as two commands (the late-limit run to 48M, then init_from its 48M checkpoint); the randomisation
# transform draws from the env's generator, so the two are separate samples of the recipe, not the same run batch
# for batch.
#   python recipes/train.py +experiment=acrobot_hardware_late_limit_randomized seed=0 device.num_threads=2 \
#       env.compile_dynamics=true hydra.run.dir=<dir>
defaults:
  - acrobot_hardware_late_limit
  - _self_

algo:
  total_frames: 60_000_000
env:
  randomization:
    preset: robustness_2025
    scale:                            # s: the nominal plant (0) until 48M, then half the preset's ranges
      kind: steps
      values: [0.0, 0.5]
      at: [48_000_000]
run_name: acrobot_hardware_late_limit_randomized_seed${seed}
