"""Evaluate a controller under the AI Olympics 2025 (ICRA) protocol and save JSON, a table and plots.

    python recipes/evaluate.py robot=acrobot policy=<spec> seeds=[0,1,2] schedule=official output=results/acrobot.json
    python recipes/evaluate.py robot=acrobot policy=<spec> seeds=1000 backend=ray   # the seeds sharded over Ray

``policy`` is ``zero``, ``lqr``, ``pretrained:<robot>``, a released ``*.npz`` policy or a checkpoint holding a policy
bundle under ``"policy"`` (see ``configs/evaluate.yaml``). Exit status: 0 ok, 2 bad input (policy spec, robot,
seeds, ...), 3 a trial reached a non-finite state (the results are still written).
"""

from __future__ import annotations

import json
from pathlib import Path

import hydra
import torch
from omegaconf import DictConfig, ListConfig, OmegaConf

from areapo_torchrl.evaluation import (
    check_robot,
    evaluate,
    get_protocol,
    load_controller,
    make_schedule,
)
from areapo_torchrl.evaluation.animation import animate_trial
from areapo_torchrl.evaluation.plots import plot_recovery, plot_scores, plot_timeseries
from areapo_torchrl.evaluation.recipe_cli import (
    EXIT_BAD_INPUT,
    EXIT_NONFINITE,
    EXIT_OK,
    backend_arguments,
    exit_with,
    fail,
)
from areapo_torchrl.evaluation.schedule import check_seeds


def _policy_label(spec: str) -> str:
    """A short name for titles: a path's file name, else the spec itself."""
    return Path(spec).name if ("/" in spec or spec.endswith((".npz", ".pt"))) else spec


def run(cfg: DictConfig) -> int:
    """The recipe; returns the exit status."""
    seeds_cfg = cfg.seeds
    seeds_value = list(seeds_cfg) if isinstance(seeds_cfg, ListConfig) else seeds_cfg
    try:
        robot = check_robot(cfg.robot.name)
        protocol = get_protocol(cfg.protocol)
        seeds = check_seeds(seeds_value)
        schedule = make_schedule(cfg.schedule, seeds, protocol)
        device = None if cfg.device is None else torch.device(cfg.device)
        controller = load_controller(cfg.policy, robot, device=device, plant=protocol.plant)
    except (ValueError, TypeError, RuntimeError) as error:
        return fail(str(error), EXIT_BAD_INPUT)
    if cfg.threads is not None:
        torch.set_num_threads(int(cfg.threads))
    output = Path(cfg.output)
    output.parent.mkdir(parents=True, exist_ok=True)
    n_trials = len(seeds)
    record = None
    if cfg.plots.enabled or cfg.gif.enabled:
        record = list(range(min(n_trials, int(cfg.plots.max_recorded_trials))))
    try:
        result = evaluate(
            controller,
            robot,
            seeds,
            schedule=schedule,
            protocol=protocol,
            duration=float(cfg.duration),
            device=device,
            progress=bool(cfg.progress),
            record=record,
            **backend_arguments(cfg),
        )
    except (ValueError, ImportError) as error:  # ImportError: backend=ray without the 'distributed' extra
        return fail(str(error), EXIT_BAD_INPUT)
    summary = result.to_dict()
    summary["controller"] = str(cfg.policy)
    summary["schedule"] = str(cfg.schedule)
    summary["config"] = OmegaConf.to_container(cfg, resolve=True)
    output.write_text(json.dumps(summary, indent=1))
    print(
        f"{robot}, {protocol.name}, policy={cfg.policy}, {n_trials} trial(s) of {cfg.duration:g} s "
        f"in {result.wall_time:.1f} s"
    )
    print(result.table())
    print(f"results: {output}")
    stem = output.with_suffix("")
    if record:
        best = max(record, key=lambda i: result.score[i])
        series = result.trajectories.trial(best)
        policy = _policy_label(str(cfg.policy))
        label = f"{robot}, {policy}, seed {seeds[best]}: score {result.score[best]:.3f}"
        if cfg.plots.enabled:
            plot_timeseries(
                series["t"],
                series["states"],
                series["torques"],
                series["reset_mode"],
                f"{stem}_timeseries.png",
                torque_limit=protocol.pid_torque_limit,
                title=label,
            )
            plot_scores(
                result.score,
                f"{stem}_scores.png",
                labels=seeds,
                title=f"{robot}, {policy}: mean {result.mean_score:.3f}",
            )
            plot_recovery(result.recovery, f"{stem}_recovery.png", title=f"{robot}, {policy}, {protocol.name}")
            print(f"plots: {stem}_timeseries.png, {stem}_scores.png, {stem}_recovery.png")
        if cfg.gif.enabled:
            gif = animate_trial(
                series["t"],
                series["states"],
                f"{stem}_best.gif",
                plant=protocol.plant_params(),
                reset_mode=series["reset_mode"],
                fps=int(cfg.gif.fps),
                start=float(cfg.gif.start),
                duration=None if cfg.gif.duration is None else float(cfg.gif.duration),
                title=label,
            )
            print(f"animation: {gif}")
    if not result.all_finite:
        bad = [seeds[i] for i in range(n_trials) if result.trials()[i]["nonfinite_time"] is not None]
        return fail(f"non-finite states in the trials of seeds {bad}; results written to {output}", EXIT_NONFINITE)
    return EXIT_OK


@hydra.main(version_base=None, config_path="../configs", config_name="evaluate")
def main(cfg: DictConfig) -> None:
    exit_with(run(cfg))


if __name__ == "__main__":
    main()
