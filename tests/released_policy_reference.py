"""Test helpers: the released AR-EAPO controllers written out in numpy, and random states to query them on."""

from __future__ import annotations

import math

import numpy as np
import torch


def numpy_released_policy(path, states: np.ndarray) -> np.ndarray:
    """The deterministic controller of a released ``ar_eapo_*.npz`` (shared/reference/README.md) in numpy.

    o = clip((scale(x) − mean)/sqrt(var + eps), ±10); a = tanh(mean head of the ReLU MLP). Two-output (hardware)
    weights give τ = torque_limits · a; one-output weights put max_torque · a on the actuated joint."""
    w = np.load(path)
    vmax = float(w["max_velocity"])
    o = np.concatenate(
        [(np.mod(states[:, :2], 2 * np.pi) - np.pi) / np.pi, np.clip(states[:, 2:], -vmax, vmax) / vmax], 1
    )
    o = np.clip((o - w["obs_norm.mean"]) / np.sqrt(w["obs_norm.var"] + w["obs_norm.eps"]), -10, 10).astype(np.float32)
    h = np.maximum(o @ w["actor.0.weight"].T + w["actor.0.bias"], 0)
    h = np.maximum(h @ w["actor.2.weight"].T + w["actor.2.bias"], 0)
    a = np.tanh(h @ w["actor.mean.weight"].T + w["actor.mean.bias"]).astype(np.float64)
    if "torque_limits" in w:
        return w["torque_limits"] * a
    torque = np.zeros((len(states), 2))
    torque[:, int(w["actuated_joint"])] = float(w["max_torque"]) * a[:, 0]
    return torque


def random_states(n: int, seed: int = 0) -> torch.Tensor:
    """n float64 states with wound-up angles (±4π) and velocities past every v_max (±35 rad/s)."""
    g = torch.Generator().manual_seed(seed)
    q = (torch.rand(n, 2, generator=g, dtype=torch.float64) - 0.5) * 8 * math.pi
    qd = (torch.rand(n, 2, generator=g, dtype=torch.float64) - 0.5) * 70
    return torch.cat((q, qd), 1)
