# @package _global_
# The acrobot one-run recipe (+experiment=acrobot_one_run) with the uptime bonus (b = 1 per step with the end
# effector above the score's 0.45 m, the pendubot recipe's reward) from 30M frames, where the learning rate first
# drops: the reward then counts exactly what the RealAI score counts, on top of the quadratic cost
# (docs/training.md, "The uptime bonus for the acrobot"). 40M frames, like the recipe it extends.
#   python recipes/train.py +experiment=acrobot_one_run_uptime_bonus seed=0 hydra.run.dir=<dir>
# The bonus from the recipe's end instead (a 52M run): add 'env.reward.uptime_bonus.at=[40_000_000]'
# algo.total_frames=52_000_000. The shipped pretrained:acrobot is that run's 52M checkpoint (training seed 2).
defaults:
  - acrobot_one_run
  - _self_

env:
  reward:
    uptime_bonus:
      kind: steps
      values: [0.0, 1.0]
      at: [30_000_000]
run_name: acrobot_one_run_uptime_bonus_seed${seed}
