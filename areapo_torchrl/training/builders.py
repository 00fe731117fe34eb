"""Builders of the recipe's parts from the composed (validated) training config.

Each function makes one thing: the training env, the actor and critic, the ``AREntropyGAE`` estimator, the
``AREAPOLoss``, the Adam optimiser, the collector, the minibatch replay buffer and the metrics logger.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from datetime import timedelta
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf
from tensordict.nn import TensorDictModule
from torchrl.collectors import BaseCollector, Collector, MultiSyncCollector
from torchrl.data import LazyTensorStorage, SamplerWithoutReplacement, TensorDictReplayBuffer
from torchrl.envs import EnvBase, TransformedEnv
from torchrl.modules import ProbabilisticActor
from torchrl.record.loggers import Logger

from areapo_torchrl.envs.factory import make_training_env
from areapo_torchrl.evaluation.protocol import get_protocol
from areapo_torchrl.modules.networks import CriticNetwork, PolicyNetwork, make_actor, make_critic
from areapo_torchrl.objectives import AREAPOLoss, AREntropyGAE
from areapo_torchrl.training.scheduled_values import build_value

__all__ = [
    "env_constructors",
    "env_kwargs",
    "make_actor_critic",
    "make_collector",
    "make_env",
    "make_estimator",
    "make_logger",
    "make_loss",
    "make_optimizer",
    "make_ray_collector",
    "make_replay_buffer",
    "policy_network",
    "ray_remote_config",
    "worker_seed",
]


def env_kwargs(cfg: DictConfig) -> dict[str, Any]:
    """Keyword arguments of ``make_training_env`` from ``cfg.robot``, ``cfg.env`` and ``cfg.device`` (plain types, so
    they pickle into collector worker processes). The plant is ``env.plant``, or the robot's (``robot.plant``)
    where that is null; fields newer than a config (``env.plant``, ``env.substeps``,
    ``env.passive_torque_limit``, ``env.velocity_limit``, ``env.position_limit``, ``env.randomization``,
    ``env.observation_noise``, ``env.action_delay``, ``env.compile_dynamics``, ``env.disturbance_reset``) take
    the values that reproduce the env before them."""
    env = cfg.env
    reset_std = OmegaConf.to_container(env.reset_std) if OmegaConf.is_list(env.reset_std) else float(env.reset_std)
    disturbance = env.get("disturbance_reset") or {}
    return {
        "robot": cfg.robot.name,
        "plant": cfg.robot.plant if env.get("plant") is None else env.plant,
        "dt": float(env.dt),
        "integrator": env.integrator,
        "substeps": int(env.get("substeps", 1)),
        "reset_mean": tuple(float(x) for x in env.reset_mean),
        "reset_std": tuple(reset_std) if isinstance(reset_std, list) else reset_std,
        "p_trunc": build_value(cfg, "env.p_trunc"),
        "disturbance_reset": build_value(cfg, "env.disturbance_reset.probability"),
        "disturbance_push": get_protocol(disturbance.get("protocol", "sim_2025")).reset_push(),
        "max_episode_steps": env.max_episode_steps,
        "reward_alpha": build_value(cfg, "env.reward.alpha"),
        "reward_q": build_value(cfg, "env.reward.q"),
        "reward_r": build_value(cfg, "env.reward.r"),
        "goal": tuple(float(x) for x in env.reward.goal),
        "uptime_bonus": build_value(cfg, "env.reward.uptime_bonus"),
        "uptime_height": float(env.reward.uptime_height),
        "passive_torque_limit": float(env.get("passive_torque_limit", 0.0)),
        **_joint_limit_kwargs(cfg, "velocity_limit"),
        **_joint_limit_kwargs(cfg, "position_limit"),
        "randomization": _randomization_ranges(env),
        "randomization_scale": build_value(cfg, "env.randomization.scale"),
        "observation_noise": tuple(
            float((env.get("observation_noise") or {}).get(k, 0.0)) for k in ("angle_std", "velocity_std")
        ),
        "action_delay": int(env.get("action_delay", 0)),
        "encoding": env.encoding,
        "max_velocity": float(env.max_velocity),
        "normalize_observations": bool(env.normalize_observations),
        "obs_norm_eps": float(env.obs_norm_eps),
        "obs_norm_clip": float(env.obs_norm_clip),
        "device": cfg.device.name,
        "compile_dynamics": bool(env.get("compile_dynamics", False)),
    }


def _joint_limit_kwargs(cfg: DictConfig, name: str) -> dict[str, Any]:
    """``{name, name_terminate, name_penalty}`` of ``make_training_env`` from ``env.<name>`` (absent: no limit;
    scheduled: the smallest bound and the largest penalty, which :class:`RunSchedules` then sets per batch)."""
    return {
        name: build_value(cfg, f"env.{name}.limit"),
        f"{name}_terminate": bool((cfg.env.get(name) or {}).get("terminate", True)),
        f"{name}_penalty": build_value(cfg, f"env.{name}.penalty"),
    }


def _randomization_ranges(env: DictConfig) -> dict[str, Any] | None:
    """``env.randomization`` without its ``scale`` (which ``env_kwargs`` passes as ``randomization_scale``)."""
    if not env.get("randomization"):
        return None
    ranges = OmegaConf.to_container(env.randomization, resolve=True)
    ranges.pop("scale", None)
    return ranges


def worker_seed(seed: int, worker: int) -> int:
    """Seed of collector worker ``worker``: the run seed for worker 0, decorrelated offsets for the others."""
    return seed if worker == 0 else (seed + 1_000_003 * worker) % 2**63


def make_env(cfg: DictConfig, *, num_envs: int | None = None, seed: int | None = None) -> TransformedEnv:
    """The batched training env (``cfg.algo.num_envs`` envs unless ``num_envs``), seeded with ``cfg.seed``
    unless ``seed``: base env + reset, truncation, reward and observation transforms
    (docs/environment.md#make_training_env)."""
    return _make_env_from_kwargs(
        env_kwargs(cfg),
        num_envs=int(cfg.algo.num_envs if num_envs is None else num_envs),
        seed=int(cfg.seed if seed is None else seed),
    )


def _make_env_from_kwargs(kwargs: dict[str, Any], *, num_envs: int, seed: int) -> TransformedEnv:
    return make_training_env(num_envs=num_envs, seed=seed, **kwargs)


def env_constructors(cfg: DictConfig) -> list[Callable[[], EnvBase]]:
    """One picklable env constructor per collector worker, each with ``num_envs / num_workers`` envs."""
    workers = int(cfg.collector.num_workers)
    kwargs = env_kwargs(cfg)
    per_worker = int(cfg.algo.num_envs) // workers
    return [
        functools.partial(_make_env_from_kwargs, kwargs, num_envs=per_worker, seed=worker_seed(int(cfg.seed), w))
        for w in range(workers)
    ]


def make_actor_critic(cfg: DictConfig, env: EnvBase) -> tuple[ProbabilisticActor, TensorDictModule]:
    """The squashed-Gaussian actor (``PolicyNetwork``) and two-head critic (``CriticNetwork``),
    docs/algorithm.md#networks."""
    obs_dim = int(env.observation_spec["observation"].shape[-1])
    action_spec = env.full_action_spec_unbatched["action"]
    algo = cfg.algo
    policy = PolicyNetwork(
        obs_dim,
        action_dim=int(action_spec.shape[-1]),
        hidden_sizes=tuple(algo.policy_hidden_sizes),
        activation=algo.activation,
        log_std_init=float(algo.log_std_init),
    )
    critic = CriticNetwork(obs_dim, hidden_sizes=tuple(algo.critic_hidden_sizes), activation=algo.activation)
    device = torch.device(cfg.device.name)
    actor = make_actor(policy.to(device), action_spec.to(device), log_prob=algo.log_prob)
    return actor, make_critic(critic.to(device))


def policy_network(actor: ProbabilisticActor) -> PolicyNetwork:
    """The ``PolicyNetwork`` inside an actor made by :func:`make_actor_critic`."""
    for module in actor.modules():
        if isinstance(module, PolicyNetwork):
            return module
    raise TypeError("the actor holds no PolicyNetwork")


def make_estimator(cfg: DictConfig, critic: TensorDictModule) -> AREntropyGAE:
    """``AREntropyGAE`` (γ = 1, λ, λ_e, τ, η) over the shared-trunk two-head critic, docs/algorithm.md#estimator.

    ``shifted=True``: one critic forward over the batch's distinct observations (s_t for all t, s'_t only where
    done and at the last step) instead of over roots and nexts stacked; the same values, about half the rows.
    ``skip_existing=True``: values already in the batch are used as they are.
    """
    algo = cfg.algo
    return AREntropyGAE(
        value_network=critic,
        skip_existing=True,
        shifted=True,
        lmbda=float(algo.lmbda),
        entropy_lmbda=None if algo.entropy_lmbda is None else float(algo.entropy_lmbda),
        tau=build_value(cfg, "algo.tau"),
        gain_step_size=float(algo.gain_step_size),
        device=torch.device(cfg.device.name),
    )


def make_loss(
    cfg: DictConfig, actor: ProbabilisticActor, critic: TensorDictModule, estimator: AREntropyGAE
) -> AREAPOLoss:
    """``AREAPOLoss``: clipped surrogate (ε) + critic_coeff·[MSE(V_r) + entropy_critic_coeff·MSE(V_e)]
    (− entropy_coeff·entropy), docs/algorithm.md#loss.

    ``estimator`` is attached as the loss's value estimator (so the loss reports its gains ρ_r, ρ_e); the
    recipe still runs it itself, once per batch, before the minibatches.
    """
    algo = cfg.algo
    loss = AREAPOLoss(
        actor,
        critic,
        clip_epsilon=float(algo.clip_epsilon),
        critic_coeff=float(algo.critic_coeff),
        entropy_critic_coeff=float(algo.entropy_critic_coeff),
        entropy_coeff=float(algo.entropy_coeff),
        normalize_advantage=bool(algo.normalize_advantage),
    )
    return loss.make_value_estimator(estimator)


def make_optimizer(cfg: DictConfig, loss: AREAPOLoss) -> torch.optim.Adam:
    """One Adam over actor + critic: lr ``algo.lr``, eps 1e-5, no weight decay (docs/algorithm.md#networks). A
    scheduled lr is
    built at its largest; the recipe sets the scheduled one before each batch (``training.scheduled_values``).

    The fused kernel does the same update as the default per-tensor loop, ~4× faster on CPU for these
    networks (≈ 10 % of an iteration).
    """
    lr = build_value(cfg, "algo.lr")
    return torch.optim.Adam(loss.parameters(), lr=lr, eps=float(cfg.algo.adam_eps), fused=True)


def make_collector(
    cfg: DictConfig, env: EnvBase, actor: ProbabilisticActor, *, total_frames: int
) -> BaseCollector:
    """The collector: ``collector=single`` → a direct ``Collector`` over ``env``; ``collector=multi_sync`` →
    a ``MultiSyncCollector`` whose workers each build a batched env of ``num_envs / num_workers`` envs
    (``env`` then only provides the specs); ``collector=ray`` → the same split over Ray actors
    (:func:`make_ray_collector`). Policy sampling (exploration RANDOM), ``num_envs × rollout_steps``
    frames per batch, no trajectory ids (unused)."""
    frames_per_batch = int(cfg.algo.num_envs) * int(cfg.algo.rollout_steps)
    common = {"frames_per_batch": frames_per_batch, "total_frames": total_frames}
    if cfg.collector.name == "single":
        return Collector(env, actor, track_traj_ids=False, **common)
    if cfg.collector.name == "ray":
        return make_ray_collector(cfg, actor, **common)
    from torchrl.weight_update import SharedMemWeightSyncScheme

    return MultiSyncCollector(
        env_constructors(cfg),
        actor,
        num_threads=1,
        num_sub_threads=1,
        weight_sync_schemes={"policy": SharedMemWeightSyncScheme(atomic=True)},
        **common,
    )


def ray_remote_config(cfg: DictConfig) -> dict[str, Any]:
    """Ray resources of one collector actor: ``collector.num_cpus_per_worker``, ``num_gpus_per_worker`` and
    ``memory_per_worker`` (bytes; null reserves none)."""
    c = cfg.collector
    remote: dict[str, Any] = {"num_cpus": float(c.num_cpus_per_worker), "num_gpus": float(c.num_gpus_per_worker)}
    if c.memory_per_worker is not None:
        remote["memory"] = int(c.memory_per_worker)
    return remote


def set_weight_sync_timeout(seconds: float) -> None:
    """How long the learner waits for the Ray actors to join the weight-sync process group.

    torchrl 0.15 fixes it at 60 s (``torchrl.weight_update._ray._DIST_TIMEOUT``, read when the group is made), which a
    busy machine exceeds while the actors import torch and build their envs; the run then fails with
    ``DistStoreError: wait timeout after 60000ms``."""
    from torchrl.weight_update import _ray as torchrl_ray_weight_sync

    torchrl_ray_weight_sync._DIST_TIMEOUT = timedelta(seconds=float(seconds))


def make_ray_collector(
    cfg: DictConfig, actor: ProbabilisticActor, *, frames_per_batch: int, total_frames: int
) -> BaseCollector:
    """``collector=ray``: torchrl's ``RayCollector`` (``Collector(backend="ray", sync=True)``) with
    ``collector.num_workers`` Ray actors, each a direct ``Collector`` over a batched env of
    ``num_envs / num_workers`` envs seeded like ``multi_sync``'s workers (:func:`env_constructors`), reserving
    :func:`ray_remote_config`. Every batch waits for all actors and stacks their rollouts (``[workers, envs, T]``).
    Joins the process's Ray runtime if one is up, else ``ray.init(**collector.ray_init_config)`` (docs/distributed.md).
    Policy weights go to the actors with ``update_policy_weights_()`` (Ray object store), once here and after every
    update."""
    from areapo_torchrl.distributed import ray_init_kwargs, require_ray

    require_ray("collector=ray")
    set_weight_sync_timeout(cfg.collector.connect_timeout_s)
    init_config = OmegaConf.to_container(cfg.collector.ray_init_config, resolve=True)
    collector = Collector(
        env_constructors(cfg),
        actor,
        backend="ray",
        sync=True,
        backend_options={
            "collector_class": Collector,
            "collector_kwargs": {"track_traj_ids": False},
            "ray_init_config": ray_init_kwargs(init_config),
            "remote_configs": ray_remote_config(cfg),
        },
        frames_per_batch=frames_per_batch,
        total_frames=total_frames,
    )
    collector.update_policy_weights_()  # connects the weight sync; the actors then hold the learner's weights
    return collector


def make_replay_buffer(cfg: DictConfig) -> TensorDictReplayBuffer:
    """Holds one batch; iterating it yields ``minibatch_size`` samples without replacement (one epoch)."""
    frames_per_batch = int(cfg.algo.num_envs) * int(cfg.algo.rollout_steps)
    return TensorDictReplayBuffer(
        storage=LazyTensorStorage(frames_per_batch, device=torch.device(cfg.device.name)),
        sampler=SamplerWithoutReplacement(drop_last=False, shuffle=True),
        batch_size=int(cfg.algo.minibatch_size),
    )


def make_logger(cfg: DictConfig, run_dir: Path) -> Logger | None:
    """The metrics logger under ``run_dir``: wandb (``<run_dir>/wandb``) in ``logger.mode``, csv
    (``<run_dir>/csv``) or none.

    wandb's ``logger.mode``: ``offline`` (the default: written under ``<run_dir>/wandb/offline-run-*``, nothing waits
    on the network; ``wandb sync`` uploads it later), ``online`` (streamed to the wandb server: needs the network
    and a wandb login) or ``disabled`` (wandb's no-op run: nothing written). It overrides ``WANDB_MODE``.
    """
    backend = cfg.logger.backend
    if backend == "none":
        return None
    if backend == "csv":
        from torchrl.record.loggers.csv import CSVLogger

        logger = CSVLogger(exp_name="csv", log_dir=str(run_dir))
        logger.log_hparams(OmegaConf.to_container(cfg, resolve=True))
        return logger
    import os

    from torchrl.record.loggers.wandb import WandbLogger

    mode = cfg.logger.mode
    os.environ.setdefault("WANDB_SILENT", "true")
    return WandbLogger(
        exp_name=cfg.run_name,
        offline=mode == "offline",
        mode=mode,
        save_dir=str(run_dir),
        project=cfg.logger.project,
        group=cfg.logger.group,
        config=OmegaConf.to_container(cfg, resolve=True),
        log_env_packages=False,
    )
