# @package _global_
# The recipe of the 54M file shipped as pretrained:acrobot-hardware-randomized until the 28M run replaced it (seed 0;
# docs/hardware_stage.md, "The randomised acrobot in one command"; the shipped file now comes from
# +experiment=acrobot_hardware_randomized_28m): the acrobot hardware recipe (+experiment=acrobot_hardware, 48M
# frames), then 12M frames on plants drawn at every reset from the robustness evaluation's ranges (each parameter
# ±20 %, Coulomb friction ×0.5-2), in one run. Checkpoints are chosen on the hardware protocol (nominal plant).
#   python recipes/train.py +experiment=acrobot_hardware_randomized seed=0 device.num_threads=1 \
#       env.compile_dynamics=true hydra.run.dir=<dir>
defaults:
  - acrobot_hardware
  - _self_

algo:
  total_frames: 60_000_000
env:
  randomization:
    preset: robustness_2025
    scale:                            # s: the nominal plant (0) until 48M, then the preset's full ranges (1)
      kind: steps
      values: [0.0, 1.0]
      at: [48_000_000]
run_name: acrobot_hardware_randomized_seed${seed}
