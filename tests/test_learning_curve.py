"""The evaluation log (``evaluations.csv``), ``plots.plot_learning_curve`` and ``recipes/plot_learning_curve.py``.

(That the training recipe writes the log is tested in ``test_train.py``.)
"""

from __future__ import annotations

import importlib.util
import math
import re
import sys
from pathlib import Path

import pytest

from areapo_torchrl.evaluation.evaluation_log import (
    EVALUATIONS_CSV,
    EvaluationLog,
    evaluation_history,
    read_evaluation_log,
    run_dir_of_checkpoint,
)
from areapo_torchrl.evaluation.plots import plot_learning_curve

PROJECT_ROOT = Path(__file__).resolve().parents[1]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def cli():
    """``recipes/plot_learning_curve.py`` imported as a module (it is a script, not part of the package)."""
    path = PROJECT_ROOT / "recipes" / "plot_learning_curve.py"
    spec = importlib.util.spec_from_file_location("areapo_plot_learning_curve", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def _write_run(run_dir: Path, scores: list[float]) -> Path:
    """A run dir with an evaluations.csv of ``scores`` at 1M, 2M, ... frames (as the recipe writes it)."""
    run_dir.mkdir(parents=True)
    log = EvaluationLog(run_dir / EVALUATIONS_CSV)
    for k, score in enumerate(scores, start=1):
        log.write(
            frames=k * 1_000_000, iteration=k * 122, wall_time_s=60.0 * k, scores={"score": score, "uptime": 60 * score}
        )
    return run_dir


def _is_png(path: Path) -> bool:
    return path.is_file() and path.stat().st_size > 1000 and path.read_bytes()[:8] == PNG_MAGIC


# ----------------------------------------------------------------------------------------------- the log
def test_log_writes_the_header_once_and_appends_rows(tmp_path):
    run = _write_run(tmp_path / "run", [0.1, 0.3])
    # a second writer on the same file (a restart into the same dir) appends without a second header
    second = EvaluationLog(run / EVALUATIONS_CSV)
    second.write(frames=3_000_000, iteration=366, wall_time_s=180.5, scores={"score": 0.7, "uptime": 42.0})
    lines = (run / EVALUATIONS_CSV).read_text().splitlines()
    assert lines[0] == "frames,iteration,wall_time_s,score,uptime" and len(lines) == 4
    rows = read_evaluation_log(run)
    assert [r["frames"] for r in rows] == [1e6, 2e6, 3e6]
    assert rows[-1] == {"frames": 3e6, "iteration": 366, "wall_time_s": 180.5, "score": 0.7, "uptime": 42.0}


def test_log_refuses_other_columns_than_its_first_row(tmp_path):
    run = _write_run(tmp_path / "run", [0.1])
    with pytest.raises(ValueError, match=r"columns \['frames', 'iteration', 'wall_time_s', 'score'\] differ"):
        EvaluationLog(run / EVALUATIONS_CSV).write(frames=1, iteration=1, wall_time_s=1.0, scores={"score": 0.2})
    with pytest.raises(ValueError, match=r"run columns.*\['frames'\]"):
        EvaluationLog(tmp_path / "other.csv").write(frames=1, iteration=1, wall_time_s=1.0, scores={"frames": 2})


def test_a_log_gains_new_columns_once_and_keeps_its_rows(tmp_path):
    run = _write_run(tmp_path / "run", [0.1, 0.3])
    before = (run / EVALUATIONS_CSV).read_text()
    log = EvaluationLog(run / EVALUATIONS_CSV)  # a resumed run whose evaluator returns one metric more
    log.write(frames=3_000_000, iteration=366, wall_time_s=180.0, scores={"score": 0.5, "uptime": 30.0, "forced": 2})
    log.write(frames=4_000_000, iteration=488, wall_time_s=240.0, scores={"score": 0.6, "uptime": 36.0, "forced": 0})
    lines = (run / EVALUATIONS_CSV).read_text().splitlines()
    assert lines[0] == "frames,iteration,wall_time_s,score,uptime,forced" and len(lines) == 5
    assert lines[1:3] == [line + ",nan" for line in before.splitlines()[1:]]
    rows = read_evaluation_log(run)
    assert [r["score"] for r in rows] == [0.1, 0.3, 0.5, 0.6] and math.isnan(rows[0]["forced"])
    assert [r["forced"] for r in rows[2:]] == [2.0, 0.0]
    assert not list(run.glob(".*staging"))
    # a metric dropped (not only added) is still refused, and the log is left as it was
    with pytest.raises(ValueError, match=r"columns .*differ from the log's"):
        EvaluationLog(run / EVALUATIONS_CSV).write(frames=5, iteration=1, wall_time_s=1.0, scores={"forced": 1})
    assert len((run / EVALUATIONS_CSV).read_text().splitlines()) == 5


def test_the_history_a_resumed_run_continues_is_the_lineage_up_to_its_checkpoint():
    def row(frames, score):
        return {"frames": frames, "iteration": frames // 10, "wall_time_s": frames / 100, "score": score}

    # evaluated to 40, resumed from 20 (the rows at 30 and 40 are an abandoned branch), then on to 50
    rows = [row(10, 0.1), row(20, 0.2), row(30, 0.3), row(40, 0.4), row(30, 0.35), row(40, 0.45), row(50, 0.5)]
    assert evaluation_history(rows, 40) == [row(10, 0.1), row(20, 0.2), row(30, 0.35), row(40, 0.45)]
    assert evaluation_history(rows, 35) == [row(10, 0.1), row(20, 0.2), row(30, 0.35)]
    assert evaluation_history(rows, 5) == []


def test_a_new_log_inherits_rows_once_atomically(tmp_path):
    source = _write_run(tmp_path / "source", [0.1, 0.3, 0.5])
    rows = read_evaluation_log(source)[:2]
    log = EvaluationLog(tmp_path / "new" / EVALUATIONS_CSV)
    (tmp_path / "new").mkdir()
    assert log.inherit(rows) is True
    assert (tmp_path / "new" / EVALUATIONS_CSV).read_text().splitlines() == (
        (source / EVALUATIONS_CSV).read_text().splitlines()[:3]
    )  # frames and iteration stay integers, the floats round-trip
    log.write(frames=3_000_000, iteration=366, wall_time_s=180.5, scores={"score": 0.7, "uptime": 42.0})
    assert [r["score"] for r in read_evaluation_log(tmp_path / "new")] == [0.1, 0.3, 0.7]
    assert EvaluationLog(tmp_path / "new" / EVALUATIONS_CSV).inherit(rows) is False  # it has rows: left as it is
    assert len(read_evaluation_log(tmp_path / "new")) == 3 and not list((tmp_path / "new").glob(".*staging"))
    assert EvaluationLog(tmp_path / "empty.csv").inherit([]) is False and not (tmp_path / "empty.csv").exists()
    with pytest.raises(ValueError, match=r"inherited rows must share one set of columns"):
        EvaluationLog(tmp_path / "mixed.csv").inherit([rows[0], {**rows[1], "extra": 1.0}])


def test_the_run_dir_of_a_checkpoint_is_the_nearest_one_with_a_log(tmp_path):
    run = _write_run(tmp_path / "run", [0.1])
    (run / "checkpoints" / "kept").mkdir(parents=True)
    assert run_dir_of_checkpoint(run / "checkpoints" / "last.pt") == run.resolve()
    assert run_dir_of_checkpoint(run / "checkpoints" / "kept" / "2000000.pt") == run.resolve()
    assert run_dir_of_checkpoint(tmp_path / "elsewhere" / "policy.pt") is None


def test_reading_a_bad_log_names_the_file(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"no evaluation log at .*nowhere \(neither a csv nor a run dir"):
        read_evaluation_log(tmp_path / "nowhere")
    (tmp_path / "bad.csv").write_text("frames,score\n100,abc\n")
    with pytest.raises(ValueError, match=r"bad\.csv, line 2: expected one number per column"):
        read_evaluation_log(tmp_path / "bad.csv")
    (tmp_path / "empty.csv").write_text("frames,score\n")
    with pytest.raises(ValueError, match=r"empty\.csv holds no evaluations"):
        read_evaluation_log(tmp_path / "empty.csv")


# ----------------------------------------------------------------------------------------------- the figure
def test_plot_learning_curve_draws_two_runs_with_reference_lines(tmp_path):
    a = _write_run(tmp_path / "a", [0.1, 0.4, 0.6])
    b = _write_run(tmp_path / "b", [0.05, 0.2])
    output = plot_learning_curve(
        {"seed 0": a / EVALUATIONS_CSV, "seed 1": b},  # a csv and a run dir
        tmp_path / "curve.png",
        title="pendubot",
        reference_lines={"released v3": 0.763, "report": 0.752},
    )
    assert output == tmp_path / "curve.png" and _is_png(output)
    rows = [{"frames": 1e6, "score": 0.3}, {"frames": 2e6, "score": 0.5}]  # rows instead of a file
    assert _is_png(plot_learning_curve({"rows": rows}, tmp_path / "rows.png"))


def test_the_frames_axis_starts_at_zero_unless_asked_not_to(tmp_path, monkeypatch):
    from areapo_torchrl.evaluation import plots

    limits = []
    save = plots._save_with_legend

    def spy(figure, ax, output, *args, **kwargs):
        limits.append(ax.get_xlim())
        return save(figure, ax, output, *args, **kwargs)

    monkeypatch.setattr(plots, "_save_with_legend", spy)
    late = {"late": [{"frames": 50e6, "score": 0.70}, {"frames": 60e6, "score": 0.71}]}
    plot_learning_curve(late, tmp_path / "whole.png")
    plot_learning_curve(late, tmp_path / "part.png", from_zero=False)
    assert limits[0][0] == 0 and 49e6 < limits[1][0] < 50e6 and limits[1][1] > 60e6


def test_plot_learning_curve_rejects_a_csv_without_scores(tmp_path):
    (tmp_path / "no_score.csv").write_text("frames,iteration,mean_reward\n1000,1,-0.5\n")
    with pytest.raises(ValueError, match=r"no_score\.csv lacks the column\(s\) \['score'\]"):
        plot_learning_curve({"a": tmp_path / "no_score.csv"}, tmp_path / "curve.png")
    with pytest.raises(ValueError, match=r"learning curve 'rows': row 0 lacks \['score'\]"):
        plot_learning_curve({"rows": [{"frames": 1.0}]}, tmp_path / "curve.png")
    with pytest.raises(ValueError, match=r"reference line 'x' must be a finite number, got 'x'"):
        plot_learning_curve({"a": [{"frames": 1.0, "score": 0.1}]}, tmp_path / "curve.png", reference_lines={"x": "x"})
    assert not (tmp_path / "curve.png").exists()


# ----------------------------------------------------------------------------------------------- the CLI
def test_cli_writes_the_figure(cli, tmp_path, capsys):
    a = _write_run(tmp_path / "run_a", [0.1, 0.4])
    b = _write_run(tmp_path / "run_b", [0.2, 0.3])
    output = tmp_path / "curve.png"
    argv = [str(a), str(b / EVALUATIONS_CSV), "--reference", "released v3=0.763", "--output", str(output)]
    assert cli.main(argv) == 0
    assert _is_png(output) and capsys.readouterr().out.strip() == str(output)
    assert [cli.default_label(str(a)), cli.default_label(str(b / EVALUATIONS_CSV))] == ["run_a", "run_b"]
    assert cli.parse_reference("a=b=0.5") == ("a=b", 0.5)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["{tmp}/missing_run"], r"plot_learning_curve.py: error: no evaluation log at .*missing_run"),
        (["{tmp}/no_score.csv"], r"lacks the column\(s\) \['score'\]"),
        (["{tmp}/no_score.csv", "--labels", "a", "b"], r"2 labels"),
        (["{tmp}/no_score.csv", "--reference", "v3"], r"expected NAME=VALUE"),
    ],
)
def test_cli_exits_2_on_bad_input(cli, tmp_path, capsys, argv, message):
    (tmp_path / "no_score.csv").write_text("frames,iteration\n1000,1\n")
    with pytest.raises(SystemExit) as exit_info:
        cli.main([arg.format(tmp=tmp_path) for arg in argv] + ["--output", str(tmp_path / "curve.png")])
    assert exit_info.value.code == 2
    assert re.search(message, capsys.readouterr().err)
    assert not (tmp_path / "curve.png").exists()
