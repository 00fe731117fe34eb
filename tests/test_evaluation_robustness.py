"""The robustness evaluation: per-trial perturbed plants, the perturbation set, bad ranges, the recipe."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from hydra_recipe import run_hydra_recipe

from areapo_torchrl.envs.dynamics import PlantParams, step
from areapo_torchrl.evaluation import evaluate, load_controller
from areapo_torchrl.evaluation.plant import PerturbedPlant
from areapo_torchrl.evaluation.robustness import (
    DEFAULT_PARAMETERS,
    Perturbation,
    PerturbationRanges,
    evaluate_robustness,
    perturbation_set,
)

PROJECT_ROOT = Path(__file__).resolve().parents[1]
NOMINAL = PlantParams.from_preset("design_C.1/model_1.0")


def _states_and_torques(n, seed=0):
    g = torch.Generator().manual_seed(seed)
    x = (torch.rand(n, 4, generator=g, dtype=torch.float64) - 0.5) * torch.tensor([8.0, 8.0, 40.0, 40.0])
    u = (torch.rand(n, 2, generator=g, dtype=torch.float64) - 0.5) * 12
    return x, u


@pytest.mark.parametrize("backend", ["numpy", "torch"])
def test_perturbed_plant_steps_each_trial_with_its_own_parameters(backend):
    plants = [
        NOMINAL,
        replace(NOMINAL, m=(0.4, 0.75), r=(0.16, 0.3)),
        replace(NOMINAL, I=(0.025, 0.06), Ir=7.5e-5),
        replace(NOMINAL, b=(0.0012, 0.0008), cf=(0.32, 0.06)),
        replace(NOMINAL, l=(0.22, 0.27)),
    ]
    gains = [1.0, 1.0, 1.0, 1.0, 0.8]
    x, u = _states_and_torques(len(plants))
    plant = PerturbedPlant(plants, 0.002, torque_gain=gains, backend=backend)
    expected = torch.stack([step(x[i], gains[i] * u[i], plants[i], 0.002) for i in range(len(plants))])
    torch.testing.assert_close(plant.step(x, u), expected, rtol=1e-13, atol=1e-12)


def test_delay_line_applies_the_command_of_d_steps_before():
    _, u = _states_and_torques(3)
    plant = PerturbedPlant([NOMINAL] * 3, 0.002, delay=[0, 1, 2])
    commands = [u * (k + 1) for k in range(4)]
    applied = [plant.actuate(c) for c in commands]
    zero = torch.zeros(2, dtype=torch.float64)
    for k in range(4):
        torch.testing.assert_close(applied[k][0], commands[k][0])
        torch.testing.assert_close(applied[k][1], commands[k - 1][1] if k >= 1 else zero)
        torch.testing.assert_close(applied[k][2], commands[k - 2][2] if k >= 2 else zero)
    plant.reset()  # a new trial starts from an empty line
    torch.testing.assert_close(plant.actuate(u)[2], zero)


def test_nominal_perturbed_plant_reproduces_the_evaluator(reference_dir):
    """A PerturbedPlant of nominal plants is the protocol's own plant: the same trajectories, sample for sample."""
    policy = load_controller(str(reference_dir / "policies" / "ar_eapo_v3hw_pendubot.npz"), "pendubot")
    kwargs = {"protocol": "hardware_2025", "duration": 2.0, "record": True}
    plain = evaluate(policy, "pendubot", [0, 3], **kwargs)
    perturbed = evaluate(policy, "pendubot", [0, 3], plant=PerturbedPlant([NOMINAL] * 2, 0.002), **kwargs)
    np.testing.assert_allclose(perturbed.trajectories.states, plain.trajectories.states, rtol=0, atol=1e-9)
    assert perturbed.score.tolist() == plain.score.tolist()
    with pytest.raises(ValueError, match=r"needs dt=0\.002 and the schedule has 2 trials"):
        evaluate(policy, "pendubot", [0, 3], protocol="hardware_2025", plant=PerturbedPlant([NOMINAL] * 3, 0.002))


def test_the_default_set_and_seeded_random_draws():
    default = perturbation_set()
    names = [p.name for p in default]
    assert names[0] == "nominal" and len(names) == len(set(names)) == 1 + 2 * len(DEFAULT_PARAMETERS) + 2 + 2 + 2
    assert {"m1 ×0.8", "I2 ×1.2", "Ir ×0.8", "b2 ×1.2", "cf ×0.5", "cf ×2", "gain ×0.8", "delay 1", "delay 2"} <= set(
        names
    )
    plant = next(p for p in default if p.name == "cf ×2").plant(NOMINAL)
    assert plant.cf == (0.32, 0.24) and plant.m == NOMINAL.m
    ranges = PerturbationRanges(parameter_range=(0.9, 1.1))
    a = perturbation_set(ranges, n_random=5, seed=3)
    assert [p.to_dict() for p in a] == [p.to_dict() for p in perturbation_set(ranges, n_random=5, seed=3)]
    assert [p.to_dict() for p in a] != [p.to_dict() for p in perturbation_set(ranges, n_random=5, seed=4)]
    for p in a[-5:]:
        assert all(0.9 <= p.scales[k] <= 1.1 for k in DEFAULT_PARAMETERS)
        assert 0.5 <= p.scales["cf1"] == p.scales["cf2"] <= 2.0 and 0.8 <= p.torque_gain <= 1.2 and p.delay in (0, 1, 2)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"parameter_range": (1.2, 0.8)}, r"parameter_range: low 1.2 > high 0.8; allowed: \[low, high\] with > 0"),
        ({"parameter_range": (0.0, 1.2)}, r"parameter_range: low 0.0 must be > 0"),
        ({"friction_range": (-0.5, 2.0)}, r"friction_range: low -0.5 must be >= 0"),
        ({"delay_range": (-1, 2)}, r"delay_range: low -1 must be >= 0"),
        ({"delay_range": (0, 1.5)}, r"delay_range must be \[low, high\] with >= 0, low <= high \(ints\)"),
        ({"torque_gain_range": (0.8,)}, r"torque_gain_range must be \[low, high\]"),
        ({"parameters": ("m1", "mass")}, r"unknown plant parameters \['mass'\]; allowed: \['m1'"),
    ],
)
def test_bad_ranges_name_the_field_and_the_allowed_range(kwargs, message):
    with pytest.raises(ValueError, match=message):
        PerturbationRanges(**kwargs)


def test_bad_perturbations_are_refused_before_anything_runs():
    with pytest.raises(ValueError, match=r"scales.m1 must be a finite factor > 0 \(a mass, length or inertia"):
        Perturbation("no mass", {"m1": 0.0})
    with pytest.raises(ValueError, match=r"scales.cf2 must be a finite factor >= 0"):
        Perturbation("negative friction", {"cf2": -1.0})
    with pytest.raises(ValueError, match=r"delay must be an int >= 0"):
        Perturbation("negative delay", delay=-1)
    with pytest.raises(ValueError, match=r"torque_gain must be a finite number > 0"):
        Perturbation("no motor", torque_gain=0.0)
    with pytest.raises(ValueError, match="no such file"):
        evaluate_robustness({"missing": "no/such/policy.npz"}, "acrobot", [Perturbation("nominal")], [0])


def test_a_plant_that_blows_up_is_reported_per_trial():
    # I2 → 0 without motor inertia makes M(q) indefinite: under LQR's saturated torque the state leaves the finite
    # numbers within 0.1 s (after the safety abort's limit, which is reported too)
    perturbations = [Perturbation("nominal"), Perturbation("broken", {"I2": 1e-9, "Ir": 0.0})]
    result = evaluate_robustness({"lqr": "lqr"}, "acrobot", perturbations, [0, 1], duration=0.5)
    rows = {(r["perturbation"], r["seed"]): r for r in result.rows}
    assert rows["nominal", 0]["nonfinite_time"] is None and rows["nominal", 1]["nonfinite_time"] is None
    assert rows["broken", 0]["nonfinite_time"] is not None and rows["broken", 1]["nonfinite_time"] is not None
    assert rows["broken", 0]["abort_time"] is not None and rows["broken", 0]["score"] == 0.0
    assert result.summary()["lqr"]["broken"]["n_nonfinite"] == 2
    # |q̇| passes 20 rad/s (a forced reset) before 25 rad/s (the abort); nothing is forced on the nominal plant
    assert [rows["broken", s]["forced_velocity"] for s in (0, 1)] == [1, 1]
    summary = result.summary()["lqr"]
    assert summary["broken"]["forced_velocity"] == 2
    assert summary["nominal"]["forced_velocity"] == summary["nominal"]["forced_position"] == 0
    assert "*2" in result.table()


def _run_recipe(overrides):
    return run_hydra_recipe("robustness", overrides)


def test_recipe_writes_json_csv_and_plot(tmp_path):
    output = tmp_path / "out" / "rb.json"
    code = _run_recipe(
        [
            "robot=pendubot",
            "policies=[zero,lqr]",
            "labels=[nothing,LQR]",
            "seeds=[0]",
            "duration=0.5",
            "perturbations.parameters=[m2]",
            "perturbations.n_random=1",
            "progress=false",
            f"output={output}",
        ]
    )
    assert code == 0
    summary = json.loads(output.read_text())
    names = [p["name"] for p in summary["perturbations"]]
    assert names == ["nominal", "m2 ×0.8", "m2 ×1.2", "cf ×0.5", "cf ×2", "gain ×0.8", "gain ×1.2", "delay 1",
                     "delay 2", "random 0"]
    assert summary["policies"] == ["nothing", "LQR"] and len(summary["trials"]) == 2 * len(names)
    assert set(summary["overview"]["LQR"]) == {"nominal", "mean", "mean_drop", "worst", "n_nonfinite"}
    assert len((tmp_path / "out" / "rb.csv").read_text().splitlines()) == 1 + 2 * len(names)
    assert (tmp_path / "out" / "rb.png").stat().st_size > 5000
    table = (tmp_path / "out" / "rb.md").read_text().splitlines()
    assert table[0] == "| perturbation | nothing | LQR |" and len(table) == 2 + len(names) + 3


def test_recipe_refuses_bad_ranges_before_running(tmp_path, capsys):
    output = tmp_path / "rb.json"
    assert _run_recipe(["perturbations.friction_range=[2.0,0.5]", f"output={output}", "policies=[zero]"]) == 2
    assert "friction_range: low 2.0 > high 0.5" in capsys.readouterr().err
    assert _run_recipe(["perturbations.delay_range=[-1,2]", f"output={output}", "policies=[zero]"]) == 2
    assert "delay_range: low -1 must be >= 0" in capsys.readouterr().err
    assert not output.exists()
