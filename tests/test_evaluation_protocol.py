"""Disturbance schedules, protocol presets and the RealAI score against the official reference trials."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from areapo_torchrl.envs.dynamics import PlantParams
from areapo_torchrl.evaluation import (
    PROTOCOLS,
    DisturbanceSchedule,
    Protocol,
    count_swingups,
    get_protocol,
    goal_height,
    is_up,
    uptime,
)

TRIALS = ("acrobot_zero_seed0", "pendubot_zero_seed0", "acrobot_ar_eapo_v3_seed0", "pendubot_ar_eapo_v3_seed0")
SIM_PLANT = PlantParams.from_preset("design_C.1/model_1.1")


@pytest.fixture(scope="module")
def trials(reference_dir):
    return {name: dict(np.load(reference_dir / "protocol" / f"{name}.npz")) for name in TRIALS}


def test_official_schedule_equals_the_recorded_one(trials, reference_dir):
    schedule = DisturbanceSchedule.official([0])
    assert schedule.times.shape == (1, 15) and schedule.targets.shape == (1, 151, 2)
    for trial in trials.values():
        np.testing.assert_array_equal(schedule.times[0].numpy(), trial["reset_times"])
        np.testing.assert_array_equal(schedule.targets[0, :15].numpy(), trial["reset_targets"])
    recorded = json.loads((reference_dir / "protocol" / "scores.json").read_text())[0]
    assert schedule.trial(0) == {"reset_times": recorded["reset_times"], "reset_targets": recorded["reset_targets"]}


def test_official_schedule_is_per_seed_and_leaves_the_global_rng_alone():
    np.random.seed(123)  # noqa: NPY002 -- the test is that the global RNG is left alone
    expected_next = np.random.rand()  # noqa: NPY002
    np.random.seed(123)  # noqa: NPY002
    batch = DisturbanceSchedule.official([5, 0, 7])
    assert np.random.rand() == expected_next  # noqa: NPY002
    single = DisturbanceSchedule.official([0])
    torch.testing.assert_close(batch.times[1], single.times[0], rtol=0, atol=0)
    assert batch.seeds == (5, 0, 7)
    # the official draw: resets centred on 3.75·k s with ±1 s jitter, targets in [−π, π)
    offsets = batch.times - torch.linspace(3.75, 56.25, 15, dtype=torch.float64)
    assert offsets.abs().max() <= 1.0 and offsets.abs().max() > 0.5
    assert batch.targets.min() >= -math.pi and batch.targets.max() < math.pi


def test_hardware_schedule_uses_the_hardware_counts():
    schedule = DisturbanceSchedule.official([0], "hardware_2025")
    assert schedule.times.shape == (1, 10) and schedule.targets.shape == (1, 101, 2)
    rng = np.random.RandomState(0)
    targets = rng.uniform(0.0, 2 * np.pi, (101, 4)) - np.pi
    times = np.linspace(60 / 11, 60 - 60 / 11, 10) + 2.0 * (rng.rand(10) - 0.5)
    np.testing.assert_array_equal(schedule.times[0].numpy(), times)
    np.testing.assert_array_equal(schedule.targets[0].numpy(), targets[:, :2])


def test_torch_schedules_are_reproducible_per_seed_and_distributed_like_the_official():
    a = DisturbanceSchedule.from_torch([3, 4])
    b = DisturbanceSchedule.from_torch([4])
    torch.testing.assert_close(a.times[1], b.times[0], rtol=0, atol=0)
    assert not torch.equal(a.times[0], a.times[1])
    bulk = DisturbanceSchedule.sample(2000, generator=torch.Generator().manual_seed(0))
    offsets = bulk.times - torch.linspace(3.75, 56.25, 15, dtype=torch.float64)
    assert offsets.min() >= -1 and offsets.max() <= 1 and abs(offsets.mean()) < 0.02
    assert bulk.targets.min() >= -math.pi and bulk.targets.max() < math.pi and abs(bulk.targets.mean()) < 0.02


def test_schedule_validation_names_the_problem():
    with pytest.raises(ValueError, match=r"times must have shape \[N, n\]"):
        DisturbanceSchedule(torch.zeros(3), torch.zeros(3, 1, 2))
    with pytest.raises(ValueError, match="at least one per reset time"):
        DisturbanceSchedule(torch.zeros(2, 3), torch.zeros(2, 1, 2))
    with pytest.raises(ValueError, match="seed"):
        DisturbanceSchedule.official([-1])
    with pytest.raises(ValueError, match="seed"):
        DisturbanceSchedule.official([])
    with pytest.raises(ValueError, match="unknown evaluation protocol 'sim_2024'"):
        DisturbanceSchedule.official([0], "sim_2024")
    assert DisturbanceSchedule.official(3).seeds == (0, 1, 2)
    subset = DisturbanceSchedule.official([5, 6, 7]).select([2, 0])
    assert subset.seeds == (7, 5)
    torch.testing.assert_close(subset.times[0], DisturbanceSchedule.official([7]).times[0], rtol=0, atol=0)


def test_protocol_presets():
    sim, hardware = get_protocol("sim_2025"), get_protocol("hardware_2025")
    assert set(PROTOCOLS) == {"sim_2025", "hardware_2025"}
    assert (sim.kp, sim.ki, sim.kd, sim.pid_dt, sim.reset_length, sim.n_disturbances) == (10, 0.1, 1.0, 0.001, 0.2, 15)
    assert not sim.has_state_limits and not sim.has_safety_limits
    assert (hardware.kp, hardware.ki, hardware.kd, hardware.reset_length, hardware.n_disturbances) == (2, 0, 0.3, 1, 10)
    assert hardware.plant == "design_C.1/model_1.0" and hardware.has_state_limits and hardware.has_safety_limits
    assert get_protocol(hardware) is hardware
    with pytest.raises(ValueError, match="reset_length must be > 0"):
        Protocol(name="bad", reset_length=0.0)
    with pytest.raises(ValueError, match="no plant preset"):
        Protocol(name="bad", plant="design_Z")


@pytest.mark.parametrize("name", TRIALS)
def test_score_of_the_recorded_trial_equals_the_official_one(trials, name):
    trial = trials[name]
    up = is_up(torch.from_numpy(trial["X"]), SIM_PLANT.l)
    assert uptime(trial["T"], up).item() == pytest.approx(float(trial["uptime"]), abs=1e-9)
    assert int(count_swingups(trial["T"], up)) == int(trial["n_swingups"])


def test_goal_region_and_swingup_dead_time():
    assert goal_height(SIM_PLANT.l) == pytest.approx(0.45)
    states = torch.tensor([[math.pi, 0, 0, 0], [math.pi, 0.9, 0, 0], [0.0, 0, 0, 0], [math.nan, 0, 0, 0]])
    assert is_up(states, SIM_PLANT.l).tolist() == [True, False, False, False]
    t = np.arange(11) * 0.5
    up = np.array([0, 1, 0, 1, 1, 0, 0, 1, 0, 0, 1], dtype=bool)  # rising edges at 0.5, 1.5, 3.5, 5.0 s
    assert int(count_swingups(t, up)) == 3  # 1.5 s is within 1 s of the counted 0.5 s
    assert count_swingups(t, np.stack((up, np.zeros_like(up)), 1)).tolist() == [3, 0]
    assert int(count_swingups(t, np.ones(11, dtype=bool))) == 0  # up from the start: no rising edge after t = 0
    assert uptime(t, up).item() == pytest.approx(0.5 * up[1:].sum())
