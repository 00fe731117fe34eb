"""Robustness to model error: a policy's score on a fixed, seeded set of perturbed plants (docs/hardware_stage.md).

The real robot is not its identified model. Each :class:`Perturbation` changes the *simulated* plant of a protocol
(``hardware_2025``: design C.1 / model 1.0) by factors on its parameters, a torque gain and an actuation delay,
while the controller, the reset wrapper's gravity compensation and the score's kinematics keep the nominal model, as
on the robot. :func:`perturbation_set` builds the set from :class:`PerturbationRanges`:

* the nominal plant;
* one parameter at a time at both ends of ``parameter_range`` (default ×0.8 and ×1.2: masses, centre-of-mass
  distances, link and motor inertias, viscous damping);
* Coulomb friction (both joints) at both ends of ``friction_range`` (×0.5, ×2), the torque gain at both ends of
  ``torque_gain_range`` (×0.8, ×1.2), and each delay of ``delay_range`` other than 0 (1 and 2 control steps);
* optionally ``n_random`` plants with everything drawn at once (uniform in the ranges, from ``seed``).

:func:`evaluate_robustness` runs all perturbations × seeds of a policy as one batch (a
:class:`~.plant.PerturbedPlant` holds one parameter vector per trial). A trial that reaches a non-finite state keeps
its ``nonfinite_time`` in the rows and is counted per perturbation (``n_nonfinite``); it is never dropped.
"""

from __future__ import annotations

import csv
import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from areapo_torchrl.envs.dynamics import PlantParams
from areapo_torchrl.evaluation.controllers import check_robot, load_controller
from areapo_torchrl.evaluation.evaluator import evaluate
from areapo_torchrl.evaluation.plant import PerturbedPlant
from areapo_torchrl.evaluation.protocol import Protocol, get_protocol
from areapo_torchrl.evaluation.reset_controller import FORCED_RESET_CAUSES
from areapo_torchrl.evaluation.schedule import DisturbanceSchedule, check_seeds

__all__ = [
    "DEFAULT_PARAMETERS",
    "PLANT_PARAMETERS",
    "Perturbation",
    "PerturbationRanges",
    "RobustnessResult",
    "evaluate_robustness",
    "perturbation_set",
]

#: perturbable plant parameters: name -> (PlantParams field, joint index or None)
PLANT_PARAMETERS: dict[str, tuple[str, int | None]] = {
    "m1": ("m", 0),
    "m2": ("m", 1),
    "l1": ("l", 0),
    "l2": ("l", 1),
    "r1": ("r", 0),
    "r2": ("r", 1),
    "I1": ("I", 0),
    "I2": ("I", 1),
    "Ir": ("Ir", None),
    "b1": ("b", 0),
    "b2": ("b", 1),
    "cf1": ("cf", 0),
    "cf2": ("cf", 1),
}
#: a mass, length or inertia must stay > 0; the other parameters >= 0
_POSITIVE = ("m1", "m2", "l1", "l2", "I1", "I2")
#: what the default set scales by parameter_range: masses, CoM distances, link and motor inertias, damping
DEFAULT_PARAMETERS: tuple[str, ...] = ("m1", "m2", "r1", "r2", "I1", "I2", "Ir", "b1", "b2")


#: the per-trial row keys of the resets forced by each limit (:data:`.reset_controller.FORCED_RESET_CAUSES`)
_FORCED_KEYS: tuple[str, ...] = tuple(f"forced_{cause}" for cause in FORCED_RESET_CAUSES)


def _is_number(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


@dataclass(frozen=True)
class Perturbation:
    """One perturbed plant: ``scales`` (parameter name of :data:`PLANT_PARAMETERS` → factor on its nominal
    value), a ``torque_gain`` (applied torque = gain · command) and a ``delay`` of whole control steps."""

    name: str
    scales: Mapping[str, float] = field(default_factory=dict)
    torque_gain: float = 1.0
    delay: int = 0

    def __post_init__(self) -> None:
        unknown = sorted(set(self.scales) - set(PLANT_PARAMETERS))
        if unknown:
            raise ValueError(f"perturbation {self.name!r}: unknown plant parameters {unknown}; allowed: "
                             f"{list(PLANT_PARAMETERS)}")
        for key, factor in self.scales.items():
            low = "> 0" if key in _POSITIVE else ">= 0"
            if not _is_number(factor) or factor < 0 or (key in _POSITIVE and factor == 0):
                what = "a mass, length or inertia must stay positive" if key in _POSITIVE else "it must stay >= 0"
                raise ValueError(
                    f"perturbation {self.name!r}: scales.{key} must be a finite factor {low} ({what}), got {factor!r}"
                )
        if not _is_number(self.torque_gain) or self.torque_gain <= 0:
            raise ValueError(f"perturbation {self.name!r}: torque_gain must be a finite number > 0, "
                             f"got {self.torque_gain!r}")
        if isinstance(self.delay, bool) or not isinstance(self.delay, numbers.Integral) or self.delay < 0:
            raise ValueError(f"perturbation {self.name!r}: delay must be an int >= 0 (control steps), "
                             f"got {self.delay!r}")
        object.__setattr__(self, "scales", {k: float(v) for k, v in self.scales.items()})
        object.__setattr__(self, "torque_gain", float(self.torque_gain))
        object.__setattr__(self, "delay", int(self.delay))

    def plant(self, nominal: PlantParams) -> PlantParams:
        """``nominal`` with the scaled parameters."""
        changes: dict[str, Any] = {}
        for key, factor in self.scales.items():
            name, joint = PLANT_PARAMETERS[key]
            value = changes.get(name, getattr(nominal, name))
            if joint is None:
                changes[name] = value * factor
            else:
                pair = list(value)
                pair[joint] = pair[joint] * factor
                changes[name] = tuple(pair)
        return replace(nominal, **changes)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "scales": dict(self.scales), "torque_gain": self.torque_gain, "delay": self.delay}


def _range(name: str, value: Any, *, minimum: float, strict: bool, integer: bool = False) -> tuple[float, float]:
    """``value`` as a (low, high) pair, or a ValueError naming ``name`` and the allowed range."""
    bound = f"{'>' if strict else '>='} {minimum:g}"
    kind = "ints" if integer else "numbers"
    allowed = f"[low, high] with {bound} <= ... low <= high ({kind})".replace(" <= ... ", ", ")
    ok_type = (lambda v: isinstance(v, numbers.Integral) and not isinstance(v, bool)) if integer else _is_number
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) or len(value) != 2:
        raise ValueError(f"{name} must be {allowed}, got {value!r}")
    low, high = value
    if not (ok_type(low) and ok_type(high)):
        raise ValueError(f"{name} must be {allowed}, got {list(value)!r}")
    if low > high:
        raise ValueError(f"{name}: low {low!r} > high {high!r}; allowed: {allowed}")
    if low < minimum or (strict and low == minimum):
        raise ValueError(f"{name}: low {low!r} must be {bound}; allowed: {allowed}")
    return (int(low), int(high)) if integer else (float(low), float(high))


@dataclass(frozen=True)
class PerturbationRanges:
    """The ranges :func:`perturbation_set` spans (factors on the nominal values; delays in control steps).

    ``parameters`` are scaled one at a time to both ends of ``parameter_range`` (factors > 0, so masses, lengths
    and inertias stay positive); Coulomb friction (``cf1``, ``cf2`` together) to both ends of ``friction_range``
    (factors >= 0); the torque gain to both ends of ``torque_gain_range`` (> 0); ``delay_range`` gives whole
    control steps (ints >= 0). Bad values raise a ValueError naming the field and the allowed range.
    """

    parameters: tuple[str, ...] = DEFAULT_PARAMETERS
    parameter_range: tuple[float, float] = (0.8, 1.2)
    friction_range: tuple[float, float] = (0.5, 2.0)
    torque_gain_range: tuple[float, float] = (0.8, 1.2)
    delay_range: tuple[int, int] = (0, 2)

    def __post_init__(self) -> None:
        if isinstance(self.parameters, (str, bytes)) or not isinstance(self.parameters, Sequence):
            raise ValueError(f"parameters must be a list of names of {list(PLANT_PARAMETERS)}, got {self.parameters!r}")
        unknown = [p for p in self.parameters if p not in PLANT_PARAMETERS]
        if unknown:
            raise ValueError(f"parameters: unknown plant parameters {unknown}; allowed: {list(PLANT_PARAMETERS)}")
        object.__setattr__(self, "parameters", tuple(self.parameters))
        for name, minimum, strict, integer in (
            ("parameter_range", 0.0, True, False),
            ("friction_range", 0.0, False, False),
            ("torque_gain_range", 0.0, True, False),
            ("delay_range", 0, False, True),
        ):
            object.__setattr__(self, name, _range(name, getattr(self, name), minimum=minimum, strict=strict,
                                                  integer=integer))


def _label(factor: float) -> str:
    return f"×{factor:g}"


def perturbation_set(
    ranges: PerturbationRanges | None = None, *, n_random: int = 0, seed: int = 0
) -> list[Perturbation]:
    """The nominal plant, the one-at-a-time perturbations of ``ranges`` (module docstring) and ``n_random`` joint
    draws (every parameter, friction and gain uniform in its range, the delay uniform over its ints; numpy
    ``default_rng(seed)``, so the set is fixed by ``seed``)."""
    ranges = PerturbationRanges() if ranges is None else ranges
    if isinstance(n_random, bool) or not isinstance(n_random, numbers.Integral) or n_random < 0:
        raise ValueError(f"n_random must be an int >= 0, got {n_random!r}")
    out = [Perturbation("nominal")]
    ends = sorted(set(ranges.parameter_range) - {1.0})
    for key in ranges.parameters:
        out += [Perturbation(f"{key} {_label(f)}", {key: f}) for f in ends]
    for f in sorted(set(ranges.friction_range) - {1.0}):
        out.append(Perturbation(f"cf {_label(f)}", {"cf1": f, "cf2": f}))
    for f in sorted(set(ranges.torque_gain_range) - {1.0}):
        out.append(Perturbation(f"gain {_label(f)}", torque_gain=f))
    low, high = ranges.delay_range
    out += [Perturbation(f"delay {d}", delay=d) for d in range(low, high + 1) if d != 0]
    rng = np.random.default_rng(seed)
    for i in range(int(n_random)):
        scales = {key: float(rng.uniform(*ranges.parameter_range)) for key in ranges.parameters}
        friction = float(rng.uniform(*ranges.friction_range))
        scales.update(cf1=friction, cf2=friction)
        gain = float(rng.uniform(*ranges.torque_gain_range))
        out.append(Perturbation(f"random {i}", scales, gain, int(rng.integers(low, high + 1))))
    return out


@dataclass
class RobustnessResult:
    """Scores of policies over perturbations × seeds.

    ``rows``: one dict per trial ``{policy, perturbation, seed, score, uptime, nonfinite_time, abort_time,
    forced_position, forced_velocity}`` (times None where they did not happen; ``forced_*`` the resets that the
    position / velocity limit forced, :attr:`.EvaluationResult.forced_resets`); ``perturbations`` and ``policies``
    in their order.
    """

    robot: str
    protocol: str
    duration: float
    seeds: tuple[int, ...]
    perturbations: list[Perturbation]
    policies: list[str]
    rows: list[dict[str, Any]] = field(default_factory=list)
    wall_time: dict[str, float] = field(default_factory=dict)

    def summary(self) -> dict[str, dict[str, dict[str, float]]]:
        """``{policy: {perturbation: {"mean", "min", "drop", "n_nonfinite", "n_aborted", "forced_position",
        "forced_velocity"}}}``; ``drop`` = nominal mean − this mean (positive = worse than on the nominal plant);
        ``forced_*`` summed over the cell's trials."""
        out: dict[str, dict[str, dict[str, float]]] = {}
        for policy in self.policies:
            cells: dict[str, dict[str, float]] = {}
            for p in self.perturbations:
                rows = [r for r in self.rows if r["policy"] == policy and r["perturbation"] == p.name]
                scores = [r["score"] for r in rows]
                cells[p.name] = {
                    "mean": float(np.mean(scores)),
                    "min": float(np.min(scores)),
                    "n_nonfinite": sum(r["nonfinite_time"] is not None for r in rows),
                    "n_aborted": sum(r["abort_time"] is not None for r in rows),
                    **{key: sum(r[key] for r in rows) for key in _FORCED_KEYS},
                }
            nominal = cells[self.perturbations[0].name]["mean"]
            for cell in cells.values():
                cell["drop"] = nominal - cell["mean"]
            out[policy] = cells
        return out

    def overview(self) -> dict[str, dict[str, float]]:
        """Per policy: ``nominal`` score, ``mean`` over the perturbed plants, ``mean_drop`` and ``worst``."""
        out = {}
        for policy, cells in self.summary().items():
            perturbed = [c["mean"] for name, c in cells.items() if name != self.perturbations[0].name]
            nominal = cells[self.perturbations[0].name]["mean"]
            mean = float(np.mean(perturbed)) if perturbed else nominal
            out[policy] = {
                "nominal": nominal,
                "mean": mean,
                "mean_drop": nominal - mean,
                "worst": float(min(perturbed)) if perturbed else nominal,
                "n_nonfinite": sum(c["n_nonfinite"] for c in cells.values()),
            }
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "robot": self.robot,
            "protocol": self.protocol,
            "duration": self.duration,
            "seeds": list(self.seeds),
            "policies": list(self.policies),
            "perturbations": [p.to_dict() for p in self.perturbations],
            "overview": self.overview(),
            "summary": self.summary(),
            "wall_time": dict(self.wall_time),
            "trials": list(self.rows),
        }

    def write_csv(self, path: str | Path) -> Path:
        """One row per trial (the ``rows``), with the perturbation's scales, gain and delay spelled out."""
        path = Path(path)
        spec = {p.name: p for p in self.perturbations}
        fields = ["policy", "perturbation", "seed", "score", "uptime", "nonfinite_time", "abort_time", *_FORCED_KEYS,
                  "torque_gain", "delay", *PLANT_PARAMETERS]
        with path.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=fields)
            writer.writeheader()
            for row in self.rows:
                p = spec[row["perturbation"]]
                scales = {k: p.scales.get(k, 1.0) for k in PLANT_PARAMETERS}
                writer.writerow({**row, "torque_gain": p.torque_gain, "delay": p.delay, **scales})
        return path

    def table(self, markdown: bool = False) -> str:
        """Mean score per perturbation (rows) and policy (columns); a ``*n`` marks n non-finite trials."""
        summary = self.summary()
        width = max(len("mean (perturbed)"), *(len(p.name) for p in self.perturbations))
        cols = [max(len(policy), 7) for policy in self.policies]
        lines = []
        if markdown:
            lines.append("| perturbation | " + " | ".join(self.policies) + " |")
            lines.append("|---|" + "---|" * len(self.policies))
        else:
            lines.append(f"{'perturbation':<{width}}  " + "  ".join(f"{p:>{c}}" for p, c in zip(self.policies, cols)))

        def cell(policy: str, name: str) -> str:
            c = summary[policy][name]
            return f"{c['mean']:.3f}" + (f" *{c['n_nonfinite']}" if c["n_nonfinite"] else "")

        for p in self.perturbations:
            values = [cell(policy, p.name) for policy in self.policies]
            if markdown:
                lines.append(f"| {p.name} | " + " | ".join(values) + " |")
            else:
                lines.append(f"{p.name:<{width}}  " + "  ".join(f"{v:>{c}}" for v, c in zip(values, cols)))
        overview = self.overview()
        for label, key in (("mean (perturbed)", "mean"), ("mean drop", "mean_drop"), ("worst", "worst")):
            values = [f"{overview[policy][key]:.3f}" for policy in self.policies]
            if markdown:
                lines.append(f"| **{label}** | " + " | ".join(values) + " |")
            else:
                lines.append(f"{label:<{width}}  " + "  ".join(f"{v:>{c}}" for v, c in zip(values, cols)))
        return "\n".join(lines)

    def plot(self, path: str | Path, title: str | None = None) -> Path:
        """Score vs perturbation, one marker series per policy, the nominal scores as dashed lines (PNG)."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        summary = self.summary()
        names = [p.name for p in self.perturbations]
        y = np.arange(len(names))
        fig, ax = plt.subplots(figsize=(7.5, 0.28 * len(names) + 1.6))
        offsets = np.linspace(-0.25, 0.25, len(self.policies)) if len(self.policies) > 1 else [0.0]
        for policy, offset, colour in zip(self.policies, offsets, plt.rcParams["axes.prop_cycle"].by_key()["color"]):
            means = [summary[policy][n]["mean"] for n in names]
            mins = [summary[policy][n]["min"] for n in names]
            ax.scatter(means, y + offset, s=18, color=colour, label=policy, zorder=3)
            ax.hlines(y + offset, mins, means, color=colour, lw=0.8, alpha=0.6)
            ax.axvline(summary[policy][names[0]]["mean"], color=colour, ls="--", lw=0.8)
            bad = [i for i, n in enumerate(names) if summary[policy][n]["n_nonfinite"]]
            if bad:
                ax.scatter([means[i] for i in bad], y[bad] + offset, marker="x", s=40, color="k", zorder=4)
        ax.set_yticks(y, names)
        ax.invert_yaxis()
        ax.set_xlabel(f"RealAI score ({self.protocol}, mean of {len(self.seeds)} seeds; line to the worst seed)")
        ax.set_xlim(0, 1)
        ax.grid(axis="x", alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
        ax.set_title(title or f"{self.robot}: score vs plant perturbation")
        fig.tight_layout()
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=120)
        plt.close(fig)
        return path


def evaluate_robustness(
    policies: Mapping[str, Any],
    robot: str,
    perturbations: Sequence[Perturbation] | None = None,
    seeds: Sequence[int] | int = (0, 1),
    *,
    protocol: str | Protocol = "hardware_2025",
    duration: float | None = None,
    progress: bool = False,
) -> RobustnessResult:
    """Score each of ``policies`` (label → controller spec of :func:`~.controllers.load_controller`, or a batched
    controller) on every perturbation × seed of the protocol, one batch of ``len(perturbations)·len(seeds)`` trials
    per policy (official schedules; perturbation-major order). ``perturbations`` default to
    :func:`perturbation_set` ``()``; the first one should be the nominal plant (``drop`` is measured from it).

    Everything is checked (robot, protocol, seeds, the perturbed plants, every policy spec) before anything runs.
    """
    check_robot(robot)
    protocol = get_protocol(protocol)
    seeds = check_seeds(seeds)
    perturbations = perturbation_set() if perturbations is None else list(perturbations)
    if not perturbations or not all(isinstance(p, Perturbation) for p in perturbations):
        raise ValueError("perturbations must be a non-empty list of Perturbation")
    names = [p.name for p in perturbations]
    if len(set(names)) != len(names):
        raise ValueError(f"perturbation names must be unique, got {names}")
    if not isinstance(policies, Mapping) or not policies:
        raise ValueError(f"policies must be a non-empty mapping label -> controller spec, got {policies!r}")
    nominal = protocol.plant_params()
    trial_perturbations = [p for p in perturbations for _ in seeds]
    params = [p.plant(nominal) for p in trial_perturbations]  # PlantParams re-checks every value
    controllers = {
        str(label): spec if callable(spec) else load_controller(spec, robot, plant=protocol.plant)
        for label, spec in policies.items()
    }
    schedule = DisturbanceSchedule.official(seeds, protocol)
    schedule = schedule.select([i for _ in perturbations for i in range(len(seeds))])
    result = RobustnessResult(robot, protocol.name, float(protocol.t_final if duration is None else duration), seeds,
                              perturbations, list(controllers))
    for label, controller in controllers.items():
        plant = PerturbedPlant(
            params,
            protocol.dt,
            torque_gain=[p.torque_gain for p in trial_perturbations],
            delay=[p.delay for p in trial_perturbations],
        )
        evaluation = evaluate(controller, robot, schedule=schedule, protocol=protocol, duration=duration,
                              progress=progress, plant=plant)
        result.wall_time[label] = evaluation.wall_time
        for i, p in enumerate(trial_perturbations):
            nonfinite, abort = float(evaluation.nonfinite_time[i]), float(evaluation.abort_time[i])
            result.rows.append({
                "policy": label,
                "perturbation": p.name,
                "seed": seeds[i % len(seeds)],
                "score": float(evaluation.score[i]),
                "uptime": float(evaluation.uptime[i]),
                "nonfinite_time": None if math.isnan(nonfinite) else nonfinite,
                "abort_time": None if math.isnan(abort) else abort,
                **dict(zip(_FORCED_KEYS, evaluation.forced_resets[i].tolist())),
            })
    return result
