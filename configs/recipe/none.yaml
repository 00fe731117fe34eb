# @package _global_
# No recipe on top of the config groups: with the default groups (algo=icra2025, env=icra2025) that is the ICRA 2025
# report's configuration, Table I (docs/algorithm.md#hyperparameters). `python recipes/train.py recipe=none` is the
# report's pendubot run (30M frames); every +experiment= preset but the one-run ones starts from it.
