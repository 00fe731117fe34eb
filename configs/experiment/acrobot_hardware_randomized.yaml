# @package _global_
# pretrained:acrobot-hardware-randomized in ONE run (docs/hardware_stage.md#randomisation-from-a-frame-on): the
# acrobot hardware recipe (+experiment=acrobot_hardware, 48M frames), then 12M frames on plants drawn at every reset
# from the robustness evaluation's ranges (each parameter ±20 %, Coulomb friction ×0.5-2), as the two-command
# fine-tune that made the shipped file did. Checkpoints are chosen on the hardware protocol (nominal plant).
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
