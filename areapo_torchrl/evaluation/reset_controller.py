"""The official reset wrapper (``GlobalPolicyTestingControllerV2``, docs/realaigym.md#random-resets) as a batched,
stateful controller.

Per call ``u = controller(x, t)`` and per trial, exactly as ``get_control_output_`` of GPTC-V2 at ``1e8544e``:

    violation = |q| > pos_limit or |q̇| > vel_limit                       (never in sim_2025)
    if (violation or t >= reset_times[k]) and not reset_mode:
        reset_mode = True; PID goal = targets[k]; reset_timer = 0
        if violation: insert t into reset_times at k and shift the later ones by t − reset_times[k − 1]
        k += 1
    if no violation in the last 10 calls and reset_timer > reset_length and reset_mode: reset_mode = False
    if reset_mode: u = PID(x) − G(q)   (gravity compensation, B = I);  reset_timer += t − last_t
    else:          u = policy(x)
    last_t = t

The returned torque is the wrapper's output before the simulator's ±τ_limit clip.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable

import numpy as np
import torch

from areapo_torchrl.envs.dynamics import gravity_vector
from areapo_torchrl.evaluation.pid import PointPID
from areapo_torchrl.evaluation.protocol import Protocol, get_protocol
from areapo_torchrl.evaluation.schedule import DisturbanceSchedule
from areapo_torchrl.transforms.position_limit import position_violation
from areapo_torchrl.transforms.velocity_limit import velocity_violation

__all__ = ["FORCED_RESET_CAUSES", "ResetController", "controller_call"]

#: the columns of ``ResetController.forced_resets``: which limit forced a reset
FORCED_RESET_CAUSES: tuple[str, str] = ("position", "velocity")

Controller = Callable[..., torch.Tensor]


def _keyword_support(controller: Controller) -> frozenset[str]:
    """Which of the keywords ``t`` and ``active`` a controller's ``__call__`` (a module's ``forward``) accepts."""
    target = controller.forward if isinstance(controller, torch.nn.Module) else controller
    try:
        params = inspect.signature(target).parameters.values()
    except (TypeError, ValueError):
        return frozenset()
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params):
        return frozenset({"t", "active"})
    return frozenset(p.name for p in params if p.name in ("t", "active"))


def controller_call(controller: Controller) -> Callable[[torch.Tensor, float, torch.Tensor], torch.Tensor]:
    """``f(state, t, reset_mode)`` calling ``controller(state)``, passing ``t=`` and ``active=~reset_mode`` where
    its signature accepts them."""
    keywords = _keyword_support(controller)
    if keywords == {"t", "active"}:
        return lambda state, t, reset_mode: controller(state, t=t, active=~reset_mode)
    if keywords == {"t"}:
        return lambda state, t, reset_mode: controller(state, t=t)
    if keywords == {"active"}:
        return lambda state, t, reset_mode: controller(state, active=~reset_mode)
    return lambda state, t, reset_mode: controller(state)


class ResetController:
    """GPTC-V2 around a batched ``policy`` (state [N, 4] → torque [N, 2]) for the ``N`` trials of ``schedule``.

    ``reset()`` starts a trial; ``controller(state, t)`` returns the torque [N, 2] of one control step at time ``t``.
    The policy is called with the whole batch whenever at least one trial is under its control (its output is
    discarded for the trials in a reset); a policy whose ``__call__`` takes ``t=`` and/or ``active=`` (bool [N]:
    the trials under its control) receives them. Usable on its own, step by step (teacher forcing).

    Attributes after each call: ``reset_mode`` (bool [N]: the step was driven by the reset PID), ``n_resets``
    (long [N]: resets started so far), :attr:`forced_resets` (of those, the ones a limit violation forced, by
    cause), and :meth:`intervals` (the reset windows so far).
    """

    def __init__(
        self,
        policy: Controller,
        schedule: DisturbanceSchedule,
        protocol: str | Protocol = "sim_2025",
        *,
        device: torch.device | str | None = None,
        dtype: torch.dtype = torch.float64,
    ) -> None:
        if not callable(policy):
            raise TypeError(f"policy must be callable (state [N, 4] -> torque [N, 2]), got {type(policy).__name__}")
        if not isinstance(schedule, DisturbanceSchedule):
            raise TypeError(f"schedule must be a DisturbanceSchedule, got {type(schedule).__name__}")
        self.protocol = get_protocol(protocol)
        if self.protocol.has_state_limits and schedule.targets.shape[1] == 0:
            raise ValueError(
                f"protocol {self.protocol.name!r} forces resets on limit violations, which need reset targets, "
                "but the schedule has none (targets.shape[1] == 0)"
            )
        self.device = schedule.times.device if device is None else torch.device(device)
        self.dtype = dtype
        self.policy = policy
        self._call_policy = controller_call(policy)
        self.schedule = schedule.to(self.device)
        self.n_trials = len(schedule)
        self.plant = self.protocol.plant_params()
        self.pid = PointPID(self.protocol.reset_gains(), self.n_trials, device=self.device, dtype=dtype)
        self.reset()

    def reset(self) -> None:
        """Back to the start of a trial: no reset active, the full schedule pending, an empty PID history."""
        n, dev = self.n_trials, self.device
        self.reset_mode = torch.zeros(n, dtype=torch.bool, device=dev)
        self.reset_timer = torch.zeros(n, dtype=torch.float64, device=dev)
        self.n_resets = torch.zeros(n, dtype=torch.long, device=dev)
        self._forced_events: list[tuple[float, list[int], list[list[bool]]]] = []  # (t, trials, causes per trial)
        # pending scheduled times (shifted by limit-forced resets), +inf appended as in GPTC-V2
        inf = torch.full((n, 1), float("inf"), dtype=torch.float64, device=dev)
        self._times = torch.cat((self.schedule.times, inf), 1)
        self._next = torch.zeros(n, 1, dtype=torch.long, device=dev)  # index of the next scheduled time
        self._previous_reset_time = torch.zeros(n, dtype=torch.float64, device=dev)
        self._calls_without_violation = torch.full((n,), self.protocol.violation_window, dtype=torch.long, device=dev)
        self._last_t = 0.0
        self._n_in_reset = 0
        self._next_due = float(self._times.min())
        self._events: list[tuple[float, torch.Tensor, bool]] = []  # (t, trial indices, started)
        self.pid.reset()
        reset_policy = getattr(self.policy, "reset", None)
        if callable(reset_policy):
            reset_policy()

    # ------------------------------------------------------------------------------------------------ one step
    def __call__(self, state: torch.Tensor, t: float) -> torch.Tensor:
        if state.shape != (self.n_trials, 4):
            raise ValueError(f"state must have shape [{self.n_trials}, 4], got {tuple(state.shape)}")
        t = float(t)
        state = state.to(self.dtype)
        violation = self._limit_violation(state)
        # python-side bookkeeping (_next_due, _n_in_reset) skips the tensor work on the many steps without events
        if violation is not None or t >= self._next_due:
            due = t >= self._times.gather(1, self._next).squeeze(1)
            start = (due if violation is None else due | violation) & ~self.reset_mode
            if start.any():
                self._start_resets(start, violation, t, state)
        if self._n_in_reset:
            ending = self.reset_mode & (self.reset_timer > self.protocol.reset_length)
            if violation is not None:
                ending &= self._calls_without_violation >= self.protocol.violation_window
            if ending.any():
                ended = torch.nonzero(ending).squeeze(1)
                self.reset_mode[ended] = False
                self._n_in_reset -= len(ended)
                self._events.append((t, ended, False))
        mode = self.reset_mode
        all_in_reset = self._n_in_reset == self.n_trials
        torque = None
        if not all_in_reset:
            torque = self._call_policy(state, t, mode)
            if torque.shape != (self.n_trials, 2):
                raise ValueError(f"the policy must return torque [N={self.n_trials}, 2], got {tuple(torque.shape)}")
            torque = torque.to(self.dtype)
        if self._n_in_reset:
            q = state[:, :2]
            reset_torque = self.pid(q, None if all_in_reset else mode) - gravity_vector(q, self.plant)
            if all_in_reset:
                self.reset_timer = self.reset_timer + (t - self._last_t)
                torque = reset_torque
            else:
                self.reset_timer = torch.where(mode, self.reset_timer + (t - self._last_t), self.reset_timer)
                torque = torch.where(mode.unsqueeze(1), reset_torque, torque)
        self._last_t = t
        return torque

    def _limit_violation(self, state: torch.Tensor) -> torch.Tensor | None:
        if not self.protocol.has_state_limits:
            return None
        position, velocity = self._violations(state)
        violation = position | velocity
        self._calls_without_violation = torch.where(violation, 0, self._calls_without_violation + 1)
        return violation

    def _violations(self, state: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Per row of ``state`` [R, 4], whether |q| > ``position_limit`` and whether |q̇| > ``velocity_limit``."""
        p = self.protocol
        return (
            position_violation(state, p.position_limit).squeeze(-1),
            velocity_violation(state, p.velocity_limit).squeeze(-1),
        )

    def _start_resets(self, start: torch.Tensor, violation: torch.Tensor | None, t: float, state: torch.Tensor) -> None:
        trials = torch.nonzero(start).squeeze(1)  # index ops on the few starting trials, not [N]-wide masks
        targets = self.schedule.targets
        self.pid.set_goal(trials, targets[trials, self.n_resets[trials].clamp(max=targets.shape[1] - 1)])
        self.reset_mode[trials] = True
        self.reset_timer[trials] = 0.0
        scheduled = trials
        if violation is not None:
            forced = trials[violation[trials]]
            scheduled = trials[~violation[trials]]
            if len(forced):
                causes = torch.stack(self._violations(state[forced]), 1)
                self._forced_events.append((t, forced.tolist(), causes.tolist()))
                # GPTC-V2 inserts t at k and adds t − reset_times[k − 1] (t itself for k = 0) to all later times
                first = self.n_resets[forced] == 0
                delay = torch.where(first, t, t - self._previous_reset_time[forced])
                self._times[forced] += delay.unsqueeze(1)
                self._previous_reset_time[forced] = t
        if len(scheduled):
            self._previous_reset_time[scheduled] = self._times[scheduled, self._next[scheduled, 0]]
            self._next[scheduled] += 1
        self.n_resets[trials] += 1
        self._n_in_reset += len(trials)
        self._next_due = float(self._times.gather(1, self._next).min())
        self._events.append((t, trials, True))

    # ------------------------------------------------------------------------------------------------- records
    @property
    def forced_resets(self) -> np.ndarray:
        """[N, 2] int: the resets so far that a limit violation forced, by cause (:data:`FORCED_RESET_CAUSES`:
        column 0 the position limit |q| > ``position_limit``, column 1 the velocity limit |q̇| > ``velocity_limit``;
        a reset that both limits force counts in both)."""
        return self.forced_reset_counts()

    def forced_reset_counts(self, until: np.ndarray | None = None) -> np.ndarray:
        """:attr:`forced_resets`, counting only the resets forced before ``until`` [N] (s; NaN or inf: no bound),
        e.g. a trial's safety abort, after which the run is over."""
        counts = np.zeros((self.n_trials, 2), dtype=np.int64)
        bound = np.full(self.n_trials, np.inf) if until is None else np.nan_to_num(until, nan=np.inf)
        for t, trials, causes in self._forced_events:
            for i, cause in zip(trials, causes):
                if t < bound[i]:
                    counts[i] += cause
        return counts

    def intervals(self) -> list[list[tuple[float, float]]]:
        """Per trial, the reset windows so far as ``(t_start, t_end)`` (``t_end`` = first step back under the
        policy, as GPTC-V2's ``disturbance_intervals``; ``inf`` while still running)."""
        out: list[list[tuple[float, float]]] = [[] for _ in range(self.n_trials)]
        for t, trials, is_start in self._events:
            for i in trials.tolist():
                if is_start:
                    out[i].append((t, float("inf")))
                else:
                    out[i][-1] = (out[i][-1][0], t)
        return out
