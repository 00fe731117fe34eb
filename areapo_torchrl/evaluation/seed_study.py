"""Reliability across training seeds: the runs of one recipe trained with several seeds, as one table and one plot
(docs/training.md#reliability-across-training-seeds).

:func:`seed_study` takes one run dir per training seed (``recipes/train.py`` wrote them). For each run it reads
``evaluations.csv`` (the training-time evaluations) and the chosen checkpoint: ``checkpoints/best.pt`` by default,
which the run chose on its own training-time evaluations, or (``checkpoint="selected"``) the kept checkpoint that
``recipes/select_checkpoint.py`` chose on the selection seeds (:func:`.checkpoint_selection.selected_checkpoint`;
its recorded scores are reused where the seeds match). It then scores the checkpoint's deterministic policy on
the **selection seeds** (default 0–9) and on the **held-out seeds** (default 10–19), one batched evaluation per seed
set. Everything is checked before the first evaluation runs. Held-out seeds must be disjoint from the selection seeds
and from the seeds the runs chose their checkpoints on (their ``eval.seeds``).

The numbers come from pure functions of the evaluation rows, each testable alone:

* :func:`evaluation_lineage`: the rows of a log that lead to its last row. A run resumed from an earlier checkpoint
  evaluates frames again that it had already passed; the rows of the abandoned branch are dropped.
* :func:`first_reaching`: the first evaluation whose score is ≥ the threshold, which gives the frames and the
  training wall-clock time to that level.
* :func:`run_summary`: one run's row: selection and held-out mean ± std over the seeds, frames and time to the
  threshold and to the final (chosen) checkpoint.
* :func:`aggregate_runs`: across runs, the mean ± std of the runs' held-out and selection means, the worst run
  (lowest held-out mean), and the mean ± std of the frames and times to the threshold and to the final checkpoint.
* :func:`markdown_table`: both as a markdown table for the README.

Runs studied earlier join a study from its JSON (``recorded=``, :func:`read_recorded_runs`): their scores, checkpoint
facts and learning curves as that study wrote them, not scored again, for run dirs that are gone or on another
machine. They must have been studied the same way (robot, protocol, trial duration, seed sets, checkpoint choice).

Every std is the population std (ddof 0), as in the rest of the project (``EvaluationResult.std_score``).
"""

from __future__ import annotations

import glob
import json
import numbers
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from areapo_torchrl.checkpoint import load_checkpoint
from areapo_torchrl.evaluation.checkpoint_selection import SelectedCheckpoint, selected_checkpoint
from areapo_torchrl.evaluation.evaluation_log import (
    CURVE_COLUMNS,
    EVALUATIONS_CSV,
    evaluation_lineage,
    read_evaluation_log,
)
from areapo_torchrl.evaluation.plots import plot_learning_curve
from areapo_torchrl.evaluation.protocol import get_protocol
from areapo_torchrl.evaluation.seed_scores import (
    STD_DDOF,
    SeedScores,
    check_duration,
    check_seed_sets,
    score_on_seeds,
    seed_range,
)
from areapo_torchrl.robots import check_robot

__all__ = [
    "SELECTED",
    "STD_DDOF",
    "RunResult",
    "SeedScores",
    "SeedStudy",
    "aggregate_runs",
    "check_duration",
    "check_seed_sets",
    "evaluation_lineage",
    "expand_run_dirs",
    "first_reaching",
    "markdown_table",
    "mean_std",
    "read_recorded_runs",
    "run_summary",
    "score_on_seeds",
    "seed_range",
    "seed_study",
]

#: ``checkpoint=`` value for each run's checkpoint chosen by ``recipes/select_checkpoint.py``
SELECTED = "selected"
#: marks, in the table, a run read from an earlier study's JSON rather than scored by this one
RECORDED_MARK = "†"


# ------------------------------------------------------------------------------------------------- pure part
def first_reaching(rows: Sequence[Mapping[str, float]], threshold: float) -> dict[str, float] | None:
    """The first row (in order) whose ``score`` is ≥ ``threshold``, or None if no row reaches it."""
    return next((dict(row) for row in rows if row["score"] >= threshold), None)


def mean_std(values: Sequence[float | None]) -> dict[str, float] | None:
    """``{"mean", "std", "n"}`` of the values that are not None (std with ddof :data:`STD_DDOF`); None if none are."""
    present = np.array([float(v) for v in values if v is not None], dtype=np.float64)
    if present.size == 0:
        return None
    return {"mean": float(present.mean()), "std": float(present.std(ddof=STD_DDOF)), "n": int(present.size)}


@dataclass(frozen=True)
class RunResult:
    """One training run of the study.

    Attributes:
        label: the run dir's name; ``run_dir`` its path, ``checkpoint`` the chosen checkpoint's path.
        seed: the training seed (the checkpoint config's ``seed``).
        frames, iteration, wall_time_s: the chosen checkpoint's (``wall_time_s`` None for checkpoints written
            before it was recorded); ``training_score``: its ``best_score``.
        curve: the lineage (:func:`evaluation_lineage`) of the run's ``evaluations.csv``.
        training_eval: how those evaluations ran (the run config's ``eval.protocol``, ``eval.seeds``,
            ``eval.duration``).
        selection, held_out: the checkpoint's scores on the two seed sets.
        selection_file: the checkpoint selection's JSON that chose the checkpoint (``checkpoint="selected"``), else
            None.
        recorded_in: the earlier study's JSON that this run was read from (:func:`read_recorded_runs`), else None
            (scored by this study).
    """

    label: str
    run_dir: str
    checkpoint: str
    seed: int | None
    frames: int
    iteration: int
    wall_time_s: float | None
    training_score: float | None
    curve: list[dict[str, float]]
    training_eval: dict[str, Any]
    selection: SeedScores
    held_out: SeedScores
    selection_file: str | None = None
    recorded_in: str | None = None


def run_summary(run: RunResult, threshold: float) -> dict[str, Any]:
    """One run's numbers: the seed sets' mean ± std, frames / wall time to ``threshold`` (first training-time
    evaluation reaching it; ``reached`` False and None values if none does) and to the final checkpoint."""
    crossing = first_reaching(run.curve, threshold)
    return {
        "label": run.label,
        "run_dir": run.run_dir,
        "checkpoint": run.checkpoint,
        "selection_file": run.selection_file,
        "recorded_in": run.recorded_in,
        "seed": run.seed,
        "selection": run.selection.to_dict(),
        "held_out": run.held_out.to_dict(),
        "threshold": {
            "value": threshold,
            "reached": crossing is not None,
            "frames": None if crossing is None else int(crossing["frames"]),
            "wall_time_s": None if crossing is None else float(crossing["wall_time_s"]),
            "score": None if crossing is None else float(crossing["score"]),
        },
        "final": {
            "frames": run.frames,
            "iteration": run.iteration,
            "wall_time_s": run.wall_time_s,
            "training_score": run.training_score,
        },
        "training_eval": dict(run.training_eval),
        "n_evaluations": len(run.curve),
        "last_evaluation_frames": int(run.curve[-1]["frames"]) if run.curve else None,
    }


def aggregate_runs(summaries: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Across the runs of :func:`run_summary`: mean ± std (``n`` runs) of the held-out and selection means, the
    worst run (lowest held-out mean), and mean ± std of frames / wall time to the threshold (over the runs that reach
    it; ``n_reached`` counts them) and to the final checkpoint. ValueError for no runs."""
    if not summaries:
        raise ValueError("aggregate_runs needs at least one run, got none")
    held_out = [s["held_out"]["mean"] for s in summaries]
    worst = min(summaries, key=lambda s: s["held_out"]["mean"])
    reached = [s["threshold"] for s in summaries if s["threshold"]["reached"]]
    return {
        "n_runs": len(summaries),
        "held_out": {**mean_std(held_out), "min": min(held_out), "max": max(held_out)},
        "selection": mean_std([s["selection"]["mean"] for s in summaries]),
        "worst": {
            "label": worst["label"],
            "seed": worst["seed"],
            "held_out": worst["held_out"]["mean"],
            "selection": worst["selection"]["mean"],
        },
        "threshold": {
            "n_reached": len(reached),
            "frames": mean_std([t["frames"] for t in reached]),
            "wall_time_s": mean_std([t["wall_time_s"] for t in reached]),
        },
        "final": {
            "frames": mean_std([s["final"]["frames"] for s in summaries]),
            "wall_time_s": mean_std([s["final"]["wall_time_s"] for s in summaries]),
        },
    }


def _frames(value: float | None) -> str:
    return "—" if value is None else f"{value / 1e6:.1f}M"


def _minutes(value: float | None) -> str:
    return "—" if value is None else f"{value / 60:.0f} min"


def _score(scores: Mapping[str, float]) -> str:
    return f"{scores['mean']:.3f} ± {scores['std']:.3f}"


def _count(n: int, noun: str) -> str:
    """``1 run``, ``3 runs``."""
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


def _spread(stats: Mapping[str, float] | None, unit: str, n_runs: int, missing: str) -> str:
    """``mean ± std`` of frames (``unit="frames"``: ``3.0M ± 1.0M``) or seconds (``"time"``: ``23 ± 7 min``), with
    ``(n/N runs)`` when only some runs count; ``missing`` when none does."""
    if stats is None:
        return missing
    if unit == "frames":
        text = f"{_frames(stats['mean'])} ± {_frames(stats['std'])}"
    else:
        text = f"{stats['mean'] / 60:.0f} ± {stats['std'] / 60:.0f} min"
    return text if stats["n"] == n_runs else f"{text} ({stats['n']}/{n_runs} runs)"


def markdown_table(
    summaries: Sequence[Mapping[str, Any]],
    aggregate: Mapping[str, Any],
    *,
    threshold: float,
    selection_seeds: Sequence[int],
    held_out_seeds: Sequence[int],
) -> str:
    """A markdown table: one row per run (its seeds' mean ± std), then the mean ± std across runs and the worst run.
    A run read from an earlier study (``recorded_in``) is labelled ``<label> †``."""
    level = f"{threshold:.3f}"
    header = [
        "run",
        "training seed",
        f"held out (seeds {seed_range(held_out_seeds)})",
        f"selection (seeds {seed_range(selection_seeds)})",
        f"frames to {level}",
        f"time to {level}",
        "frames to final",
        "time to final",
    ]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]

    def run_cells(s: Mapping[str, Any]) -> list[str]:
        crossing, final = s["threshold"], s["final"]
        reached = crossing["reached"]
        return [
            _score(s["held_out"]),
            _score(s["selection"]),
            _frames(crossing["frames"]) if reached else "not reached",
            _minutes(crossing["wall_time_s"]) if reached else "not reached",
            _frames(final["frames"]),
            _minutes(final["wall_time_s"]),
        ]

    def label(s: Mapping[str, Any]) -> str:
        return f"{s['label']} {RECORDED_MARK}" if s.get("recorded_in") else s["label"]

    for s in summaries:
        seed = "—" if s["seed"] is None else str(s["seed"])
        lines.append("| " + " | ".join([label(s), seed, *run_cells(s)]) + " |")
    n = aggregate["n_runs"]
    threshold_stats = aggregate["threshold"]
    mean_row = [
        f"**mean ± std ({_count(n, 'run')})**",
        "",
        f"**{_score(aggregate['held_out'])}**",
        _score(aggregate["selection"]),
        _spread(threshold_stats["frames"], "frames", n, "not reached"),
        _spread(threshold_stats["wall_time_s"], "time", n, "not reached"),
        _spread(aggregate["final"]["frames"], "frames", n, "—"),
        _spread(aggregate["final"]["wall_time_s"], "time", n, "—"),
    ]
    lines.append("| " + " | ".join(mean_row) + " |")
    worst = next(s for s in summaries if s["label"] == aggregate["worst"]["label"])
    seed = "—" if worst["seed"] is None else str(worst["seed"])
    lines.append("| " + " | ".join([f"**worst**: {label(worst)}", seed, *run_cells(worst)]) + " |")
    return "\n".join(lines)


# ------------------------------------------------------------------------------------------------- the study
@dataclass
class SeedStudy:
    """The result of :func:`seed_study`: its settings and one :class:`RunResult` per run."""

    robot: str
    protocol: str
    threshold: float
    checkpoint: str
    selection_seeds: tuple[int, ...]
    held_out_seeds: tuple[int, ...]
    duration: float
    runs: list[RunResult]

    def summaries(self) -> list[dict[str, Any]]:
        return [run_summary(run, self.threshold) for run in self.runs]

    def to_dict(self) -> dict[str, Any]:
        """Everything, JSON-able: the settings, ``runs`` (:func:`run_summary`, with each learning curve) and
        ``aggregate`` (:func:`aggregate_runs`)."""
        summaries = self.summaries()
        for summary, run in zip(summaries, self.runs):
            summary["curve"] = [dict(row) for row in run.curve]
        return {
            "robot": self.robot,
            "protocol": self.protocol,
            "threshold": self.threshold,
            "checkpoint": self.checkpoint,
            "selection_seeds": list(self.selection_seeds),
            "held_out_seeds": list(self.held_out_seeds),
            "duration": self.duration,
            "std_ddof": STD_DDOF,
            "runs": summaries,
            "aggregate": aggregate_runs(summaries),
        }

    def caption(self) -> str:
        sources = sorted({run.recorded_in for run in self.runs if run.recorded_in})
        recorded = f" {RECORDED_MARK}: as recorded in {', '.join(sources)}, not scored again." if sources else ""
        return (
            f"{self.robot}, {self.protocol} ({self.duration:g} s trials, official schedules), "
            f"{_count(len(self.runs), 'training run')}, checkpoint {self._checkpoint_text()}. Scores: mean ± std over "
            f"the seeds (per run) and of the runs' means (std with ddof {STD_DDOF}). Frames and training wall-clock "
            f"time to the first training-time evaluation ≥ {self.threshold:.3f}, and to the chosen checkpoint (final)."
            f"{recorded}"
        )

    def _checkpoint_text(self) -> str:
        if self.checkpoint != SELECTED:
            return self.checkpoint
        return (
            f"selected (each run's kept checkpoint chosen on seeds {seed_range(self.selection_seeds)} by "
            "recipes/select_checkpoint.py)"
        )

    def markdown(self) -> str:
        """:meth:`caption` and :func:`markdown_table`."""
        summaries = self.summaries()
        table = markdown_table(
            summaries,
            aggregate_runs(summaries),
            threshold=self.threshold,
            selection_seeds=self.selection_seeds,
            held_out_seeds=self.held_out_seeds,
        )
        return f"{self.caption()}\n\n{table}\n"

    def plot(self, path: str | Path) -> Path:
        """Every run's training-time learning curve on one plot, the threshold as a dashed line
        (:func:`~.plots.plot_learning_curve`)."""
        curves = {f"{run.label} (seed {run.seed})": run.curve for run in self.runs}
        title = f"{self.robot}, {self.protocol}: {_count(len(self.runs), 'training run')}, training-time evaluations"
        return plot_learning_curve(curves, path, title=title, reference_lines={"threshold": self.threshold})


def expand_run_dirs(run_dirs: Sequence[str | Path] | str | Path) -> list[Path]:
    """The run dirs (a list, or one path or pattern), each entry with a glob pattern (``*``, ``?``, ``[``) expanded to
    the directories it matches, in sorted order.

    ValueError for no entries, a pattern that matches no directory, a path that is not a directory, or a run dir
    named twice.
    """
    entries = _as_list(run_dirs)
    if not entries or not all(isinstance(entry, (str, Path)) for entry in entries):
        raise ValueError(f"runs must be a non-empty list of run dirs (one per training seed), got {run_dirs!r}")
    paths: list[Path] = []
    for entry in entries:
        text = str(entry)
        if any(char in text for char in "*?["):
            matches = sorted(Path(p) for p in glob.glob(text) if Path(p).is_dir())
            if not matches:
                raise ValueError(f"the run-dir pattern {text!r} matches no directory")
            paths.extend(matches)
        elif not Path(text).is_dir():
            raise ValueError(f"run dir {text!r} is not a directory (expected a run dir of recipes/train.py)")
        else:
            paths.append(Path(text))
    repeated = _repeated([str(p.resolve()) for p in paths])
    if repeated:
        raise ValueError(f"each run dir must be given once, got {repeated} more than once")
    return paths


def _check_threshold(threshold: float) -> float:
    if isinstance(threshold, bool) or not isinstance(threshold, numbers.Real) or not 0.0 <= threshold <= 1.0:
        raise ValueError(f"threshold must be a RealAI score in [0, 1], got {threshold!r}")
    return float(threshold)


def _read_run(
    run_dir: Path, checkpoint: str, robot: str, protocol: str, duration: float, held_out: tuple[int, ...]
) -> tuple[dict[str, Any], list[dict[str, float]], Path, SelectedCheckpoint | None]:
    """The run's checkpoint state, log lineage, checkpoint path and (``checkpoint="selected"``) the selection that
    chose it, every check of :func:`seed_study` made (ValueError naming it)."""
    if not (run_dir / EVALUATIONS_CSV).is_file():
        raise ValueError(f"run {run_dir}: no {EVALUATIONS_CSV} (has the run evaluated yet?)")
    rows = read_evaluation_log(run_dir, required=CURVE_COLUMNS)
    choice = None
    if checkpoint == SELECTED:
        choice = selected_checkpoint(run_dir, protocol, robot=robot, duration=duration)
        _check_not_chosen_on(held_out, f"{choice.source} chose on seeds", choice.selection.seeds)
        path = choice.path
    else:
        path = run_dir / "checkpoints" / checkpoint
    if not path.is_file():
        found = sorted(str(p.relative_to(run_dir / "checkpoints")) for p in (run_dir / "checkpoints").rglob("*.pt"))
        raise ValueError(f"run {run_dir}: no checkpoint checkpoints/{checkpoint}; it has {found}")
    state = load_checkpoint(path)
    config = state["config"]
    bundle_robot = state["policy"]["robot"]
    if bundle_robot != robot:
        raise ValueError(f"run {run_dir}: {path.name} holds a {bundle_robot} policy, the study's robot is {robot!r}")
    eval_cfg = config.get("eval", {})
    if eval_cfg.get("kind") != "realai":
        raise ValueError(
            f"run {run_dir}: its evaluations.csv holds eval.kind={eval_cfg.get('kind')!r} scores; "
            "the study times runs to a RealAI score and needs eval.kind='realai'"
        )
    if eval_cfg.get("protocol") != protocol:
        raise ValueError(
            f"run {run_dir} was evaluated under eval.protocol={eval_cfg.get('protocol')!r} during training; "
            f"the study's protocol is {protocol!r} (its threshold is a score of that protocol)"
        )
    training_seeds = [int(s) for s in eval_cfg.get("seeds", ())]
    _check_not_chosen_on(held_out, f"run {run_dir} chose its checkpoints on eval.seeds", training_seeds)
    return state, evaluation_lineage(rows), path, choice


def _check_not_chosen_on(held_out: Sequence[int], chooser: str, seeds: Sequence[int]) -> None:
    """ValueError ``"<chooser> <seeds>, which include the held-out seeds ..."`` when ``seeds`` share one with
    ``held_out``: held-out seeds are never chosen on."""
    shared = sorted(set(seeds) & set(held_out))
    if shared:
        raise ValueError(
            f"{chooser} {list(seeds)}, which include the held-out seeds {shared}; "
            "held-out seeds must never be chosen on"
        )


def _recorded(choice: SelectedCheckpoint | None, name: str, seeds: tuple[int, ...]) -> SeedScores | None:
    """The selection's recorded ``selection`` / ``held_out`` scores when they are on ``seeds``; else None."""
    recorded = None if choice is None else getattr(choice, name)
    return recorded if recorded is not None and recorded.seeds == seeds else None


def seed_study(
    run_dirs: Sequence[str | Path] | str | Path,
    robot: str,
    *,
    threshold: float,
    checkpoint: str = "best.pt",
    protocol: str = "sim_2025",
    selection_seeds: Sequence[int] | int = 10,
    held_out_seeds: Sequence[int] | int = tuple(range(10, 20)),
    duration: float | None = None,
    device: str | None = None,
    backend: str = "local",
    backend_options: Mapping[str, Any] | None = None,
    progress: bool = False,
    reuse: bool = True,
    recorded: Sequence[str | Path] | str | Path = (),
    report: Callable[[str], None] | None = None,
) -> SeedStudy:
    """Read and score each run of ``run_dirs`` (one per training seed; glob patterns expand,
    :func:`expand_run_dirs`), as the module docstring says.

    ``checkpoint`` is a path under ``<run dir>/checkpoints/`` (``best.pt``, ``last.pt``, ``kept/<name>.pt``), or
    :data:`SELECTED` (``"selected"``): each run's checkpoint chosen by ``recipes/select_checkpoint.py`` under the same
    ``protocol`` and ``duration`` (its ``checkpoint_selection_<protocol>.json``; the chosen file must be unchanged
    since, and the seeds it was chosen on disjoint from ``held_out_seeds``). With ``reuse``, the scores that selection
    recorded are taken where their seeds equal the study's (the same deterministic evaluation), and only the rest is
    scored.
    ``threshold`` is the RealAI score the runs are timed to (``configs/seed_study.yaml`` holds the report's levels
    per robot). Each checkpoint is scored under
    ``protocol`` (official schedules, ``duration`` s trials, default the protocol's) on ``selection_seeds`` and on
    ``held_out_seeds``, one batched evaluation each (``backend="ray"``: split over Ray tasks, the same per-seed
    scores; ``backend_options`` as :func:`~.evaluator.evaluate`'s). ``report`` (e.g. ``print``) gets a line per run as
    it finishes.

    ``recorded``: earlier studies' JSON files (:func:`read_recorded_runs`), whose runs join this one as they were
    scored, before the runs of ``run_dirs``, which may then be empty; a run counts once (by its run dir's path).
    Labels are the run dirs' names, or their paths where two names are the same.

    Every input is checked before the first evaluation: the robot, the protocol, the seed sets (disjoint), the
    threshold, and each run (a directory with ``evaluations.csv`` and the checkpoint, the study's robot, training-time
    evaluations of ``eval.kind=realai`` under ``protocol`` on seeds outside the held-out set); a bad one is a
    ValueError naming it and what is allowed.
    """
    robot = check_robot(robot)
    protocol_name = get_protocol(protocol).name
    selection, held_out = check_seed_sets(selection_seeds, held_out_seeds)
    threshold = _check_threshold(threshold)
    duration = check_duration(duration, protocol_name)
    valid_path = isinstance(checkpoint, str) and checkpoint.endswith(".pt") and not Path(checkpoint).is_absolute()
    if not (valid_path or checkpoint == SELECTED):
        raise ValueError(
            f"checkpoint must be a *.pt path under <run dir>/checkpoints/ (best.pt) or {SELECTED!r} (each run's "
            f"choice by recipes/select_checkpoint.py), got {checkpoint!r}"
        )
    settings = {"robot": robot, "protocol": protocol_name, "checkpoint": checkpoint, "duration": duration}
    earlier = [
        run
        for source in _as_list(recorded)
        for run in read_recorded_runs(source, **settings, selection_seeds=selection, held_out_seeds=held_out)
    ]
    paths = expand_run_dirs(run_dirs) if _as_list(run_dirs) or not earlier else []
    _check_each_run_once([run.run_dir for run in earlier] + [str(path.resolve()) for path in paths])
    evaluation = {"device": device, "progress": progress, "backend": backend, "backend_options": backend_options}
    loaded = [(path, *_read_run(path, checkpoint, robot, protocol_name, duration, held_out)) for path in paths]
    run_dirs_all = [run.run_dir for run in earlier] + [str(path) for path in paths]
    names = [Path(run_dir).resolve().name for run_dir in run_dirs_all]
    labels = names if len(set(names)) == len(names) else run_dirs_all

    runs = [replace(run, label=label) for run, label in zip(earlier, labels)]
    for label, (path, state, curve, checkpoint_path, choice) in zip(labels[len(earlier):], loaded):
        scores = {}
        for name, seeds in (("selection", selection), ("held_out", held_out)):
            scores[name] = (_recorded(choice, name, seeds) if reuse else None) or score_on_seeds(
                state["policy"], robot, seeds, protocol_name, duration, **evaluation
            )
        config = state["config"]
        eval_cfg = config.get("eval", {})
        wall_time = state.get("wall_time_s")
        run = RunResult(
            label=label,
            run_dir=str(path.resolve()),
            checkpoint=str(checkpoint_path),
            seed=None if config.get("seed") is None else int(config["seed"]),
            frames=int(state["frames"]),
            iteration=int(state["iteration"]),
            wall_time_s=None if wall_time is None else float(wall_time),
            training_score=None if state.get("best_score") is None else float(state["best_score"]),
            curve=curve,
            training_eval={
                "protocol": eval_cfg.get("protocol"),
                "seeds": [int(s) for s in eval_cfg.get("seeds", ())],
                "duration": eval_cfg.get("duration"),
            },
            selection=scores["selection"],
            held_out=scores["held_out"],
            selection_file=None if choice is None else str(choice.source),
        )
        runs.append(run)
        if report is not None:
            report(
                f"{label} (seed {run.seed}, {_relative(checkpoint_path, path)} at {run.frames / 1e6:.1f}M frames): "
                f"held out {run.held_out.mean:.3f} ± {run.held_out.std:.3f}, selection {run.selection.mean:.3f} ± "
                f"{run.selection.std:.3f}"
            )
    return SeedStudy(robot, protocol_name, threshold, checkpoint, selection, held_out, duration, runs)


#: the settings a recorded study must share with the study it joins (:func:`read_recorded_runs`)
STUDY_SETTINGS = ("robot", "protocol", "checkpoint", "duration", "selection_seeds", "held_out_seeds")


def read_recorded_runs(
    path: str | Path,
    *,
    robot: str,
    protocol: str,
    checkpoint: str,
    duration: float,
    selection_seeds: Sequence[int],
    held_out_seeds: Sequence[int],
) -> list[RunResult]:
    """The runs of an earlier study, read from its JSON (:meth:`SeedStudy.to_dict`: the ``<output>.json`` of
    ``recipes/seed_study.py``) as that study scored them, each with ``recorded_in`` set to ``path`` (or kept, for a run
    that study had itself read from another file).

    ValueError naming the file when it is not a seed study's JSON, when it was studied with another value of one of
    :data:`STUDY_SETTINGS` than the keyword arguments (its scores would not be comparable), when a run lacks a field
    (its learning curve included), or when a run chose its checkpoints on a held-out seed.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"recorded study {str(path)!r} is not a file (expected an <output>.json of seed_study.py)")
    try:
        record = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise ValueError(f"recorded study {path} is not JSON ({error})") from None
    if not isinstance(record, dict) or not {*STUDY_SETTINGS, "runs"} <= record.keys():
        raise ValueError(f"recorded study {path} is not a seed study's JSON (it needs {[*STUDY_SETTINGS, 'runs']})")
    this_study = (robot, protocol, checkpoint, duration, list(selection_seeds), list(held_out_seeds))
    expected = dict(zip(STUDY_SETTINGS, this_study, strict=True))
    for key, value in expected.items():
        if record[key] != value:
            raise ValueError(
                f"recorded study {path} has {key}={record[key]!r}, this study has {key}={value!r}: "
                "the runs of a study must be scored the same way"
            )
    runs = []
    for index, entry in enumerate(record["runs"]):
        try:
            final = entry["final"]
            run = RunResult(
                label=str(entry["label"]),
                run_dir=str(entry["run_dir"]),
                checkpoint=str(entry["checkpoint"]),
                seed=None if entry["seed"] is None else int(entry["seed"]),
                frames=int(final["frames"]),
                iteration=int(final["iteration"]),
                wall_time_s=final["wall_time_s"],
                training_score=final["training_score"],
                curve=[dict(row) for row in entry["curve"]],
                training_eval=dict(entry["training_eval"]),
                selection=SeedScores.from_dict(entry["selection"]),
                held_out=SeedScores.from_dict(entry["held_out"]),
                selection_file=entry.get("selection_file"),
                recorded_in=entry.get("recorded_in") or str(path),
            )
        except (KeyError, TypeError, ValueError) as error:
            raise ValueError(f"recorded study {path}: run {index} is incomplete or malformed ({error!r})") from None
        _check_not_chosen_on(
            held_out_seeds, f"recorded run {run.label} ({path}) chose its checkpoints on eval.seeds",
            run.training_eval.get("seeds", ()),
        )
        runs.append(run)
    return runs


def _as_list(paths: Sequence[str | Path] | str | Path | None) -> list[str | Path]:
    """A list of paths given as a list, one path, or None (none)."""
    if paths is None:
        return []
    return [paths] if isinstance(paths, (str, Path)) else list(paths)


def _repeated(items: Sequence[str]) -> list[str]:
    """The items that occur more than once, sorted."""
    return sorted(item for item, count in Counter(items).items() if count > 1)


def _check_each_run_once(run_dirs: Sequence[str]) -> None:
    """ValueError when a run dir is both studied and recorded, or recorded twice: each run counts once."""
    repeated = _repeated(run_dirs)
    if repeated:
        raise ValueError(
            f"each run must count once, got {repeated} more than once "
            "(in runs and in a recorded study, or in two recorded studies)"
        )


def _relative(checkpoint: Path, run_dir: Path) -> str:
    """The checkpoint's path under ``<run_dir>/checkpoints/`` (``kept/38000000.pt``), else the full path."""
    try:
        return str(checkpoint.resolve().relative_to((run_dir / "checkpoints").resolve()))
    except ValueError:
        return str(checkpoint)
