"""Run-level plumbing of the recipe: seeding, threads, the run directory, the run's wall clock, "every N frames"
schedules."""

from __future__ import annotations

import random
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from omegaconf import DictConfig

__all__ = ["FrameSchedule", "RunClock", "configure_torch", "resolve_run_dir", "seed_everything"]


def seed_everything(seed: int) -> None:
    """Seeds torch (CPU and CUDA), numpy and python's ``random`` with ``seed``."""
    torch.manual_seed(seed)
    np.random.seed(seed % 2**32)  # noqa: NPY002 (libraries may draw from the legacy global RNG)
    random.seed(seed)


def configure_torch(device_cfg: DictConfig) -> None:
    """Applies ``device.num_threads`` (torch intra-op threads) when it is set."""
    if device_cfg.num_threads is not None:
        torch.set_num_threads(int(device_cfg.num_threads))


def resolve_run_dir(run_dir: str | Path | None) -> Path:
    """The run's output directory: ``run_dir`` if given, else hydra's run dir (under ``@hydra.main``), else
    ``outputs/<date>/<time>`` in the working directory. Created if missing."""
    if run_dir is None:
        from hydra.core.hydra_config import HydraConfig

        if HydraConfig.initialized():
            run_dir = HydraConfig.get().runtime.output_dir
        else:
            run_dir = Path("outputs") / time.strftime("%Y-%m-%d") / time.strftime("%H-%M-%S")
    path = Path(run_dir)
    path.mkdir(parents=True, exist_ok=True)
    return path


@dataclass(frozen=True)
class FrameSchedule:
    """Fires each time the frame count crosses a multiple of ``interval`` (never when ``interval`` is 0)."""

    interval: int

    def due(self, frames_before: int, frames_after: int) -> bool:
        return self.interval > 0 and frames_after // self.interval > frames_before // self.interval


class RunClock:
    """Wall-clock seconds of a run: ``offset`` (a resumed run: its checkpoint's wall time) plus the seconds since
    the clock was made."""

    def __init__(self, offset: float = 0.0) -> None:
        self.offset = float(offset)
        self._start = time.perf_counter()

    def seconds(self) -> float:
        return self.offset + time.perf_counter() - self._start
