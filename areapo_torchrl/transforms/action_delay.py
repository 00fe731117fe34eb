"""Actuation delay: each episode's actions reach the plant d control steps late, d ~ U{0, …, k} per env and reset.

With the last k actions a_{t−1}, …, a_{t−k} kept in ``"action_history"`` (zeros at a reset: no torque was commanded
before the start) and the episode's delay d in ``"action_delay"``, step t applies

    ã_t = a_t (d = 0),   ã_t = a_{t−d} (d ≥ 1)

while the tensordict keeps the policy's a_t (its log-probability is the policy's). Both entries live in the
tensordict, so partial resets and resumed collectors keep them per env.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Bounded, Composite, Unbounded
from torchrl.envs import Transform

from areapo_torchrl.transforms._common import RandomTransformMixin

__all__ = ["ActionDelay"]

_POLICY_ACTION = "_policy_action"  # the policy's a_t beside the delayed ã_t, in the env's copy of the step input


class ActionDelay(RandomTransformMixin, Transform):
    """Delays the env's actions by d ∈ {0, …, ``max_delay``} control steps, drawn per env at every reset (module
    docstring).

    Args:
        max_delay: k >= 1 control steps.
        action_key, history_key, delay_key: the action, the last k actions [..., k, A] and the delay [..., 1].
        seed / generator: the transform's own random stream; without either it draws from its base env's
            ``generator`` (reseeded by ``env.set_seed``), else from torch's global RNG.
    """

    def __init__(
        self,
        max_delay: int,
        *,
        action_key: NestedKey = "action",
        history_key: NestedKey = "action_history",
        delay_key: NestedKey = "action_delay",
        seed: int | None = None,
        generator: torch.Generator | None = None,
    ):
        if isinstance(max_delay, bool) or not isinstance(max_delay, int) or max_delay < 1:
            raise ValueError(f"max_delay must be an integer >= 1 (control steps), got {max_delay!r}")
        super().__init__(in_keys=[], out_keys=[])
        self.max_delay = max_delay
        self.action_key, self.history_key, self.delay_key = action_key, history_key, delay_key
        self.init_random_stream(seed, generator)

    def delayed(self, action: torch.Tensor, history: torch.Tensor, delay: torch.Tensor) -> torch.Tensor:
        """ã [..., A]: the action ``delay`` steps back in (a_t, a_{t−1}, …, a_{t−k})."""
        window = torch.cat((action.unsqueeze(-2), history), -2)  # [..., k + 1, A]
        index = delay.unsqueeze(-1).expand(*delay.shape[:-1], 1, action.shape[-1])
        return window.gather(-2, index).squeeze(-2)

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        # ``tensordict`` is the env's shallow copy of the caller's (which keeps a_t); the base env gets ã_t, and
        # _step (which sees this copy) reads a_t back from _POLICY_ACTION
        action = tensordict.get(self.action_key)
        applied = self.delayed(action, tensordict.get(self.history_key), tensordict.get(self.delay_key))
        tensordict.set(_POLICY_ACTION, action)
        return tensordict.set(self.action_key, applied)

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        history = tensordict.get(self.history_key)
        action = tensordict.get(_POLICY_ACTION).to(history.dtype)
        next_tensordict.set(self.history_key, torch.cat((action.unsqueeze(-2), history[..., :-1, :]), -2))
        return next_tensordict.set(self.delay_key, tensordict.get(self.delay_key))

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        spec = self.parent.full_action_spec[self.action_key]
        shape = tensordict_reset.batch_size
        device = tensordict_reset.device or spec.device
        history = torch.zeros((*shape, self.max_delay, spec.shape[-1]), dtype=spec.dtype, device=device)
        delay = torch.randint(
            0, self.max_delay + 1, (*shape, 1), generator=self.random_generator(device), device=device
        )
        tensordict_reset.set(self.history_key, history)
        return tensordict_reset.set(self.delay_key, delay)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        action = self.parent.full_action_spec[self.action_key]
        shape, device = observation_spec.shape, observation_spec.device
        observation_spec[self.history_key] = Unbounded(
            shape=(*shape, self.max_delay, action.shape[-1]), dtype=action.dtype, device=device
        )
        observation_spec[self.delay_key] = Bounded(
            low=0, high=self.max_delay, shape=(*shape, 1), dtype=torch.int64, device=device
        )
        return observation_spec

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        raise RuntimeError(f"{type(self).__name__} acts on env steps and resets; use it inside a TransformedEnv")

    def __repr__(self) -> str:
        return f"{type(self).__name__}(max_delay={self.max_delay})"
