"""Recovery after the resets (areapo_torchrl.evaluation.recovery): the windows, the figures on a series whose answer is
known, the same figures from a real evaluation against a sample-by-sample count, and what the recipe writes."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from areapo_torchrl.evaluation import evaluate, get_protocol, recovery_summary, trial_recovery
from areapo_torchrl.evaluation.plots import plot_recovery
from areapo_torchrl.evaluation.recovery import control_windows, describe_recovery
from areapo_torchrl.kinematics import is_up


def test_control_windows_lie_between_the_resets():
    assert control_windows([], 10.0) == [(0.0, 10.0)]
    assert control_windows([(1.0, 2.0), (5.0, 6.0)], 10.0) == [(0.0, 1.0), (2.0, 5.0), (6.0, 10.0)]
    # a reset still running at the end has no window after it; a reset at t = 0 leaves an empty first window
    assert control_windows([(0.0, 1.0), (4.0, math.inf)], 10.0) == [(0.0, 0.0), (1.0, 4.0)]
    # an abort at 5 s ends the windows there
    assert control_windows([(1.0, 2.0), (6.0, 7.0)], 5.0) == [(0.0, 1.0), (2.0, 5.0)]


def _series(up_intervals, duration=10.0, dt=0.01):
    t = np.round(np.arange(0.0, duration + dt / 2, dt), 10)
    up = np.zeros_like(t, dtype=bool)
    for a, b in up_intervals:
        up[(t >= a - 1e-9) & (t < b - 1e-9)] = True
    return t, up


def test_recovery_of_a_known_series():
    # up 0.5-1.0 (the first swing-up), reset 1-2, up 2.3-4.0, down 4.0-4.2, up 4.2-5, reset 5-6, never up after 6
    t, up = _series([(0.5, 1.0), (2.3, 4.0), (4.2, 5.0)])
    result = trial_recovery(t, up, [(1.0, 2.0), (5.0, 6.0)], end=10.005)
    assert result.first_swingup_time == pytest.approx(0.5)
    np.testing.assert_allclose(result.recovery_times, [0.3, np.nan])
    np.testing.assert_allclose(result.time_down_after_recovery, [0.2, 0.0], atol=1e-9)
    summary = recovery_summary([result, result])
    assert summary["n_windows"] == 4 and summary["n_not_recovered"] == 2 and summary["n_first_swingups"] == 2
    assert summary["recovery_mean"] == pytest.approx(0.3) and summary["down_after_recovery_mean"] == pytest.approx(0.1)
    assert "2 not up again before the next reset" in describe_recovery([result, result])
    # up at the very first sample after a reset: recovered at once
    t, up = _series([(2.0, 3.0)])
    assert trial_recovery(t, up, [(1.0, 2.0)], end=10.005).recovery_times.tolist() == [0.0]
    # never up: no first swing-up, nothing to average
    never = trial_recovery(*_series([]), [(1.0, 2.0)], end=10.005)
    assert math.isnan(never.first_swingup_time)
    assert math.isnan(recovery_summary([never])["recovery_mean"])
    assert "never before the first reset" in describe_recovery([never])


def test_bad_series_are_refused():
    t, up = _series([])
    with pytest.raises(ValueError, match="one goal test per sample time"):
        trial_recovery(t, up[:-1], [], end=10.0)
    with pytest.raises(ValueError, match="end must be a finite time > 0"):
        trial_recovery(t, up, [], end=math.nan)


def _count_by_samples(t, up, start, stop):
    """The recovery time and the time down again of one window, one sample at a time."""
    recovered_at, down = None, 0.0
    for i in range(len(t)):
        if not start <= t[i] < stop:
            continue
        if recovered_at is None:
            recovered_at = t[i] if up[i] else None
        elif not up[i]:
            down += t[i] - t[i - 1]
    return (math.nan if recovered_at is None else recovered_at - start), down


@pytest.mark.parametrize("protocol", ["sim_2025", "hardware_2025"])
def test_evaluation_recovery_matches_a_sample_by_sample_count(protocol):
    spec = "pretrained:pendubot-hardware" if protocol == "hardware_2025" else "pretrained:pendubot"
    result = evaluate(spec, "pendubot", seeds=[0, 3], protocol=protocol, duration=12.0, record=True)
    proto = get_protocol(protocol)
    plant = proto.plant_params()
    for i in range(result.n_trials):
        series = result.trajectories.trial(i)
        up = is_up(torch.from_numpy(series["states"]), plant.l, proto.height).numpy()
        windows = control_windows(result.reset_intervals[i], float(np.nextafter(series["t"][-1], np.inf)))
        expected = [_count_by_samples(series["t"], up, a, b) for a, b in windows]
        got = result.recovery[i]
        assert len(got.recovery_times) == len(windows) - 1 >= 1  # every trial meets a reset in 12 s
        np.testing.assert_allclose(
            [got.first_swingup_time, *got.recovery_times], [e[0] for e in expected], rtol=0, atol=1e-9
        )
        np.testing.assert_allclose(got.time_down_after_recovery, [e[1] for e in expected[1:]], rtol=0, atol=1e-9)
    # the policy swings up after its resets, and the JSON carries the figures (no NaN in it)
    assert result.mean_recovery_time < 3.0
    summary = json.loads(json.dumps(result.to_dict(), allow_nan=False))
    assert summary["recovery"]["n_windows"] == sum(len(r.recovery_times) for r in result.recovery)
    assert len(summary["trials"][0]["recovery_times"]) == len(result.recovery[0].recovery_times)
    assert "recovery after a reset" in result.table()


def test_plot_recovery_writes_a_figure(tmp_path):
    t, up = _series([(0.5, 1.0), (2.3, 4.0), (4.2, 5.0)])
    result = trial_recovery(t, up, [(1.0, 2.0), (5.0, 6.0)], end=10.005)
    path = plot_recovery([result], tmp_path / "recovery.png", title="synthetic")
    assert path.stat().st_size > 1000
    with pytest.raises(ValueError, match="bin_width"):
        plot_recovery([result], tmp_path / "bad.png", bin_width=0.0)
