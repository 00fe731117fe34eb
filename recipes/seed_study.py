"""Reliability across training seeds: score each run's chosen checkpoint on selection and held-out seeds, time the
runs to a threshold, and write JSON, a markdown table for the README and all learning curves on one plot.

    python recipes/seed_study.py robot=acrobot 'runs=[/work/runs/acrobot_one_run_seed*]' output=study/acrobot.json
    python recipes/seed_study.py robot=pendubot 'runs=[/work/runs/pendubot_one_run_seed*]' checkpoint=selected \\
        output=study/pendubot.json       # each run's checkpoint chosen by recipes/select_checkpoint.py
    python recipes/seed_study.py robot=acrobot protocol=hardware_2025 'runs=[RUN_A,RUN_B]' threshold=0.57 \\
        selection_seeds=3 'held_out_seeds=[10,11,12]' output=/tmp/study/hw_acrobot.json
    python recipes/seed_study.py robot=acrobot 'runs=[RUN_C]' checkpoint=selected \\
        'recorded=[study/acrobot.json]' output=study/acrobot_all.json   # + the runs of an earlier study, as scored

One run dir per training seed (``configs/seed_study.yaml``; docs/training.md#reliability-across-training-seeds). Exit
status: 0 ok, 2 bad input (a run without evaluations.csv or the checkpoint, another robot's run, overlapping seed sets,
an unknown protocol, ...: nothing is evaluated), 3 a trial reached a non-finite state (the results are still written).
"""

from __future__ import annotations

import json
from pathlib import Path

import hydra
import torch
from omegaconf import DictConfig, ListConfig, OmegaConf

from areapo_torchrl.evaluation import check_robot, get_protocol
from areapo_torchrl.evaluation.recipe_cli import (
    EXIT_BAD_INPUT,
    EXIT_NONFINITE,
    EXIT_OK,
    backend_arguments,
    exit_with,
    fail,
)
from areapo_torchrl.evaluation.seed_study import seed_study


def _seeds(value):
    return list(value) if isinstance(value, ListConfig) else value


def _paths(value):
    """A list of paths from the config (a list, one path, or null/empty: none)."""
    if value is None:
        return []
    return OmegaConf.to_container(value) if isinstance(value, ListConfig) else value


def _threshold(cfg: DictConfig, robot: str, protocol: str) -> float:
    """``threshold``, else ``levels[protocol][robot]``; ValueError when neither is set."""
    if cfg.threshold is not None:
        return cfg.threshold
    level = OmegaConf.select(cfg, f"levels.{protocol}.{robot}")
    if level is None:
        raise ValueError(f"no default threshold levels.{protocol}.{robot} in the config: pass threshold=<score>")
    return level


def run(cfg: DictConfig) -> int:
    """The recipe; returns the exit status."""
    recorded = _paths(cfg.recorded)
    if OmegaConf.is_missing(cfg, "runs") and not recorded:
        return fail("runs is required: runs=[RUN_DIR,...] (one run dir of recipes/train.py per training seed), "
                    "or recorded=[STUDY_JSON,...] (an earlier study's runs)", EXIT_BAD_INPUT)
    runs = [] if OmegaConf.is_missing(cfg, "runs") else _paths(cfg.runs)
    if cfg.threads is not None:
        torch.set_num_threads(int(cfg.threads))
    try:
        robot = check_robot(cfg.robot.name)
        protocol = get_protocol(cfg.protocol).name
        study = seed_study(
            runs,
            robot,
            threshold=_threshold(cfg, robot, protocol),
            checkpoint=cfg.checkpoint,
            protocol=protocol,
            selection_seeds=_seeds(cfg.selection_seeds),
            held_out_seeds=_seeds(cfg.held_out_seeds),
            duration=None if cfg.duration is None else cfg.duration,
            device=cfg.device,
            **backend_arguments(cfg),
            progress=bool(cfg.progress),
            reuse=bool(cfg.reuse),
            recorded=recorded,
            report=print,
        )
    except (ValueError, TypeError, ImportError) as error:  # CheckpointError: a ValueError; ImportError: no Ray
        return fail(str(error), EXIT_BAD_INPUT)
    output = Path(cfg.output)
    output.parent.mkdir(parents=True, exist_ok=True)
    stem = output.with_suffix("")
    summary = study.to_dict()
    summary["config"] = OmegaConf.to_container(cfg, resolve=True)
    output.write_text(json.dumps(summary, indent=1))
    table = study.markdown()
    Path(f"{stem}.md").write_text(table)
    study.plot(f"{stem}.png")
    print(table)
    print(f"results: {output}, {stem}.md, {stem}.png")
    bad = [
        (run["label"], name, run[name]["n_nonfinite"])
        for run in summary["runs"]
        for name in ("selection", "held_out")
        if run[name]["n_nonfinite"]
    ]
    if bad:
        return fail(f"non-finite states in trials (run, seed set, trials): {bad}; results written to {output}",
                    EXIT_NONFINITE)
    return EXIT_OK


@hydra.main(version_base=None, config_path="../configs", config_name="seed_study")
def main(cfg: DictConfig) -> None:
    exit_with(run(cfg))


if __name__ == "__main__":
    main()
