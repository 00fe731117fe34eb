"""Run RealAIGym-style controller objects (the official baselines) in the batched evaluation.

A RealAIGym controller handles one state at a time through ``get_control_output_(x, t)`` (what GPTC-V2 calls, so
the controller's own filter and compensation terms are bypassed, docs/realaigym.md#the-controller-interface) or
``get_control_output(x, t)``, and
it may keep internal state. :class:`RealAIGymController` keeps one instance per trial and calls it only while the
trial is under the policy's control, as the official wrapper does.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any

import numpy as np
import torch

__all__ = ["RealAIGymController"]


class RealAIGymController:
    """A batched controller around per-trial RealAIGym controller objects.

    Give either ``controller`` (a prototype, deep-copied for every trial) or ``factory`` (called once per trial).
    Each instance is initialised with ``init()`` (or ``init_()``) at :meth:`reset`, like ``Simulator.simulate``.
    """

    def __init__(self, controller: Any = None, *, factory: Callable[[], Any] | None = None) -> None:
        if (controller is None) == (factory is None):
            raise ValueError("give exactly one of controller (a prototype object) or factory (a callable)")
        if factory is not None and not callable(factory):
            raise TypeError(f"factory must be callable, got {type(factory).__name__}")
        self._make = factory if factory is not None else (lambda: copy.deepcopy(controller))
        self._method = _control_method(controller if controller is not None else None)
        self._instances: list[Any] = []

    def reset(self) -> None:
        """Forget the instances; new ones are made (and initialised) at the next call."""
        self._instances = []

    def _ensure(self, n_trials: int) -> None:
        if len(self._instances) == n_trials:
            return
        self._instances = [self._make() for _ in range(n_trials)]
        for instance in self._instances:
            if self._method is None:
                self._method = _control_method(instance)
            init = getattr(instance, "init", None) or getattr(instance, "init_", None)
            if callable(init):
                init()

    def __call__(self, state: torch.Tensor, t: float = 0.0, active: torch.Tensor | None = None) -> torch.Tensor:
        n_trials = state.shape[0]
        self._ensure(n_trials)
        x = state.detach().to("cpu", torch.float64).numpy()
        rows = range(n_trials) if active is None else torch.nonzero(active).flatten().tolist()
        out = np.zeros((n_trials, 2))
        for i in rows:
            u = np.asarray(getattr(self._instances[i], self._method)(x[i].copy(), t), dtype=np.float64)
            if u.shape != (2,):
                raise ValueError(f"{self._method} must return 2 torques, got shape {u.shape}")
            out[i] = u
        return torch.from_numpy(out).to(state.device, state.dtype)


def _control_method(controller: Any) -> str | None:
    if controller is None:
        return None
    for name in ("get_control_output_", "get_control_output"):
        if callable(getattr(controller, name, None)):
            return name
    raise TypeError(f"{type(controller).__name__} has neither get_control_output_(x, t) nor get_control_output(x, t)")
