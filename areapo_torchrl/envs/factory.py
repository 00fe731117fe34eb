"""The AR-EAPO training environment: the batched plant and its transforms, composed in the one right order."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import torch
from torchrl.envs import Compose, EnvBase, InitTracker, StepCounter, Transform, TransformedEnv

from areapo_torchrl.envs.double_pendulum import DoublePendulumEnv
from areapo_torchrl.envs.dynamics import PlantParams
from areapo_torchrl.transforms import (
    ActionDelay,
    AngleEncoding,
    BernoulliTruncation,
    DisturbanceReset,
    GaussianReset,
    ObservationNoise,
    PlantRandomization,
    PositionLimit,
    QuadraticCostReward,
    ResetPush,
    RunningObservationNorm,
    UptimeBonus,
    VelocityLimit,
    VelocityNormalization,
    check_disturbance_probability,
    check_randomization_scale,
    resolve_randomization,
    resolve_reset_std,
)
from areapo_torchrl.transforms.functional import observation_dim
from areapo_torchrl.transforms.gaussian_reset import check_angle_limit

__all__ = ["make_training_env", "observation_normalizer"]


def make_training_env(
    robot: str,
    num_envs: int | Sequence[int],
    *,
    plant: str | PlantParams = "design_C.1/model_1.1",
    dt: float = 0.01,
    integrator: str = "rk4",
    substeps: int = 1,
    reset_mean: float | Sequence[float] = (0.0, 0.0, 0.0, 0.0),
    reset_std: float | Sequence[float] | str = 6.0,
    p_trunc: float = 0.005,
    disturbance_reset: float = 0.0,
    disturbance_push: ResetPush | None = None,
    max_episode_steps: int | None = None,
    reward_alpha: float = 0.001,
    reward_q: float | Sequence[float] = (100.0, 100.0, 4.0, 2.0),
    reward_r: float = 0.0,
    goal: Sequence[float] = (math.pi, 0.0, 0.0, 0.0),
    uptime_bonus: float = 0.0,
    uptime_height: float = 0.9,
    passive_torque_limit: float = 0.0,
    velocity_limit: float | None = None,
    velocity_limit_terminate: bool = True,
    velocity_limit_penalty: float = 0.0,
    position_limit: float | None = None,
    position_limit_terminate: bool = True,
    position_limit_penalty: float = 0.0,
    randomization: Mapping[str, Sequence[float] | None] | str | None = None,
    randomization_scale: float = 1.0,
    observation_noise: tuple[float, float] = (0.0, 0.0),
    action_delay: int = 0,
    encoding: str = "realaigym",
    max_velocity: float = 30.0,
    normalize_observations: bool = True,
    obs_norm_eps: float = 1e-8,
    obs_norm_clip: float = 10.0,
    device: torch.device | str = "cpu",
    dtype: torch.dtype = torch.float32,
    seed: int | None = 0,
    compile_dynamics: bool = False,
) -> TransformedEnv:
    """A batched training env (``batch_size = [num_envs]``, or the given shape) for ``robot``.

    The composition (in this order): :class:`PlantRandomization` (only if ``randomization`` gives a range: per-env
    plant parameters drawn at every reset; the base env then has ``per_env_params=True``), :class:`ActionDelay`
    (only if ``action_delay`` k > 0: actions act d ~ U{0..k} steps late), :class:`GaussianReset`
    (x0 ~ N(reset_mean, reset_std²)), :class:`DisturbanceReset` (only if ``disturbance_reset`` p > 0: with
    probability p a reset instead continues from the ended episode's last state, pushed by ``disturbance_push``, e.g.
    ``get_protocol("sim_2025").reset_push()``), :class:`ObservationNoise` (only if ``observation_noise`` =
    (σ_q, σ_q̇) is not 0: the observation is encoded from ``"measured_state"`` = state + noise), :class:`AngleEncoding` +
    :class:`VelocityNormalization` (``"observation"`` = ``encode_observation(state, encoding, max_velocity)``),
    :class:`QuadraticCostReward`
    (r = −α[eᵀQe + R τ²] on the next state), :class:`UptimeBonus` (r += b·1[y_ee > h·(l1 + l2)], only if
    ``uptime_bonus`` b > 0; h = ``uptime_height``), :class:`VelocityLimit` (only if ``velocity_limit`` v̄ is
    given: a step to max|q̇| > v̄ terminates if ``velocity_limit_terminate`` and costs ``velocity_limit_penalty``),
    :class:`PositionLimit` (only if ``position_limit`` q̄ is given: the same for max|q| > q̄, the angles unwrapped;
    the reset then starts every angle inside ±q̄, moved by whole turns, and the ``"trig_unwrapped"`` encoding lets
    the policy see how far it is), ``StepCounter(max_episode_steps)`` (only if given),
    :class:`BernoulliTruncation` (p_trunc per step; omitted when 0), :class:`RunningObservationNorm` (if
    ``normalize_observations``; SB3 statistics), ``InitTracker``. ``terminated`` is False unless a velocity or
    position limit terminates.

    ``reset_std`` is σ (one number or 4) or a name of :data:`~areapo_torchrl.transforms.RESET_PRESETS`
    (``"icra2025_text"`` σ = 6, ``"icra2025_table"`` σ = 2, ``"iros2024"`` σ = 0.01). ``seed`` seeds the base
    env's generator, from which the reset and the truncation draw (``env.set_seed`` reseeds both).
    ``dt`` defaults to 0.01 s, the training step of the authors' published code (``configs/env/icra2025.yaml``):
    five times the 0.002 s evaluation step that a bare :class:`DoublePendulumEnv` defaults to (the simulator's rate),
    as the policy acts at 100 Hz in training. ``substeps`` n integrates each step as n steps of dt/n (the hardware
    plant: dt 0.01, n = 5; see :class:`DoublePendulumEnv`). ``compile_dynamics=True`` runs the plant step as one
    compiled kernel, and each control step of a disturbance reset's burst too.
    ``passive_torque_limit`` τ_p > 0 gives one action per joint (the passive joint's motor up to τ_p N m; see
    :class:`DoublePendulumEnv`), 0 one action on the actuated joint. ``randomization`` is a preset name of
    :data:`~areapo_torchrl.transforms.RANDOMIZATION_PRESETS` or ``{field: (low, high) factor range}`` (with an
    optional ``"preset"`` entry whose ranges the others replace); see :class:`PlantRandomization`.
    ``randomization_scale`` s ∈ [0, 1] draws from that fraction of each range (0: the nominal plant, and no
    randomisation transform at all; a schedule sets it between batches with ``PlantRandomization.set_scale``).
    Keys: ``"observation"`` (policy input), ``"state"`` (raw), ``"action"`` ∈ [−1, 1], ``"reward"``,
    ``"done"``, ``"terminated"``, ``"truncated"``, ``"is_init"`` (+ ``"step_count"`` with a step limit).

    Example:
        >>> from areapo_torchrl.envs import make_training_env, observation_normalizer
        >>> env = make_training_env("pendubot", num_envs=8, seed=0)  # the ICRA 2025 MDP, dt 0.01 s
        >>> rollout = env.rollout(5, break_when_any_done=False)  # random actions
        >>> rollout["observation"].shape  # encoded angles and velocities, running-normalised
        torch.Size([8, 5, 4])
        >>> bool((rollout["next", "reward"] <= 0).all())  # r = −α[eᵀQe + Rτ²]
        True
        >>> type(observation_normalizer(env)).__name__
        'RunningObservationNorm'
    """
    if isinstance(num_envs, bool) or not isinstance(num_envs, (int, Sequence, torch.Size)):
        raise TypeError(f"num_envs must be an int or a batch shape, got {num_envs!r}")
    batch_size = (num_envs,) if isinstance(num_envs, int) else tuple(num_envs)
    if not batch_size or any(isinstance(n, bool) or not isinstance(n, int) or n <= 0 for n in batch_size):
        raise ValueError(f"num_envs must be a positive int (or a shape of positive ints), got {num_envs!r}")
    if max_episode_steps is not None and (
        isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps, int) or max_episode_steps <= 0
    ):
        raise ValueError(f"max_episode_steps must be None or a positive int, got {max_episode_steps!r}")
    reset_std = resolve_reset_std(reset_std)
    if isinstance(randomization, str):
        randomization = {"preset": randomization}
    randomization = dict(randomization or {})
    ranges = resolve_randomization(randomization.pop("preset", None), randomization)
    if check_randomization_scale(randomization_scale, "randomization_scale") == 0:
        ranges = {}
    noise = ObservationNoise(*observation_noise)  # validates the arguments even when σ = 0
    position_limit = check_angle_limit(position_limit, "position_limit")
    if isinstance(action_delay, bool) or not isinstance(action_delay, int) or action_delay < 0:
        raise ValueError(f"action_delay must be an integer >= 0 (control steps; 0 = none), got {action_delay!r}")

    base = DoublePendulumEnv(
        robot,
        plant,
        dt=dt,
        integrator=integrator,
        substeps=substeps,
        batch_size=batch_size,
        device=device,
        dtype=dtype,
        compile_dynamics=compile_dynamics,
        passive_torque_limit=passive_torque_limit,
        per_env_params=bool(ranges),
        seed=seed,
    )
    transforms: list[Transform] = []
    if ranges:
        transforms.append(PlantRandomization(base.plant, ranges, scale=randomization_scale))
    if action_delay:
        transforms.append(ActionDelay(action_delay))
    transforms.append(GaussianReset(reset_mean, reset_std, angle_limit=position_limit))
    if check_disturbance_probability(disturbance_reset, "disturbance_reset") > 0:
        if disturbance_push is None:
            raise ValueError(
                f"disturbance_reset = {disturbance_reset!r} needs disturbance_push, the reset controller that pushes "
                '(e.g. areapo_torchrl.evaluation.get_protocol("sim_2025").reset_push())'
            )
        transforms.append(
            DisturbanceReset(
                base.plant,
                base.dt,
                disturbance_push,
                disturbance_reset,
                integrator=integrator,
                substeps=substeps,
                compile=compile_dynamics,
            )
        )
    noisy = bool(noise.std.any())
    if noisy:
        transforms.append(noise)
    transforms += [
        AngleEncoding(encoding, in_key=noise.out_keys[0] if noisy else "state"),
        VelocityNormalization(max_velocity),
        QuadraticCostReward(goal, reward_q, reward_r, reward_alpha),
    ]
    bonus = UptimeBonus(base.plant.l, uptime_bonus, uptime_height)  # validates the arguments even when b = 0
    if bonus.bonus > 0:
        transforms.append(bonus)
    if velocity_limit is not None:
        transforms.append(
            VelocityLimit(velocity_limit, terminate=velocity_limit_terminate, penalty=velocity_limit_penalty)
        )
    if position_limit is not None:
        transforms.append(
            PositionLimit(position_limit, terminate=position_limit_terminate, penalty=position_limit_penalty)
        )
    if max_episode_steps is not None:
        transforms.append(StepCounter(max_steps=max_episode_steps))
    truncation = BernoulliTruncation(p_trunc)  # validates p_trunc even when it is 0
    if truncation.p > 0:
        transforms.append(truncation)
    if normalize_observations:
        transforms.append(RunningObservationNorm(observation_dim(encoding), eps=obs_norm_eps, clip=obs_norm_clip))
    transforms.append(InitTracker())
    return TransformedEnv(base, Compose(*transforms))


def _transforms_of(env: EnvBase) -> list[Transform]:
    found: list[Transform] = []
    while isinstance(env, TransformedEnv):
        stack = [env.transform]
        while stack:
            t = stack.pop()
            if isinstance(t, Compose):
                stack.extend(t.transforms)
            else:
                found.append(t)
        env = env.base_env
    return found


def observation_normalizer(env: EnvBase) -> RunningObservationNorm | None:
    """The :class:`RunningObservationNorm` of ``env`` (e.g. of :func:`make_training_env`), or None.

    Its buffers ``mean``, ``var``, ``count``, ``eps``, ``clip`` are the statistics to save with a policy;
    ``freeze()`` / ``unfreeze()`` stop / resume their updates.
    """
    if not isinstance(env, EnvBase):
        raise TypeError(f"env must be a torchrl EnvBase, got {type(env).__name__}")
    norms = [t for t in _transforms_of(env) if isinstance(t, RunningObservationNorm)]
    if len(norms) > 1:
        raise ValueError(f"env has {len(norms)} RunningObservationNorm transforms; expected at most one")
    return norms[0] if norms else None
