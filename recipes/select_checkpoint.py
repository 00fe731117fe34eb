"""Choose a training run's checkpoint on selection seeds, then report it on held-out seeds; JSON, a markdown table
and a plot of score vs frames.

    python recipes/select_checkpoint.py run=/work/runs/acrobot_hw protocol=hardware_2025 min_frames=40000000
    python recipes/select_checkpoint.py run=outputs/pendubot selection_seeds=3 score_held_out=false output=sel.json

Every kept checkpoint (``checkpoints/kept/<frames>.pt``, written with ``checkpoint.keep=true``) in the frame range is
scored on the official schedules of the selection seeds (default 0–9); the best mean is chosen and then scored on the
held-out seeds (default 10–19). The output JSON is rewritten after each checkpoint, and a later run of the same
command scores only the checkpoints it has not seen (``configs/select_checkpoint.yaml``, docs/training.md). Exit
status: 0 ok, 2 bad input (no kept checkpoints in the range, overlapping seed sets, another robot's checkpoint, ...:
nothing is evaluated), 3 a trial reached a non-finite state (the results are still written).
"""

from __future__ import annotations

import json
from pathlib import Path

import hydra
import torch
from omegaconf import DictConfig, ListConfig, OmegaConf

from areapo_torchrl.checkpoint import atomic_write_text, load_checkpoint
from areapo_torchrl.evaluation.checkpoint_selection import (
    CheckpointSelection,
    kept_checkpoints,
    read_selection,
    select_checkpoint,
    selection_path,
)
from areapo_torchrl.evaluation.recipe_cli import (
    EXIT_BAD_INPUT,
    EXIT_NONFINITE,
    EXIT_OK,
    backend_arguments,
    exit_with,
    fail,
)


def _seeds(value):
    return list(value) if isinstance(value, ListConfig) else value


def _protocol(cfg: DictConfig) -> str:
    """``protocol``, else the run's training-time ``eval.protocol`` (read from its first kept checkpoint)."""
    if cfg.protocol is not None:
        return cfg.protocol
    first = kept_checkpoints(cfg.run, cfg.min_frames, cfg.max_frames)[0]
    protocol = load_checkpoint(first.path)["config"].get("eval", {}).get("protocol")
    if protocol is None:
        raise ValueError(f"{first.path} records no eval.protocol: pass protocol=sim_2025 or protocol=hardware_2025")
    return protocol


def _previous(output: Path) -> dict | None:
    """The earlier selection at ``output`` (None when there is none); ValueError naming it when it is not one."""
    if not output.is_file():
        return None
    try:
        return read_selection(output)
    except ValueError as error:
        raise ValueError(f"output {error}; move it away or pass reuse=false") from None


def _write(selection: CheckpointSelection, output: Path, cfg: DictConfig) -> None:
    summary = selection.to_dict()
    summary["config"] = OmegaConf.to_container(cfg, resolve=True)
    atomic_write_text(json.dumps(summary, indent=1), output)


def run(cfg: DictConfig) -> int:
    """The recipe; returns the exit status."""
    if OmegaConf.is_missing(cfg, "run"):
        return fail("run is required: run=RUN_DIR (a run dir of recipes/train.py with checkpoint.keep=true)",
                    EXIT_BAD_INPUT)
    if cfg.threads is not None:
        torch.set_num_threads(int(cfg.threads))
    try:
        protocol = _protocol(cfg)
        output = Path(cfg.output) if cfg.output is not None else selection_path(cfg.run, protocol)
        previous = _previous(output) if cfg.reuse else None
        selection = select_checkpoint(
            cfg.run,
            OmegaConf.select(cfg, "robot.name"),
            protocol=protocol,
            selection_seeds=_seeds(cfg.selection_seeds),
            held_out_seeds=_seeds(cfg.held_out_seeds),
            score_held_out=bool(cfg.score_held_out),
            min_frames=cfg.min_frames,
            max_frames=cfg.max_frames,
            duration=cfg.duration,
            device=cfg.device,
            **backend_arguments(cfg),
            previous=previous,
            progress=bool(cfg.progress),
            report=None if cfg.progress else print,
            on_scored=lambda partial: _write(partial, output, cfg),
        )
    except (ValueError, TypeError, ImportError) as error:  # CheckpointError: a ValueError; ImportError: no Ray
        return fail(str(error), EXIT_BAD_INPUT)
    _write(selection, output, cfg)
    stem = output.with_suffix("")
    table = selection.markdown()
    atomic_write_text(table, f"{stem}.md")
    selection.plot(f"{stem}.png")
    print(table)
    print(selection.describe())
    print(f"results: {output}, {stem}.md, {stem}.png")
    nonfinite = [row.frames for row in selection.rows if row.scores.n_nonfinite]
    if selection.held_out is not None and selection.held_out.n_nonfinite:
        nonfinite.append("held out")
    if nonfinite:
        return fail(f"non-finite states in trials of the checkpoints at frames {nonfinite}; results written to "
                    f"{output}", EXIT_NONFINITE)
    return EXIT_OK


@hydra.main(version_base=None, config_path="../configs", config_name="select_checkpoint")
def main(cfg: DictConfig) -> None:
    exit_with(run(cfg))


if __name__ == "__main__":
    main()
