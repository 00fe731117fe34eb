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
"""

from __future__ import annotations

import csv
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

__all__ = [
    "CURVE_COLUMNS",
    "EVALUATIONS_CSV",
    "RUN_COLUMNS",
    "EvaluationLog",
    "evaluation_lineage",
    "read_evaluation_log",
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

    def _add_columns(self, columns: tuple[str, ...]) -> None:
        """Rewrites the log with ``columns`` (a superset of its own), ``nan`` where its rows lack one; atomically:
        the old log stays whole until the new one replaces it."""
        with self.path.open(newline="") as file:
            rows = list(csv.DictReader(file))
        staging = self.path.with_name(f".{self.path.name}.migrating")
        with staging.open("w", newline="") as file:
            writer = csv.writer(file)
            writer.writerow(columns)
            writer.writerows([row.get(name, "nan") for name in columns] for row in rows)
            file.flush()
            os.fsync(file.fileno())
        os.replace(staging, self.path)
        self.columns = columns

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
