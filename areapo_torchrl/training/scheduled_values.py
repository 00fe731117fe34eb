"""The config values a run may schedule over its frames, and where the recipe sets them between batches.

:data:`SCHEDULED_FIELDS`: the Adam learning rate ``algo.lr`` (every param group), the entropy temperature
``algo.tau`` (the estimator's τ), and the env's ``env.p_trunc`` (:class:`BernoulliTruncation`), reward weights
``env.reward.alpha`` / ``q`` / ``r`` (:class:`QuadraticCostReward`), uptime bonus ``env.reward.uptime_bonus``
(:class:`UptimeBonus`), the domain randomisation's scale ``env.randomization.scale`` (:class:`PlantRandomization`),
the disturbance-reset probability ``env.disturbance_reset.probability`` (:class:`DisturbanceReset`), and the joint
limits' bounds and penalties ``env.velocity_limit.limit`` / ``.penalty`` (:class:`VelocityLimit`) and
``env.position_limit.limit`` / ``.penalty`` (:class:`PositionLimit`).
Each is a plain value or a schedule (:mod:`areapo_torchrl.training.schedules`). A limit's bound may be +∞ (``.inf``;
``null`` means +∞ throughout): no limit, so ``{kind: steps, values: [.inf, 11.0], at: [f1]}`` switches a limit on
at frame ``f1``.

The env is built with each scheduled value's largest (so that a transform the schedule ever needs, omitted at 0,
is there), a limit's bound with its smallest (the transform is there unless the bound is +∞ throughout);
:meth:`RunSchedules.apply` then sets every value for the frames collected so far, before each batch (and before the
collector's first reset).
A checkpoint saves the run's resolved schedules (``"schedules"``), so a resumed run follows the same ones, except
that it may *extend* the schedule of any field of :data:`RESUME_MAY_EXTEND` (all of them): a new schedule that gives
the same value at every batch the checkpoint has trained (e.g. ``{kind: steps, values: [5e-4, 1e-4], at: [f1]}``
with ``f1`` past the checkpoint's frames, for a run trained at a constant 5e-4). The resumed run is then the run that
the new schedule gives from scratch, batch for batch (:meth:`RunSchedules.extended_by`). That holds for the env's
fields too: the resumed env is built from the new schedule's largest value, and a transform that the checkpoint's run
omitted at 0 (the uptime bonus) adds exactly 0 wherever the two schedules agree. The one exception is a truncation
probability extended from a constant 0: its transform would draw from the env's generator, which the checkpoint's
run did not, so that resume is refused; so is a randomisation scale extended from a constant 0 (no randomisation
transform, and a base env without per-env parameters). A limit extended from +∞ adds its transform, which draws
nothing and acts only where the new bound is finite; so does the reset's fold of drawn angles into the position
limit (:meth:`GaussianReset.set_angle_limit`), which follows the limit's schedule. A checkpoint written before a
field was scheduled resumes with that field's value from its own config.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import torch
from omegaconf import DictConfig, OmegaConf
from torchrl.envs import EnvBase, TransformedEnv

from areapo_torchrl.checkpoint import CheckpointError
from areapo_torchrl.objectives.functional import check_temperature
from areapo_torchrl.training.schedules import Schedule, Value, parse_schedule
from areapo_torchrl.transforms import (
    BernoulliTruncation,
    DisturbanceReset,
    GaussianReset,
    PlantRandomization,
    PositionLimit,
    QuadraticCostReward,
    UptimeBonus,
    VelocityLimit,
)

if TYPE_CHECKING:
    from areapo_torchrl.objectives import AREntropyGAE

__all__ = [
    "RESUME_MAY_EXTEND",
    "SCHEDULED_FIELDS",
    "RunSchedules",
    "ScheduleExtensionError",
    "ScheduledField",
    "build_value",
    "resume_may_extend",
    "run_schedules",
]


@dataclass(frozen=True)
class ScheduledField:
    """A config field that may follow a schedule: its name, the metric it is logged as, its size (None for a
    number, else the length of a list), whether the transform it sets, which the env factory leaves out at 0,
    draws random numbers (from the base env's generator, so that adding it changes every later draw), for a
    field added to the config after checkpoints first saved schedules, the constant that reproduces those
    checkpoints' runs, and whether it is a joint limit's bound (``null`` and +∞ mean no limit; the env is built
    with its smallest value)."""

    name: str
    metric: str
    size: int | None = None
    transform_draws: bool = False
    added_default: Value | None = None
    limit: bool = False

    @property
    def is_env(self) -> bool:
        return self.name.startswith("env.")


SCHEDULED_FIELDS: tuple[ScheduledField, ...] = (
    ScheduledField("algo.lr", "train/lr"),
    ScheduledField("algo.tau", "train/tau"),
    ScheduledField("env.p_trunc", "env/p_trunc", transform_draws=True),
    ScheduledField("env.reward.alpha", "env/reward_alpha"),
    ScheduledField("env.reward.q", "env/reward_q", size=4),
    ScheduledField("env.reward.r", "env/reward_r"),
    ScheduledField("env.reward.uptime_bonus", "env/uptime_bonus"),
    ScheduledField("env.randomization.scale", "env/randomization_scale", transform_draws=True, added_default=1.0),
    ScheduledField("env.disturbance_reset.probability", "env/disturbance_reset", added_default=0.0),
    ScheduledField("env.velocity_limit.limit", "env/velocity_limit", limit=True),
    ScheduledField("env.velocity_limit.penalty", "env/velocity_limit_penalty", added_default=0.0),
    ScheduledField("env.position_limit.limit", "env/position_limit", limit=True),
    ScheduledField("env.position_limit.penalty", "env/position_limit_penalty", added_default=0.0),
)
# The transform each joint limit's pair of fields sets: its bound and its penalty.
_JOINT_LIMITS = {"env.velocity_limit": VelocityLimit, "env.position_limit": PositionLimit}
_FIELDS = {f.name: f for f in SCHEDULED_FIELDS}

# Scheduled fields whose schedule a resumed run may extend (:meth:`RunSchedules.extended_by`): all (module docstring).
RESUME_MAY_EXTEND = tuple(f.name for f in SCHEDULED_FIELDS)


class ScheduleExtensionError(CheckpointError):
    """A resumed run's schedule that differs from its checkpoint's over the frames already trained."""


def _spec(cfg: DictConfig, name: str) -> Any:
    """Field ``name`` of ``cfg`` as plain data; a field added since the config was written: its ``added_default``
    (a limit's bound: +∞, as for ``null``)."""
    node = OmegaConf.select(cfg, name)
    field = _FIELDS[name]
    if node is None and field.limit:
        return math.inf
    if node is None and field.added_default is not None:
        return field.added_default
    return OmegaConf.to_container(node, resolve=True) if OmegaConf.is_config(node) else node


def _parse(spec: Any, name: str, *, begin: int = 0, until: int | None = None) -> Schedule:
    field = _FIELDS[name]
    return parse_schedule(spec, name=name, size=field.size, begin=begin, until=until, infinite=field.limit)


def build_value(cfg: DictConfig, name: str) -> Value | None:
    """The value the part that holds field ``name`` is built with: a plain value as it is, a schedule's largest
    (element-wise), a limit's bound its smallest (None: +∞ throughout, no limit); :meth:`RunSchedules.apply` sets
    the scheduled one before each batch."""
    schedule = _parse(_spec(cfg, name), name, until=int(cfg.algo.total_frames))
    if not _FIELDS[name].limit:
        return schedule.highest()
    return None if schedule.lowest() == math.inf else schedule.lowest()


def _transforms(env: EnvBase, kind: type) -> list[Any]:
    found = []
    while isinstance(env, TransformedEnv):
        found.extend(m for m in env.transform.modules() if isinstance(m, kind))
        env = env.base_env
    return found


class RunSchedules:
    """A run's schedules, config field → :class:`Schedule`, for every field of :data:`SCHEDULED_FIELDS`."""

    def __init__(self, schedules: Mapping[str, Schedule]) -> None:
        missing = sorted(set(_FIELDS) - set(schedules))
        if missing:
            raise ValueError(f"RunSchedules needs a schedule for each of {sorted(_FIELDS)}; missing {missing}")
        self.schedules = dict(schedules)

    @classmethod
    def from_config(cls, cfg: DictConfig, *, begin: int = 0) -> RunSchedules:
        """The config's schedules; a linear/cosine one without ``begin``/``until`` runs from frame ``begin``
        (the run's first) to ``algo.total_frames``."""
        until = int(cfg.algo.total_frames)
        return cls({f.name: _parse(_spec(cfg, f.name), f.name, begin=begin, until=until) for f in SCHEDULED_FIELDS})

    @classmethod
    def from_state_dict(cls, state: Mapping[str, Any], config: DictConfig | None = None) -> RunSchedules:
        """Schedules saved by :meth:`state_dict`; a field scheduled only since they were saved: its value in the
        run's ``config`` (the checkpoint's, where that has it), else its ``added_default`` (a limit's bound: +∞)."""
        config = OmegaConf.create() if config is None else config
        specs = {f.name: _spec(config, f.name) for f in SCHEDULED_FIELDS if f.name not in state} | dict(state)
        return cls({name: _parse(spec, name) for name, spec in specs.items()})

    def state_dict(self) -> dict[str, dict[str, Any]]:
        return {name: schedule.to_dict() for name, schedule in self.schedules.items()}

    def extended_by(
        self, new: RunSchedules, fields: Iterable[str], *, trained_frames: int, frames_per_batch: int
    ) -> RunSchedules:
        """These schedules (a checkpoint's) with those of ``new`` for ``fields`` (of :data:`RESUME_MAY_EXTEND`),
        each of which must give the same value before every batch trained so far: frames
        ``f = trained_frames − k·b`` (``k ≥ 1``, ``b = frames_per_batch``, ``f ≥ 0``). Raises
        :class:`ScheduleExtensionError` naming the field, the first such frame where they differ and both values."""
        unknown = sorted(set(fields) - set(RESUME_MAY_EXTEND))
        if unknown:
            raise ValueError(f"only the schedules of {list(RESUME_MAY_EXTEND)} may be extended, got {unknown}")
        schedules = dict(self.schedules)
        trained = range(trained_frames % frames_per_batch, trained_frames, frames_per_batch)
        for name in fields:
            old, replacement = self.schedules[name], new.schedules[name]
            if _FIELDS[name].transform_draws and old.highest() == 0 != replacement.highest():
                raise ScheduleExtensionError(
                    f"cannot resume with {name} = {replacement.to_dict()}: the checkpoint's run had {name} = 0 "
                    "throughout, so its env lacks the transform that this value sets, and adding it would change "
                    "the env's random draws; start a fine-tune with init_from= instead"
                )
            for frames in trained:
                if replacement.value(frames) != old.value(frames):
                    raise ScheduleExtensionError(
                        f"cannot resume with {name} = {replacement.to_dict()}: it gives {replacement.value(frames)!r} "
                        f"at frame {frames}, where the checkpoint's run used {old.value(frames)!r} "
                        f"({old.to_dict()}); a resumed run may change the schedule only after the "
                        f"{trained_frames} frames it has trained (or start a fine-tune with init_from=)"
                    )
            schedules[name] = replacement
        return RunSchedules(schedules)

    def values(self, frames: int) -> dict[str, Value]:
        """Every field's value after ``frames`` frames."""
        return {name: schedule.value(frames) for name, schedule in self.schedules.items()}

    def changing_env_fields(self) -> list[str]:
        """The env fields whose schedules are not constant (they must be set in the env between batches)."""
        return [n for n, s in self.schedules.items() if _FIELDS[n].is_env and not s.is_constant]

    def apply(
        self, frames: int, optimizer: torch.optim.Optimizer, estimator: AREntropyGAE, env: EnvBase | None
    ) -> dict[str, float]:
        """Sets the values for ``frames`` frames: Adam's lr (every param group), the estimator's τ and, where their
        schedules change, the transforms of ``env`` (None: an env in collector workers, whose values must then be
        constant); returns them as metrics (``train/lr``, ``train/tau``, ``env/p_trunc``, ``env/reward_q0``...)."""
        values = self.values(frames)
        for group in optimizer.param_groups:
            group["lr"] = values["algo.lr"]
        estimator.tau = check_temperature(values["algo.tau"])
        changing = self.changing_env_fields()
        if changing:
            if env is None:
                raise ValueError(f"the schedules of {changing} change the env, but it was not given")
            _set_env_values(env, values)
        metrics: dict[str, float] = {}
        for name, value in values.items():
            metric = _FIELDS[name].metric
            if isinstance(value, tuple):
                metrics.update({f"{metric}{i}": v for i, v in enumerate(value)})
            else:
                metrics[metric] = value
        return metrics


def _set_env_values(env: EnvBase, values: Mapping[str, Value]) -> None:
    for transform in _transforms(env, BernoulliTruncation):
        transform.set_probability(values["env.p_trunc"])
    for transform in _transforms(env, QuadraticCostReward):
        transform.set_weights(
            alpha=values["env.reward.alpha"], q_weights=values["env.reward.q"], r_weight=values["env.reward.r"]
        )
    for transform in _transforms(env, UptimeBonus):
        transform.set_bonus(values["env.reward.uptime_bonus"])
    for transform in _transforms(env, PlantRandomization):
        transform.set_scale(values["env.randomization.scale"])
    for transform in _transforms(env, DisturbanceReset):
        transform.set_probability(values["env.disturbance_reset.probability"])
    for prefix, kind in _JOINT_LIMITS.items():
        for transform in _transforms(env, kind):
            transform.set_limit(values[f"{prefix}.limit"])
            transform.set_penalty(values[f"{prefix}.penalty"])
    for transform in _transforms(env, GaussianReset):  # episodes start inside the position limit while it acts
        transform.set_angle_limit(values["env.position_limit.limit"])


def resume_may_extend(checkpoint: Mapping[str, Any]) -> tuple[str, ...]:
    """The fields whose schedules a resume of ``checkpoint`` may extend: :data:`RESUME_MAY_EXTEND`, or none for a
    checkpoint written before schedules existed (its values were constants, with no schedule to extend)."""
    return RESUME_MAY_EXTEND if "schedules" in checkpoint else ()


def run_schedules(cfg: DictConfig, checkpoint: Mapping[str, Any] | None) -> RunSchedules:
    """The schedules of a run: a resumed run's (``cfg.resume``) are its checkpoint's, with the config's for the
    fields of :data:`RESUME_MAY_EXTEND` that extend them (:meth:`RunSchedules.extended_by`; checkpoints written
    before schedules existed: the config's, from frame 0); a fine-tune's (``cfg.init_from``) are the config's, from
    the checkpoint's frames; a fresh run's are the config's, from frame 0."""
    extendable = resume_may_extend(checkpoint) if cfg.resume and checkpoint is not None else ()
    if extendable:
        saved_config = OmegaConf.create(checkpoint["config"])
        changed = [name for name in extendable if _spec(cfg, name) != _spec(saved_config, name)]
        return RunSchedules.from_state_dict(checkpoint["schedules"], saved_config).extended_by(
            RunSchedules.from_config(cfg),
            changed,
            trained_frames=int(checkpoint["frames"]),
            frames_per_batch=int(cfg.algo.num_envs) * int(cfg.algo.rollout_steps),
        )
    begin = int(checkpoint["frames"]) if cfg.init_from and checkpoint is not None else 0
    return RunSchedules.from_config(cfg, begin=begin)
