"""The batched GPTC-V2 reset wrapper: teacher forcing against the official trials, and its quirks."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from areapo_torchrl.evaluation import (
    DisturbanceSchedule,
    PIDGains,
    PointPID,
    Protocol,
    ResetController,
    get_protocol,
    load_controller,
    time_grid,
)

TRIALS = (  # (file, robot, controller spec relative to the reference dir)
    ("acrobot_zero_seed0", "acrobot", "zero"),
    ("pendubot_zero_seed0", "pendubot", "zero"),
    ("acrobot_ar_eapo_v3_seed0", "acrobot", "policies/ar_eapo_v3_acrobot.npz"),
    ("pendubot_ar_eapo_v3_seed0", "pendubot", "policies/ar_eapo_v3_pendubot.npz"),
)


class RowwiseControllers:
    """One controller per row of the batch (the four reference trials run with different controllers)."""

    def __init__(self, controllers):
        self.controllers = controllers

    def __call__(self, state):
        return torch.cat([c(state[i : i + 1]) for i, c in enumerate(self.controllers)])


def test_teacher_forcing_reproduces_the_official_torques(reference_dir):
    data = [np.load(reference_dir / "protocol" / f"{name}.npz") for name, _, _ in TRIALS]
    controllers = []
    for _, robot, spec in TRIALS:
        controllers.append(load_controller(spec if spec == "zero" else str(reference_dir / spec), robot))
    schedule = DisturbanceSchedule.official([0] * len(TRIALS))
    reset_controller = ResetController(RowwiseControllers(controllers), schedule)
    X = torch.from_numpy(np.stack([d["X"] for d in data], 1))  # [K+1, 4 trials, 4]
    T = data[0]["T"]
    n_steps = len(T) - 1
    U = np.zeros((n_steps, len(TRIALS), 2))
    mode = np.zeros((n_steps, len(TRIALS)), dtype=bool)
    with torch.inference_mode():
        for k in range(n_steps):
            U[k] = reset_controller(X[k], T[k]).clamp(-6.0, 6.0).numpy()
            mode[k] = reset_controller.reset_mode.numpy()
    for i, (name, _, spec) in enumerate(TRIALS):
        recorded_u, recorded_mode = data[i]["U"], data[i]["reset_mode"]
        np.testing.assert_array_equal(mode[:, i], recorded_mode, err_msg=name)
        error = np.abs(U[:, i] - recorded_u)
        assert error[recorded_mode].max() <= 1e-9, name  # the reset PID + gravity compensation: float64
        if spec == "zero":
            assert error.max() <= 1e-9, name
        else:
            # the float32 MLP: the reference ran it one state at a time (a numpy sgemv), we batch it (sgemm); their
            # float32 rounding alone is up to 1.4e-5 N m away from the exact float64 result (see notes/issue4.md)
            policy_error = error[~recorded_mode]
            assert policy_error.max() <= 3e-5, name
            assert np.mean(policy_error <= 1e-5) >= 0.99, name
            assert np.median(policy_error) <= 3e-6, name
    assert reset_controller.n_resets.tolist() == [15] * len(TRIALS)
    windows = reset_controller.intervals()[0]
    assert len(windows) == 15
    steps = [round((end - start) / 0.002) for start, end in windows]
    assert set(steps) <= {100, 101} and len(set(steps)) == 2  # 0.2 s windows of 100–101 steps


def test_pid_quirks_derivative_kick_and_integral_never_cleared():
    gains = PIDGains(kp=10.0, ki=0.1, kd=1.0, dt=0.001, position_limit=math.inf, torque_limit=6.0)
    pid = PointPID(gains, 1)
    pid.set_goal(torch.tensor([True]), torch.tensor([[0.01, -0.02]], dtype=torch.float64))
    q = torch.zeros(1, 2, dtype=torch.float64)
    first, second, third = pid(q), pid(q), pid(q + 0.001)
    e = np.array([0.01, -0.02])
    np.testing.assert_allclose(first[0], 10 * e + 0.1 * e * 0.001)  # no D term in the first two calls
    np.testing.assert_allclose(second[0], 10 * e + 0.1 * 2 * e * 0.001)
    e3 = e - 0.001
    np.testing.assert_allclose(third[0], 10 * e3 + 0.1 * (2 * e + e3) * 0.001 + 1.0 * (e3 - e) / 0.001)
    # a new goal keeps the history: the integral continues and the first call kicks the derivative
    pid.set_goal(torch.tensor([True]), torch.tensor([[0.0, 0.0]], dtype=torch.float64))
    e4 = -np.array([0.001, 0.001])
    kicked = 10 * e4 + 0.1 * (2 * e + e3 + e4) * 0.001 + (e4 - e3) / 0.001
    assert np.abs(kicked).max() > 6  # the kick saturates the PID output at its ±6 N m limit
    np.testing.assert_allclose(pid(q + 0.001)[0], np.clip(kicked, -6, 6))
    # rows outside `active` leave their history untouched
    pid2 = PointPID(gains, 2)
    pid2(torch.ones(2, 2, dtype=torch.float64), active=torch.tensor([True, False]))
    assert pid2.n_calls.tolist() == [1, 0] and pid2.error_sum[1].abs().max() == 0


def _run(controller: ResetController, states: torch.Tensor, t: np.ndarray) -> np.ndarray:
    mode = []
    with torch.inference_mode():
        for k in range(len(t)):
            controller(states[k], t[k])
            mode.append(controller.reset_mode.clone().numpy())
    return np.stack(mode)


def test_limit_violation_forces_a_reset_and_shifts_the_schedule():
    protocol = Protocol(name="limits", reset_length=0.1, velocity_limit=20.0, violation_window=10, kp=1.0, ki=0, kd=0)
    schedule = DisturbanceSchedule([[1.0, 2.0]], [[[0.1, 0.2], [0.3, 0.4], [0.5, 0.6]]])
    calls = []
    controller = ResetController(lambda x: calls.append(1) or torch.zeros(1, 2, dtype=x.dtype), schedule, protocol)
    t = time_grid(3.0, 0.002)[:-1]
    states = torch.zeros(len(t), 1, 4, dtype=torch.float64)
    violating = (t >= 0.5) & (t < 0.7)  # a velocity violation for 0.2 s from 0.5 s
    states[violating, 0, 2] = 25.0
    mode = _run(controller, states, t)[:, 0]
    starts = t[np.flatnonzero(np.diff(mode.astype(int)) == 1) + 1]
    # forced reset at 0.5 s, then the schedule shifted by 0.5 s (the delay since "reset_times[-1]" = t itself)
    np.testing.assert_allclose(starts, [0.5, 1.5, 2.5], atol=0.0021)
    first_end = t[np.flatnonzero(np.diff(mode.astype(int)) == -1)[0] + 1]
    # the 0.1 s window only ends after 10 calls without a violation: 0.698 s + 10 · 0.002 s
    assert first_end == pytest.approx(0.716, abs=0.0021)
    assert controller.n_resets.item() == 3
    assert controller.forced_resets.tolist() == [[0, 1]]  # of the 3, one forced, by the velocity limit
    # each reset takes the next target: forced resets consume targets too
    torch.testing.assert_close(controller.pid.goal, torch.tensor([[0.5, 0.6]], dtype=torch.float64))
    assert len(calls) == np.sum(~mode)  # the policy is not called while every trial is in a reset


@pytest.mark.parametrize(
    ("joint_state", "causes"),
    [
        ({0: 11.5}, [1, 0]),
        ({1: -11.5}, [1, 0]),
        ({3: 21.0}, [0, 1]),
        ({0: 11.5, 2: -21.0}, [1, 1]),
        ({0: 10.9, 2: 19.9}, [0, 0]),
    ],
)
def test_forced_resets_are_counted_by_the_limit_that_forced_them(joint_state, causes):
    # the hardware protocol's limits: |q| > 3.5π ≈ 10.996 forces a reset, so does |q̇| > 20 rad/s
    protocol = get_protocol("hardware_2025")
    schedule = DisturbanceSchedule([[5.0]], torch.zeros(1, 3, 2))
    controller = ResetController(lambda x: torch.zeros(1, 2, dtype=x.dtype), schedule, protocol)
    state = torch.zeros(1, 4, dtype=torch.float64)
    for index, value in joint_state.items():
        state[0, index] = value
    with torch.inference_mode():
        controller(state, 0.1)
    assert controller.forced_resets.tolist() == [causes]
    assert controller.n_resets.item() == int(any(causes))
    assert controller.forced_reset_counts().tolist() == [causes]
    assert controller.forced_reset_counts(until=np.array([0.1])).tolist() == [[0, 0]]  # forced at t = 0.1, not before
    assert controller.forced_reset_counts(until=np.array([np.nan])).tolist() == [causes]  # NaN: no abort, no bound
    controller.reset()
    assert controller.forced_resets.tolist() == [[0, 0]] and controller.forced_reset_counts().tolist() == [[0, 0]]


def test_policy_receives_time_and_active_mask_when_it_asks():
    seen = []

    def policy(state, t, active):
        seen.append((t, active.clone()))
        return torch.zeros(state.shape[0], 2, dtype=state.dtype)

    schedule = DisturbanceSchedule([[0.004], [10.0]], torch.zeros(2, 1, 2))
    controller = ResetController(policy, schedule)
    with torch.inference_mode():
        for t in time_grid(0.01, 0.002)[:-1]:
            controller(torch.zeros(2, 4, dtype=torch.float64), t)
    assert [round(t, 6) for t, _ in seen] == [0.0, 0.002, 0.004, 0.006, 0.008]
    assert [a.tolist() for _, a in seen[2:]] == [[False, True]] * 3


def test_reset_controller_rejects_bad_input():
    schedule = DisturbanceSchedule.official([0])
    with pytest.raises(TypeError, match="policy must be callable"):
        ResetController("zero", schedule)
    controller = ResetController(lambda x: torch.zeros(1, 2), schedule)
    with pytest.raises(ValueError, match=r"state must have shape \[1, 4\]"):
        controller(torch.zeros(2, 4), 0.0)
    with pytest.raises(ValueError, match="need reset targets"):
        ResetController(lambda x: x, DisturbanceSchedule.empty(1), "hardware_2025")
