"""What a training checkpoint holds and how a run is put back into it (resume).

:func:`training_state` gathers everything that decides the rest of a run: actor, critic, optimiser, estimator
gains and trace, observation-normalisation statistics, every RNG (global torch / numpy / python, the env's and
the transforms' generators), the minibatch sampler's pending permutation, the collector's carried env state,
frame and iteration counters, the run's wall time so far (``wall_time_s``; older checkpoints lack it and resume
at 0), the run's resolved schedules (``schedules``; older checkpoints lack it: their values are constant), the
config, and the deployable policy bundle. :func:`restore_training_state`
puts a freshly built run back into that state, so that on CPU a resumed run continues exactly like an
uninterrupted one. :func:`warm_start_training_state` (``init_from``, fine-tuning) takes only the learner from a
checkpoint, into a run whose config may differ, or only the policy (actor and observation statistics) from a shipped
policy file (``pretrained:<name>``), with a fresh critic; :func:`load_start_state` reads what a run starts from.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torchrl.collectors import BaseCollector, Collector
from torchrl.data import TensorDictReplayBuffer
from torchrl.envs import EnvBase, TransformedEnv
from torchrl.modules import ProbabilisticActor

from areapo_torchrl.checkpoint import (
    CHECKPOINT_FORMAT_VERSION,
    CHECKPOINT_KIND,
    PRETRAINED_KIND,
    CheckpointError,
    capture_global_rng_state,
    load_checkpoint,
    load_checkpoint_or_policy_file,
    make_policy_bundle,
    restore_global_rng_state,
)
from areapo_torchrl.envs.factory import observation_normalizer
from areapo_torchrl.evaluation.controllers import pretrained_path
from areapo_torchrl.objectives import AREntropyGAE
from areapo_torchrl.training.builders import policy_network
from areapo_torchrl.training.observation_extension import (
    extend_optimizer_state,
    extend_statistics,
    extend_tensors,
    observation_positions,
)
from areapo_torchrl.training.scheduled_values import SCHEDULED_FIELDS, RunSchedules

__all__ = [
    "ADDED_FIELD_DEFAULTS",
    "RESUME_MAY_DIFFER",
    "RunCounters",
    "TrainingParts",
    "check_resume_compatible",
    "env_generators",
    "load_start_state",
    "policy_bundle",
    "pull_worker_statistics",
    "push_worker_statistics",
    "restore_training_state",
    "run_lineage",
    "training_state",
    "warm_start_training_state",
]

# Config fields a resumed run may change; every other field must equal the checkpoint's.
RESUME_MAY_DIFFER = (
    "resume",
    "init_from",  # a fine-tuned run resumes with init_from=null
    "run_name",
    "progress_bar",
    "eval",
    "checkpoint",
    "logger",
    "device.num_threads",
    "algo.total_frames",
    # where and with what resources collector=ray runs (a local instance or a cluster) does not change the run
    "collector.ray_init_config",
    "collector.num_cpus_per_worker",
    "collector.num_gpus_per_worker",
    "collector.memory_per_worker",
    "collector.connect_timeout_s",
    "robot.hardware",  # acts only through the env.* fields that interpolate it, which are compared (resolved)
)

# Config fields added after checkpoints were first written, with the value that reproduces what those
# checkpoints ran: a checkpoint without the field compares as if it had this value.
ADDED_FIELD_DEFAULTS: dict[str, Any] = {
    "env.reward.uptime_bonus": 0.0,
    "env.reward.uptime_height": 0.9,
    "env.plant": None,
    "env.substeps": 1,
    "env.passive_torque_limit": 0.0,
    "env.velocity_limit.limit": None,
    "env.velocity_limit.terminate": True,
    "env.velocity_limit.penalty": 0.0,
    "env.position_limit.limit": None,
    "env.position_limit.terminate": True,
    "env.position_limit.penalty": 0.0,
    **{f"env.randomization.{k}": None for k in ("preset", "m", "r", "I", "Ir", "b", "cf", "torque_gain")},
    **{field.name: field.added_default for field in SCHEDULED_FIELDS if field.added_default is not None},
    "env.observation_noise.angle_std": 0.0,
    "env.observation_noise.velocity_std": 0.0,
    "env.action_delay": 0,
    "env.disturbance_reset.probability": 0.0,
    "env.disturbance_reset.protocol": "sim_2025",
    "env.compile_dynamics": False,
    "algo.target_kl": None,
    "algo.critic_warmup_until": 0,
}


@dataclass
class TrainingParts:
    """The stateful parts of a run, as the recipe builds them (what a checkpoint saves and restores)."""

    env: EnvBase
    actor: ProbabilisticActor
    critic: TensorDictModule
    estimator: AREntropyGAE
    optimizer: torch.optim.Optimizer
    buffer: TensorDictReplayBuffer
    collector: BaseCollector
    schedules: RunSchedules | None = None


@dataclass
class RunCounters:
    """Progress of a run: frames collected, iterations done, best evaluation score so far (or None), wall-clock
    seconds since the run started (as of the last checkpoint written)."""

    frames: int = 0
    iteration: int = 0
    best_score: float | None = None
    wall_time_s: float = 0.0


# --------------------------------------------------------------------------------------------- env parts
def _env_modules(env: EnvBase) -> Iterator[tuple[str, Any]]:
    """(path, object) for the base env and every transform of a (nested) TransformedEnv."""
    path = "env"
    while isinstance(env, TransformedEnv):
        for name, module in env.transform.named_modules():
            yield f"{path}.transform{'.' + name if name else ''}", module
        env, path = env.base_env, f"{path}.base_env"
    yield path, env


def env_generators(env: EnvBase) -> dict[str, torch.Generator]:
    """Every ``torch.Generator`` held by the env or its transforms, by attribute path (each one once)."""
    found: dict[str, torch.Generator] = {}
    seen: set[int] = set()
    for path, obj in _env_modules(env):
        for attr, value in vars(obj).items():
            if isinstance(value, torch.Generator) and id(value) not in seen:
                seen.add(id(value))
                found[f"{path}.{attr}"] = value
    return found


def _torque_limits(env: EnvBase) -> list[float]:
    """Per-joint limits ``[τ1_max, τ2_max]`` of the env's normalised action, ``τ = limits · a`` (0 on a joint no
    action entry drives): ``[0, 6]`` for the one-action acrobot, ``[0.5, 6]`` with one action per joint."""
    base = env.base_env
    limits = [0.0, 0.0]
    for joint, limit in zip(getattr(base, "action_joints", base.actuated_joints), base.torque_limit):
        limits[joint] = float(limit)
    return limits


def policy_bundle(cfg: DictConfig, actor: ProbabilisticActor, env: EnvBase) -> dict[str, Any]:
    """The deployable policy bundle (:mod:`areapo_torchrl.checkpoint`): network, encoding, v_max, per-joint torque
    limits, and the statistics of ``env``'s normaliser (for ``collector=multi_sync`` the caller first pulls worker
    0's into it)."""
    norm = observation_normalizer(env)
    return make_policy_bundle(
        policy_network(actor),
        robot=cfg.robot.name,
        encoding=cfg.env.encoding,
        max_velocity=float(cfg.env.max_velocity),
        torque_limits=_torque_limits(env),
        obs_norm=None if norm is None else norm.export_statistics(),
    )


# --------------------------------------------------------------------------------------------- collector
def _carrier(collector: BaseCollector) -> TensorDict | None:
    # The direct Collector carries the env's current tensordict (state, observation, step counts) from one
    # batch to the next in `_carrier` (torchrl 0.15, pinned <0.16). Saving it lets a resumed run continue the
    # same episodes; multi-process collectors keep theirs in the workers.
    return getattr(collector, "_carrier", None) if isinstance(collector, Collector) else None


def _normalizer_prefix(env: EnvBase) -> str | None:
    norm = observation_normalizer(env)
    if norm is None or not isinstance(env, TransformedEnv):
        return None
    for name, module in env.transform.named_modules():
        if module is norm:
            return name
    return None


def _worker_states(state: Any) -> list[dict[str, Any]]:
    """The per-worker collector states in a multi-worker collector's ``state_dict()``: ``MultiSyncCollector``'s
    ``{"worker0": ..., "worker1": ...}`` or ``RayCollector``'s list (one per actor)."""
    if isinstance(state, list):
        return state
    return [worker for name, worker in state.items() if name.startswith("worker")]


def pull_worker_statistics(collector: BaseCollector, env: EnvBase) -> None:
    """Multi-worker collectors (``multi_sync``, ``ray``): copy worker 0's observation statistics into ``env``'s
    normaliser (the one the checkpoint and the policy bundle read). No-op for the direct collector, whose env *is*
    ``env``."""
    prefix = _normalizer_prefix(env)
    if isinstance(collector, Collector) or prefix is None:
        return
    worker = _worker_states(collector.state_dict())[0]["env_state_dict"]
    start = f"{prefix}."
    observation_normalizer(env).load_state_dict({k[len(start) :]: v for k, v in worker.items() if k.startswith(start)})


def push_worker_statistics(collector: BaseCollector, env: EnvBase) -> None:
    """Multi-worker collectors: load ``env``'s observation statistics into every worker (after a resume or a warm
    start). Ray actors hold their own copy of the policy: they also get the (restored) learner's weights."""
    prefix = _normalizer_prefix(env)
    if isinstance(collector, Collector):
        return
    state = collector.state_dict()
    separate_policies = isinstance(state, list)  # RayCollector; MultiSyncCollector's workers share the memory
    if prefix is not None:
        stats = observation_normalizer(env).state_dict()
        for worker in _worker_states(state):
            worker["env_state_dict"].update({f"{prefix}.{k}": v.clone() for k, v in stats.items()})
            if separate_policies:
                worker.pop("policy_state_dict", None)  # sent below, from the learner
        collector.load_state_dict(state)
    if separate_policies:
        collector.update_policy_weights_()


# --------------------------------------------------------------------------------------------- save
def training_state(
    cfg: DictConfig, counters: RunCounters, parts: TrainingParts, *, started_from: Sequence[Mapping[str, Any]] = ()
) -> dict[str, Any]:
    """The checkpoint dict (keys ``areapo_torchrl.checkpoint.CHECKPOINT_KEYS``, ``wall_time_s``, ``started_from``
    (:func:`run_lineage`) and, with ``parts.schedules``, ``schedules``), tensors cloned to CPU.

    With a multi-process collector, call :func:`pull_worker_statistics` first.
    """
    env, actor, collector = parts.env, parts.actor, parts.collector
    norm = observation_normalizer(env)
    carrier = _carrier(collector)
    state = {
        "format_version": CHECKPOINT_FORMAT_VERSION,
        "kind": CHECKPOINT_KIND,
        "frames": int(counters.frames),
        "iteration": int(counters.iteration),
        "best_score": counters.best_score,
        "wall_time_s": float(counters.wall_time_s),
        "config": OmegaConf.to_container(cfg, resolve=True),
        "actor": actor.state_dict(),
        "critic": parts.critic.state_dict(),
        "optimizer": parts.optimizer.state_dict(),
        "estimator": parts.estimator.state_dict(),
        "obs_norm": None if norm is None else norm.state_dict(),
        "rng": {
            "global": capture_global_rng_state(),
            "env": {name: gen.get_state() for name, gen in env_generators(env).items()},
        },
        "collector": {
            "carrier": None if carrier is None else carrier.to_dict(),
            "sampler": dict(parts.buffer.sampler.state_dict()),
        },
        "policy": policy_bundle(cfg, actor, env),
        "started_from": [dict(entry) for entry in started_from],
    }
    if parts.schedules is not None:
        state["schedules"] = parts.schedules.state_dict()
    return _to_cpu(state)


def _to_cpu(obj: Any) -> Any:
    if isinstance(obj, torch.Tensor):
        return obj.detach().cpu().clone()
    if isinstance(obj, Mapping):
        return {k: _to_cpu(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return type(obj)(_to_cpu(v) for v in obj)
    return obj


# --------------------------------------------------------------------------------------------- resume
def _flatten(container: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(container, Mapping):
        out: dict[str, Any] = {}
        for k, v in container.items():
            out.update(_flatten(v, f"{prefix}{k}."))
        return out
    return {prefix[:-1]: container}


def _is_within(name: str, fields: Sequence[str]) -> bool:
    return any(name == field or name.startswith(field + ".") for field in fields)


def check_resume_compatible(
    saved_config: Mapping[str, Any], cfg: DictConfig, path: str, *, extendable: Sequence[str] = ()
) -> None:
    """Raises :class:`CheckpointError` listing every field (other than :data:`RESUME_MAY_DIFFER` and
    ``extendable``) where the current config differs from the one the checkpoint was trained with.
    ``extendable``: scheduled fields whose schedules the run checks instead (``RunSchedules.extended_by``)."""
    may_differ = (*RESUME_MAY_DIFFER, *extendable)
    flat = _flatten(saved_config)
    added = {  # a field the checkpoint lacks, unless it holds the field's sub-fields (a schedule: its kind, ...)
        name: value
        for name, value in ADDED_FIELD_DEFAULTS.items()
        if not any(key == name or key.startswith(name + ".") for key in flat)
    }
    saved = {**added, **flat}
    now = _flatten(OmegaConf.to_container(cfg, resolve=True))
    diffs = [
        f"{name}: {saved.get(name, '<absent>')!r} in the checkpoint, {now.get(name, '<absent>')!r} now"
        for name in sorted(set(saved) | set(now))
        if not _is_within(name, may_differ) and saved.get(name, "<absent>") != now.get(name, "<absent>")
    ]
    if diffs:
        raise CheckpointError(
            f"cannot resume from {path}: the config differs from the checkpoint's (re-run with the "
            "overrides of the checkpoint's run, see its .hydra/overrides.yaml):\n  " + "\n  ".join(diffs)
        )


def _load_learner_state(state: Mapping[str, Any], parts: TrainingParts) -> None:
    """Actor, critic, optimiser, estimator gains/trace and observation statistics from a checkpoint dict."""
    parts.actor.load_state_dict(state["actor"])
    parts.critic.load_state_dict(state["critic"])
    parts.optimizer.load_state_dict(state["optimizer"])
    parts.estimator.load_state_dict(state["estimator"])
    norm = observation_normalizer(parts.env)
    if (norm is None) != (state["obs_norm"] is None):
        raise CheckpointError("the checkpoint's observation normalisation does not match env.normalize_observations")
    if norm is not None:
        norm.load_state_dict(state["obs_norm"])


def load_start_state(cfg: DictConfig) -> dict[str, Any] | None:
    """What a run starts from: ``resume``'s training checkpoint; ``init_from``'s training checkpoint or shipped
    policy file (one written by ``export_policy``, or ``pretrained:<name>``); None for a run from scratch.

    A shipped policy file comes back as ``{"kind": PRETRAINED_KIND, "policy", "frames", "iteration", "wall_time_s",
    "config"}``: its bundle and the counters of the run that trained it."""
    if cfg.resume:
        return load_checkpoint(cfg.resume)
    if not cfg.init_from:
        return None
    spec = str(cfg.init_from)
    shipped = load_checkpoint_or_policy_file(pretrained_path(spec) if spec.startswith("pretrained:") else spec)
    if shipped["kind"] != PRETRAINED_KIND:
        return shipped  # a training checkpoint
    training = shipped["training"]
    return {
        "kind": PRETRAINED_KIND,
        "policy": shipped["policy"],
        "frames": int(training.get("frames") or 0),
        "iteration": int(training.get("iteration") or 0),
        "wall_time_s": float(training.get("wall_time_s") or 0.0),
        "config": training.get("config"),
        "started_from": list(training.get("started_from") or ()),
    }


def run_lineage(cfg: DictConfig, checkpoint: Mapping[str, Any] | None) -> list[dict[str, Any]]:
    """The runs this run continues, oldest first, as its checkpoints record them (``"started_from"``): one entry
    ``{"init_from", "frames", "config"}`` per fine-tune in the chain (the file or ``pretrained:<name>`` it started
    from, that file's frames and its training config). A run from scratch has none; a resumed run keeps its
    checkpoint's; a fine-tune (``init_from``) has its start file's, then that file. A file written before this
    record existed counts as a run from scratch, so its chain is only as long as what was recorded."""
    if checkpoint is None:
        return []
    inherited = [dict(entry) for entry in checkpoint.get("started_from") or ()]
    if cfg.resume:
        return inherited
    start = {"init_from": str(cfg.init_from), "frames": int(checkpoint["frames"]), "config": checkpoint.get("config")}
    return [*inherited, start]


#: the policy-bundle fields a shipped policy must share with the run that fine-tunes it
_BUNDLE_FIELDS_TO_MATCH = ("robot", "encoding", "max_velocity", "torque_limits", "network")


def _matched(value: Any, ignored: Sequence[str] = ()) -> Any:
    """A bundle field as compared: sequences as lists of floats, a network config without its ``log_std_init``
    (only the initial weights depend on it, and the shipped weights replace them) and the ``ignored`` keys."""
    if isinstance(value, Mapping):
        return {k: _matched(v) for k, v in value.items() if k != "log_std_init" and k not in ignored}
    if isinstance(value, list | tuple):
        return [float(v) for v in value]
    return value


def _load_shipped_policy(bundle: Mapping[str, Any], cfg: DictConfig, parts: TrainingParts, path: str) -> None:
    """The policy network's weights and the observation statistics of a shipped policy, into a fresh run whose
    policy has the same robot, encoding (or one that extends it: :func:`observation_positions`), v_max, per-joint
    torque limits and network (CheckpointError otherwise)."""
    own = policy_bundle(cfg, parts.actor, parts.env)
    try:
        positions = observation_positions(bundle["encoding"], own["encoding"])
    except ValueError:
        positions = None  # the encodings differ, and the new observation does not contain the old one
    # an extended observation changes the encoding and the network's input size, nothing else
    extended = () if positions is None else ("encoding", "obs_dim")
    differ = [
        f"{name}: {bundle.get(name)!r} in {path}, {own[name]!r} in this config"
        for name in _BUNDLE_FIELDS_TO_MATCH
        if name not in extended and _matched(bundle.get(name), extended) != _matched(own[name], extended)
    ]
    if (bundle["obs_norm"] is None) != (own["obs_norm"] is None):
        used = "without" if bundle["obs_norm"] is None else "with"
        differ.append(f"obs_norm: {path} was trained {used} observation normalisation (env.normalize_observations)")
    if differ:
        raise CheckpointError(f"cannot fine-tune the policy in {path} under this config:\n  " + "\n  ".join(differ))
    network = policy_network(parts.actor)
    network.load_state_dict(extend_tensors(bundle["state_dict"], network.state_dict(), positions))
    if bundle["obs_norm"] is not None:
        norm = observation_normalizer(parts.env)
        norm.load_statistics(extend_statistics(bundle["obs_norm"], norm.dim, positions))


def _learner_state_for(state: Mapping[str, Any], cfg: DictConfig, parts: TrainingParts) -> Mapping[str, Any]:
    """A training checkpoint's learner fitted to this run's observation: unchanged for the same ``env.encoding``;
    for a larger observation that contains the saved one, the networks' first layers, Adam's moments of them and
    the observation statistics extended (:mod:`~areapo_torchrl.training.observation_extension`); ValueError
    naming both encodings otherwise."""
    saved_encoding = (state.get("config") or {}).get("env", {}).get("encoding", cfg.env.encoding)
    if saved_encoding == cfg.env.encoding:
        return state
    positions = observation_positions(saved_encoding, cfg.env.encoding)
    params = [p for group in parts.optimizer.param_groups for p in group["params"]]
    norm = observation_normalizer(parts.env)
    return {
        **state,
        "actor": extend_tensors(state["actor"], parts.actor.state_dict(), positions),
        "critic": extend_tensors(state["critic"], parts.critic.state_dict(), positions),
        "optimizer": extend_optimizer_state(state["optimizer"], params, positions),
        "obs_norm": None if state["obs_norm"] is None or norm is None
        else extend_statistics(state["obs_norm"], norm.dim, positions),
    }


def warm_start_training_state(
    state: Mapping[str, Any], parts: TrainingParts, path: str, cfg: DictConfig
) -> RunCounters:
    """Fine-tuning (``init_from``) in a freshly built run whose config may differ; the env, its generators and the
    sampler keep this run's own seeded state. From a training checkpoint it takes the learner (see
    :func:`_load_learner_state`); from a shipped policy file (:func:`load_start_state`) only the policy and the
    observation statistics: the critic, Adam and the gains start afresh (``algo.critic_warmup_until`` lets the
    critic learn the policy's values before the policy moves).

    The frame, iteration and wall-time counters continue from the checkpoint's, so a learning curve is in the
    policy's total frames; the best score starts afresh (this run's best.pt is selected on its own evaluations).
    """
    if state.get("kind") == PRETRAINED_KIND:
        _load_shipped_policy(state["policy"], cfg, parts, path)
    else:
        own_hyperparameters = [{k: v for k, v in g.items() if k != "params"} for g in parts.optimizer.param_groups]
        try:
            _load_learner_state(_learner_state_for(state, cfg, parts), parts)
        except (RuntimeError, ValueError, KeyError) as error:  # shape/key mismatches of load_state_dict
            first_line = str(error).strip().splitlines()[0]
            raise CheckpointError(
                f"cannot warm-start from {path}: its networks, optimiser or observation statistics do not fit this "
                "config (network sizes and env.normalize_observations must match, env.encoding match or extend the "
                f"saved one): {first_line}"
            ) from error
        for group, hyperparameters in zip(parts.optimizer.param_groups, own_hyperparameters):
            group.update(hyperparameters)  # Adam's moments come from the checkpoint, lr & co. from this config
    push_worker_statistics(parts.collector, parts.env)
    return RunCounters(
        frames=int(state["frames"]),
        iteration=int(state["iteration"]),
        best_score=None,
        wall_time_s=float(state.get("wall_time_s", 0.0)),
    )


def restore_training_state(state: Mapping[str, Any], parts: TrainingParts) -> RunCounters:
    """Loads a checkpoint dict into a freshly built run (collector already made); returns the counters."""
    _load_learner_state(state, parts)
    generators = env_generators(parts.env)
    saved_generators = state["rng"]["env"]
    if set(generators) != set(saved_generators):
        raise CheckpointError(
            f"the env's random generators {sorted(generators)} differ from the checkpoint's {sorted(saved_generators)}"
        )
    for name, gen in generators.items():
        gen.set_state(saved_generators[name])
    carrier = _carrier(parts.collector)
    saved_carrier = state["collector"]["carrier"]
    if carrier is not None and saved_carrier is not None:
        carrier.update(TensorDict.from_dict(saved_carrier, batch_size=carrier.batch_size, device=carrier.device))
    parts.buffer.sampler.load_state_dict(state["collector"]["sampler"])
    push_worker_statistics(parts.collector, parts.env)
    restore_global_rng_state(state["rng"]["global"])
    return RunCounters(
        frames=int(state["frames"]),
        iteration=int(state["iteration"]),
        best_score=state["best_score"],
        wall_time_s=float(state.get("wall_time_s", 0.0)),  # optional: checkpoints written before it lack it
    )
