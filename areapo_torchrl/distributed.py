"""Ray plumbing shared by ``collector=ray`` (training) and ``backend="ray"`` (sharded evaluation).

Ray is an optional extra (``pip install -e ".[distributed]"``), imported only here and only when asked for. A run
either joins the Ray runtime already initialised in its process (tests, notebooks, a hydra Ray launcher job), or
starts one with ``ray.init(**ray_init_kwargs(config))``: a fresh local instance (``address: null``) or an existing
cluster (``address: auto`` after ``ray start --head``, or ``ray://host:10001``). See ``docs/distributed.md``.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from types import ModuleType
from typing import Any

__all__ = ["DISTRIBUTED_EXTRA", "RAY_INIT_DEFAULTS", "ray_init_kwargs", "ray_runtime", "require_ray"]

DISTRIBUTED_EXTRA = 'pip install -e ".[distributed]"'

# What ray.init gets unless the config says otherwise: no dashboard (no web server, no extra processes); worker
# output stays in Ray's session logs (/tmp/ray/session_latest/logs) instead of the driver's terminal, which it would
# flood with each actor's repr. A worker's exception still reaches the driver, with its traceback.
RAY_INIT_DEFAULTS: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}


def require_ray(feature: str) -> ModuleType:
    """``import ray``, or an ``ImportError`` that names ``feature`` and the extra to install.

    Also turns Ray's usage-statistics report off (``RAY_USAGE_STATS_ENABLED=0`` unless already set), so nothing
    tries the network.
    """
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    try:
        import ray
    except ImportError as error:
        raise ImportError(
            f"{feature} needs Ray, which is not installed: install the 'distributed' extra ({DISTRIBUTED_EXTRA})"
        ) from error
    return ray


def ray_init_kwargs(config: Mapping[str, Any] | None) -> dict[str, Any]:
    """Keyword arguments of ``ray.init``: :data:`RAY_INIT_DEFAULTS` updated with ``config`` (a mapping, e.g.
    ``collector.ray_init_config``; ``None`` values are dropped, so ``address: null`` means "start a local one")."""
    if config is not None and not isinstance(config, Mapping):
        raise TypeError(f"ray_init_config must be a mapping of ray.init arguments, got {config!r}")
    kwargs = dict(RAY_INIT_DEFAULTS)
    kwargs.update({str(k): v for k, v in dict(config or {}).items() if v is not None})
    return kwargs


@contextmanager
def ray_runtime(config: Mapping[str, Any] | None, feature: str) -> Iterator[ModuleType]:
    """The ``ray`` module with a runtime initialised for the ``with`` block: the process's own if one is already
    running (left running afterwards), else ``ray.init(**ray_init_kwargs(config))``, shut down at the end."""
    ray = require_ray(feature)
    owned = not ray.is_initialized()
    if owned:
        ray.init(**ray_init_kwargs(config))
    try:
        yield ray
    finally:
        if owned:
            ray.shutdown()
