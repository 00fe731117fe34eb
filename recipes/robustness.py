"""Score policies on a fixed, seeded set of perturbed plants under the hardware protocol; JSON, CSV and a plot.

    python recipes/robustness.py robot=acrobot seeds=[0,1] output=robustness/acrobot.json
    python recipes/robustness.py robot=pendubot policies=[pretrained:pendubot,lqr] labels=[ours,LQR] \\
        perturbations.parameter_range=[0.9,1.1] perturbations.n_random=8

Each perturbation changes the simulated plant only; the controllers, the reset wrapper's gravity compensation and
the score keep the protocol's nominal model (``configs/robustness.yaml``, docs/hardware_stage.md). Exit status: 0 ok,
2 bad input (a range, a policy spec, the robot, seeds, ...: nothing runs), 3 a trial reached a non-finite state
(the results are still written, the trial flagged).
"""

from __future__ import annotations

import json
from pathlib import Path

import hydra
import torch
from omegaconf import DictConfig, ListConfig, OmegaConf

from areapo_torchrl.evaluation import check_robot, get_protocol, load_controller
from areapo_torchrl.evaluation.recipe_cli import EXIT_BAD_INPUT, EXIT_NONFINITE, EXIT_OK, exit_with, fail
from areapo_torchrl.evaluation.robustness import PerturbationRanges, evaluate_robustness, perturbation_set
from areapo_torchrl.evaluation.schedule import check_seeds


def _label(spec: str) -> str:
    """A policy's default name: a file's stem, else the spec itself."""
    return Path(spec).stem if spec.endswith((".npz", ".pt")) else spec


def _plain(value):
    return OmegaConf.to_container(value, resolve=True) if OmegaConf.is_config(value) else value


def run(cfg: DictConfig) -> int:
    """The recipe; returns the exit status."""
    p = cfg.perturbations
    try:
        robot = check_robot(cfg.robot.name)
        protocol = get_protocol(cfg.protocol)
        seeds = check_seeds(list(cfg.seeds) if isinstance(cfg.seeds, ListConfig) else cfg.seeds)
        ranges = PerturbationRanges(
            parameters=tuple(_plain(p.parameters)),
            parameter_range=_plain(p.parameter_range),
            friction_range=_plain(p.friction_range),
            torque_gain_range=_plain(p.torque_gain_range),
            delay_range=_plain(p.delay_range),
        )
        perturbations = perturbation_set(ranges, n_random=_plain(p.n_random), seed=_plain(p.seed))
        specs = _plain(cfg.policies)
        if isinstance(specs, str) or not isinstance(specs, list) or not specs:
            raise ValueError(f"policies must be a non-empty list of controller specs, got {specs!r}")
        labels = [_label(str(s)) for s in specs] if cfg.labels is None else [str(x) for x in cfg.labels]
        if len(labels) != len(specs) or len(set(labels)) != len(labels):
            raise ValueError(f"labels must be {len(specs)} distinct names (one per policy), got {labels!r}")
        policies = dict(zip(labels, (str(s) for s in specs)))
        controllers = {k: load_controller(v, robot, plant=protocol.plant) for k, v in policies.items()}
    except (ValueError, TypeError, RuntimeError) as error:
        return fail(str(error), EXIT_BAD_INPUT)
    if cfg.threads is not None:
        torch.set_num_threads(int(cfg.threads))
    output = Path(cfg.output)
    output.parent.mkdir(parents=True, exist_ok=True)
    print(f"{robot}, {protocol.name}: {len(perturbations)} plants × {len(seeds)} seeds × {len(controllers)} policies")
    result = evaluate_robustness(
        controllers, robot, perturbations, seeds, protocol=protocol, duration=float(cfg.duration),
        progress=bool(cfg.progress),
    )
    summary = result.to_dict()
    summary["policy_specs"] = {k: str(v) for k, v in policies.items()}
    summary["config"] = OmegaConf.to_container(cfg, resolve=True)
    output.write_text(json.dumps(summary, indent=1))
    stem = output.with_suffix("")
    result.write_csv(f"{stem}.csv")
    result.plot(f"{stem}.png")
    Path(f"{stem}.md").write_text(result.table(markdown=True) + "\n")
    print(result.table())
    print("wall time [s]: " + ", ".join(f"{k} {v:.0f}" for k, v in result.wall_time.items()))
    print(f"results: {output}, {stem}.csv, {stem}.png, {stem}.md")
    bad = [r for r in result.rows if r["nonfinite_time"] is not None]
    if bad:
        cells = sorted({(r["policy"], r["perturbation"], r["seed"]) for r in bad})
        return fail(f"non-finite states in {len(bad)} trial(s) {cells}; results written to {output}", EXIT_NONFINITE)
    return EXIT_OK


@hydra.main(version_base=None, config_path="../configs", config_name="robustness")
def main(cfg: DictConfig) -> None:
    exit_with(run(cfg))


if __name__ == "__main__":
    main()
