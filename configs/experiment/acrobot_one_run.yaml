# @package _global_
# The acrobot one-run recipe (configs/recipe/acrobot_one_run.yaml), the default of robot=acrobot runs, as a preset:
# `+experiment=acrobot_one_run` is `robot=acrobot` with recipe=acrobot_one_run (docs/training.md).
defaults:
  - override /robot: acrobot
  - override /recipe: acrobot_one_run
