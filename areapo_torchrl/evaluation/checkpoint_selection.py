"""Choose a run's checkpoint on selection seeds: score every kept checkpoint of a training run under a protocol, pick
the best mean, and report the chosen one's held-out score (docs/training.md#choosing-a-checkpoint).

A run trained with ``checkpoint.keep=true`` keeps ``checkpoints/kept/<frames>.pt`` at every checkpoint interval. Its
``best.pt`` is chosen on the run's own training-time evaluations (``eval.seeds``, a few seeds); the shipped policies
are chosen instead on the official schedules of seeds 0–9 (the **selection seeds**), and reported on seeds 10–19
(the **held-out seeds**), which are never chosen on. :func:`select_checkpoint` does that choice:

1. :func:`kept_checkpoints` lists the kept checkpoints in a frame range, in order of frames.
2. Each one's deterministic policy is scored on the selection seeds (one batched evaluation).
3. :func:`choose` takes the highest mean score over the seeds; on a tie, the checkpoint with the fewest frames.
4. The chosen checkpoint alone is scored on the held-out seeds (optional), after the choice.

Scoring a checkpoint takes minutes, so results are reused: ``previous`` (the JSON of an earlier selection, e.g. the
same output file) gives the scores of every checkpoint whose file (size and modification time), protocol, seeds and
duration are the same, and only the new checkpoints of a run that went on are scored. Every std is the population
std (ddof 0), as in ``EvaluationResult.std_score``.

The selection's JSON (by default ``<run dir>/checkpoint_selection_<protocol>.json``, :func:`selection_path`) is read
back by :func:`selected_checkpoint`, which the seed study uses (``checkpoint="selected"``) to score each run's chosen
checkpoint.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from areapo_torchrl.checkpoint import load_checkpoint
from areapo_torchrl.evaluation.evaluation_log import (
    CURVE_COLUMNS,
    EVALUATIONS_CSV,
    evaluation_lineage,
    read_evaluation_log,
)
from areapo_torchrl.evaluation.plots import plot_learning_curve
from areapo_torchrl.evaluation.protocol import get_protocol
from areapo_torchrl.evaluation.schedule import check_seeds
from areapo_torchrl.evaluation.seed_scores import (
    SeedScores,
    check_duration,
    check_seed_sets,
    score_on_seeds,
    seed_range,
)
from areapo_torchrl.robots import check_robot

__all__ = [
    "SELECTION_JSON",
    "CheckpointScores",
    "CheckpointSelection",
    "KeptCheckpoint",
    "SelectedCheckpoint",
    "choose",
    "kept_checkpoints",
    "read_selection",
    "select_checkpoint",
    "selected_checkpoint",
    "selection_path",
]

#: where ``recipes/train.py`` keeps a checkpoint per interval with ``checkpoint.keep=true``
KEPT_DIR = Path("checkpoints") / "kept"
_KEPT_NAME = re.compile(r"(\d+)\.pt")
#: the selection's JSON in the run dir, as ``recipes/select_checkpoint.py`` writes it by default
SELECTION_JSON = "checkpoint_selection_{protocol}.json"


@dataclass(frozen=True)
class KeptCheckpoint:
    """One kept checkpoint: its frames (from its name, ``<frames>.pt``) and its file's identity."""

    frames: int
    path: Path
    size: int
    mtime_ns: int

    @property
    def identity(self) -> tuple[str, int, int]:
        """``(path, size, mtime_ns)``: a score is reused only for the same, unchanged file."""
        return str(self.path), self.size, self.mtime_ns

    @classmethod
    def of(cls, path: Path, frames: int) -> KeptCheckpoint:
        stat = path.stat()
        return cls(frames, path, stat.st_size, stat.st_mtime_ns)


def _check_frames(name: str, value: int | None) -> int | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ValueError(f"{name} must be a number of frames >= 0 (or None: no bound), got {value!r}")
    return value


def kept_checkpoints(
    run_dir: str | Path, min_frames: int | None = None, max_frames: int | None = None
) -> list[KeptCheckpoint]:
    """The run's ``checkpoints/kept/<frames>.pt`` with ``min_frames ≤ frames ≤ max_frames`` (None: no bound), in order
    of frames.

    ValueError when the run dir has no kept checkpoints (a run trained without ``checkpoint.keep=true``), when a bound
    is not a number of frames ≥ 0, when ``min_frames > max_frames``, or when none lies in the range (the message
    lists the frames there are).
    """
    run_dir = Path(run_dir)
    min_frames, max_frames = _check_frames("min_frames", min_frames), _check_frames("max_frames", max_frames)
    if min_frames is not None and max_frames is not None and min_frames > max_frames:
        raise ValueError(f"min_frames ({min_frames}) must be <= max_frames ({max_frames})")
    kept_dir = run_dir / KEPT_DIR
    found = sorted(
        (int(match.group(1)), path)
        for path in (kept_dir.iterdir() if kept_dir.is_dir() else ())
        if path.is_file() and (match := _KEPT_NAME.fullmatch(path.name))
    )
    if not found:
        raise ValueError(
            f"run {run_dir}: no kept checkpoints in {kept_dir} (train with checkpoint.keep=true to keep one per "
            "checkpoint.interval_frames)"
        )
    low = -math.inf if min_frames is None else min_frames
    high = math.inf if max_frames is None else max_frames
    chosen = [KeptCheckpoint.of(path.resolve(), frames) for frames, path in found if low <= frames <= high]
    if not chosen:
        raise ValueError(
            f"run {run_dir}: no kept checkpoint with {min_frames} <= frames <= {max_frames}; it has frames "
            f"{[frames for frames, _ in found]}"
        )
    return chosen


@dataclass(frozen=True)
class CheckpointScores:
    """A kept checkpoint and its scores on the selection seeds."""

    checkpoint: KeptCheckpoint
    scores: SeedScores

    @property
    def frames(self) -> int:
        return self.checkpoint.frames

    def to_dict(self) -> dict[str, Any]:
        return {
            "frames": self.frames,
            "path": str(self.checkpoint.path),
            "size": self.checkpoint.size,
            "mtime_ns": self.checkpoint.mtime_ns,
            **self.scores.to_dict(),
        }


def choose(rows: Sequence[CheckpointScores]) -> int:
    """The index of the row with the highest mean score; on a tie, the one with the fewest frames. ValueError for no
    rows."""
    if not rows:
        raise ValueError("choose needs at least one scored checkpoint, got none")
    return min(range(len(rows)), key=lambda i: (-rows[i].scores.mean, rows[i].frames))


@dataclass(frozen=True)
class CheckpointSelection:
    """The result of :func:`select_checkpoint`: its settings, every scored checkpoint in order of frames, the chosen
    one's index, its held-out scores (None when not asked for), and the run's training-time evaluations (the lineage
    of its ``evaluations.csv`` and their ``eval.seeds``; empty unless they are RealAI scores under the same
    protocol)."""

    run_dir: str
    robot: str
    protocol: str
    duration: float
    selection_seeds: tuple[int, ...]
    held_out_seeds: tuple[int, ...]
    rows: list[CheckpointScores]
    chosen: int
    held_out: SeedScores | None
    training_curve: list[dict[str, float]]
    training_seeds: tuple[int, ...] = ()

    @property
    def chosen_row(self) -> CheckpointScores:
        return self.rows[self.chosen]

    def to_dict(self) -> dict[str, Any]:
        """Everything, JSON-able (``checkpoints``: one :meth:`CheckpointScores.to_dict` per row)."""
        return {
            "run_dir": self.run_dir,
            "robot": self.robot,
            "protocol": self.protocol,
            "duration": self.duration,
            "selection_seeds": list(self.selection_seeds),
            "held_out_seeds": list(self.held_out_seeds),
            "checkpoints": [row.to_dict() for row in self.rows],
            "chosen": self.chosen_row.to_dict(),
            "held_out": None if self.held_out is None else self.held_out.to_dict(),
            "training_curve": [dict(row) for row in self.training_curve],
            "training_seeds": list(self.training_seeds),
        }

    def describe(self) -> str:
        """One line: the chosen checkpoint, its selection score and (when measured) its held-out score."""
        row = self.chosen_row
        text = (
            f"chosen: {row.checkpoint.path} ({row.frames / 1e6:.2f}M frames), {self.protocol} seeds "
            f"{seed_range(self.selection_seeds)} {row.scores.mean:.4f} ± {row.scores.std:.4f}"
        )
        if self.held_out is not None:
            text += (
                f"; held out (seeds {seed_range(self.held_out_seeds)}, measured after the choice) "
                f"{self.held_out.mean:.4f} ± {self.held_out.std:.4f}"
            )
        return text

    def markdown(self) -> str:
        """A markdown table, one row per checkpoint (the chosen one in bold)."""
        seeds = seed_range(self.selection_seeds)
        lines = [
            f"{self.robot}, {self.protocol} ({self.duration:g} s trials, official schedules), run {self.run_dir}: "
            f"mean ± std over seeds {seeds} (ddof 0); the chosen checkpoint in bold.",
            "",
            f"| frames | seeds {seeds} | non-finite trials | forced resets (position, velocity) |",
            "|---|---|---|---|",
        ]
        for index, row in enumerate(self.rows):
            score = f"{row.scores.mean:.3f} ± {row.scores.std:.3f}"
            if index == self.chosen:
                score = f"**{score}**"
            forced = "–" if row.scores.forced_resets is None else ", ".join(map(str, row.scores.forced_resets))
            lines.append(f"| {row.frames / 1e6:.2f}M | {score} | {row.scores.n_nonfinite} | {forced} |")
        if self.held_out is not None:
            lines += ["", f"Held out, seeds {seed_range(self.held_out_seeds)} (the chosen checkpoint, scored after the "
                      f"choice): {self.held_out.mean:.3f} ± {self.held_out.std:.3f}."]
        return "\n".join(lines) + "\n"

    def plot(self, path: str | Path) -> Path:
        """Score vs frames on the selection seeds, beside the run's training-time evaluations, with the chosen
        checkpoint's score as a dashed line (:func:`~.plots.plot_learning_curve`)."""
        curves: dict[str, list[dict[str, float]]] = {
            f"seeds {seed_range(self.selection_seeds)}": [
                {"frames": float(row.frames), "score": row.scores.mean} for row in self.rows
            ]
        }
        if self.training_curve:
            curves[f"training-time evaluations, seeds {seed_range(self.training_seeds)}"] = self.training_curve
        row = self.chosen_row
        title = f"{self.robot}, {self.protocol}: kept checkpoints of {Path(self.run_dir).name}"
        return plot_learning_curve(
            curves,
            path,
            title=title,
            reference_lines={f"chosen, {row.frames / 1e6:.2f}M": row.scores.mean},
            from_zero=False,  # the candidates may be a run's last frames only
        )


def _reusable(
    previous: Mapping[str, Any] | None, settings: Mapping[str, Any]
) -> dict[tuple[str, int, int], SeedScores]:
    """The scores of ``previous`` (a :meth:`CheckpointSelection.to_dict`) by (path, size, mtime_ns), when its settings
    equal ``settings``; else none."""
    if not previous or any(previous.get(key) != value for key, value in settings.items()):
        return {}
    return {
        _recorded_identity(row): SeedScores.from_dict(row) for row in previous.get("checkpoints", ())
    }


def _recorded_identity(entry: Mapping[str, Any]) -> tuple[str, int, int]:
    """:attr:`KeptCheckpoint.identity` of a :meth:`CheckpointScores.to_dict` read back."""
    return entry["path"], int(entry["size"]), int(entry["mtime_ns"])


def _reusable_held_out(
    previous: Mapping[str, Any] | None,
    settings: Mapping[str, Any],
    chosen: CheckpointScores,
    held_out: tuple[int, ...],
) -> SeedScores | None:
    """The held-out scores of ``previous`` when it chose the same, unchanged checkpoint under the same settings and
    scored it on the same held-out seeds; else None."""
    if not _reusable(previous, settings) or not previous.get("held_out"):
        return None
    if _recorded_identity(previous["chosen"]) != chosen.checkpoint.identity:
        return None
    return SeedScores.from_dict(previous["held_out"]) if tuple(previous["held_out"]["seeds"]) == held_out else None


def select_checkpoint(
    run_dir: str | Path,
    robot: str | None = None,
    *,
    protocol: str = "sim_2025",
    selection_seeds: Sequence[int] | int = 10,
    held_out_seeds: Sequence[int] | int = tuple(range(10, 20)),
    score_held_out: bool = True,
    min_frames: int | None = None,
    max_frames: int | None = None,
    duration: float | None = None,
    device: str | None = None,
    backend: str = "local",
    backend_options: Mapping[str, Any] | None = None,
    previous: Mapping[str, Any] | None = None,
    progress: bool = False,
    report: Callable[[str], None] | None = None,
    on_scored: Callable[[CheckpointSelection], None] | None = None,
) -> CheckpointSelection:
    """Score the kept checkpoints of ``run_dir`` in ``[min_frames, max_frames]`` and choose one, as the module
    docstring says.

    ``robot`` (None: the checkpoints' own) must be the robot of every checkpoint. Each checkpoint is scored under
    ``protocol`` (official schedules, ``duration`` s trials, default the protocol's) on ``selection_seeds``; with
    ``score_held_out`` the chosen one is then scored on ``held_out_seeds``, which must be disjoint from the selection
    seeds either way. ``previous`` (an earlier :meth:`CheckpointSelection.to_dict`) supplies the scores of unchanged
    checkpoints under the same settings. ``report`` (e.g. ``print``) gets a line per checkpoint; ``on_scored`` gets the
    selection so far after each newly scored checkpoint (e.g. to write it to disk, so an interrupted selection loses
    nothing).

    Every input is checked before the first evaluation: the protocol, the seed sets, the duration, the frame range and
    that the run has kept checkpoints in it; a bad one is a ValueError naming it and what is allowed. A checkpoint of
    another robot is a ValueError when it is loaded (nothing of it is scored). ``backend`` / ``backend_options``:
    where each evaluation runs (:func:`~.evaluator.evaluate`; ``"ray"`` splits its seeds over Ray tasks).
    """
    evaluation = {"device": device, "backend": backend, "backend_options": backend_options}
    protocol = get_protocol(protocol).name
    selection, held_out = check_seed_sets(selection_seeds, held_out_seeds)
    duration = check_duration(duration, protocol)
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ValueError(f"run dir {str(run_dir)!r} is not a directory (expected a run dir of recipes/train.py)")
    candidates = kept_checkpoints(run_dir, min_frames, max_frames)
    robot = None if robot is None else check_robot(robot)
    first = _load_policy_checkpoint(candidates[0].path, robot)
    robot = first["policy"]["robot"]
    training_curve, training_seeds = _training_curve(run_dir, first["config"], protocol)
    settings = {"robot": robot, "protocol": protocol, "duration": duration, "selection_seeds": list(selection)}
    reusable = _reusable(previous, settings)
    loaded = {candidates[0].path: first}

    rows: list[CheckpointScores] = []

    def selection_so_far(held: SeedScores | None = None) -> CheckpointSelection:
        return CheckpointSelection(
            str(run_dir), robot, protocol, duration, selection, held_out, list(rows), choose(rows), held,
            training_curve, training_seeds,
        )

    bar = _progress_bar(len(candidates)) if progress else None
    for candidate in candidates:
        scores = reusable.get(candidate.identity)
        reused = scores is not None
        if not reused:
            state = loaded.pop(candidate.path, None) or _load_policy_checkpoint(candidate.path, robot)
            scores = score_on_seeds(state["policy"], robot, selection, protocol, duration, **evaluation)
        rows.append(CheckpointScores(candidate, scores))
        if not reused and on_scored is not None:
            on_scored(selection_so_far())
        line = f"{candidate.frames / 1e6:.2f}M frames: {scores.mean:.4f} ± {scores.std:.4f}{' (reused)' * reused}"
        if report is not None:
            report(line)
        if bar is not None:
            best = rows[choose(rows)]
            bar.set_postfix_str(f"{line}; best {best.scores.mean:.4f} at {best.frames / 1e6:.2f}M", refresh=False)
            bar.update(1)
    if bar is not None:
        bar.close()
    held = None
    if score_held_out:
        chosen = rows[choose(rows)]
        held = _reusable_held_out(previous, settings, chosen, held_out)
        if held is None:
            policy = _load_policy_checkpoint(chosen.checkpoint.path, robot)["policy"]
            held = score_on_seeds(policy, robot, held_out, protocol, duration, **evaluation)
    return selection_so_far(held)


def _training_curve(
    run_dir: Path, config: Mapping[str, Any], protocol: str
) -> tuple[list[dict[str, float]], tuple[int, ...]]:
    """The lineage of the run's training-time evaluations and their seeds, when they are RealAI scores under
    ``protocol``; else ``([], ())`` (another protocol's or a mean reward's scores are not comparable)."""
    eval_cfg = config.get("eval", {})
    log = run_dir / EVALUATIONS_CSV
    if eval_cfg.get("kind") != "realai" or eval_cfg.get("protocol") != protocol or not log.is_file():
        return [], ()
    seeds = eval_cfg.get("seeds", ())
    return evaluation_lineage(read_evaluation_log(log, required=CURVE_COLUMNS)), check_seeds(seeds)


def _load_policy_checkpoint(path: Path, robot: str | None) -> dict[str, Any]:
    state = load_checkpoint(path)
    bundle_robot = state["policy"]["robot"]
    if robot is not None and bundle_robot != robot:
        raise ValueError(f"{path} holds a {bundle_robot} policy, the selection's robot is {robot!r}")
    return state


def _progress_bar(total: int):
    from tqdm.auto import tqdm

    return tqdm(total=total, unit="checkpoint", desc="scoring kept checkpoints")


# ------------------------------------------------------------------------------------------------- reading it back
def selection_path(run_dir: str | Path, protocol: str) -> Path:
    """``<run_dir>/checkpoint_selection_<protocol>.json`` (:data:`SELECTION_JSON`), where the recipe writes by
    default."""
    return Path(run_dir) / SELECTION_JSON.format(protocol=protocol)


def read_selection(path: str | Path) -> dict[str, Any]:
    """A selection's JSON (:meth:`CheckpointSelection.to_dict`) read back; ValueError naming the file when it is not
    JSON or not a checkpoint selection."""
    path = Path(path)
    try:
        record = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise ValueError(f"{path} is not JSON ({error})") from None
    if not isinstance(record, dict) or not {"checkpoints", "chosen"} <= record.keys():
        raise ValueError(f"{path} is not a checkpoint selection (no 'checkpoints' and 'chosen')")
    return record


@dataclass(frozen=True)
class SelectedCheckpoint:
    """The checkpoint that a selection (its JSON, ``source``) chose: its path and frames, its scores on the selection
    seeds it was chosen on, and its held-out scores (None when the selection did not measure them)."""

    path: Path
    frames: int
    selection: SeedScores
    held_out: SeedScores | None
    source: Path


def selected_checkpoint(
    run_dir: str | Path, protocol: str, *, robot: str | None = None, duration: float | None = None
) -> SelectedCheckpoint:
    """The checkpoint that ``recipes/select_checkpoint.py`` chose for ``run_dir`` under ``protocol``, read from
    :func:`selection_path`.

    ValueError (naming the file and what to do) when there is no selection, when it is not one, when it was made for
    another robot, protocol or trial ``duration`` (None: the protocol's), or when the chosen checkpoint is gone or was
    written again since it was chosen (its size or modification time differ): the choice is then stale.
    """
    protocol = get_protocol(protocol).name
    duration = check_duration(duration, protocol)
    path = selection_path(run_dir, protocol)
    rerun = f"choose it with: python recipes/select_checkpoint.py run={run_dir} protocol={protocol}"
    if not path.is_file():
        raise ValueError(f"run {run_dir}: no checkpoint selection {path.name}; {rerun}")
    record = read_selection(path)
    expected = {"robot": robot, "protocol": protocol, "duration": duration}
    for key, value in expected.items():
        if value is not None and record.get(key) != value:
            raise ValueError(f"{path} was made with {key}={record.get(key)!r}, not {value!r}; {rerun}")
    chosen = record["chosen"]
    checkpoint = Path(chosen["path"])
    if not checkpoint.is_file():
        raise ValueError(f"{path} chose {checkpoint}, which is gone; {rerun}")
    if KeptCheckpoint.of(checkpoint, int(chosen["frames"])).identity != _recorded_identity(chosen):
        raise ValueError(f"{path} chose {checkpoint}, which was written again since (size or time differ); {rerun}")
    held_out = record.get("held_out")
    return SelectedCheckpoint(
        path=checkpoint,
        frames=int(chosen["frames"]),
        selection=SeedScores.from_dict(chosen),
        held_out=None if not held_out else SeedScores.from_dict(held_out),
        source=path,
    )
