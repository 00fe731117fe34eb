"""Run-level plumbing of the recipe: seeding, threads, the run directory, the run's wall clock, "every N frames"
schedules, a stop on SIGINT / SIGTERM at the end of an iteration, the command that resumes a run."""

from __future__ import annotations

import contextlib
import logging
import random
import shlex
import signal
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import FrameType

import numpy as np
import torch
from omegaconf import DictConfig

__all__ = [
    "FrameSchedule",
    "GracefulStop",
    "RunClock",
    "configure_torch",
    "resolve_run_dir",
    "resume_command",
    "seed_everything",
]

log = logging.getLogger("areapo_torchrl.train")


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


class GracefulStop:
    """Turns the first SIGINT (Ctrl-C) or SIGTERM into a request to stop at the end of the current iteration.

    :meth:`install` before the training loop and :meth:`restore` after it (or ``with GracefulStop() as stop:``)
    put the handlers in place (main thread only; elsewhere nothing is installed) and the previous ones back.
    ``requested`` is the name of the first signal (``"SIGINT"`` / ``"SIGTERM"``) or None. A second signal aborts
    at once: a second SIGINT raises ``KeyboardInterrupt``, a second SIGTERM ``SystemExit(143)``.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.requested: str | None = None
        self._previous: dict[int, object] = {}

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        name = signal.Signals(signum).name
        if self.requested is not None:
            log.warning("%s again: stopping now, without a checkpoint", name)
            if signum == signal.SIGINT:
                raise KeyboardInterrupt
            raise SystemExit(128 + signum)
        self.requested = name
        log.warning(
            "%s: stopping at the end of this iteration, after writing last.pt (%s again stops at once)",
            name,
            "Ctrl-C" if signum == signal.SIGINT else name,
        )

    @staticmethod
    def exit_code_of(name: str) -> int:
        """The shell's code for a process ended by signal ``name`` (130 for SIGINT, 143 for SIGTERM)."""
        return 128 + int(signal.Signals[name])

    def install(self) -> GracefulStop:
        """Installs the handlers (in the main thread; elsewhere signals cannot be handled and this does nothing)."""
        if threading.current_thread() is threading.main_thread():
            for signum in self.SIGNALS:
                self._previous[signum] = signal.signal(signum, self._handle)
        return self

    def restore(self) -> None:
        """Puts the handlers from before :meth:`install` back."""
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous.clear()

    def __enter__(self) -> GracefulStop:
        return self.install()

    def __exit__(self, *exc_info: object) -> None:
        self.restore()

    @staticmethod
    @contextlib.contextmanager
    def ignored_by_new_processes() -> Iterator[None]:
        """Processes started inside this block (collector workers) ignore SIGINT: a Ctrl-C in the terminal, which
        reaches the whole process group, then stops only the main process (at the end of its iteration)."""
        if threading.current_thread() is not threading.main_thread():
            yield
            return
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            yield
        finally:
            signal.signal(signal.SIGINT, previous)


def resume_command(checkpoint: str | Path, run_dir: str | Path, overrides: Sequence[str] | None = None) -> str:
    """The shell command that continues a run from ``checkpoint`` in ``run_dir``: ``python recipes/train.py``
    with the run's command-line ``overrides`` (those of hydra, when it ran the recipe) less ``resume=`` /
    ``init_from=`` (a fine-tune resumes without it), then ``resume=<checkpoint>`` and ``hydra.run.dir=<run_dir>``.
    Called outside hydra (``train(cfg)`` in-process) without ``overrides``, the command has no overrides."""
    if overrides is None:
        overrides = []
        from hydra.core.hydra_config import HydraConfig

        if HydraConfig.initialized():
            overrides = list(HydraConfig.get().overrides.task)
    kept = [o for o in overrides if not o.lstrip("+~").startswith(("resume=", "init_from="))]
    words = ["python", "recipes/train.py", *kept, f"resume={Path(checkpoint).resolve()}"]
    words.append(f"hydra.run.dir={Path(run_dir).resolve()}")
    return " ".join(shlex.quote(w) for w in words)
