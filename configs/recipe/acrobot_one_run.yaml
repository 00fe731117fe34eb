# @package _global_
# The acrobot recipe in ONE run from scratch, 40M frames, the default of acrobot runs (configs/train.yaml:
# recipe=${robot}_one_run; recipe=none leaves the config groups alone, the report's Table I): the recipe without the
# bonus (configs/recipe/acrobot_one_run_no_bonus.yaml) and, from 30M frames where the learning rate first drops, the
# uptime bonus (b = 1 per step with the end effector above the score's 0.45 m, as the pendubot's recipe has): the
# reward then counts what the RealAI score counts, on top of the quadratic cost. Three training seeds: 0.739 ± 0.005
# held out against 0.719 ± 0.003 without it (docs/training.md, "The uptime bonus for the acrobot").
#   python recipes/train.py robot=acrobot seed=0 device.num_threads=1 hydra.run.dir=<dir>
defaults:
  - acrobot_one_run_no_bonus
  - _self_

env:
  reward:
    uptime_bonus:
      kind: steps
      values: [0.0, 1.0]
      at: [30_000_000]
run_name: acrobot_one_run_seed${seed}
