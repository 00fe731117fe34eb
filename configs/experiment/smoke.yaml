# @package _global_
# End-to-end in under a minute on 2 CPU cores: 4 short iterations with the report's networks, a 2-seed,
# 2-second evaluation, a checkpoint. `python recipes/train.py +experiment=smoke`
defaults:
  - override /recipe: none       # the config groups alone, not the default one-run recipe
  - _self_

algo:
  num_envs: 16
  rollout_steps: 64
  epochs: 2
  minibatch_size: 256
  total_frames: 4096
eval:
  interval_frames: 2048
  seeds: [0, 1]
  duration: 2.0
checkpoint:
  interval_frames: 2048
device:
  num_threads: 1   # tiny batches gain nothing from more threads (and a busy 2-core box loses a lot)
run_name: smoke_${robot.name}_seed${seed}
