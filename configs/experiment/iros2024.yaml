# @package _global_
# The IROS 2024 (AR-EAPO v2) preset: hyperparameters from the released checkpoints, the published MDP.
defaults:
  - override /recipe: none       # the config groups alone, not the default one-run recipe
  - override /algo: iros2024
  - override /env: iros2024
