"""Plot the learning curves (evaluation score vs frames) of training runs from their ``evaluations.csv``.

    python recipes/plot_learning_curve.py outputs/<run>                      # -> learning_curve.png
    python recipes/plot_learning_curve.py RUN_DIR_OR_CSV [...] --labels a b \\
        --reference "released v3=0.763" --reference "report=0.752" --title pendubot --output curve.png

Each input is a run dir (``recipes/train.py`` writes ``<run dir>/evaluations.csv``) or the csv itself; its
label defaults to the run dir's name. Exit status 2 on bad input (a missing csv, one without the ``frames`` and
``score`` columns or without rows, labels that do not match the inputs, a malformed ``--reference``).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from areapo_torchrl.evaluation.evaluation_log import EVALUATIONS_CSV, read_evaluation_log
from areapo_torchrl.evaluation.plots import plot_learning_curve


def parse_reference(text: str) -> tuple[str, float]:
    """``"name=value"`` → ``(name, value)`` (the last ``=`` splits, so names may contain one)."""
    name, sep, value = text.rpartition("=")
    try:
        number = float(value)
    except ValueError:
        number = None
    if not sep or not name.strip() or number is None:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE with a number VALUE, got {text!r}")
    return name.strip(), number


def default_label(source: str) -> str:
    """The run dir's name (for ``<run dir>/evaluations.csv`` too), else the csv file's stem."""
    path = Path(source)
    if path.name == EVALUATIONS_CSV:
        return path.resolve().parent.name
    return path.resolve().name if path.is_dir() else path.stem


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="plot_learning_curve.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", metavar="RUN_DIR_OR_CSV", help="run dirs or evaluations.csv files")
    parser.add_argument("--labels", nargs="+", help="one label per input (default: the run dirs' names)")
    parser.add_argument(
        "--reference",
        action="append",
        type=parse_reference,
        default=[],
        metavar="NAME=VALUE",
        help='a dashed horizontal reference line, e.g. "released v3=0.763" (repeatable)',
    )
    parser.add_argument("--title", default=None, help="figure title")
    parser.add_argument("--output", default="learning_curve.png", help="the figure (default: %(default)s)")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Parses ``argv`` and writes the figure; returns 0, or exits with status 2 on bad input."""
    parser = build_parser()
    args = parser.parse_args(argv)
    labels = args.labels if args.labels is not None else [default_label(run) for run in args.runs]
    if len(labels) != len(args.runs):
        parser.error(f"got {len(labels)} labels {labels} for {len(args.runs)} inputs {args.runs}")
    if len(set(labels)) != len(labels):
        parser.error(f"the labels must be distinct, got {labels} (pass --labels)")
    references = dict(args.reference)
    if len(references) != len(args.reference):
        parser.error(f"the --reference names must be distinct, got {[name for name, _ in args.reference]}")
    try:
        curves = {label: read_evaluation_log(run) for label, run in zip(labels, args.runs)}
        output = plot_learning_curve(curves, args.output, title=args.title, reference_lines=references)
    except (FileNotFoundError, ValueError) as error:
        parser.exit(2, f"{parser.prog}: error: {error}\n")
    print(output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
