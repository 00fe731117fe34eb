"""Training checkpoints and the deployable policy bundle.

A **policy bundle** is the plain dict a deployed controller needs (format_version 1)::

    {"format_version": 1, "robot": "acrobot" | "pendubot", "encoding": "realaigym" | "trig" | "trig_unwrapped",
     "max_velocity": float, "max_torque": float, "torque_limits": [τ1_max, τ2_max],
     "network": PolicyNetwork.config(), "state_dict": PolicyNetwork.state_dict(),
     "obs_norm": None | {"mean": Tensor[D], "var": Tensor[D], "count": float, "eps": float, "clip": float}}

The deterministic torque is ``τ = torque_limits · tanh(μ(o))`` [N m]. A network with one output (``action_dim`` 1)
drives the robot's actuated joint only, so its ``torque_limits`` are ``[0, max_torque]`` (acrobot) or
``[max_torque, 0]`` (pendubot); a network with two outputs drives both joints, each with its own limit (e.g. the
hardware-stage ``[0.5, 6]``: the passive joint's motor gets at most 0.5 N m). ``max_torque`` is
``max(torque_limits)``. ``torque_limits`` is optional on reading: bundles written before it existed are one-output
bundles, and theirs follow from ``robot`` and ``max_torque``.

A **shipped policy file** (``areapo_torchrl/pretrained/<robot>.pt``, written by :func:`export_policy`) is
``{"format_version": 1, "kind": "areapo_torchrl.pretrained_policy", "policy": bundle, "training": {...},
"evaluation": None | {...}}``: the bundle plus where it came from (frames, iterations, wall time, best
periodic-evaluation score, the run's config, and ``started_from``: the fine-tunes the run continued, oldest first,
each ``{"init_from", "frames", "config"}``, empty for a run from scratch) and, optionally, its measured RealAI
scores. It is a few hundred
kB, where a training checkpoint (critic and optimiser included) is about 4 MB.

A **training checkpoint** is a dict with everything a run needs to continue bit for bit on CPU: actor,
critic, optimiser, estimator gains and trace, observation-normalisation statistics, RNG states, the
collector's carried env state, frame count, the config, the lineage ``"started_from"`` (as in a shipped file;
optional on reading), and the bundle under ``"policy"`` (so ``load_controller(path)`` deploys it).

Every value is a tensor or a plain python container of tensors/str/int/float/bool/None, so checkpoints load
with ``torch.load(..., weights_only=True)``: nothing in a checkpoint can execute code. Writes are atomic
(temp file in the same directory, fsync, ``os.replace``), so a crash mid-write never leaves a corrupt file.
"""

from __future__ import annotations

import math
import os
import random
import tempfile
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
import torch

from areapo_torchrl.robots import AI_OLYMPICS_ROBOTS, actuated_joint

CHECKPOINT_FORMAT_VERSION = 1
POLICY_BUNDLE_FORMAT_VERSION = 1
CHECKPOINT_KIND = "areapo_torchrl.training_checkpoint"
PRETRAINED_KIND = "areapo_torchrl.pretrained_policy"
#: the training checkpoint's entries a shipped policy file keeps under "training"
PRETRAINED_TRAINING_KEYS = ("frames", "iteration", "wall_time_s", "best_score", "config", "started_from")

POLICY_BUNDLE_KEYS = (
    "format_version",
    "robot",
    "encoding",
    "max_velocity",
    "max_torque",
    "network",
    "state_dict",
    "obs_norm",
)
#: written by :func:`make_policy_bundle` since per-joint limits exist; optional on reading (older bundles lack it)
OPTIONAL_POLICY_BUNDLE_KEYS = ("torque_limits",)
OBS_NORM_KEYS = ("mean", "var", "count", "eps", "clip")
CHECKPOINT_KEYS = (
    "format_version",
    "kind",
    "frames",
    "iteration",
    "config",
    "actor",
    "critic",
    "optimizer",
    "estimator",
    "obs_norm",
    "rng",
    "collector",
    "best_score",
    "policy",
)

__all__ = [
    "CHECKPOINT_FORMAT_VERSION",
    "CHECKPOINT_KEYS",
    "POLICY_BUNDLE_FORMAT_VERSION",
    "PRETRAINED_KIND",
    "RENAMED_CONFIG_KEYS",
    "CheckpointError",
    "atomic_torch_save",
    "atomic_write",
    "atomic_write_text",
    "bundle_torque_limits",
    "capture_global_rng_state",
    "export_policy",
    "load_checkpoint",
    "load_checkpoint_or_policy_file",
    "load_policy_file",
    "make_policy_bundle",
    "migrate_config",
    "read_torch_dict",
    "restore_global_rng_state",
    "save_checkpoint",
    "validate_policy_bundle",
]

#: Training-config keys renamed since checkpoints were first written (old dotted name → new dotted name).
#: :func:`load_checkpoint`, :func:`load_policy_file` and :func:`export_policy` apply it to a file's config and to the
#: configs of its ``started_from`` entries (:func:`migrate_config`), so
#: ``resume=`` / ``init_from=`` of an older checkpoint compare and read it under today's names.
RENAMED_CONFIG_KEYS: dict[str, str] = {
    "algo.vf_coef": "algo.critic_coeff",  # torchrl's loss argument names (ClipPPOLoss, AREAPOLoss)
    "algo.c2": "algo.entropy_critic_coeff",
    "algo.ent_coef": "algo.entropy_coeff",
}


class CheckpointError(ValueError):
    """A checkpoint (or policy bundle) file that is missing keys, corrupt, or of an incompatible format."""


# --------------------------------------------------------------------------------------------- policy bundle
def make_policy_bundle(
    network: torch.nn.Module,
    *,
    robot: str,
    encoding: str,
    max_velocity: float,
    max_torque: float | None = None,
    torque_limits: Sequence[float] | None = None,
    obs_norm: Mapping[str, Any] | None,
) -> dict[str, Any]:
    """The deployable policy bundle (module docstring) of a ``PolicyNetwork`` and its observation statistics.

    Give ``max_torque`` (one-output network: the actuated joint's limit) or ``torque_limits`` (per joint, N m;
    what a two-output network needs), or both where they agree. Tensors are detached CPU copies, so the bundle
    stays valid while training goes on.
    """
    if not hasattr(network, "config"):
        raise TypeError(f"network must be a PolicyNetwork (with .config()), got {type(network).__name__}")
    if max_torque is None and torque_limits is None:
        raise CheckpointError("a policy bundle needs max_torque or torque_limits")
    if torque_limits is None:
        if robot not in AI_OLYMPICS_ROBOTS:
            raise CheckpointError(f"robot must be one of {AI_OLYMPICS_ROBOTS}, got {robot!r}")
        torque_limits = [0.0, 0.0]
        torque_limits[actuated_joint(robot)] = float(max_torque)
    limits = [float(x) for x in torque_limits]
    bundle = {
        "format_version": POLICY_BUNDLE_FORMAT_VERSION,
        "robot": robot,
        "encoding": encoding,
        "max_velocity": float(max_velocity),
        "max_torque": float(max(limits) if max_torque is None else max_torque),
        "torque_limits": limits,
        "network": dict(network.config()),
        "state_dict": {k: v.detach().cpu().clone() for k, v in network.state_dict().items()},
        "obs_norm": None if obs_norm is None else _obs_norm_entry(obs_norm),
    }
    return validate_policy_bundle(bundle)


def _obs_norm_entry(obs_norm: Mapping[str, Any]) -> dict[str, Any]:
    missing = [k for k in OBS_NORM_KEYS if k not in obs_norm]
    if missing:
        raise CheckpointError(f"obs_norm is missing {missing}; it needs {list(OBS_NORM_KEYS)}")
    return {
        "mean": torch.as_tensor(obs_norm["mean"]).detach().cpu().clone(),
        "var": torch.as_tensor(obs_norm["var"]).detach().cpu().clone(),
        "count": float(obs_norm["count"]),
        "eps": float(obs_norm["eps"]),
        "clip": float(obs_norm["clip"]),
    }


def validate_policy_bundle(bundle: Any, source: str = "policy bundle") -> dict[str, Any]:
    """Checks the keys, version and field types of a policy bundle; returns it (or raises CheckpointError)."""
    if not isinstance(bundle, Mapping):
        raise CheckpointError(f"{source}: a policy bundle must be a dict, got {type(bundle).__name__}")
    missing = [k for k in POLICY_BUNDLE_KEYS if k not in bundle]
    if missing:
        raise CheckpointError(f"{source}: policy bundle is missing keys {missing}")
    if bundle["format_version"] != POLICY_BUNDLE_FORMAT_VERSION:
        raise CheckpointError(
            f"{source}: policy bundle format_version {bundle['format_version']!r} is not supported "
            f"(this version of areapo_torchrl reads format_version {POLICY_BUNDLE_FORMAT_VERSION})"
        )
    if bundle["robot"] not in AI_OLYMPICS_ROBOTS:
        raise CheckpointError(f"{source}: robot must be one of {AI_OLYMPICS_ROBOTS}, got {bundle['robot']!r}")
    if not isinstance(bundle["network"], Mapping) or not isinstance(bundle["state_dict"], Mapping):
        raise CheckpointError(f"{source}: 'network' and 'state_dict' must be dicts")
    if bundle["obs_norm"] is not None:
        if not isinstance(bundle["obs_norm"], Mapping):
            raise CheckpointError(f"{source}: 'obs_norm' must be None or a dict, got {type(bundle['obs_norm'])}")
        missing = [k for k in OBS_NORM_KEYS if k not in bundle["obs_norm"]]
        if missing:
            raise CheckpointError(f"{source}: policy bundle obs_norm is missing keys {missing}")
    bundle_torque_limits(bundle, source)
    return dict(bundle)


def bundle_torque_limits(bundle: Mapping[str, Any], source: str = "policy bundle") -> tuple[float, float]:
    """The per-joint limits ``(τ1_max, τ2_max)`` [N m] of ``τ = torque_limits · tanh(μ)`` (module docstring).

    A bundle without ``"torque_limits"`` (written before they existed) is a one-output bundle: ``max_torque`` on
    the robot's actuated joint, 0 on the other. Raises :class:`CheckpointError` for limits that are not two
    finite numbers ≥ 0 with one > 0, that disagree with ``max_torque``, a one-output network whose limits drive
    the passive joint, or a network with neither 1 nor 2 outputs.
    """
    action_dim = bundle["network"].get("action_dim", 1)
    if action_dim not in (1, 2):
        raise CheckpointError(
            f"{source}: the policy network has action_dim={action_dim!r}; allowed: 1 (the actuated joint) or 2 "
            "(one action per joint)"
        )
    max_torque = bundle["max_torque"]
    if isinstance(max_torque, bool) or not isinstance(max_torque, (int, float)) or not 0 < max_torque < math.inf:
        raise CheckpointError(f"{source}: max_torque must be a finite number > 0 (N m), got {max_torque!r}")
    joint = actuated_joint(bundle["robot"])
    raw = bundle.get("torque_limits")
    if raw is None:
        if action_dim != 1:
            raise CheckpointError(
                f"{source}: a network with {action_dim} outputs needs 'torque_limits' (one limit per joint, N m)"
            )
        limits = [0.0, 0.0]
        limits[joint] = float(max_torque)
        return limits[0], limits[1]
    try:
        limits = [float(x) for x in raw]
    except (TypeError, ValueError):
        raise CheckpointError(f"{source}: torque_limits must be 2 numbers (N m per joint), got {raw!r}") from None
    if len(limits) != 2 or not all(0 <= x < math.inf for x in limits) or max(limits) <= 0:
        raise CheckpointError(
            f"{source}: torque_limits must be 2 finite numbers >= 0 (N m per joint, one > 0), got {raw!r}"
        )
    if not math.isclose(max(limits), float(max_torque), rel_tol=1e-9):
        raise CheckpointError(f"{source}: max_torque {max_torque!r} is not max(torque_limits) = {max(limits)!r}")
    if action_dim == 1 and limits[1 - joint] != 0:
        raise CheckpointError(
            f"{source}: a one-output {bundle['robot']} network drives joint {joint + 1} only, but torque_limits "
            f"{limits} give joint {2 - joint} a torque; use a two-output network or set that limit to 0"
        )
    return limits[0], limits[1]


def migrate_config(config: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of a checkpoint's (nested, plain) config with the keys of :data:`RENAMED_CONFIG_KEYS` under their new
    names; a config already under the new names comes back equal. Raises :class:`CheckpointError` for a config
    that holds a quantity under both its old and its new name with different values."""
    migrated = _deep_copy_mapping(config)
    for old, new in RENAMED_CONFIG_KEYS.items():
        *old_parents, old_leaf = old.split(".")
        old_parent = _walk(migrated, old_parents)
        if old_parent is None or old_leaf not in old_parent:
            continue
        value = old_parent.pop(old_leaf)
        *new_parents, new_leaf = new.split(".")
        new_parent = migrated
        for name in new_parents:
            new_parent = new_parent.setdefault(name, {})
        if new_leaf in new_parent and new_parent[new_leaf] != value:
            raise CheckpointError(
                f"the checkpoint's config holds {old}={value!r} and its new name {new}={new_parent[new_leaf]!r}"
            )
        new_parent[new_leaf] = value
    return migrated


def _deep_copy_mapping(config: Mapping[str, Any]) -> dict[str, Any]:
    return {k: _deep_copy_mapping(v) if isinstance(v, Mapping) else v for k, v in config.items()}


def _walk(config: dict[str, Any], names: Sequence[str]) -> dict[str, Any] | None:
    for name in names:
        config = config.get(name)
        if not isinstance(config, dict):
            return None
    return config


# --------------------------------------------------------------------------------------------- RNG states
def capture_global_rng_state() -> dict[str, Any]:
    """The torch (CPU and CUDA), numpy and python global RNG states, as weights-only-loadable values."""
    np_state = np.random.get_state()  # noqa: NPY002 (the legacy global RNG is what we save)
    state: dict[str, Any] = {
        "torch": torch.get_rng_state(),
        "numpy": {
            "name": np_state[0],
            "key": torch.from_numpy(np_state[1].astype(np.int64)),
            "pos": int(np_state[2]),
            "has_gauss": int(np_state[3]),
            "cached_gaussian": float(np_state[4]),
        },
        "python": _python_state_to_plain(random.getstate()),
    }
    if torch.cuda.is_available() and torch.cuda.is_initialized():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def restore_global_rng_state(state: Mapping[str, Any]) -> None:
    """Inverse of :func:`capture_global_rng_state`."""
    torch.set_rng_state(state["torch"])
    np_state = state["numpy"]
    np.random.set_state(  # noqa: NPY002
        (
            np_state["name"],
            np_state["key"].numpy().astype(np.uint32),
            np_state["pos"],
            np_state["has_gauss"],
            np_state["cached_gaussian"],
        )
    )
    version, internal, gauss = state["python"]
    random.setstate((version, tuple(internal), gauss))
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def _python_state_to_plain(state: tuple) -> list:
    version, internal, gauss = state
    return [version, list(internal), gauss]


# --------------------------------------------------------------------------------------------- save / load
def atomic_write(path: str | os.PathLike, write: Callable[[BinaryIO], Any]) -> Path:
    """``write(file)`` to a temp file in the target directory, fsync, then ``os.replace`` onto ``path``.

    The file gets the permissions of a plain ``open(path, "w")`` (0666 less the umask), not ``mkstemp``'s 0600.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.chmod(tmp_name, 0o666 & ~_current_umask())
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp_name, path)
    except BaseException:
        Path(tmp_name).unlink(missing_ok=True)
        raise
    _fsync_directory(path.parent)
    return path


def atomic_torch_save(obj: Any, path: str | os.PathLike) -> Path:
    """``torch.save`` of ``obj`` to ``path``, atomically (:func:`atomic_write`)."""
    return atomic_write(path, lambda f: torch.save(obj, f))


def atomic_write_text(text: str, path: str | os.PathLike) -> Path:
    """``text`` (UTF-8) to ``path``, atomically (:func:`atomic_write`): a crash mid-write keeps the old file."""
    return atomic_write(path, lambda f: f.write(text.encode("utf-8")))


def _current_umask() -> int:
    mask = os.umask(0)  # the umask can only be read by setting it
    os.umask(mask)
    return mask


def _fsync_directory(directory: Path) -> None:
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:  # platforms without directory fds
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def save_checkpoint(state: Mapping[str, Any], path: str | os.PathLike) -> Path:
    """Validates a training-checkpoint dict (keys of :data:`CHECKPOINT_KEYS`) and writes it atomically."""
    missing = [k for k in CHECKPOINT_KEYS if k not in state]
    if missing:
        raise CheckpointError(f"refusing to write {path}: checkpoint state is missing keys {missing}")
    validate_policy_bundle(state["policy"], source=f"{path}")
    return atomic_torch_save(dict(state), path)


def read_torch_dict(path: str | os.PathLike, *, map_location: str | torch.device = "cpu") -> Mapping[str, Any]:
    """The dict in a torch file, read weights-only: ``FileNotFoundError`` for a missing file, :class:`CheckpointError`
    naming the path for one that is corrupt, truncated, of another type, or holds no dict."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint not found: {path}")
    try:
        state = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as err:  # torch raises many types here (RuntimeError, UnpicklingError, IndexError, ...)
        raise CheckpointError(
            f"{path} is not a readable torch checkpoint (corrupt, truncated or another file type): {err}"
        ) from err
    if not isinstance(state, Mapping):
        raise CheckpointError(f"{path}: expected a checkpoint dict, found {type(state).__name__}")
    return state


def load_policy_file(path: str | os.PathLike) -> dict[str, Any]:
    """Loads and validates a shipped policy file written by :func:`export_policy` (``pretrained/*.pt``): its
    ``policy`` bundle checked by :func:`validate_policy_bundle`, its ``training`` config under today's key names.
    Raises :class:`CheckpointError` naming the path for any other file."""
    return _validated_policy_file(read_torch_dict(path), Path(path))


def load_checkpoint_or_policy_file(path: str | os.PathLike) -> dict[str, Any]:
    """The file read once: a shipped policy file (kind ``PRETRAINED_KIND``) as :func:`load_policy_file` returns it,
    anything else as :func:`load_checkpoint` does (or its error)."""
    path = Path(path)
    state = read_torch_dict(path)
    if state.get("kind") == PRETRAINED_KIND:
        return _validated_policy_file(state, path)
    return _validated_checkpoint(state, path)


def _validated_policy_file(shipped: Mapping[str, Any], path: Path) -> dict[str, Any]:
    if shipped.get("kind") != PRETRAINED_KIND:
        kind = shipped.get("kind")
        raise CheckpointError(f"{path} is not a shipped policy file (kind {kind!r}, not {PRETRAINED_KIND!r})")
    if shipped.get("format_version") != POLICY_BUNDLE_FORMAT_VERSION:
        raise CheckpointError(
            f"{path}: format_version {shipped.get('format_version')!r} is not supported "
            f"(this version of areapo_torchrl reads format_version {POLICY_BUNDLE_FORMAT_VERSION})"
        )
    shipped = dict(shipped)
    shipped["policy"] = validate_policy_bundle(shipped.get("policy"), source=str(path))
    shipped["training"] = _record_under_current_names(shipped.get("training") or {})
    return shipped


def load_checkpoint(path: str | os.PathLike, *, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """Loads and validates a training checkpoint written by :func:`save_checkpoint`.

    Its ``"config"`` comes under today's key names (:func:`migrate_config`). Raises ``FileNotFoundError`` for a
    missing file and :class:`CheckpointError` (a ``ValueError``) naming the path for a file that is not a torch
    checkpoint or is truncated, lacks keys, or has another format_version.
    """
    return _validated_checkpoint(read_torch_dict(path, map_location=map_location), Path(path))


def _validated_checkpoint(state: Mapping[str, Any], path: Path) -> dict[str, Any]:
    if state.get("kind") != CHECKPOINT_KIND:
        hint = " (it holds a policy bundle: evaluate it, but it cannot resume training)" if "policy" in state else ""
        raise CheckpointError(f"{path} is not an areapo_torchrl training checkpoint{hint}")
    if state.get("format_version") != CHECKPOINT_FORMAT_VERSION:
        raise CheckpointError(
            f"{path}: checkpoint format_version {state.get('format_version')!r} is incompatible "
            f"(this version of areapo_torchrl reads format_version {CHECKPOINT_FORMAT_VERSION})"
        )
    missing = [k for k in CHECKPOINT_KEYS if k not in state]
    if missing:
        raise CheckpointError(f"{path}: checkpoint is missing keys {missing}")
    validate_policy_bundle(state["policy"], source=str(path))
    return _record_under_current_names(state)


def _record_under_current_names(record: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of a checkpoint or of a shipped file's ``training`` record with its ``config``, and the config of each
    ``started_from`` entry (a null list becomes ``[]``), under today's key names (:func:`migrate_config`)."""
    record = dict(record)
    if isinstance(record.get("config"), Mapping):
        record["config"] = migrate_config(record["config"])
    if "started_from" in record:
        record["started_from"] = [_record_under_current_names(entry) for entry in record["started_from"] or ()]
    return record


def export_policy(
    checkpoint: str | os.PathLike | Mapping[str, Any],
    path: str | os.PathLike,
    *,
    robot: str | None = None,
    evaluation: Mapping[str, Any] | None = None,
) -> Path:
    """Writes the shipped policy file (module docstring) of a training checkpoint, atomically; returns ``path``.

    ``checkpoint`` is a checkpoint's path or the dict :func:`load_checkpoint` returned. ``robot``, when given,
    must be the checkpoint's robot. ``evaluation`` is stored as given (plain values only, so the file stays
    weights-only loadable), e.g. the mean and per-seed RealAI scores on seeds 0–9.
    """
    source = "the checkpoint" if isinstance(checkpoint, Mapping) else str(checkpoint)
    state = checkpoint if isinstance(checkpoint, Mapping) else load_checkpoint(checkpoint)
    if state.get("kind") != CHECKPOINT_KIND:
        raise CheckpointError(f"{source} is not an areapo_torchrl training checkpoint (kind {state.get('kind')!r})")
    bundle = validate_policy_bundle(state["policy"], source=source)
    if robot is not None and bundle["robot"] != robot:
        raise CheckpointError(f"{source} holds a {bundle['robot']} policy, not a {robot} one")
    training = _record_under_current_names({key: state.get(key) for key in PRETRAINED_TRAINING_KEYS})
    shipped = {
        "format_version": POLICY_BUNDLE_FORMAT_VERSION,
        "kind": PRETRAINED_KIND,
        "policy": bundle,
        "training": training,
        "evaluation": None if evaluation is None else dict(evaluation),
    }
    return atomic_torch_save(shipped, path)
