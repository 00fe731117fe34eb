"""The training loop and its helpers.

``loop`` (``train(cfg, run_dir=None) -> TrainResult``: the loop that ``recipes/train.py`` runs),
``config_validation`` (``validate_config``), ``builders`` (env, actor/critic, estimator, loss, optimiser, collector,
replay buffer, logger from the config), ``state`` (what a checkpoint holds; resume), ``observation_extension``
(fine-tuning into a larger observation: ``env.encoding`` trig → trig_unwrapped), ``evaluation`` (periodic
evaluation), ``metrics`` (per-iteration metrics), ``runtime`` (seeding, threads, run dir, wall clock, frame
schedules), ``schedules`` / ``scheduled_values`` (values over frames). The run's ``evaluations.csv`` is written and
read by :mod:`areapo_torchrl.evaluation.evaluation_log`.
"""

from areapo_torchrl.training.config_validation import ConfigError, validate_config

__all__ = ["ConfigError", "validate_config"]
