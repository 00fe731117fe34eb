"""Export a policy as a RealAIGym (AI Olympics) leaderboard controller: ``con_<name>.py`` plus an npz of weights.

The organisers run controller files of their own format (see ``docs/leaderboard.md``): a module that defines
``controller`` (a ``double_pendulum`` ``AbstractController``), ``leaderboard_config`` and, for the hardware stage,
``robot`` and ``dt``. :func:`export_realaigym` writes such a module for any policy that :func:`load_controller` can
load. The file is rendered from ``templates/realaigym_controller.py.tmpl`` and needs only numpy and the
``double_pendulum`` package: it runs the controller of :class:`~areapo_torchrl.evaluation.PolicyController` in
numpy, per state ``x = (q1, q2, q̇1, q̇2)``::

    o = clip((enc(x) − μ)/sqrt(σ² + ε), ±clip)      (float64; no normalisation where the policy has none)
    a = tanh(W_n act(… act(W_1 o + b_1) …) + b_n)    (float32, as the torch controller)
    τ = torque_limits · a                            (per joint; a one-output policy has 0 on the passive joint)

The weights file (format :data:`WEIGHTS_FORMAT_VERSION`) holds plain arrays, loadable with
``np.load(..., allow_pickle=False)``: ``layer{i}.weight`` ``[out, in]`` / ``layer{i}.bias`` (float32), ``n_layers``,
``activation``, ``encoding``, ``max_velocity``, ``torque_limits`` (2,), ``normalize`` and, when it is true,
``obs_mean``, ``obs_var``, ``obs_eps``, ``obs_clip``; ``robot`` and ``source`` (the spec it came from).
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import sys
import tempfile
import uuid
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from string import Template
from types import ModuleType
from typing import Any

import numpy as np
import torch
from torch import nn

from areapo_torchrl.evaluation.controllers import check_robot, load_controller
from areapo_torchrl.modules.networks import ACTIVATIONS, PolicyNetwork
from areapo_torchrl.robots import actuated_joint

__all__ = [
    "CONTROL_DT",
    "STAGES",
    "STAGE_FOLDERS",
    "WEIGHTS_FORMAT_VERSION",
    "RealAIGymExport",
    "export_realaigym",
    "load_exported_controller",
    "policy_arrays",
    "render_controller_file",
]

WEIGHTS_FORMAT_VERSION = 1
#: where the organisers' repository keeps a stage's controller files (and runs its scoring script)
STAGE_FOLDERS: dict[str, str] = {"sim": "leaderboard/{robot}/simulation_v3", "hardware": "experiments/icra_2025"}
STAGES: tuple[str, ...] = tuple(STAGE_FOLDERS)
#: the command the organisers run in that folder
STAGE_COMMANDS: dict[str, str] = {
    "sim": "python calculate_leaderboard_score.py con_{name}.py",
    "hardware": "python leaderboard_score_run.py con_{name}.py",
}
_STAGE_TITLES = {"sim": "ICRA 2025 simulation stage", "hardware": "ICRA 2025 hardware stage"}
#: the trajectory file each stage's scoring reads (``leaderboard_config["csv_path"]``)
_CSV_PATHS = {"sim": "{name}/sim_swingup.csv", "hardware": "trajectory.csv"}
#: control period of the 2025 protocol (500 Hz, the simulator's step); the hardware stage reads ``dt`` from the file
CONTROL_DT = 0.002
DEFAULT_NAME = "areapo_torchrl"
DEFAULT_SIMPLE_NAME = "AR-EAPO (areapo_torchrl)"
DEFAULT_DESCRIPTION = "Average-reward entropy advantage policy optimisation (AR-EAPO) policy trained with TorchRL"
MAX_DESCRIPTION_LENGTH = 100  # the organisers' limit for short_description
TEMPLATE = Path(__file__).resolve().parent / "templates" / "realaigym_controller.py.tmpl"


@dataclass(frozen=True)
class RealAIGymExport:
    """What :func:`export_realaigym` wrote: the controller module and its weights, and where they go."""

    controller_file: Path
    weights_file: Path
    name: str
    robot: str
    stage: str

    @property
    def folder(self) -> str:
        """The folder of the organisers' repository the two files go into."""
        return STAGE_FOLDERS[self.stage].format(robot=self.robot)

    @property
    def command(self) -> str:
        """The command the organisers run in :attr:`folder` to score the controller."""
        return STAGE_COMMANDS[self.stage].format(name=self.name)


# --------------------------------------------------------------------------------------------- the weights
def _policy_layers(network: PolicyNetwork) -> list[nn.Linear]:
    """The ``Linear`` layers of trunk + mean head, checking the trunk is ``Linear, act, Linear, act, …``."""
    activation = ACTIVATIONS.get(network.activation)
    modules = list(network.trunk)
    linear = modules[0::2]
    acts = modules[1::2]
    if (
        activation is None
        or len(linear) != len(acts)
        or not all(type(m) is nn.Linear for m in linear)
        or not all(type(m) is activation for m in acts)
    ):
        raise ValueError(
            f"cannot export a policy trunk {network.trunk}: expected Linear, {network.activation}, Linear, ... "
            f"with an activation of {sorted(ACTIVATIONS)}"
        )
    return [*linear, network.mean]


def _torque_limits(controller: nn.Module) -> np.ndarray:
    """The per-joint torque limits τ_max [2] of a policy controller: ``torque = torque_limits · tanh(μ(o))`` (a
    one-output policy has its ``max_torque`` on the actuated joint and 0 on the other)."""
    limits = _tensor_array(controller.torque_limits, np.float64)
    if limits.shape != (2,) or not np.all(np.isfinite(limits)) or np.any(limits < 0):
        raise ValueError(f"torque limits must be 2 finite numbers >= 0 (N m, per joint), got {limits}")
    return limits


def _tensor_array(value: Any, dtype: type) -> np.ndarray:
    if isinstance(value, torch.Tensor):
        value = value.detach().cpu().numpy()
    return np.asarray(value, dtype=dtype)


def policy_arrays(controller: nn.Module, *, source: str = "") -> dict[str, np.ndarray]:
    """The weights-file arrays (module docstring) of a policy controller (what :func:`load_controller` returns).

    Raises ValueError for a controller without a policy network (``"zero"``, ``"lqr"``) or one whose network the
    numpy controller cannot run.
    """
    network = getattr(controller, "network", None)
    if not isinstance(network, PolicyNetwork):
        raise ValueError(
            f"only a policy can be exported, and {type(controller).__name__} has no policy network: give a "
            "checkpoint, a policy bundle, 'pretrained:<robot>' or a released *.npz policy"
        )
    layers = _policy_layers(network)
    limits = _torque_limits(controller)
    action_dim = network.action_dim
    if action_dim not in (1, 2):
        raise ValueError(f"a RealAIGym controller drives 2 joints; a policy with {action_dim} outputs cannot")
    arrays: dict[str, np.ndarray] = {
        "format_version": np.array(WEIGHTS_FORMAT_VERSION),
        "robot": np.array(controller.robot),
        "source": np.array(source),
        "encoding": np.array(controller.encoding),
        "max_velocity": np.array(float(controller.max_velocity)),
        "torque_limits": limits,
        "activation": np.array(network.activation),
        "n_layers": np.array(len(layers)),
        "normalize": np.array(bool(controller.normalize)),
    }
    for i, layer in enumerate(layers):
        arrays[f"layer{i}.weight"] = _tensor_array(layer.weight, np.float32)
        arrays[f"layer{i}.bias"] = _tensor_array(layer.bias, np.float32)
    if controller.normalize:
        arrays["obs_mean"] = _tensor_array(controller.obs_mean, np.float64)
        arrays["obs_var"] = _tensor_array(controller.obs_var, np.float64)
        arrays["obs_eps"] = np.array(float(controller.obs_eps))
        arrays["obs_clip"] = np.array(float(controller.obs_clip))
    return arrays


# --------------------------------------------------------------------------------------------- the module
def _check_name(name: str) -> str:
    if not isinstance(name, str) or not name.isascii() or not name.isidentifier():
        raise ValueError(
            f"bad controller name {name!r}: it must be a Python identifier (ASCII letters, digits and _, not "
            "starting with a digit), since the organisers import the file as module con_<name>"
        )
    return name


def _check_text(field: str, value: str, max_length: int | None = None) -> str:
    if not isinstance(value, str):
        raise TypeError(f"{field} must be a str, got {type(value).__name__}")
    bad = [c for c in (",", "\n", "\r") if c in value]
    if bad:
        raise ValueError(
            f"bad {field} {value!r}: no commas or line breaks allowed (the leaderboard table is a csv file)"
        )
    if max_length is not None and len(value) > max_length:
        raise ValueError(f"{field} has {len(value)} characters; the leaderboard allows at most {max_length}")
    return value


def _check_stage(stage: str) -> str:
    if stage not in STAGES:
        raise ValueError(f"unknown stage {stage!r}; allowed: {list(STAGES)}")
    return stage


def render_controller_file(
    *,
    name: str,
    robot: str,
    stage: str,
    weights_file: str,
    source: str = "",
    username: str = "",
    description: str = DEFAULT_DESCRIPTION,
    simple_name: str = DEFAULT_SIMPLE_NAME,
    dt: float = CONTROL_DT,
) -> str:
    """The source of ``con_<name>.py`` (module docstring), rendered from the package's template."""
    _check_name(name)
    check_robot(robot)
    _check_stage(stage)
    values = {
        "name": name,
        "robot": robot,
        "stage_title": _STAGE_TITLES[stage],
        "name_literal": repr(name),
        "robot_literal": repr(robot),
        "source_literal": repr(str(source)),
        "dt_literal": repr(float(dt)),
        "csv_path_literal": repr(_CSV_PATHS[stage].format(name=name)),
        "simple_name_literal": repr(_check_text("simple_name", simple_name)),
        "description_literal": repr(_check_text("description", description, MAX_DESCRIPTION_LENGTH)),
        "username_literal": repr(_check_text("username", username)),
        "weights_file_literal": repr(weights_file),
        "format_version_literal": repr(WEIGHTS_FORMAT_VERSION),
    }
    return Template(TEMPLATE.read_text()).substitute(values)


def export_realaigym(
    policy: str | os.PathLike | Mapping[str, Any] | nn.Module,
    robot: str,
    output_dir: str | os.PathLike,
    *,
    name: str = DEFAULT_NAME,
    stage: str = "sim",
    force: bool = False,
    username: str = "",
    description: str = DEFAULT_DESCRIPTION,
    simple_name: str = DEFAULT_SIMPLE_NAME,
) -> RealAIGymExport:
    """Writes ``output_dir/con_<name>.py`` and ``output_dir/<name>_policy.npz`` for ``policy``; returns their paths.

    ``policy`` is a :func:`load_controller` spec (checkpoint, policy bundle, ``"pretrained:<robot>"``, released
    ``*.npz``) or a loaded policy controller. ``stage`` is ``"sim"`` (``leaderboard/<robot>/simulation_v3``) or
    ``"hardware"`` (``experiments/icra_2025``); the simulation stage allows no torque on the passive joint. Both
    files are written in a temporary folder inside ``output_dir`` and then moved into place, weights first, so a
    failure leaves no partial file. Raises ValueError for a bad spec, name, stage or text field, and
    FileExistsError where an output file exists and ``force`` is false.
    """
    _check_name(name)
    _check_stage(stage)
    check_robot(robot)
    output_dir = Path(output_dir)
    controller_file = output_dir / f"con_{name}.py"
    weights_file = output_dir / f"{name}_policy.npz"  # not con_*: the leaderboard imports every con_* file
    existing = [str(p) for p in (controller_file, weights_file) if p.exists()]
    if existing and not force:
        raise FileExistsError(f"refusing to overwrite {existing} (pass force=True / --force to replace)")
    if output_dir.exists() and not output_dir.is_dir():
        raise NotADirectoryError(f"output {output_dir} exists and is not a directory")
    if isinstance(policy, nn.Module):
        controller, source = policy, type(policy).__name__
    else:
        controller = load_controller(policy, robot)
        source = "policy bundle" if isinstance(policy, Mapping) else str(policy)
    if getattr(controller, "robot", robot) != robot:
        raise ValueError(f"the policy is a {controller.robot} policy, but robot={robot!r}")
    arrays = policy_arrays(controller, source=source)
    passive = 1 - actuated_joint(robot)
    if stage == "sim" and arrays["torque_limits"][passive] > 0:
        raise ValueError(
            f"the simulation stage allows no torque on the {robot}'s passive joint {passive + 1}, but this policy's "
            f"torque limits are {arrays['torque_limits'].tolist()} N m: export it for the hardware stage "
            "(stage='hardware', --stage hardware)"
        )
    text = render_controller_file(
        name=name,
        robot=robot,
        stage=stage,
        weights_file=weights_file.name,
        source=source,
        username=username,
        description=description,
        simple_name=simple_name,
    )
    output_dir.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=output_dir, prefix=f".con_{name}."))
    try:
        with open(staging / weights_file.name, "wb") as f:
            np.savez(f, **arrays)
        (staging / controller_file.name).write_text(text)
        for path in (staging / weights_file.name, staging / controller_file.name):
            os.replace(path, output_dir / path.name)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return RealAIGymExport(controller_file, weights_file, name, robot, stage)


def load_exported_controller(controller_file: str | os.PathLike) -> Any:
    """Imports an exported ``con_<name>.py`` (under a fresh module name) and returns its ``controller``.

    Needs the ``double_pendulum`` package (or a module standing in for
    ``double_pendulum.controller.abstract_controller``) on the path.
    """
    module = _import_file(Path(controller_file))
    return module.controller


def _import_file(path: Path) -> ModuleType:
    if not path.is_file():
        raise FileNotFoundError(f"no controller file {path}")
    module_name = f"_areapo_realaigym_{path.stem}_{uuid.uuid4().hex}"
    spec = importlib.util.spec_from_file_location(module_name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module
    try:
        spec.loader.exec_module(module)
    finally:
        del sys.modules[module_name]
    return module
