# @package _global_
# The pendubot one-run recipe (configs/recipe/pendubot_one_run.yaml), the default of robot=pendubot runs, as a preset:
# `+experiment=pendubot_one_run` is `robot=pendubot` with recipe=pendubot_one_run (docs/training.md).
defaults:
  - override /robot: pendubot
  - override /recipe: pendubot_one_run
