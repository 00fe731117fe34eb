"""Task reward: quadratic cost of the wrapped state error and of the applied torque."""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Composite, Unbounded
from torchrl.envs import Transform

from areapo_torchrl.transforms._common import as_float_vector, cast_buffer
from areapo_torchrl.transforms.functional import quadratic_cost_reward

__all__ = ["REWARD_PRESETS", "QuadraticCostReward"]

UPRIGHT = (math.pi, 0.0, 0.0, 0.0)

#: (α, Q diagonal, R): the ICRA 2025 report (default) and the released IROS 2024 ``environment.py``.
REWARD_PRESETS: dict[str, tuple[float, tuple[float, ...], float]] = {
    "icra2025": (0.001, (100.0, 100.0, 4.0, 2.0), 0.0),
    "iros2024": (0.001, (50.0, 50.0, 4.0, 2.0), 1.0),
}


class QuadraticCostReward(Transform):
    """``r = −α [eᵀ Q e + R·|τ|²]`` on the next state, ``e = (wrap(q − g_q), q̇ − g_q̇)``, wrap to [−π, π).

    Computed from ``("next", "state")`` x_{t+1} (the pre-reset state at an episode end) and
    ``("next", "applied_torque")`` τ_t, the clipped joint torque that drove the step (the passive joint's is
    0, so |τ|² is the actuated joint's u²). Defaults (ICRA 2025): α = 0.001, Q = diag(100, 100, 4, 2), R = 0,
    g = (π, 0, 0, 0); IROS 2024: Q = diag(50, 50, 4, 2), R = 1 (:meth:`from_preset`). Overwrites ``"reward"``.

    Example:
        >>> import torch
        >>> from torchrl.envs import TransformedEnv
        >>> from areapo_torchrl.envs import DoublePendulumEnv
        >>> from areapo_torchrl.transforms import QuadraticCostReward
        >>> env = TransformedEnv(DoublePendulumEnv("acrobot"), QuadraticCostReward())  # α 0.001, Q diag(100, 100, 4, 2)
        >>> td = env.reset()
        >>> td["action"] = torch.zeros(1)
        >>> round(float(env.step(td)["next", "reward"]), 4)  # hanging at rest: −0.001 · 100 · π²
        -0.987
    """

    def __init__(
        self,
        goal: Sequence[float] = UPRIGHT,
        q_weights: float | Sequence[float] = (100.0, 100.0, 4.0, 2.0),
        r_weight: float = 0.0,
        alpha: float = 0.001,
        *,
        state_key: NestedKey = "state",
        torque_key: NestedKey = "applied_torque",
        reward_key: NestedKey = "reward",
    ):
        super().__init__(in_keys=[state_key, torque_key], out_keys=[reward_key])
        self.register_buffer("goal", torch.tensor(as_float_vector("goal", goal, 4), dtype=torch.float64))
        self.register_buffer("q_weights", torch.zeros(4, dtype=torch.float64))
        self.set_weights(alpha=alpha, q_weights=q_weights, r_weight=r_weight)

    def set_weights(
        self,
        *,
        alpha: float | None = None,
        q_weights: float | Sequence[float] | None = None,
        r_weight: float | None = None,
    ) -> None:
        """Sets α, the diagonal of Q and R (each ≥ 0; None keeps the current one), e.g. from a schedule between
        batches."""
        if alpha is not None:
            self.alpha = as_float_vector("reward alpha", alpha, 1, min_value=0.0)[0]
        if q_weights is not None:
            q = as_float_vector("reward q_weights", q_weights, 4, min_value=0.0)
            self.q_weights.copy_(torch.tensor(q, dtype=torch.float64))
        if r_weight is not None:
            self.r_weight = as_float_vector("reward r_weight", r_weight, 1, min_value=0.0)[0]

    @classmethod
    def from_preset(cls, name: str, **kwargs) -> QuadraticCostReward:
        """A reward from :data:`REWARD_PRESETS` (``"icra2025"``, ``"iros2024"``)."""
        if name not in REWARD_PRESETS:
            raise ValueError(f"unknown reward preset {name!r}; allowed: {sorted(REWARD_PRESETS)}")
        alpha, q, r = REWARD_PRESETS[name]
        return cls(q_weights=q, r_weight=r, alpha=alpha, **kwargs)

    def reward(self, state: torch.Tensor, torque: torch.Tensor) -> torch.Tensor:
        """r [..., 1] for states [..., 4] and applied torques [..., k]."""
        goal = cast_buffer(self, "goal", state.dtype, state.device)
        q_weights = cast_buffer(self, "q_weights", state.dtype, state.device)
        return quadratic_cost_reward(state, torque, goal, q_weights, self.r_weight, self.alpha)

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        state_key, torque_key = self.in_keys
        reward = self.reward(next_tensordict.get(state_key), next_tensordict.get(torque_key))
        next_tensordict.set(self.out_keys[0], reward)
        return next_tensordict

    forward = _call

    def transform_reward_spec(self, reward_spec: Composite) -> Composite:
        key = self.out_keys[0]
        if key not in reward_spec.keys(True):
            state_spec = self.parent.full_observation_spec[self.in_keys[0]]
            reward_spec[key] = Unbounded(
                shape=(*state_spec.shape[:-1], 1), dtype=state_spec.dtype, device=state_spec.device
            )
        return reward_spec

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(goal={self.goal.tolist()}, q_weights={self.q_weights.tolist()}, "
            f"r_weight={self.r_weight}, alpha={self.alpha})"
        )
