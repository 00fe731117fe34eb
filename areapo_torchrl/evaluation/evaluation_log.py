"""The evaluation log of a training run: ``<run dir>/evaluations.csv``, one row per periodic evaluation.

Columns, in this order: ``frames``, ``iteration``, ``wall_time_s`` (wall-clock seconds since the run's set-up
finished; a resumed run continues from its checkpoint's value, or from 0 when the checkpoint has none, as those
written before this log existed), then the evaluator's metrics in
the order it returns them (``eval.kind=realai``: ``score``, ``uptime``, ``n_swingups``, ``forced_position``,
``forced_velocity``; ``mean_reward``: ``score``, ``mean_reward``). The header is written with the first row; every
row is appended, flushed and fsynced as it is written, so a crash loses nothing already logged.
:func:`read_evaluation_log` reads a log back (e.g. for :func:`areapo_torchrl.evaluation.plots.plot_learning_curve`).

A resumed run whose evaluator returns metrics that the log lacks (a log written before ``forced_position`` and
``forced_velocity`` existed) rewrites the log once, atomically, with the new columns, ``nan`` in the rows before.

A run resumed into a new run dir from another run's checkpoint starts its log with the learning curve it continues:
:func:`evaluation_history` of the other run's log (found by :func:`run_dir_of_checkpoint`) up to the checkpoint's
frames, written by :meth:`EvaluationLog.inherit`. Each run dir's log is then its policy's whole learning curve, as
for a run resumed in its own dir.
"""

from __future__ import annotations

import csv
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

__all__ = [
    "CURVE_COLUMNS",
    "EVALUATIONS_CSV",
    "RUN_COLUMNS",
    "EvaluationLog",
    "evaluation_history",
    "evaluation_lineage",
    "read_evaluation_log",
    "run_dir_of_checkpoint",
]

#: file name of the log inside a run dir
EVALUATIONS_CSV = "evaluations.csv"
#: the columns before the evaluator's metrics
RUN_COLUMNS = ("frames", "iteration", "wall_time_s")
#: the columns of a learning curve (a seed study's, a checkpoint selection's plot)
CURVE_COLUMNS = ("frames", "wall_time_s", "score")


class EvaluationLog:
    """Appends one row per evaluation to the csv at ``path`` (header with the first row; the module docstring).

    The columns are fixed by the first row (or by the header of a non-empty file already at ``path``); a later
    evaluation that returns other metrics raises ValueError rather than shift the columns, unless it only adds
    columns to a log that already exists: that log is migrated (module docstring).
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        self.columns: tuple[str, ...] | None = None

    def write(self, *, frames: int, iteration: int, wall_time_s: float, scores: Mapping[str, float]) -> None:
        """Appends the row ``frames, iteration, wall_time_s, *scores.values()`` and flushes it to disk."""
        clash = [name for name in scores if name in RUN_COLUMNS]
        if clash:
            raise ValueError(f"evaluation metrics may not be named like the run columns {list(RUN_COLUMNS)}: {clash}")
        row = {"frames": int(frames), "iteration": int(iteration), "wall_time_s": float(wall_time_s)}
        row.update({name: float(value) for name, value in scores.items()})
        write_header = False
        if self.columns is None:
            existing = self._existing_header()
            write_header = existing is None
            self.columns = tuple(row) if existing is None else existing
            if existing is not None and set(existing) < set(row):
                self._add_columns(tuple(row))
        if tuple(row) != self.columns:
            raise ValueError(
                f"{self.path}: this evaluation's columns {list(row)} differ from the log's {list(self.columns)}"
            )
        with self.path.open("a", newline="") as file:
            writer = csv.writer(file)
            if write_header:
                writer.writerow(self.columns)
            writer.writerow(row.values())
            file.flush()
            os.fsync(file.fileno())

    def inherit(self, rows: Sequence[Mapping[str, float]]) -> bool:
        """Starts an empty (or absent) log with ``rows`` (``{column: value}``, the columns of the first row, in its
        order), written at once and atomically; returns False and writes nothing when the log already has rows or
        ``rows`` is empty. ``frames`` and ``iteration`` are written as integers."""
        if not rows or self._existing_header() is not None:
            return False
        columns = tuple(rows[0])
        if columns[: len(RUN_COLUMNS)] != RUN_COLUMNS or any(tuple(row) != columns for row in rows):
            raise ValueError(
                f"{self.path}: inherited rows must share one set of columns starting with {list(RUN_COLUMNS)}, "
                f"got {sorted({tuple(row) for row in rows})}"
            )
        self._write_atomically(columns, [[_cell(name, row[name]) for name in columns] for row in rows])
        self.columns = columns
        return True

    def _add_columns(self, columns: tuple[str, ...]) -> None:
        """Rewrites the log with ``columns`` (a superset of its own), ``nan`` where its rows lack one; atomically:
        the old log stays whole until the new one replaces it."""
        with self.path.open(newline="") as file:
            rows = list(csv.DictReader(file))
        self._write_atomically(columns, [[row.get(name, "nan") for name in columns] for row in rows])
        self.columns = columns

    def _write_atomically(self, columns: Sequence[str], rows: Sequence[Sequence[Any]]) -> None:
        """The whole log (header ``columns``, then ``rows``) through a staging file: the old log stays whole until
        the new one replaces it."""
        staging = self.path.with_name(f".{self.path.name}.staging")
        with staging.open("w", newline="") as file:
            writer = csv.writer(file)
            writer.writerow(columns)
            writer.writerows(rows)
            file.flush()
            os.fsync(file.fileno())
        os.replace(staging, self.path)

    def _existing_header(self) -> tuple[str, ...] | None:
        if not self.path.is_file() or self.path.stat().st_size == 0:
            return None
        with self.path.open(newline="") as file:
            return tuple(next(csv.reader(file), ()))


def read_evaluation_log(
    source: str | os.PathLike, *, required: Sequence[str] = ("frames", "score")
) -> list[dict[str, float]]:
    """The rows of an evaluation log as ``{column: float}`` dicts, in file order.

    ``source`` is the csv or a run dir holding :data:`EVALUATIONS_CSV`. Raises ``FileNotFoundError`` when there
    is no such file, and ValueError naming the file when it lacks a ``required`` column, has no rows, or holds a
    non-numeric value.
    """
    path = Path(source)
    if path.is_dir():
        path = path / EVALUATIONS_CSV
    if not path.is_file():
        raise FileNotFoundError(f"no evaluation log at {path} (neither a csv nor a run dir with {EVALUATIONS_CSV})")
    with path.open(newline="") as file:
        reader = csv.DictReader(file)
        header = list(reader.fieldnames or [])
        missing = [name for name in required if name not in header]
        if missing:
            raise ValueError(f"{path} lacks the column(s) {missing} of an evaluation log; its columns are {header}")
        rows = []
        for record in reader:
            try:
                rows.append({name: float(value) for name, value in record.items()})
            except (TypeError, ValueError):
                raise ValueError(
                    f"{path}, line {reader.line_num}: expected one number per column {header}, got {record}"
                ) from None
    if not rows:
        raise ValueError(f"{path} holds no evaluations (only a header)")
    return rows


def _cell(name: str, value: float) -> int | float:
    return int(value) if name in ("frames", "iteration") else float(value)


def evaluation_history(rows: Sequence[Mapping[str, float]], frames: int) -> list[dict[str, float]]:
    """The learning curve that a run resumed from a checkpoint at ``frames`` continues: the rows of
    :func:`evaluation_lineage` at or before ``frames``."""
    return [row for row in evaluation_lineage(rows) if row["frames"] <= frames]


def run_dir_of_checkpoint(checkpoint: str | os.PathLike, levels: int = 3) -> Path | None:
    """The run dir that wrote ``checkpoint``: its nearest ancestor, at most ``levels`` up (``<run>/checkpoints/
    last.pt``, ``<run>/checkpoints/kept/<frames>.pt``), that holds :data:`EVALUATIONS_CSV`; None if there is none."""
    parents = Path(checkpoint).resolve().parents
    return next((parent for parent in parents[:levels] if (parent / EVALUATIONS_CSV).is_file()), None)


def evaluation_lineage(rows: Sequence[Mapping[str, float]]) -> list[dict[str, float]]:
    """The rows (file order) that lead to the last one: a row drops every earlier row at the same or more frames.

    A run resumed from a checkpoint before its last evaluation appends evaluations of frames it had passed already;
    the earlier rows at those frames belong to the abandoned branch. The result has strictly increasing ``frames``.
    """
    lineage: list[dict[str, float]] = []
    for row in rows:
        while lineage and lineage[-1]["frames"] >= row["frames"]:
            lineage.pop()
        lineage.append(dict(row))
    return lineage
