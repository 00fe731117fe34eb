"""Choosing a run's checkpoint on selection seeds (areapo_torchrl.evaluation.checkpoint_selection,
recipes/select_checkpoint.py): the candidates and the choice on hand-made files, one tiny training run end to end
(scores equal to direct evaluations, reuse of unchanged checkpoints, an interrupted selection), and bad input."""

from __future__ import annotations

import json
import os
import re
import shutil
from pathlib import Path

import pytest
import shipped_forced_reset
from hydra_recipe import run_hydra_recipe
from test_seed_study import TINY_REALAI
from test_train import compose_config

from areapo_torchrl.checkpoint import load_checkpoint
from areapo_torchrl.evaluation import evaluate, load_controller
from areapo_torchrl.evaluation import seed_scores as scores_module
from areapo_torchrl.evaluation.checkpoint_selection import (
    CheckpointScores,
    CheckpointSelection,
    KeptCheckpoint,
    choose,
    kept_checkpoints,
)
from areapo_torchrl.evaluation.seed_scores import SeedScores, score_on_seeds
from areapo_torchrl.training.loop import train


# ----------------------------------------------------------------------------------------------- pure part
def _kept_dir(tmp_path: Path, names: list[str]) -> Path:
    kept = tmp_path / "run" / "checkpoints" / "kept"
    kept.mkdir(parents=True)
    for name in names:
        (kept / name).write_bytes(b"x")
    return tmp_path / "run"


def test_kept_checkpoints_are_the_numbered_files_in_the_range_in_order_of_frames(tmp_path):
    run = _kept_dir(tmp_path, ["4000.pt", "12000.pt", "800.pt", "best.pt", "notes.txt", ".9000.pt.tmp"])
    assert [c.frames for c in kept_checkpoints(run)] == [800, 4000, 12000]
    assert [c.frames for c in kept_checkpoints(run, min_frames=4000)] == [4000, 12000]
    assert [c.frames for c in kept_checkpoints(run, max_frames=4000)] == [800, 4000]
    first = kept_checkpoints(run)[0]
    assert first.path == (run / "checkpoints" / "kept" / "800.pt").resolve() and first.size == 1
    with pytest.raises(ValueError, match=r"no kept checkpoint with 5000 <= frames <= 6000; it has frames \[800, "):
        kept_checkpoints(run, 5000, 6000)
    with pytest.raises(ValueError, match=r"min_frames \(7\) must be <= max_frames \(6\)"):
        kept_checkpoints(run, 7, 6)
    with pytest.raises(ValueError, match=r"min_frames must be a number of frames >= 0.*got -1"):
        kept_checkpoints(run, -1)
    with pytest.raises(ValueError, match=r"no kept checkpoints in .*checkpoint.keep=true"):
        kept_checkpoints(tmp_path)


def _scored(frames: int, *scores: float) -> CheckpointScores:
    return CheckpointScores(KeptCheckpoint(frames, Path(f"/r/{frames}.pt"), 1, 0), SeedScores((0, 1), scores))


def test_choose_takes_the_best_mean_and_on_a_tie_the_fewest_frames():
    rows = [_scored(2, 0.5, 0.7), _scored(4, 0.7, 0.7), _scored(6, 0.6, 0.8), _scored(8, 0.69, 0.69)]
    assert choose(rows) == 1  # 0.7 at 4 and at 6: the earlier
    assert choose(rows[2:]) == 0
    with pytest.raises(ValueError, match="at least one scored checkpoint"):
        choose([])


# ----------------------------------------------------------------------------------------------- the recipe
@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """A tiny pendubot run keeping a checkpoint every 256 frames (4 of them), evaluated for 1 s on seed 0."""
    run_dir = tmp_path_factory.mktemp("selection") / "tiny"
    train(compose_config([*TINY_REALAI, "checkpoint.keep=true", "checkpoint.interval_frames=256"]), run_dir=run_dir)
    return run_dir


def _spy(monkeypatch, calls: list, interrupt_at: int | None = None) -> list:
    """Records the seeds of every evaluation the selection runs in ``calls``; the ``interrupt_at``-th raises
    KeyboardInterrupt (Ctrl-C)."""

    def spy(policy, robot, seeds, **options):
        calls.append(tuple(seeds))
        if len(calls) == interrupt_at:
            raise KeyboardInterrupt
        return evaluate(policy, robot, seeds, **options)

    monkeypatch.setattr(scores_module, "evaluate", spy)
    return calls


@pytest.fixture
def evaluations(monkeypatch):
    return _spy(monkeypatch, [])


def _overrides(run: Path, output: Path, *more: str) -> list[str]:
    return [f"run={run}", "selection_seeds=[0,1]", "held_out_seeds=[10]", "duration=1.0", f"output={output}",
            "progress=false", *more]


def test_recipe_scores_every_kept_checkpoint_chooses_the_best_and_reports_it_held_out(tiny_run, tmp_path, evaluations,
                                                                                     capsys):
    output = tmp_path / "sel" / "tiny.json"
    assert run_hydra_recipe("select_checkpoint", _overrides(tiny_run, output)) == 0
    result = json.loads(output.read_text())
    kept = sorted((tiny_run / "checkpoints" / "kept").glob("*.pt"), key=lambda p: int(p.stem))
    assert [row["frames"] for row in result["checkpoints"]] == [int(p.stem) for p in kept] and len(kept) == 4
    assert (result["robot"], result["protocol"], result["selection_seeds"]) == ("pendubot", "sim_2025", [0, 1])
    assert evaluations == [(0, 1)] * 4 + [(10,)]
    # each row is the checkpoint's own evaluation; the chosen one has the best mean; its held-out score is measured
    for row, path in zip(result["checkpoints"], kept):
        direct = evaluate(load_checkpoint(path)["policy"], "pendubot", [0, 1], duration=1.0)
        assert row["scores"] == [float(s) for s in direct.score] and row["path"] == str(path.resolve())
        assert row["forced_resets"] == {"position": 0, "velocity": 0}  # sim_2025 has no state limits
    means = [row["mean"] for row in result["checkpoints"]]
    assert result["chosen"]["mean"] == max(means) and result["chosen"]["frames"] == result["checkpoints"][
        means.index(max(means))]["frames"]
    chosen_policy = load_checkpoint(result["chosen"]["path"])["policy"]
    held_out = evaluate(chosen_policy, "pendubot", [10], duration=1.0)
    assert result["held_out"]["scores"] == [float(s) for s in held_out.score]
    # the training-time evaluations (realai, same protocol) come along for the plot
    assert result["training_seeds"] == [0] and [r["frames"] for r in result["training_curve"]] == [512, 1024]
    out = capsys.readouterr().out
    assert "chosen: " in out and "held out (seeds 10, measured after the choice)" in out
    assert output.with_suffix(".md").read_text().count("**") == 2 and output.with_suffix(".png").stat().st_size > 0
    assert "| forced resets (position, velocity) |" in output.with_suffix(".md").read_text()
    # the same command again: every score, the held-out one too, is reused
    evaluations.clear()
    assert run_hydra_recipe("select_checkpoint", _overrides(tiny_run, output)) == 0
    assert evaluations == [] and json.loads(output.read_text())["held_out"] == result["held_out"]
    assert run_hydra_recipe("select_checkpoint", _overrides(tiny_run, output, "held_out_seeds=[11]")) == 0
    assert evaluations == [(11,)]


def test_a_second_selection_scores_only_new_or_changed_checkpoints(tiny_run, tmp_path, evaluations, capsys):
    output = tmp_path / "tiny.json"
    assert run_hydra_recipe("select_checkpoint", _overrides(tiny_run, output, "score_held_out=false")) == 0
    first = json.loads(output.read_text())
    assert evaluations == [(0, 1)] * 4
    evaluations.clear()
    assert run_hydra_recipe("select_checkpoint", _overrides(tiny_run, output, "score_held_out=false")) == 0
    assert evaluations == [] and "(reused)" in capsys.readouterr().out
    assert json.loads(output.read_text())["checkpoints"] == first["checkpoints"]
    # a checkpoint file written again is scored again; other seeds invalidate every row
    changed = Path(first["checkpoints"][1]["path"])
    stat = changed.stat()
    os.utime(changed, ns=(stat.st_atime_ns, stat.st_mtime_ns + 1_000_000))
    assert run_hydra_recipe("select_checkpoint", _overrides(tiny_run, output, "score_held_out=false")) == 0
    assert evaluations == [(0, 1)]
    evaluations.clear()
    more = _overrides(tiny_run, output, "score_held_out=false")
    assert run_hydra_recipe("select_checkpoint", [*more, "selection_seeds=[0]"]) == 0
    assert evaluations == [(0,)] * 4


def test_an_interrupted_selection_keeps_what_it_scored(tiny_run, tmp_path, monkeypatch):
    output = tmp_path / "tiny.json"
    _spy(monkeypatch, [], interrupt_at=3)
    with pytest.raises(KeyboardInterrupt):
        run_hydra_recipe("select_checkpoint", _overrides(tiny_run, output))
    assert len(json.loads(output.read_text())["checkpoints"]) == 2
    calls = _spy(monkeypatch, [])
    assert run_hydra_recipe("select_checkpoint", _overrides(tiny_run, output)) == 0
    assert calls == [(0, 1), (0, 1), (10,)]


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["held_out_seeds=[1,10]"], r"share the seeds \[1\].*never be chosen on"),
        (["robot=acrobot"], r"holds a pendubot policy, the selection's robot is 'acrobot'"),
        (["min_frames=600", "max_frames=500"], r"min_frames \(600\) must be <= max_frames \(500\)"),
        (["min_frames=100000"], r"no kept checkpoint with 100000 <= frames <= None; it has frames \[256, 512, 768, "),
        (["protocol=sim_2026"], r"unknown evaluation protocol 'sim_2026'; allowed: \['hardware_2025', 'sim_2025'\]"),
        (["duration=-1"], r"duration must be a number of seconds > 0"),
    ],
)
def test_bad_input_fails_before_anything_is_evaluated(tiny_run, tmp_path, evaluations, capsys, overrides, message):
    output = tmp_path / "tiny.json"
    assert run_hydra_recipe("select_checkpoint", [*_overrides(tiny_run, output), *overrides]) == 2
    assert evaluations == [] and not output.exists()
    assert re.search(message, capsys.readouterr().err)


def test_a_run_without_kept_checkpoints_or_a_foreign_output_is_refused(tiny_run, tmp_path, capsys):
    plain = tmp_path / "plain"
    (plain / "checkpoints").mkdir(parents=True)
    assert run_hydra_recipe("select_checkpoint", _overrides(plain, tmp_path / "a.json")) == 2
    assert "checkpoint.keep=true" in capsys.readouterr().err
    foreign = tmp_path / "foreign.json"
    foreign.write_text("not json")
    assert run_hydra_recipe("select_checkpoint", _overrides(tiny_run, foreign)) == 2
    assert "is not JSON" in capsys.readouterr().err and foreign.read_text() == "not json"
    assert run_hydra_recipe("select_checkpoint", [f"output={foreign}"]) == 2
    assert "run is required" in capsys.readouterr().err


# ----------------------------------------------------------------------------------------------- into the seed study
def _study(run: Path, output: Path, *more: str) -> list[str]:
    return ["robot=pendubot", f"runs=[{run}]", "checkpoint=selected", "selection_seeds=[0,1]", "held_out_seeds=[10]",
            "duration=1.0", "threshold=0.0", f"output={output}", "progress=false", *more]


def test_the_seed_study_scores_each_runs_selected_checkpoint(tiny_run, tmp_path, evaluations, capsys):
    run = tmp_path / "tiny"
    shutil.copytree(tiny_run, run)  # the selection is written into the run dir, as by default
    output = tmp_path / "study.json"
    assert run_hydra_recipe("seed_study", _study(run, output)) == 2
    assert re.search(r"no checkpoint selection checkpoint_selection_sim_2025.json; choose it with: python "
                     r"recipes/select_checkpoint.py run=.*tiny protocol=sim_2025", capsys.readouterr().err)
    selection_overrides = [o for o in _overrides(run, tmp_path) if not o.startswith("output=")]
    assert run_hydra_recipe("select_checkpoint", selection_overrides) == 0
    selection = json.loads((run / "checkpoint_selection_sim_2025.json").read_text())
    evaluations.clear()

    # the study takes the chosen checkpoint and, on the same seeds, the scores the selection recorded
    assert run_hydra_recipe("seed_study", _study(run, output)) == 0
    assert evaluations == []
    study = json.loads(output.read_text())
    (row,) = study["runs"]
    chosen = selection["chosen"]
    assert row["checkpoint"] == chosen["path"] and row["final"]["frames"] == chosen["frames"]
    assert row["selection_file"] == str(run / "checkpoint_selection_sim_2025.json")
    assert row["selection"]["scores"] == chosen["scores"] and row["held_out"] == selection["held_out"]
    assert f"tiny (seed 0, kept/{chosen['frames']}.pt at" in capsys.readouterr().out
    caption = output.with_suffix(".md").read_text()
    assert "checkpoint selected (each run's kept checkpoint chosen on seeds 0–1" in caption
    # other held-out seeds are scored; reuse=false scores both sets again, to the same numbers
    assert run_hydra_recipe("seed_study", _study(run, output, "held_out_seeds=[11]")) == 0
    assert evaluations == [(11,)]
    evaluations.clear()
    assert run_hydra_recipe("seed_study", _study(run, output, "reuse=false")) == 0
    assert evaluations == [(0, 1), (10,)]
    rescored = json.loads(output.read_text())["runs"][0]
    assert rescored["selection"] == row["selection"] and rescored["held_out"] == row["held_out"]
    evaluations.clear()

    # a choice made on a held-out seed, under another duration, or of a checkpoint written since is refused
    refused = [
        (["selection_seeds=[0]", "held_out_seeds=[1]"], r"chose on seeds \[0, 1\], which include the held-out seeds "
                                                         r"\[1\]"),
        (["duration=2.0"], r"was made with duration=1.0, not 2.0"),
    ]
    for more, message in refused:
        assert run_hydra_recipe("seed_study", _study(run, output, *more)) == 2
        assert re.search(message, capsys.readouterr().err)
    chosen_file = Path(chosen["path"])
    stat = chosen_file.stat()
    os.utime(chosen_file, ns=(stat.st_atime_ns, stat.st_mtime_ns + 1_000_000))
    assert run_hydra_recipe("seed_study", _study(run, output)) == 2
    assert "which was written again since" in capsys.readouterr().err
    assert evaluations == []


def test_the_evaluation_backend_reaches_every_evaluation(tiny_run, tmp_path, monkeypatch):
    """backend=ray and ray.* go to each evaluation of the selection and of the seed study (tests/test_distributed.py
    runs them on Ray)."""
    seen = []

    def spy(policy, robot, seeds, *, backend, backend_options, **options):
        seen.append((backend, backend_options))
        return evaluate(policy, robot, seeds, **options)

    monkeypatch.setattr(scores_module, "evaluate", spy)
    ray = ["backend=ray", "ray.shards=2", "ray.init_config.address=local"]
    options = {"shards": 2, "num_cpus_per_shard": 1.0, "ray_init_config": {"address": "local", "num_cpus": None}}
    assert run_hydra_recipe("select_checkpoint", [*_overrides(tiny_run, tmp_path / "sel.json"), *ray]) == 0
    assert seen == [("ray", options)] * 5  # 4 checkpoints, then the chosen one held out
    seen.clear()
    study = [o for o in _study(tiny_run, tmp_path / "study.json") if o != "checkpoint=selected"]
    assert run_hydra_recipe("seed_study", [*study, *ray]) == 0
    assert seen == [("ray", options)] * 2
    seen.clear()
    assert run_hydra_recipe("seed_study", study) == 0
    assert seen == [("local", None)] * 2


def test_scores_on_seeds_count_the_forced_resets_and_older_files_read_as_not_counted():
    """The shipped acrobot passes the position limit once (``shipped_forced_reset``: the seed and when)."""
    policy = load_controller("pretrained:acrobot-hardware", "acrobot").to_bundle()
    seeds, duration = [shipped_forced_reset.SEED], shipped_forced_reset.DURATION
    scores = score_on_seeds(policy, "acrobot", seeds, "hardware_2025", duration=duration)
    assert scores.forced_resets == (1, 0)
    assert SeedScores.from_dict(scores.to_dict()) == scores
    old = {k: v for k, v in scores.to_dict().items() if k != "forced_resets"}  # a selection file from before
    assert SeedScores.from_dict(old).forced_resets is None
    rows = [CheckpointScores(KeptCheckpoint(f, Path(f"/r/{f}.pt"), 1, 0), s) for f, s in ((1, scores), (2, old))]
    rows[1] = CheckpointScores(rows[1].checkpoint, SeedScores.from_dict(old))
    selection = CheckpointSelection("/r", "acrobot", "hardware_2025", duration, tuple(seeds), (10,), rows, 0, None, [])
    assert selection.markdown().splitlines()[4:6] == [
        f"| 0.00M | **{scores.mean:.3f} ± 0.000** | 0 | 1, 0 |",
        f"| 0.00M | {scores.mean:.3f} ± 0.000 | 0 | – |",
    ]
