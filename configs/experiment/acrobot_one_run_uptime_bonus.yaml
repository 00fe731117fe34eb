# @package _global_
# The acrobot one-run recipe, the uptime bonus from 30M included (configs/recipe/acrobot_one_run.yaml), under the name
# its first runs had, before the bonus joined the default recipe: the shipped pretrained:acrobot records this command,
#   python recipes/train.py +experiment=acrobot_one_run_uptime_bonus 'env.reward.uptime_bonus.at=[40_000_000]' \
#       algo.total_frames=52_000_000 seed=2
# (the bonus from the recipe's end instead, a 52M run; its 52M checkpoint). docs/training.md.
defaults:
  - acrobot_one_run
  - _self_

run_name: acrobot_one_run_uptime_bonus_seed${seed}
