"""recipes/evaluate.py end to end (a subprocess, as users run it) and its exits on bad input (in-process)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra.errors import MissingConfigException
from hydra_recipe import run_hydra_recipe

from areapo_torchrl.evaluation import PolicyController
from areapo_torchrl.modules.networks import PolicyNetwork

PROJECT_ROOT = Path(__file__).resolve().parents[1]
RECIPE = PROJECT_ROOT / "recipes" / "evaluate.py"


def test_recipe_end_to_end(reference_dir, tmp_path):
    policy = reference_dir / "policies" / "ar_eapo_v3_pendubot.npz"
    command = [
        sys.executable,
        str(RECIPE),
        "robot=pendubot",
        f"policy={policy}",
        "seeds=[0,1]",
        "duration=4",
        "output=out/results.json",
        "gif.enabled=true",
        "gif.duration=1",
        "progress=false",
    ]
    done = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    summary = json.loads((tmp_path / "out" / "results.json").read_text())
    assert summary["robot"] == "pendubot" and summary["protocol"] == "sim_2025"
    assert summary["mean_score"] == pytest.approx(sum(t["score"] for t in summary["trials"]) / 2)
    assert [t["seed"] for t in summary["trials"]] == [0, 1]
    assert len(summary["trials"][0]["reset_times"]) == 15 and len(summary["trials"][0]["reset_targets"][0]) == 2
    assert summary["recovery"]["n_windows"] == sum(len(t["recovery_times"]) for t in summary["trials"])
    for name in ("results_timeseries.png", "results_scores.png", "results_recovery.png", "results_best.gif"):
        assert (tmp_path / "out" / name).stat().st_size > 1000, name
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no outputs/, .hydra/ or log files
    assert "mean" in done.stdout and "score" in done.stdout and "recovery" in done.stdout


@pytest.mark.parametrize(
    "recipe, overrides, expected",
    [
        ("evaluate", [], "outputs/evaluate/acrobot_sim_2025.json"),
        ("evaluate", ["robot=pendubot", "protocol=hardware_2025"], "outputs/evaluate/pendubot_hardware_2025.json"),
        ("robustness", ["robot=pendubot"], "outputs/robustness/pendubot.json"),
        ("seed_study", ["runs=[a]"], "outputs/seed_study/acrobot.json"),
    ],
)
def test_default_outputs_land_in_the_git_ignored_outputs_folder(recipe, overrides, expected):
    """Run from the checkout without ``output=``, the scoring recipes write under ``outputs/`` (as train.py does),
    one file per robot (and protocol), not ``results.json`` beside the sources."""
    with initialize_config_dir(version_base=None, config_dir=str(PROJECT_ROOT / "configs")):
        cfg = compose(recipe, overrides=overrides)
    assert cfg.output == expected
    assert "outputs/" in (PROJECT_ROOT / ".gitignore").read_text().split()


def test_unknown_robot_is_named_with_the_robots_there_are():
    """robot=cartpole fails where hydra composes the config (before the recipe runs), naming it and the options."""
    with pytest.raises(MissingConfigException) as error:
        run_hydra_recipe("evaluate", ["robot=cartpole", "policy=zero"])
    assert "cartpole" in str(error.value) and "acrobot" in str(error.value) and "pendubot" in str(error.value)


def test_bad_policy_spec_exits_with_a_clear_message(tmp_path, capsys):
    code = run_hydra_recipe("evaluate", [f"output={tmp_path}/r.json", "policy=no/such/policy.pt"])
    assert code == 2
    assert "bad policy spec 'no/such/policy.pt'" in capsys.readouterr().err
    assert run_hydra_recipe("evaluate", [f"output={tmp_path}/r.json", "policy=zero", "seeds=[-3]"]) == 2
    assert run_hydra_recipe("evaluate", [f"output={tmp_path}/r.json", "policy=zero", "protocol=sim_1999"]) == 2
    assert not (tmp_path / "r.json").exists()


def test_a_policy_file_that_is_no_npz_exits_with_its_name(tmp_path, capsys):
    bad = tmp_path / "policy.npz"
    bad.write_bytes(b"\x80\x04 a pickle or anything else")
    assert run_hydra_recipe("evaluate", [f"output={tmp_path}/r.json", f"policy={bad}"]) == 2
    err = capsys.readouterr().err
    assert f"cannot read {bad}" in err and "policy=<file> must be a released AR-EAPO policy (*.npz" in err
    assert not (tmp_path / "r.json").exists()


def test_non_finite_result_exits_non_zero_but_writes_the_results(tmp_path, capsys):
    network = PolicyNetwork(4, 1, (8, 8))
    with torch.no_grad():
        network.mean.bias.fill_(math.nan)
    bundle = PolicyController(network, "acrobot").to_bundle()
    torch.save({"policy": bundle}, tmp_path / "nan.pt")
    code = run_hydra_recipe(
        "evaluate",
        [
            f"output={tmp_path}/r.json",
            f"policy={tmp_path}/nan.pt",
            "duration=0.5",
            "plots.enabled=false",
            "progress=false",
        ],
    )
    assert code == 3
    assert "non-finite" in capsys.readouterr().err
    summary = json.loads((tmp_path / "r.json").read_text())
    assert summary["all_finite"] is False and summary["trials"][0]["nonfinite_time"] is not None
