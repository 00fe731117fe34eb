"""Test helper: a hydra recipe of ``recipes/`` run in-process, as ``python recipes/<name>.py <overrides>`` would."""

from __future__ import annotations

import importlib.util
from pathlib import Path

from hydra import compose, initialize_config_dir

PROJECT_ROOT = Path(__file__).resolve().parents[1]


def run_hydra_recipe(name: str, overrides: list[str]) -> int:
    """``recipes/<name>.py`` loaded afresh and its ``run`` called on ``configs/<name>.yaml`` composed with
    ``overrides``; returns the exit code ``run`` returns. Composition errors (e.g. an unknown config group
    option) raise as hydra raises them."""
    with initialize_config_dir(version_base=None, config_dir=str(PROJECT_ROOT / "configs")):
        cfg = compose(name, overrides=overrides)
    spec = importlib.util.spec_from_file_location(f"{name}_recipe", PROJECT_ROOT / "recipes" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.run(cfg)
