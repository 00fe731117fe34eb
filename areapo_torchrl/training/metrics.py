"""Per-iteration training metrics (names as logged: ``train/*``, ``eval/*``)."""

from __future__ import annotations

import torch
from tensordict import TensorDictBase

from areapo_torchrl.objectives import AREntropyGAE

__all__ = ["LOSS_METRIC_KEYS", "MinibatchMeans", "iteration_metrics"]

# the loss-module outputs that are logged, as ``train/<key>`` (one name per quantity: the loss's own, torchrl's)
LOSS_METRIC_KEYS = (
    "loss_objective",
    "loss_critic",
    "loss_entropy_critic",
    "loss_entropy",
    "kl_approx",
    "clip_fraction",
    "mean_ratio",
    "entropy",
    "explained_variance",
    "entropy_explained_variance",
)


class MinibatchMeans:
    """Means over an iteration's minibatches of the loss outputs in :data:`LOSS_METRIC_KEYS` (one sync), the
    count of optimiser steps taken (``count``), the count of minibatches whose step was skipped (``skipped``: a
    non-finite gradient; not in the means), and whether ``algo.target_kl`` ended the updates early
    (``kl_stopped``)."""

    def __init__(self) -> None:
        self._sums: dict[str, torch.Tensor] = {}
        self.count = 0
        self.skipped = 0
        self.kl_stopped = False

    def add(self, losses: TensorDictBase) -> None:
        for key in LOSS_METRIC_KEYS:
            value = losses.get(key, None)
            if value is not None:
                value = value.detach()
                self._sums[key] = self._sums[key] + value if key in self._sums else value
        self.count += 1

    def means(self) -> dict[str, float]:
        if not self._sums:
            return {}
        keys = list(self._sums)
        values = (torch.stack([self._sums[k].float() for k in keys]) / self.count).tolist()
        return dict(zip(keys, values))


def iteration_metrics(
    data: TensorDictBase,
    losses: MinibatchMeans,
    estimator: AREntropyGAE,
    *,
    frames: int,
    frames_per_s: float,
    seconds: dict[str, float],
) -> dict[str, float]:
    """``train/*`` metrics of one iteration: frames, throughput, the minibatch means of the losses, approx-KL,
    clip fraction and explained variances, the gains ρ_r and ρ_e after the update, the batch's mean reward and
    entropy reward, the mean pre-tanh policy σ, the number of finished episodes, the number of optimiser steps
    taken (``updates``) and skipped (``skipped_updates``: non-finite gradients), whether ``algo.target_kl`` stopped
    the epochs early (``kl_early_stop``: 0 or 1), and the wall time of each
    phase (``seconds``: ``collect`` = the rollout, ``estimate`` = the estimator alone, ``update`` = estimator +
    SGD) as ``time_<phase>_s``."""
    keys = estimator.tensor_keys
    batch = torch.stack(
        [
            data.get(("next", keys.reward)).float().mean(),
            data.get(("next", keys.entropy_reward)).float().mean(),
            data.get("scale").float().mean(),
            data.get(("next", keys.done)).float().sum(),
            estimator.reward_gain.float(),
            estimator.entropy_gain.float(),
        ]
    ).tolist()
    metrics = {
        "frames": float(frames),
        "frames_per_s": frames_per_s,
        "updates": float(losses.count),
        "skipped_updates": float(losses.skipped),
        "kl_early_stop": float(losses.kl_stopped),
    }
    metrics.update({f"time_{phase}_s": value for phase, value in seconds.items()})
    metrics.update(losses.means())
    metrics.update(
        reward=batch[0],
        entropy_reward=batch[1],
        policy_std=batch[2],
        episodes=batch[3],
        reward_gain=batch[4],
        entropy_gain=batch[5],
    )
    return {f"train/{k}": v for k, v in metrics.items()}
