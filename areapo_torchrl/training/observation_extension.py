"""Fine-tuning into a larger observation: a checkpoint trained on observation ``o`` (size D) continues on ``o'``
(size D' > D) that holds every entry of ``o`` at known positions, so that the fine-tune starts from the same policy.

The one such pair today is ``env.encoding`` ``"trig"`` → ``"trig_unwrapped"``: ``o' = (cos q, sin q, q / 3.5π, q̇)``
adds the unwrapped angles to ``o = (cos q, sin q, q̇)`` (:func:`observation_positions`). The networks' first layers
``W x + b`` act on the normalised observation; each saved weight ``W`` [H, D] becomes ``W'`` [H, D'] with
``W'[:, p_j] = W[:, j]`` for the old entries ``j`` at their new positions ``p_j`` and zero columns for the added
entries, so ``W' x' = W x`` for every observation and the policy, the critic and the entropy head are unchanged
at the first step. Adam's moments of those weights are extended the same way (zero for the new columns: no history).
The observation statistics keep their old entries; an added entry starts at mean 0, variance 1 (it enters as it
is: ``q / 3.5π`` lies in [−1, 1] under the hardware limit) and then updates with the rest (docs/training.md,
"Fine-tuning into a larger observation").
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import torch

from areapo_torchrl.transforms.functional import observation_dim

__all__ = [
    "extend_optimizer_state",
    "extend_statistics",
    "extend_tensors",
    "observation_positions",
]

#: (saved encoding, new encoding) → the positions in the new observation of the saved one's entries
_EXTENSIONS: dict[tuple[str, str], tuple[int, ...]] = {
    # (cos q1, sin q1, cos q2, sin q2, q̇1, q̇2) → (cos q1, sin q1, cos q2, sin q2, q1/3.5π, q2/3.5π, q̇1, q̇2)
    ("trig", "trig_unwrapped"): (0, 1, 2, 3, 6, 7),
}


def observation_positions(saved_encoding: str, encoding: str) -> tuple[int, ...]:
    """Where each entry of the ``saved_encoding`` observation lies in the ``encoding`` one (the identity when they
    are equal); ValueError naming both when the new observation does not contain the saved one."""
    size = observation_dim(saved_encoding)
    observation_dim(encoding)  # an unknown name fails here, naming the allowed ones
    if saved_encoding == encoding:
        return tuple(range(size))
    if (saved_encoding, encoding) not in _EXTENSIONS:
        allowed = ", ".join(f"{a!r} → {b!r}" for a, b in _EXTENSIONS)
        raise ValueError(
            f"cannot fine-tune a policy trained with env.encoding={saved_encoding!r} under env.encoding={encoding!r}: "
            f"the new observation must contain the old one (allowed changes: {allowed}, or the same encoding)"
        )
    return _EXTENSIONS[saved_encoding, encoding]


def _extended(saved: torch.Tensor, size: int, positions: Sequence[int]) -> torch.Tensor:
    """``saved`` [..., D] as [..., size]: its columns at ``positions``, zeros elsewhere."""
    out = saved.new_zeros((*saved.shape[:-1], size))
    out[..., list(positions)] = saved
    return out


def _fitted(saved: Any, own: torch.Tensor | None, positions: Sequence[int]) -> Any:
    """``saved`` widened to ``own``'s shape when it is a first-layer tensor: the same shape but the last (input)
    dim, the saved observation's size there and a larger one now; otherwise ``saved`` as it is."""
    is_input_weight = (
        isinstance(saved, torch.Tensor)
        and isinstance(own, torch.Tensor)
        and saved.shape != own.shape
        and saved.dim() == own.dim() >= 2
        and saved.shape[:-1] == own.shape[:-1]
        and saved.shape[-1] == len(positions)
        and own.shape[-1] > max(positions)
    )
    return _extended(saved, own.shape[-1], positions) if is_input_weight else saved


def extend_tensors(
    saved: Mapping[str, torch.Tensor], own: Mapping[str, torch.Tensor], positions: Sequence[int]
) -> dict[str, torch.Tensor]:
    """A state dict ``saved`` fitted to ``own`` (a freshly built module's): each first-layer weight widened with
    zero columns; every other entry as saved (``load_state_dict`` then reports any other mismatch)."""
    return {name: _fitted(value, own.get(name), positions) for name, value in saved.items()}


def extend_optimizer_state(
    saved: Mapping[str, Any], params: Iterable[torch.Tensor], positions: Sequence[int]
) -> dict[str, Any]:
    """An ``Optimizer.state_dict()`` fitted to ``params`` (the new optimiser's, in its order): the per-parameter
    buffers of a widened weight (Adam's ``exp_avg``, ``exp_avg_sq``) widened with zero columns."""
    own = dict(enumerate(params))
    state = {
        index: {name: _fitted(value, own.get(int(index)), positions) for name, value in buffers.items()}
        for index, buffers in saved["state"].items()
    }
    return {"state": state, "param_groups": saved["param_groups"]}


def extend_statistics(saved: Mapping[str, Any], size: int, positions: Sequence[int]) -> dict[str, Any]:
    """Observation statistics (``mean``, ``var``, ...) of the saved observation as ``size`` entries: the saved ones
    at ``positions``, mean 0 and variance 1 for the added ones; ``count``, ``eps``, ``clip`` as saved."""
    mean = torch.as_tensor(saved["mean"], dtype=torch.float64).reshape(-1)
    var = torch.as_tensor(saved["var"], dtype=torch.float64).reshape(-1)
    if mean.shape != (len(positions),):
        raise ValueError(f"the saved statistics have {mean.shape[0]} entries, the saved observation {len(positions)}")
    new_var = torch.ones(size, dtype=torch.float64)
    new_var[list(positions)] = var
    return {**saved, "mean": _extended(mean, size, positions), "var": new_var}
