"""The seed study (areapo_torchrl.evaluation.seed_study, recipes/seed_study.py): its pure numbers on hand-made rows,
one end-to-end run of the recipe on two tiny training runs, and its refusals of bad input before anything runs."""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hydra_recipe import run_hydra_recipe
from test_train import TINY, compose_config

from areapo_torchrl.checkpoint import load_checkpoint
from areapo_torchrl.evaluation import evaluate
from areapo_torchrl.evaluation import seed_scores as scores_module
from areapo_torchrl.evaluation.evaluation_log import read_evaluation_log
from areapo_torchrl.evaluation.seed_study import (
    RunResult,
    SeedScores,
    SeedStudy,
    aggregate_runs,
    check_seed_sets,
    evaluation_lineage,
    expand_run_dirs,
    first_reaching,
    markdown_table,
    read_recorded_runs,
    run_summary,
)
from areapo_torchrl.training.loop import train


def _row(frames: float, wall_time_s: float, score: float) -> dict[str, float]:
    return {"frames": frames, "iteration": frames / 100, "wall_time_s": wall_time_s, "score": score}


# ----------------------------------------------------------------------------------------------- pure part
def test_lineage_drops_the_rows_of_a_branch_abandoned_by_a_resume():
    # evaluated at 2, 4, 6M; resumed from the 3M checkpoint: 4 and 6M evaluated again, then 8M
    rows = [_row(2, 10, 0.1), _row(4, 20, 0.2), _row(6, 30, 0.9), _row(4, 25, 0.3), _row(6, 35, 0.4), _row(8, 45, 0.5)]
    lineage = evaluation_lineage(rows)
    assert [(r["frames"], r["score"]) for r in lineage] == [(2, 0.1), (4, 0.3), (6, 0.4), (8, 0.5)]
    assert evaluation_lineage(rows[:3]) == rows[:3]


def test_first_reaching_is_the_first_evaluation_at_or_above_the_threshold():
    rows = [_row(2e6, 100, 0.3), _row(4e6, 200, 0.6), _row(6e6, 300, 0.5), _row(8e6, 400, 0.7)]
    assert first_reaching(rows, 0.6) == rows[1]
    assert first_reaching(rows, 0.65)["frames"] == 8e6
    assert first_reaching(rows, 0.71) is None


def test_seed_sets_must_be_disjoint_and_without_repeats():
    assert check_seed_sets(3, [10, 11]) == ((0, 1, 2), (10, 11))
    with pytest.raises(ValueError, match=r"share the seeds \[2\].*never be chosen on"):
        check_seed_sets(3, [2, 10])
    with pytest.raises(ValueError, match=r"held_out_seeds must not repeat a seed, got \[10, 10\]"):
        check_seed_sets(3, [10, 10])


def test_run_dirs_expand_patterns_sorted_and_are_named_once(tmp_path):
    for name in ("run_seed1", "run_seed0", "other"):
        (tmp_path / name).mkdir()
    assert expand_run_dirs(f"{tmp_path}/run_seed*") == [tmp_path / "run_seed0", tmp_path / "run_seed1"]
    other, seed1 = tmp_path / "other", tmp_path / "run_seed1"
    assert expand_run_dirs([other, f"{tmp_path}/run_seed[1]"]) == [other, seed1]
    with pytest.raises(ValueError, match=r"given once, got \['.*run_seed0'\] more than once"):
        expand_run_dirs([f"{tmp_path}/run_seed*", tmp_path / "run_seed0"])
    with pytest.raises(ValueError, match="is not a directory"):
        expand_run_dirs([tmp_path / "missing"])
    for nothing in ([], None):
        message = rf"runs must be a non-empty list of run dirs .*, got {re.escape(repr(nothing))}"
        with pytest.raises(ValueError, match=message):
            expand_run_dirs(nothing)


def _run(label: str, seed: int, held_out, curve, frames: int, wall_time_s: float | None) -> RunResult:
    return RunResult(
        label=label, run_dir=f"/runs/{label}", checkpoint=f"/runs/{label}/checkpoints/best.pt", seed=seed,
        frames=frames, iteration=frames // 8192, wall_time_s=wall_time_s, training_score=max(r["score"] for r in curve),
        curve=curve, training_eval={"protocol": "sim_2025", "seeds": [0, 1, 2], "duration": None},
        selection=SeedScores((0, 1), (held_out[0] + 0.01, held_out[1] + 0.01)), held_out=SeedScores((10, 11), held_out),
    )


def test_aggregate_and_table_of_three_hand_made_runs():
    runs = [
        _run("a", 0, (0.70, 0.72), [_row(2e6, 600, 0.5), _row(4e6, 1200, 0.68), _row(6e6, 1800, 0.7)], 6_000_000, 1800),
        _run("b", 1, (0.60, 0.62), [_row(2e6, 700, 0.5), _row(4e6, 1400, 0.6)], 4_000_000, None),
        _run("c", 2, (0.80, 0.78), [_row(2e6, 500, 0.67), _row(4e6, 1000, 0.8)], 4_000_000, 1000),
    ]
    summaries = [run_summary(run, 0.667) for run in runs]
    assert summaries[0]["threshold"] == {"value": 0.667, "reached": True, "frames": 4_000_000, "wall_time_s": 1200.0,
                                         "score": 0.68}
    assert summaries[1]["threshold"]["reached"] is False and summaries[1]["threshold"]["frames"] is None
    assert (summaries[0]["held_out"]["mean"], summaries[0]["held_out"]["std"]) == pytest.approx((0.71, 0.01))
    aggregate = aggregate_runs(summaries)
    assert aggregate["n_runs"] == 3
    assert aggregate["held_out"]["mean"] == pytest.approx(np.mean([0.71, 0.61, 0.79]))
    assert aggregate["held_out"]["std"] == pytest.approx(np.std([0.71, 0.61, 0.79]))  # ddof 0, as the project
    assert (aggregate["held_out"]["min"], aggregate["held_out"]["max"]) == pytest.approx((0.61, 0.79))
    assert aggregate["selection"]["mean"] == pytest.approx(np.mean([0.72, 0.62, 0.80]))
    assert aggregate["worst"] == {"label": "b", "seed": 1, "held_out": pytest.approx(0.61),
                                  "selection": pytest.approx(0.62)}
    assert aggregate["threshold"]["n_reached"] == 2
    assert aggregate["threshold"]["frames"] == {"mean": 3e6, "std": 1e6, "n": 2}  # a at 4M, c at 2M
    assert aggregate["threshold"]["wall_time_s"] == {"mean": 850.0, "std": 350.0, "n": 2}
    assert aggregate["final"]["frames"]["mean"] == pytest.approx(14e6 / 3)
    assert aggregate["final"]["wall_time_s"] == {"mean": 1400.0, "std": 400.0, "n": 2}  # b has no wall time
    table = markdown_table(summaries, aggregate, threshold=0.667, selection_seeds=(0, 1), held_out_seeds=(10, 11))
    lines = table.splitlines()
    assert lines[0] == ("| run | training seed | held out (seeds 10–11) | selection (seeds 0–1) | frames to 0.667 | "
                        "time to 0.667 | frames to final | time to final |")
    assert lines[2] == "| a | 0 | 0.710 ± 0.010 | 0.720 ± 0.010 | 4.0M | 20 min | 6.0M | 30 min |"
    assert lines[3] == "| b | 1 | 0.610 ± 0.010 | 0.620 ± 0.010 | not reached | not reached | 4.0M | — |"
    assert lines[5] == (
        "| **mean ± std (3 runs)** |  | **0.703 ± 0.074** | 0.713 ± 0.074 | 3.0M ± 1.0M (2/3 runs) | "
        "14 ± 6 min (2/3 runs) | 4.7M ± 0.9M | 23 ± 7 min (2/3 runs) |"
    )
    assert lines[6] == "| **worst**: b | 1 | 0.610 ± 0.010 | 0.620 ± 0.010 | not reached | not reached | 4.0M | — |"
    assert len(lines) == 7
    one = markdown_table(summaries[:1], aggregate_runs(summaries[:1]), threshold=0.667, selection_seeds=(0, 1),
                         held_out_seeds=(10, 11))
    assert "| **mean ± std (1 run)** |  | **0.710 ± 0.000** |" in one
    with pytest.raises(ValueError, match="at least one run"):
        aggregate_runs([])


SETTINGS = {"robot": "acrobot", "protocol": "sim_2025", "checkpoint": "selected", "duration": 60.0,
            "selection_seeds": (0, 1), "held_out_seeds": (10, 11)}


def _hand_made_study(runs: list[RunResult]) -> SeedStudy:
    return SeedStudy(threshold=0.667, runs=runs, **SETTINGS)


def test_recorded_runs_read_back_as_the_study_wrote_them(tmp_path):
    runs = [
        _run("a", 0, (0.70, 0.72), [_row(2e6, 600, 0.5), _row(4e6, 1200, 0.68)], 4_000_000, 1200.5),
        _run("b", 1, (0.60, 0.62), [_row(2e6, 700, 0.5)], 2_000_000, None),
    ]
    path = tmp_path / "study.json"
    path.write_text(json.dumps(_hand_made_study(runs).to_dict()))
    recorded = read_recorded_runs(path, **SETTINGS)
    assert recorded == [replace(run, recorded_in=str(path)) for run in runs]
    # a run the earlier study had itself read from another file keeps that file
    again = tmp_path / "again.json"
    again.write_text(json.dumps(_hand_made_study(recorded).to_dict()))
    assert [run.recorded_in for run in read_recorded_runs(again, **SETTINGS)] == [str(path)] * 2
    # the table marks them and the caption names the file
    study = _hand_made_study(recorded)
    markdown = study.markdown()
    assert "| a † | 0 | 0.710 ± 0.010 |" in markdown and "| **worst**: b † | 1 |" in markdown
    assert f"†: as recorded in {path}, not scored again." in markdown
    assert "†" not in _hand_made_study(runs).markdown()


@pytest.mark.parametrize(
    "change, message",
    [
        ({"duration": 10.0}, r"has duration=60.0, this study has duration=10.0: the runs of a study must be scored"),
        ({"held_out_seeds": (10, 12)}, r"has held_out_seeds=\[10, 11\], this study has held_out_seeds=\[10, 12\]"),
        ({"checkpoint": "best.pt"}, r"has checkpoint='selected', this study has checkpoint='best.pt'"),
        ({"robot": "pendubot"}, r"has robot='acrobot', this study has robot='pendubot'"),
        ({"held_out_seeds": (1, 2), "selection_seeds": (0,)},
         r"recorded run a \(.*\) chose its checkpoints on eval.seeds \[0, 1, 2\], which include the held-out seeds"),
    ],
)
def test_recorded_runs_must_be_scored_as_this_study(tmp_path, change, message):
    path = tmp_path / "study.json"
    summary = _hand_made_study([_run("a", 0, (0.7, 0.7), [_row(2e6, 600, 0.5)], 2_000_000, 600)]).to_dict()
    if "held_out_seeds" in change and "selection_seeds" in change:  # the earlier study was made with these sets
        summary.update(selection_seeds=[0], held_out_seeds=[1, 2])
    path.write_text(json.dumps(summary))
    with pytest.raises(ValueError, match=message):
        read_recorded_runs(path, **{**SETTINGS, **change})


def test_a_recorded_study_that_is_no_study_is_refused(tmp_path):
    with pytest.raises(ValueError, match=r"recorded study '.*missing.json' is not a file"):
        read_recorded_runs(tmp_path / "missing.json", **SETTINGS)
    (tmp_path / "text.json").write_text("not json")
    with pytest.raises(ValueError, match=r"text.json is not JSON"):
        read_recorded_runs(tmp_path / "text.json", **SETTINGS)
    (tmp_path / "selection.json").write_text(json.dumps({"checkpoints": [], "chosen": {}}))
    with pytest.raises(ValueError, match=r"selection.json is not a seed study's JSON \(it needs \['robot'"):
        read_recorded_runs(tmp_path / "selection.json", **SETTINGS)
    summary = _hand_made_study([_run("a", 0, (0.7, 0.7), [_row(2e6, 600, 0.5)], 2_000_000, 600)]).to_dict()
    del summary["runs"][0]["curve"]
    (tmp_path / "no_curve.json").write_text(json.dumps(summary))
    with pytest.raises(ValueError, match=r"no_curve.json: run 0 is incomplete or malformed \(KeyError\('curve'\)\)"):
        read_recorded_runs(tmp_path / "no_curve.json", **SETTINGS)


# ----------------------------------------------------------------------------------------------- the recipe
TINY_REALAI = [o for o in TINY if not o.startswith(("eval.kind=", "eval.mean_reward_steps="))] + [
    "eval.kind=realai",
    "eval.seeds=[0]",
    "eval.duration=1.0",
]


@pytest.fixture(scope="module")
def tiny_runs(tmp_path_factory):
    """Two tiny pendubot runs (training seeds 0 and 1), each with two realai evaluations of 1 s on seed 0."""
    root = tmp_path_factory.mktemp("seed_study")
    for seed in (0, 1):
        train(compose_config([*TINY_REALAI, f"seed={seed}"]), run_dir=root / f"tiny_seed{seed}")
    return root


def _run_recipe(overrides: list[str]) -> int:
    return run_hydra_recipe("seed_study", overrides)


def _study_overrides(root: Path, output: Path) -> list[str]:
    return ["robot=pendubot", f"runs=[{root}/tiny_seed*]", "selection_seeds=[0]", "held_out_seeds=[10]",
            "duration=1.0", "threshold=0.0", f"output={output}", "progress=false"]


def test_recipe_end_to_end_on_two_tiny_runs(tiny_runs, tmp_path, capsys, monkeypatch):
    calls = []

    def spy(policy, robot, seeds, **options):
        calls.append((policy["robot"], tuple(seeds), options["protocol"], options["duration"]))
        return evaluate(policy, robot, seeds, **options)

    monkeypatch.setattr(scores_module, "evaluate", spy)
    output = tmp_path / "study" / "pendubot.json"
    assert _run_recipe(_study_overrides(tiny_runs, output)) == 0
    # one batched evaluation per run and seed set
    assert calls == [("pendubot", seeds, "sim_2025", 1.0) for _ in range(2) for seeds in ((0,), (10,))]
    study = json.loads(output.read_text())
    assert (study["robot"], study["protocol"], study["threshold"]) == ("pendubot", "sim_2025", 0.0)
    assert (study["selection_seeds"], study["held_out_seeds"], study["std_ddof"]) == ([0], [10], 0)
    assert [run["label"] for run in study["runs"]] == ["tiny_seed0", "tiny_seed1"]  # the glob, sorted
    assert [run["seed"] for run in study["runs"]] == [0, 1]  # from each checkpoint's config
    for run in study["runs"]:
        state = load_checkpoint(run["checkpoint"])
        rows = read_evaluation_log(run["run_dir"])
        assert run["final"]["frames"] == state["frames"] and run["final"]["wall_time_s"] == state["wall_time_s"]
        assert run["curve"] == rows and len(rows) == 2
        assert run["threshold"] == {"value": 0.0, "reached": True, "frames": 512, "score": rows[0]["score"],
                                    "wall_time_s": rows[0]["wall_time_s"]}
        # selection seed 0 for 1 s is how the run scored its own checkpoints: best.pt's training-time score again
        assert run["selection"]["scores"] == [pytest.approx(state["best_score"], abs=1e-12)]
        assert len(run["held_out"]["scores"]) == 1 and run["training_eval"]["seeds"] == [0]
    held_out = [run["held_out"]["mean"] for run in study["runs"]]
    assert study["aggregate"]["held_out"]["mean"] == pytest.approx(np.mean(held_out))
    assert study["aggregate"]["worst"]["held_out"] == min(held_out)
    table = output.with_suffix(".md").read_text()
    assert "| tiny_seed0 | 0 |" in table and "| tiny_seed1 | 1 |" in table and "**mean ± std (2 runs)**" in table
    assert "frames to 0.000" in table and "held out (seeds 10)" in table
    assert output.with_suffix(".png").stat().st_size > 1000
    printed = capsys.readouterr().out
    assert "tiny_seed0 (seed 0, best.pt at" in printed and "| **worst**:" in printed
    assert study["config"]["runs"] == [f"{tiny_runs}/tiny_seed*"]


@pytest.mark.parametrize(
    "change, message",
    [
        ({"runs": "[]"}, "runs must be a non-empty list"),
        ({"runs": "[{empty}]"}, "no evaluations.csv"),
        ({"runs": "[{root}/no_such_seed*]"}, "matches no directory"),
        ({"runs": "[{root}/tiny_seed0,{root}/tiny_seed0]"}, "given once"),
        ({"checkpoint": "kept/x.pt"}, r"no checkpoint checkpoints/kept/x.pt; it has \['best.pt', 'last.pt'\]"),
        ({"held_out_seeds": "[0,10]"}, r"share the seeds \[0\]"),
        ({"held_out_seeds": "[0]", "selection_seeds": "[1]"}, r"eval.seeds \[0\], which include the held-out seeds"),
        ({"protocol": "sim_1999"}, r"unknown evaluation protocol 'sim_1999'; allowed: \['hardware_2025', 'sim_2025'\]"),
        ({"protocol": "hardware_2025"}, "evaluated under eval.protocol='sim_2025' during training"),
        ({"robot": "acrobot"}, "holds a pendubot policy, the study's robot is 'acrobot'"),
        ({"threshold": "1.5"}, r"threshold must be a RealAI score in \[0, 1\], got 1.5"),
    ],
)
def test_bad_input_exits_2_before_anything_is_evaluated(tiny_runs, tmp_path, capsys, monkeypatch, change, message):
    monkeypatch.setattr(scores_module, "evaluate", lambda *a, **k: pytest.fail("evaluated despite bad input"))
    (tmp_path / "empty").mkdir()
    overrides = dict(item.split("=", 1) for item in _study_overrides(tiny_runs, tmp_path / "out.json"))
    overrides.update({key: value.format(root=tiny_runs, empty=tmp_path / "empty") for key, value in change.items()})
    assert _run_recipe([f"{key}={value}" for key, value in overrides.items()]) == 2
    assert re.search(message, capsys.readouterr().err)
    assert not (tmp_path / "out.json").exists()


def test_runs_are_required(capsys):
    assert _run_recipe([]) == 2
    assert "runs is required" in capsys.readouterr().err


def test_a_recorded_study_joins_a_new_one_as_it_was_scored(tiny_runs, tmp_path, monkeypatch):
    calls = []

    def spy(policy, robot, seeds, **options):
        calls.append(tuple(seeds))
        return evaluate(policy, robot, seeds, **options)

    monkeypatch.setattr(scores_module, "evaluate", spy)
    both, first, joined = tmp_path / "both.json", tmp_path / "seed0.json", tmp_path / "joined.json"
    overrides = {item.split("=", 1)[0]: item for item in _study_overrides(tiny_runs, both)}
    assert _run_recipe(list(overrides.values())) == 0
    assert _run_recipe([*overrides.values(), f"runs=[{tiny_runs}/tiny_seed0]", f"output={first}"]) == 0
    calls.clear()
    assert _run_recipe([*overrides.values(), f"runs=[{tiny_runs}/tiny_seed1]", f"recorded=[{first}]",
                        f"output={joined}"]) == 0
    assert calls == [(0,), (10,)]  # only the new run is scored
    expected, study = json.loads(both.read_text()), json.loads(joined.read_text())
    assert [run["recorded_in"] for run in study["runs"]] == [str(first), None]

    def without_source(runs):
        return [{key: value for key, value in run.items() if key != "recorded_in"} for run in runs]

    assert without_source(study["runs"]) == without_source(expected["runs"])  # scores, facts and curves as scored
    assert study["aggregate"] == expected["aggregate"]
    assert "| tiny_seed0 † | 0 |" in joined.with_suffix(".md").read_text()
    # a study of recorded runs alone scores nothing
    calls.clear()
    only = [o for key, o in overrides.items() if key != "runs"]
    assert _run_recipe([*only, f"recorded=[{joined}]", f"output={tmp_path / 'only.json'}"]) == 0
    assert calls == [] and json.loads((tmp_path / "only.json").read_text())["aggregate"] == expected["aggregate"]


def test_the_documented_acrobot_study_reads_back_with_the_recipe_defaults(tmp_path, monkeypatch):
    """docs/training.md tells users to join docs/figures/seed_study_acrobot.json with recorded=: it must read back."""
    study_json = Path(__file__).resolve().parents[1] / "docs" / "figures" / "seed_study_acrobot.json"
    monkeypatch.setattr(scores_module, "evaluate", lambda *a, **k: pytest.fail("a recorded run was scored again"))
    output = tmp_path / "acrobot.json"
    assert _run_recipe(["robot=acrobot", "checkpoint=selected", f"recorded=[{study_json}]", f"output={output}",
                        "progress=false"]) == 0
    recorded, study = json.loads(study_json.read_text()), json.loads(output.read_text())
    for run, recorded_run in zip(study["runs"], recorded["runs"], strict=True):
        # the same scores; written before forced resets were counted, they read as not counted
        assert run["held_out"] == {**recorded_run["held_out"], "forced_resets": None}
    assert all(run["recorded_in"] == str(study_json) for run in study["runs"])


@pytest.mark.parametrize(
    "change, message",
    [
        ({"runs": "[{root}/tiny_seed0]"}, r"each run must count once, got \['.*tiny_seed0'\] more than once"),
        ({"duration": "2.0"}, r"has duration=1.0, this study has duration=2.0"),
        ({"recorded": "[{root}/no_such.json]"}, r"recorded study '.*no_such.json' is not a file"),
    ],
)
def test_bad_recorded_studies_exit_2_before_anything_is_evaluated(tiny_runs, tmp_path, capsys, monkeypatch, change,
                                                                   message):
    recorded = tmp_path / "seed0.json"
    overrides = dict(item.split("=", 1) for item in _study_overrides(tiny_runs, recorded))
    first = {**overrides, "runs": f"[{tiny_runs}/tiny_seed0]"}
    assert _run_recipe([f"{key}={value}" for key, value in first.items()]) == 0
    monkeypatch.setattr(scores_module, "evaluate", lambda *a, **k: pytest.fail("evaluated despite bad input"))
    overrides.update({"output": str(tmp_path / "out.json"), "recorded": f"[{recorded}]"})
    overrides.update({key: value.format(root=tiny_runs) for key, value in change.items()})
    assert _run_recipe([f"{key}={value}" for key, value in overrides.items()]) == 2
    assert re.search(message, capsys.readouterr().err)
    assert not (tmp_path / "out.json").exists()
