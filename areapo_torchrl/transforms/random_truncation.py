"""Per-step Bernoulli truncation: each step ends the episode with probability p (geometric lengths)."""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Composite
from torchrl.envs import Transform

from areapo_torchrl.transforms._common import RandomTransformMixin

__all__ = ["P_TRUNC_ICRA2025", "P_TRUNC_IROS2024", "BernoulliTruncation"]

#: Per-step truncation probabilities: ICRA 2025 (mean episode 1/p = 200 steps) and the IROS 2024 code.
P_TRUNC_ICRA2025 = 0.005
P_TRUNC_IROS2024 = 0.001


class BernoulliTruncation(RandomTransformMixin, Transform):
    """``truncated ← truncated ∨ (u < p)``, ``done ← done ∨ truncated``; u ~ U[0, 1) per env and step.

    Episode lengths are then Geometric(p) with mean 1/p (torchrl's ``RandomTruncationTransform`` draws one
    horizon per episode instead, which is a different distribution). It ORs into what is already set, so it
    composes with ``StepCounter(max_steps)`` in either order (IROS 2024: ``max_steps=1000``, p = 0.001;
    ICRA 2025: p = 0.005). ``terminated`` is untouched: every end is a truncation and is bootstrapped.

    Args:
        p: probability in [0, 1).
        seed / generator: the transform's own random stream; without either it draws from its base env's
            ``generator`` (reseeded by ``env.set_seed``), else from torch's global RNG.

    Example:
        >>> from torchrl.envs import TransformedEnv
        >>> from areapo_torchrl.envs import DoublePendulumEnv
        >>> from areapo_torchrl.transforms import BernoulliTruncation
        >>> env = TransformedEnv(DoublePendulumEnv("pendubot", batch_size=[2]), BernoulliTruncation(p=0.5, seed=0))
        >>> env.rollout(3, break_when_any_done=False)["next", "truncated"].squeeze(-1)  # each step with probability p
        tensor([[ True,  True,  True],
                [False,  True, False]])
    """

    def __init__(
        self,
        p: float = P_TRUNC_ICRA2025,
        *,
        truncated_key: NestedKey = "truncated",
        done_key: NestedKey = "done",
        seed: int | None = None,
        generator: torch.Generator | None = None,
    ):
        super().__init__(in_keys=[], out_keys=[])
        self.set_probability(p)
        self.truncated_key, self.done_key = truncated_key, done_key
        self.init_random_stream(seed, generator)

    def set_probability(self, p: float) -> None:
        """Sets the per-step truncation probability p ∈ [0, 1) (e.g. from a schedule, between batches)."""
        if isinstance(p, bool) or not isinstance(p, (int, float)) or not (math.isfinite(p) and 0 <= p < 1):
            raise ValueError(f"truncation probability p must be in [0, 1), got {p!r}")
        self.p = float(p)

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        done = next_tensordict.get(self.done_key)
        u = torch.rand(done.shape, generator=self.random_generator(done.device), device=done.device)
        truncated = u < self.p
        previous = next_tensordict.get(self.truncated_key, None)
        if previous is not None:
            truncated = truncated | previous
        next_tensordict.set(self.truncated_key, truncated)
        next_tensordict.set(self.done_key, done | truncated)
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        if self.truncated_key not in tensordict_reset.keys(True):
            tensordict_reset.set(self.truncated_key, torch.zeros_like(tensordict_reset.get(self.done_key)))
        return tensordict_reset

    def transform_done_spec(self, done_spec: Composite) -> Composite:
        if self.truncated_key not in done_spec.keys(True):
            done_spec[self.truncated_key] = done_spec[self.done_key].clone()
        return done_spec

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        raise RuntimeError(f"{type(self).__name__} acts on env steps only; use it inside a TransformedEnv")

    def __repr__(self) -> str:
        return f"{type(self).__name__}(p={self.p})"
