"""Export a policy as a RealAIGym (AI Olympics) leaderboard controller: ``con_<name>.py`` + ``<name>_policy.npz``.

    python recipes/export_realaigym.py pretrained:pendubot --robot pendubot --output submission/ \\
        --name areapo_torchrl --username my-github-name
    python recipes/export_realaigym.py outputs/<run>/checkpoints/best.pt --robot acrobot --output hw/ --stage hardware

POLICY is any ``load_controller`` spec: a checkpoint, ``pretrained:<robot>``, a released ``*.npz`` policy. The
controller file needs only numpy and the ``double_pendulum`` package; copy both files into the organisers' folder
(``leaderboard/<robot>/simulation_v3`` for ``--stage sim``, ``experiments/icra_2025`` for ``--stage hardware``), where
they run ``python calculate_leaderboard_score.py con_<name>.py`` (see ``docs/leaderboard.md``). Exit status 2 on bad
input (unknown spec, a name that is no Python identifier, an existing file without ``--force``, ...).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from areapo_torchrl.export.realaigym import (
    DEFAULT_DESCRIPTION,
    DEFAULT_NAME,
    DEFAULT_SIMPLE_NAME,
    STAGES,
    export_realaigym,
)
from areapo_torchrl.robots import AI_OLYMPICS_ROBOTS


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="export_realaigym.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("policy", help="a load_controller spec: checkpoint, pretrained:<robot>, released *.npz")
    parser.add_argument("--robot", required=True, choices=AI_OLYMPICS_ROBOTS)
    parser.add_argument("--output", required=True, type=Path, help="folder for con_<name>.py and <name>_policy.npz")
    parser.add_argument("--name", default=DEFAULT_NAME, help=f"controller name, a Python identifier ({DEFAULT_NAME})")
    parser.add_argument("--stage", default="sim", choices=STAGES, help="sim (simulation_v3) or hardware (icra_2025)")
    parser.add_argument("--force", action="store_true", help="overwrite existing output files")
    parser.add_argument("--username", default="", help="your GitHub user name (leaderboard_config)")
    parser.add_argument("--description", default=DEFAULT_DESCRIPTION, help="short description, <= 100 chars, no ','")
    parser.add_argument("--simple-name", default=DEFAULT_SIMPLE_NAME, help="the name the leaderboard shows")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        export = export_realaigym(
            args.policy,
            args.robot,
            args.output,
            name=args.name,
            stage=args.stage,
            force=args.force,
            username=args.username,
            description=args.description,
            simple_name=args.simple_name,
        )
    except (ValueError, FileExistsError, NotADirectoryError) as error:  # CheckpointError is a ValueError
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(f"wrote {export.controller_file} and {export.weights_file}")
    print(f"submit: copy both into {export.folder}/ of the double_pendulum repository; there: {export.command}")
    if not args.username:
        print("note: leaderboard_config has no username; pass --username <your GitHub user name>")
    return 0


if __name__ == "__main__":
    sys.exit(main())
