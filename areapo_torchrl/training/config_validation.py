"""One place that checks the composed training config before anything is built.

:func:`validate_config` walks every field the recipe reads and raises a single :class:`ConfigError` (a
``ValueError``) whose message has one line per bad field: ``<dotted name>: <what is allowed>, got <value>``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, ListConfig, OmegaConf

from areapo_torchrl.envs.dynamics import INTEGRATORS
from areapo_torchrl.evaluation.controllers import available_pretrained, pretrained_path
from areapo_torchrl.evaluation.protocol import PROTOCOLS
from areapo_torchrl.robots import AI_OLYMPICS_ROBOTS
from areapo_torchrl.training.scheduled_values import SCHEDULED_FIELDS
from areapo_torchrl.training.schedules import Schedule, checked_schedule
from areapo_torchrl.transforms.functional import ENCODINGS

ACTIVATIONS = ("relu", "tanh", "elu", "silu", "leaky_relu")
LOG_PROB_MODES = ("sb3", "torchrl")
COLLECTORS = ("single", "multi_sync", "ray")
LOGGER_BACKENDS = ("wandb", "csv", "none")
WANDB_MODES = ("offline", "online", "disabled")  # wandb.init(mode=...)
EVAL_KINDS = ("realai", "mean_reward")
DEVICES = ("cpu", "cuda")

__all__ = ["ConfigError", "validate_config"]


class ConfigError(ValueError):
    """A composed config with bad values; the message names each bad field and what it allows."""


_MISSING = object()


def _is_number(x: Any) -> bool:
    return not isinstance(x, bool) and isinstance(x, (int, float)) and math.isfinite(x)


def _is_int(x: Any) -> bool:
    return not isinstance(x, bool) and isinstance(x, int)


def _is_pretrained(spec: str) -> bool:
    if not spec.startswith("pretrained:"):
        return False
    try:
        pretrained_path(spec)
    except ValueError:
        return False
    return True


def _is_sequence(x: Any) -> bool:
    return isinstance(x, (Sequence, ListConfig)) and not isinstance(x, str)


class _Checker:
    """Collects ``name: problem, got value`` lines for the fields of one config."""

    def __init__(self, cfg: DictConfig) -> None:
        self.cfg = cfg
        self.errors: list[str] = []
        self.schedules: dict[str, Schedule] = {}  # the valid scheduled fields, by name

    def get(self, name: str) -> Any:
        value = OmegaConf.select(self.cfg, name, default=_MISSING, throw_on_missing=False)
        return value

    def check(self, name: str, ok: Callable[[Any], bool], allowed: str) -> Any:
        value = self.get(name)
        if value is _MISSING:
            self.errors.append(f"{name}: missing (expected {allowed})")
            return None
        try:
            good = bool(ok(value))
        except (TypeError, ValueError):
            good = False
        if not good:
            shown = OmegaConf.to_container(value) if isinstance(value, (DictConfig, ListConfig)) else value
            self.errors.append(f"{name}: must be {allowed}, got {shown!r}")
            return None
        return value

    # common shapes of fields
    def positive_int(self, name: str) -> int | None:
        return self.check(name, lambda v: _is_int(v) and v >= 1, "a positive integer")

    def non_negative_int(self, name: str) -> int | None:
        return self.check(name, lambda v: _is_int(v) and v >= 0, "an integer >= 0")

    def positive(self, name: str) -> float | None:
        return self.check(name, lambda v: _is_number(v) and v > 0, "a finite number > 0")

    def non_negative(self, name: str) -> float | None:
        return self.check(name, lambda v: _is_number(v) and v >= 0, "a finite number >= 0")

    def unit_interval(self, name: str) -> float | None:
        return self.check(name, lambda v: _is_number(v) and 0 <= v <= 1, "a number in [0, 1]")

    def one_of(self, name: str, choices: Sequence[Any]) -> Any:
        return self.check(name, lambda v: v in choices, f"one of {list(choices)}")

    def boolean(self, name: str) -> bool | None:
        return self.check(name, lambda v: isinstance(v, bool), "true or false")

    def optional_file(self, name: str) -> str | None:
        return self.check(
            name, lambda v: v is None or (isinstance(v, str) and Path(v).is_file()), "null or an existing file"
        )

    def schedule(
        self,
        name: str,
        ok: Callable[[float], bool],
        allowed: str,
        *,
        size: int | None = None,
        until: Any = None,
        infinite: bool = False,
    ) -> Schedule | None:
        """A value that may follow a schedule over frames (``training.schedules``): a number (a list of ``size``
        numbers; +∞ too if ``infinite``) or a schedule mapping, whose every value must satisfy ``ok``. Returns the
        parsed schedule (None when the value has problems) and keeps it in ``self.schedules``."""
        value = self.get(name)
        if value is _MISSING:
            self.errors.append(f"{name}: missing (expected {allowed} or a schedule of them)")
            return None
        spec = OmegaConf.to_container(value, resolve=True) if isinstance(value, (DictConfig, ListConfig)) else value
        until = until if _is_int(until) and until > 0 else None
        schedule, problems = checked_schedule(
            spec, name=name, size=size, ok=ok, allowed=allowed, until=until, infinite=infinite
        )
        self.errors.extend(problems)
        if schedule is not None:
            self.schedules[name] = schedule
        return schedule

    def floats(self, name: str, length: int, ok: Callable[[float], bool], allowed: str) -> Any:
        return self.check(
            name,
            lambda v: _is_sequence(v) and len(v) == length and all(_is_number(x) and ok(x) for x in v),
            f"a list of {length} {allowed}",
        )


def validate_config(cfg: DictConfig) -> DictConfig:
    """Checks every field of the composed training config; returns ``cfg`` or raises :class:`ConfigError`."""
    c = _Checker(cfg)

    # --- top level
    c.check("seed", lambda v: _is_int(v) and 0 <= v < 2**63, "an integer in [0, 2**63)")
    c.optional_file("resume")
    c.check(
        "init_from",
        lambda v: v is None or (isinstance(v, str) and (Path(v).is_file() or _is_pretrained(v))),
        f"null, an existing checkpoint or policy file, or one of {[f'pretrained:{n}' for n in available_pretrained()]}",
    )
    if cfg.get("resume") and cfg.get("init_from"):
        c.errors.append(
            f"resume={cfg.resume!r} and init_from={cfg.init_from!r}: give one of them (resume continues a run with "
            "its own config; init_from fine-tunes a checkpoint under a new config)"
        )
    c.check("run_name", lambda v: isinstance(v, str) and v != "" and "/" not in v, "a non-empty name without '/'")
    c.boolean("progress_bar")

    # --- robot
    c.one_of("robot.name", AI_OLYMPICS_ROBOTS)
    c.check("robot.plant", _is_known_plant, "a PlantParams preset name")

    # --- algo
    total_frames = c.get("algo.total_frames")
    c.schedule("algo.tau", lambda v: v >= 0, "a finite number >= 0", until=total_frames)
    c.unit_interval("algo.lmbda")
    c.check(
        "algo.entropy_lmbda",
        lambda v: v is None or (_is_number(v) and 0 <= v <= 1),
        "null or a number in [0, 1]",
    )
    c.check("algo.gain_step_size", lambda v: _is_number(v) and 0 < v <= 1, "a number in (0, 1]")
    c.check("algo.clip_epsilon", lambda v: _is_number(v) and 0 < v < 1, "a number in (0, 1)")
    c.non_negative("algo.critic_coeff")
    c.non_negative("algo.entropy_critic_coeff")
    c.non_negative("algo.entropy_coeff")
    c.boolean("algo.normalize_advantage")
    c.schedule("algo.lr", lambda v: v > 0, "a finite number > 0", until=total_frames)
    c.positive("algo.adam_eps")
    c.positive("algo.max_grad_norm")
    c.check("algo.target_kl", lambda v: v is None or (_is_number(v) and v > 0), "null or a number > 0")
    c.non_negative_int("algo.critic_warmup_until")
    for name in ("algo.policy_hidden_sizes", "algo.critic_hidden_sizes"):
        c.check(
            name,
            lambda v: _is_sequence(v) and len(v) > 0 and all(_is_int(x) and x > 0 for x in v),
            "a non-empty list of positive integers",
        )
    c.one_of("algo.activation", ACTIVATIONS)
    c.check("algo.log_std_init", lambda v: _is_number(v) and -20 <= v <= 2, "a number in [-20, 2]")
    c.one_of("algo.log_prob", LOG_PROB_MODES)
    num_envs = c.positive_int("algo.num_envs")
    rollout_steps = c.positive_int("algo.rollout_steps")
    c.positive_int("algo.epochs")
    minibatch = c.positive_int("algo.minibatch_size")
    total_frames = c.positive_int("algo.total_frames")
    if num_envs and rollout_steps:
        batch = num_envs * rollout_steps
        if minibatch and minibatch > batch:
            c.errors.append(
                f"algo.minibatch_size: must be <= algo.num_envs × algo.rollout_steps = {batch}, got {minibatch}"
            )
        if total_frames and total_frames < batch:
            c.errors.append(
                f"algo.total_frames: must be >= one batch (algo.num_envs × algo.rollout_steps = {batch}), "
                f"got {total_frames}"
            )

    # --- env
    c.positive("env.dt")
    c.one_of("env.integrator", INTEGRATORS)
    c.floats("env.reset_mean", 4, lambda x: True, "finite numbers")
    c.check(
        "env.reset_std",
        lambda v: (
            (_is_number(v) and v >= 0) or (_is_sequence(v) and len(v) == 4 and all(_is_number(x) and x >= 0 for x in v))
        ),
        "a number >= 0 or a list of 4 numbers >= 0",
    )
    c.schedule("env.p_trunc", lambda v: 0 <= v < 1, "a probability in [0, 1)", until=total_frames)
    c.schedule(
        "env.disturbance_reset.probability", lambda v: 0 <= v <= 1, "a probability in [0, 1]", until=total_frames
    )
    c.one_of("env.disturbance_reset.protocol", sorted(PROTOCOLS))
    c.check("env.max_episode_steps", lambda v: v is None or (_is_int(v) and v >= 1), "null or a positive integer")
    c.schedule("env.reward.alpha", lambda v: v > 0, "a finite number > 0", until=total_frames)
    c.schedule("env.reward.q", lambda v: v >= 0, "numbers >= 0 (the diagonal of Q)", size=4, until=total_frames)
    c.schedule("env.reward.r", lambda v: v >= 0, "a finite number >= 0", until=total_frames)
    c.floats("env.reward.goal", 4, lambda x: True, "finite numbers")
    c.schedule("env.reward.uptime_bonus", lambda v: v >= 0, "a finite number >= 0", until=total_frames)
    c.check("env.reward.uptime_height", lambda v: _is_number(v) and -1 < v < 1, "a number in (-1, 1) (of l1 + l2)")
    c.one_of("env.encoding", ENCODINGS)
    c.positive("env.max_velocity")
    c.check("env.plant", lambda v: v is None or _is_known_plant(v), "null (robot.plant) or a PlantParams preset name")
    c.positive_int("env.substeps")
    c.check(
        "env.passive_torque_limit",
        lambda v: _is_number(v) and 0 <= v <= 6,
        "a number in [0, 6] (N m on the passive joint; 0 = one action, on the actuated joint)",
    )
    joint_limits = (
        ("velocity_limit", lambda v: v > 0, "a number > 0 (rad/s) or inf (off)"),
        ("position_limit", lambda v: v >= math.pi, "a number >= π (rad: episodes start inside it) or inf (off)"),
    )
    for name, ok, allowed in joint_limits:
        if c.get(f"env.{name}.limit") is not None:
            c.schedule(f"env.{name}.limit", ok, allowed, until=total_frames, infinite=True)
        terminate = c.boolean(f"env.{name}.terminate")
        penalty = c.schedule(f"env.{name}.penalty", lambda v: v >= 0, "a finite number >= 0", until=total_frames)
        never_penalised = penalty is not None and penalty.highest() == 0
        if c.get(f"env.{name}.limit") is not None and terminate is False and never_penalised:
            c.errors.append(
                f"env.{name}: a limit with terminate=false and a penalty of 0 throughout does nothing; "
                "set one of them, or limit=null"
            )
    _check_randomization(c)
    c.non_negative("env.observation_noise.angle_std")
    c.non_negative("env.observation_noise.velocity_std")
    c.non_negative_int("env.action_delay")
    c.boolean("env.normalize_observations")
    c.boolean("env.compile_dynamics")
    c.positive("env.obs_norm_eps")
    c.positive("env.obs_norm_clip")

    # --- collector
    c.one_of("collector.name", COLLECTORS)
    workers = c.positive_int("collector.num_workers")
    if c.get("collector.name") == "single" and workers not in (None, 1):
        c.errors.append(f"collector.num_workers: must be 1 for collector=single, got {workers}")
    if c.get("collector.name") != "single":
        for name in _ENV_SCHEDULES:
            if name in c.schedules and not c.schedules[name].is_constant:
                c.errors.append(
                    f"{name}: must be constant with collector={c.get('collector.name')} (its envs live in worker "
                    "processes, where a schedule cannot reach them); use collector=single to schedule env values "
                    "(the default one-run recipes do: recipe=none runs the config groups' constant values)"
                )
    if c.get("collector.name") in ("multi_sync", "ray") and workers and num_envs and rollout_steps:
        if num_envs % workers:
            c.errors.append(
                f"collector.num_workers: must divide algo.num_envs = {num_envs} (each worker holds "
                f"num_envs / num_workers envs), got {workers}"
            )
    if c.get("collector.name") == "ray":
        c.positive("collector.num_cpus_per_worker")
        c.non_negative("collector.num_gpus_per_worker")
        c.positive("collector.connect_timeout_s")
        c.check("collector.memory_per_worker", lambda v: v is None or (_is_int(v) and v >= 1), "null or bytes >= 1")
        c.check("collector.ray_init_config", lambda v: isinstance(v, DictConfig), "a mapping of ray.init arguments")

    # --- logger
    backend = c.one_of("logger.backend", LOGGER_BACKENDS)
    if backend == "wandb":
        c.one_of("logger.mode", WANDB_MODES)
        c.check("logger.project", lambda v: isinstance(v, str) and v != "", "a non-empty string")

    # --- device
    device = c.one_of("device.name", DEVICES)
    if device == "cuda" and not torch.cuda.is_available():
        c.errors.append("device.name: 'cuda' was asked for but torch.cuda.is_available() is False")
    c.check("device.num_threads", lambda v: v is None or (_is_int(v) and v >= 1), "null or a positive integer")

    # --- eval
    eval_kind = c.one_of("eval.kind", EVAL_KINDS)
    c.non_negative_int("eval.interval_frames")
    c.check(
        "eval.seeds",
        lambda v: _is_sequence(v) and len(v) > 0 and all(_is_int(x) and x >= 0 for x in v),
        "a non-empty list of integers >= 0",
    )
    c.check("eval.duration", lambda v: v is None or (_is_number(v) and v > 0), "null or a number of seconds > 0")
    if eval_kind == "realai":
        c.check("eval.protocol", lambda v: isinstance(v, str) and v != "", "a protocol name")
    c.positive_int("eval.mean_reward_steps")
    c.boolean("eval.at_end")

    # --- checkpoint
    c.check("checkpoint.dir", lambda v: isinstance(v, str) and v != "", "a directory name")
    c.non_negative_int("checkpoint.interval_frames")
    c.boolean("checkpoint.keep")

    if c.errors:
        raise ConfigError("invalid training config:\n  " + "\n  ".join(c.errors))
    return cfg


_ENV_SCHEDULES = tuple(field.name for field in SCHEDULED_FIELDS if field.is_env)


def _check_randomization(c: _Checker) -> None:
    """``env.randomization``: a known preset (or null) and per-field factor ranges (null or [low, high])."""
    from areapo_torchrl.transforms.plant_randomization import RANDOMIZATION_PRESETS, check_randomization_ranges

    block = c.get("env.randomization")
    if block is _MISSING or not isinstance(block, DictConfig):
        c.errors.append(f"env.randomization: must be a mapping of factor ranges, got {block!r}")
        return
    spec = OmegaConf.to_container(block, resolve=True)
    scale = spec.pop("scale", 1.0)
    if "scale" in block:
        until = c.get("algo.total_frames")
        c.schedule("env.randomization.scale", lambda v: 0 <= v <= 1, "a number in [0, 1]", until=until)
    preset = spec.pop("preset", None)
    if preset is not None and preset not in RANDOMIZATION_PRESETS:
        allowed = sorted(RANDOMIZATION_PRESETS)
        c.errors.append(f"env.randomization.preset: must be null or one of {allowed}, got {preset!r}")
    for name, value in spec.items():
        try:
            check_randomization_ranges({name: value}, prefix="env.randomization.")
        except ValueError as e:
            c.errors.append(str(e))
    if scale != 1.0 and preset is None and all(value is None for value in spec.values()):
        c.errors.append(
            f"env.randomization.scale: {scale!r} scales no range (env.randomization.preset and every field are "
            "null); set a preset or a range, or leave scale at 1.0"
        )


def _is_known_plant(name: Any) -> bool:
    from areapo_torchrl.envs.dynamics import PlantParams

    return isinstance(name, str) and name in PlantParams.presets()
