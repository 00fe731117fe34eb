# @package _global_
# The acrobot recipe for the ICRA 2025 hardware stage (pretrained:acrobot-hardware; docs/hardware_stage.md): the model 1.0
# plant with both motors (env=hardware2025), AR-EAPO with the authors' hardware settings and the lr annealed over the
# second half of 40M frames (algo=hardware2025), checkpoints chosen on the hardware protocol.
#   python recipes/train.py +experiment=acrobot_hardware seed=0 device.num_threads=1 hydra.run.dir=<dir>
defaults:
  - override /robot: acrobot
  - override /env: hardware2025
  - override /algo: hardware2025
  - _self_

eval:
  protocol: hardware_2025
run_name: acrobot_hardware_seed${seed}
