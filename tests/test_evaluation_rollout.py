"""The batched evaluation loop: full official trials, closed-loop agreement, non-finite states, the hardware preset."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from areapo_torchrl.evaluation import DisturbanceSchedule, EvaluationResult, evaluate, simulate, time_grid


@pytest.mark.parametrize("robot", ["acrobot", "pendubot"])
def test_v3_weights_score_like_the_official_trial_on_seed_0(reference_dir, robot):
    recorded = np.load(reference_dir / "protocol" / f"{robot}_ar_eapo_v3_seed0.npz")
    result = evaluate(str(reference_dir / "policies" / f"ar_eapo_v3_{robot}.npz"), robot, seeds=[0])
    assert result.duration == 60.0 and len(result.reset_intervals[0]) == 15
    assert abs(result.score[0] - float(recorded["score"])) <= 0.03
    assert result.score[0] > 0.5  # far above the zero controller's 0.011
    assert result.all_finite


def test_zero_controller_closed_loop_follows_the_official_trajectory(reference_dir):
    recorded = np.load(reference_dir / "protocol" / "acrobot_zero_seed0.npz")
    result = evaluate("zero", "acrobot", seeds=[0], duration=10.0, record=True)
    series = result.trajectories.trial(0)
    n = len(series["t"])
    np.testing.assert_array_equal(series["t"], recorded["T"][:n])
    np.testing.assert_allclose(series["states"], recorded["X"][:n], rtol=0, atol=1e-9)  # 3 resets, 2 reset kicks
    np.testing.assert_allclose(series["torques"], recorded["U"][: n - 1], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(series["reset_mode"], recorded["reset_mode"][: n - 1])
    assert n == 5001


def test_time_grid_is_accumulated_like_the_simulator():
    grid = time_grid(60.0, 0.002)
    assert len(grid) == 30001 and grid[-1] >= 60.0
    assert grid[1500] == sum([0.002] * 1500)
    with pytest.raises(ValueError, match="duration must be"):
        time_grid(-1.0, 0.002)


class NanAfter(torch.nn.Module):
    """Zero torque, except NaN on trial 0 from t = 1 s (a broken controller)."""

    def forward(self, state, t):
        torque = torch.zeros(state.shape[0], 2, dtype=state.dtype)
        if t >= 1.0:
            torque[0] = math.nan
        return torque


def test_non_finite_states_are_reported_and_never_up():
    result = evaluate(NanAfter(), "acrobot", seeds=[0, 1], duration=3.0, record=True)
    assert result.nonfinite_time[0] == pytest.approx(1.002, abs=1e-9) and math.isnan(result.nonfinite_time[1])
    assert not result.all_finite
    assert np.isnan(result.trajectories.states[-1, 0]).all() and np.isfinite(result.trajectories.states[:, 1]).all()
    summary = result.to_dict()
    json.dumps(summary, allow_nan=False)
    assert (
        summary["trials"][0]["nonfinite_time"] == pytest.approx(1.002)
        and summary["trials"][1]["nonfinite_time"] is None
    )
    assert "non-finite" in result.table()


class Spin(torch.nn.Module):
    """Full torque on both joints of trial 0 (it spins up past the limits); zero on the others."""

    def forward(self, state):
        torque = torch.zeros(state.shape[0], 2, dtype=state.dtype)
        torque[0] = 6.0
        return torque


def test_hardware_protocol_forces_resets_and_aborts_on_safety_violations():
    result = evaluate(Spin(), "acrobot", seeds=[0, 1], protocol="hardware_2025", duration=20.0, record=True)
    states = result.trajectories.states
    abort = result.abort_time[0]
    assert 0 < abort < 20 and math.isnan(result.abort_time[1])
    k = int(np.searchsorted(result.trajectories.t, abort))
    assert np.abs(states[k, 0]).max() > 25 or np.abs(states[k, 0, :2]).max() > 4 * math.pi
    assert np.abs(states[:k, 0, 2:]).max() <= 25 and np.abs(states[:k, 0, :2]).max() <= 4 * math.pi
    scheduled_before_20s = int((result.schedule.times[0] < 20).sum())
    assert len(result.reset_intervals[0]) > scheduled_before_20s + 3  # velocity-limit resets
    assert len(result.reset_intervals[1]) == int((result.schedule.times[1] < 20).sum())
    assert all(end - start >= 1.0 for start, end in result.reset_intervals[1])  # 1 s windows


def test_evaluate_api():
    result = evaluate("zero", "pendubot", seeds=[4, 2], duration=2.0, record=[1])
    assert isinstance(result, EvaluationResult)
    assert result.seeds == (4, 2) and result.score.shape == (2,) and result.trajectories.trials == (1,)
    assert result.mean_score == pytest.approx(result.score.mean()) and result.protocol == "sim_2025"
    assert result.trajectories.states.shape == (len(time_grid(2.0, 0.002)), 1, 4)
    summary = result.to_dict()
    assert {"robot", "protocol", "mean_score", "std_score", "trials"} <= set(summary)
    assert set(summary["trials"][0]) >= {"seed", "score", "uptime", "n_swingups", "reset_times", "reset_targets"}
    torch_schedule = evaluate("zero", "pendubot", seeds=[4], schedule="torch", duration=1.0)
    assert torch_schedule.schedule.times[0, 0] != result.schedule.times[0, 0]
    explicit = evaluate("zero", "pendubot", schedule=DisturbanceSchedule.empty(3), duration=1.0)
    assert explicit.score.tolist() == [0.0, 0.0, 0.0] and explicit.seeds is None
    with pytest.raises(ValueError, match="unknown schedule 'random'"):
        evaluate("zero", "pendubot", seeds=[0], schedule="random")
    with pytest.raises(ValueError, match="needs seeds"):
        evaluate("zero", "pendubot")
    with pytest.raises(ValueError, match="record indices"):
        simulate(lambda x: x[:, :2] * 0, DisturbanceSchedule.empty(2), duration=0.1, record=[5])
