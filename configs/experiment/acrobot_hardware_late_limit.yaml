# @package _global_
# The acrobot hardware recipe (+experiment=acrobot_hardware, 48M frames) with the protocol's position limit
# (|q_i| > 3.5π forces a reset) learnt from 40M on, where the uptime bonus starts: from then a step beyond
# 3.5π terminates the episode with a penalty of 10 (PositionLimit; docs/hardware_stage.md, "The limit switched on
# late"). The policy stays winding-blind (the trig encoding): it learns to spin the elbow less. Before 40M the bound is
# +∞ (no limit), so those 40M frames are the acrobot_hardware run's, batch for batch.
#   python recipes/train.py +experiment=acrobot_hardware_late_limit seed=0 device.num_threads=2 \
#       env.compile_dynamics=true hydra.run.dir=<dir>
defaults:
  - acrobot_hardware
  - _self_

env:
  position_limit:
    limit:                            # q̄ [rad]: off (+∞) until 40M, then 3.5π
      kind: steps
      values: [.inf, 10.995574287564276]
      at: [40_000_000]
    penalty:                          # c: r −= c at a step beyond q̄
      kind: steps
      values: [0.0, 10.0]
      at: [40_000_000]
checkpoint:
  interval_frames: 1_000_000          # a kept checkpoint every 1M frames: select_checkpoint.py chooses among 40-48M
run_name: acrobot_hardware_late_limit_seed${seed}
