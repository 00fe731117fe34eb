"""Periodic evaluation of the deterministic policy during training (best-checkpoint selection).

Two evaluators, chosen by ``eval.kind``:

* ``realai``: the ICRA 2025 protocol of :mod:`areapo_torchrl.evaluation` on the policy bundle: one batched
  trial per seed of ``eval.seeds``; score = mean RealAI score (higher is better), as the report selected
  checkpoints.
* ``mean_reward``: a deterministic rollout of ``eval.mean_reward_steps`` steps in a training-like env with
  ``len(eval.seeds)`` envs and frozen observation statistics; score = mean per-step reward (higher is better).

An evaluation never changes the training run: it uses its own env and generators, and the global RNG states
are restored afterwards.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import torch
from omegaconf import DictConfig
from torchrl.envs import ExplorationType, set_exploration_type
from torchrl.modules import ProbabilisticActor

from areapo_torchrl.checkpoint import capture_global_rng_state, restore_global_rng_state
from areapo_torchrl.envs.factory import observation_normalizer
from areapo_torchrl.evaluation import evaluate, load_controller
from areapo_torchrl.evaluation.reset_controller import FORCED_RESET_CAUSES
from areapo_torchrl.training.builders import make_env

__all__ = ["Evaluator", "MeanRewardEvaluator", "RealAIEvaluator", "make_evaluator"]


Evaluator = Callable[[dict[str, Any], ProbabilisticActor], dict[str, float]]


class _PreservesRNG:
    """Restores the global torch / numpy / python RNG states after :meth:`run`."""

    def run(self, bundle: dict[str, Any], actor: ProbabilisticActor) -> dict[str, float]:
        raise NotImplementedError

    def __call__(self, bundle: dict[str, Any], actor: ProbabilisticActor) -> dict[str, float]:
        rng = capture_global_rng_state()
        try:
            return self.run(bundle, actor)
        finally:
            restore_global_rng_state(rng)


class MeanRewardEvaluator(_PreservesRNG):
    """Mean per-step reward of the deterministic policy tanh(μ): ``steps`` steps of ``len(seeds)`` envs."""

    name = "mean_reward"

    def __init__(self, cfg: DictConfig) -> None:
        self.seed = int(cfg.eval.seeds[0])
        self.steps = int(cfg.eval.mean_reward_steps)
        self.env = make_env(cfg, num_envs=len(cfg.eval.seeds), seed=self.seed)
        self.normalizer = observation_normalizer(self.env)
        if self.normalizer is not None:
            self.normalizer.freeze()

    def run(self, bundle: dict[str, Any], actor: ProbabilisticActor) -> dict[str, float]:
        if self.normalizer is not None:
            self.normalizer.load_statistics(bundle["obs_norm"])
        self.env.set_seed(self.seed)  # the same initial states at every evaluation
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
            rollout = self.env.rollout(self.steps, actor, break_when_any_done=False)
        reward = rollout.get(("next", "reward"))
        return {"score": float(reward.mean()), "mean_reward": float(reward.mean())}


class RealAIEvaluator(_PreservesRNG):
    """Mean RealAI score of ``eval.protocol`` (:func:`areapo_torchrl.evaluation.evaluate`) over ``eval.seeds``, with
    the mean uptime, number of swing-ups, and resets forced by the position and the velocity limit (per trial; 0
    under a protocol without state limits)."""

    name = "realai"

    def __init__(self, cfg: DictConfig) -> None:
        self.robot = cfg.robot.name
        self.seeds = [int(s) for s in cfg.eval.seeds]
        self.kwargs: dict[str, Any] = {"protocol": cfg.eval.protocol, "device": cfg.device.name}
        if cfg.eval.duration is not None:
            self.kwargs["duration"] = float(cfg.eval.duration)

    def run(self, bundle: dict[str, Any], actor: ProbabilisticActor) -> dict[str, float]:
        result = evaluate(load_controller(bundle, self.robot), self.robot, self.seeds, **self.kwargs)
        forced = result.forced_resets.mean(axis=0)
        return {
            "score": result.mean_score,
            "uptime": float(result.uptime.mean()),
            "n_swingups": float(result.n_swingups.mean()),
            **{f"forced_{cause}": float(n) for cause, n in zip(FORCED_RESET_CAUSES, forced)},
        }


def make_evaluator(cfg: DictConfig) -> _PreservesRNG:
    """The evaluator of ``eval.kind``: ``realai`` (:class:`RealAIEvaluator`) or ``mean_reward``
    (:class:`MeanRewardEvaluator`); there is no fallback from one to the other."""
    if cfg.eval.kind == "realai":
        return RealAIEvaluator(cfg)
    return MeanRewardEvaluator(cfg)
