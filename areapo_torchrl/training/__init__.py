"""The training recipe's helpers (the loop itself is ``recipes/train.py``).

``config_validation`` (``validate_config``), ``builders`` (env, actor/critic, estimator, loss, optimiser,
collector, replay buffer, logger from the config), ``state`` (what a checkpoint holds; resume),
``evaluation`` (periodic evaluation), ``metrics`` (per-iteration metrics), ``runtime`` (seeding, threads,
run dir, frame schedules).
"""

from areapo_torchrl.training.config_validation import ConfigError, validate_config

__all__ = ["ConfigError", "validate_config"]
