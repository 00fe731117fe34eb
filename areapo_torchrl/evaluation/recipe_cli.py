"""What the hydra evaluation recipes (``recipes/evaluate.py``, ``robustness.py``, ``select_checkpoint.py``,
``seed_study.py``) share: their exit statuses, the one-line error they print, the exit of their ``main``, and the
evaluation backend they read from ``backend`` / ``ray.*`` (``configs/evaluation_backend/default.yaml``).

A recipe's ``run(cfg)`` returns a status: :data:`EXIT_OK`, :data:`EXIT_BAD_INPUT` (a bad value, refused before
anything runs, the message names it) or :data:`EXIT_NONFINITE` (a trial reached a non-finite state; the results are
still written). ``main`` ends with ``exit_with(run(cfg))``.
"""

from __future__ import annotations

import sys
from typing import Any

from omegaconf import DictConfig, OmegaConf

__all__ = ["EXIT_BAD_INPUT", "EXIT_NONFINITE", "EXIT_OK", "backend_arguments", "exit_with", "fail"]

EXIT_OK = 0
EXIT_BAD_INPUT = 2
EXIT_NONFINITE = 3


def fail(message: str, code: int) -> int:
    """Prints ``error: <message>`` to stderr and returns ``code`` (a recipe's ``run`` returns it)."""
    print(f"error: {message}", file=sys.stderr)
    return code


def exit_with(code: int) -> None:
    """Ends the process with status ``code`` unless it is :data:`EXIT_OK` (hydra's ``main`` then returns normally)."""
    if code != EXIT_OK:
        sys.exit(code)


def backend_arguments(cfg: DictConfig) -> dict[str, Any]:
    """``evaluate``'s ``backend`` and ``backend_options`` from the config's ``backend`` and ``ray.*``."""
    backend = cfg.get("backend", "local")
    if backend != "ray":
        return {"backend": backend}
    ray_cfg = OmegaConf.to_container(cfg.ray, resolve=True)
    options = {"shards": ray_cfg["shards"], "num_cpus_per_shard": float(ray_cfg["num_cpus_per_shard"])}
    return {"backend": backend, "backend_options": {**options, "ray_init_config": ray_cfg["init_config"]}}
