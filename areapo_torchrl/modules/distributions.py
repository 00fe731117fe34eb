"""The tanh-squashed diagonal Gaussian with Stable-Baselines3 numerics (docs/algorithm.md#networks).

u ~ N(μ, σ²), y = tanh(u) ∈ (−1, 1), a = c + h·y with c = (high + low)/2, h = (high − low)/2.
The log-density of a stored action is always recomputed from the squashed value:

    log π(a) = Σ_i [ log N(atanh(clip(y_i, ±(1 − ε_f32))); μ_i, σ_i) − log(1 − y_i² + 1e−6) − log h_i ]

with ε_f32 the float32 machine epsilon. For [low, high] = [−1, 1] (h = 1) this is exactly SB3's
``SquashedDiagGaussianDistribution.log_prob(actions)`` used by the AR-EAPO authors; torchrl's ``TanhNormal``
differs near saturation.
"""

from __future__ import annotations

from typing import ClassVar

import torch
from torch.distributions import Distribution, Normal, constraints

# clip of the squashed value before atanh: float32 machine epsilon, as SB3 (which trains in float32)
ATANH_CLIP_EPS = float(torch.finfo(torch.float32).eps)
# SB3's additive constant inside the log-Jacobian of tanh
SB3_JACOBIAN_EPS = 1e-6


class SquashedNormal(Distribution):
    """Diagonal Gaussian squashed by tanh into [low, high], with the SB3 log-prob (module docstring).

    Usable as ``ProbabilisticActor(distribution_class=SquashedNormal, distribution_kwargs={"low": ..,
    "high": ..})`` with in_keys ``loc`` and ``scale``. The last dimension is the event (action) dimension:
    ``log_prob`` sums over it and returns ``loc.shape[:-1]``. ``deterministic_sample`` is c + h·tanh(μ).
    There is no closed-form entropy (torchrl then falls back to a Monte-Carlo estimate).
    """

    arg_constraints: ClassVar[dict[str, constraints.Constraint]] = {
        "loc": constraints.real,
        "scale": constraints.positive,
    }
    has_rsample = True

    def __init__(
        self,
        loc: torch.Tensor,
        scale: torch.Tensor,
        low: torch.Tensor | float = -1.0,
        high: torch.Tensor | float = 1.0,
        jacobian_eps: float = SB3_JACOBIAN_EPS,
        validate_args: bool | None = None,
    ) -> None:
        if loc.ndim < 1:
            raise ValueError(f"loc must have an action dimension (ndim >= 1), got shape {tuple(loc.shape)}")
        low = torch.as_tensor(low, dtype=loc.dtype, device=loc.device)
        high = torch.as_tensor(high, dtype=loc.dtype, device=loc.device)
        if not bool((high > low).all()):
            raise ValueError(f"SquashedNormal needs high > low, got low={low.tolist()}, high={high.tolist()}")
        self.base_dist = Normal(loc, scale, validate_args=validate_args)
        self.low, self.high = low, high
        self._center = (high + low) / 2
        self._half_range = (high - low) / 2
        self.jacobian_eps = float(jacobian_eps)
        super().__init__(loc.shape[:-1], loc.shape[-1:], validate_args=validate_args)

    @property
    def loc(self) -> torch.Tensor:
        return self.base_dist.loc

    @property
    def scale(self) -> torch.Tensor:
        return self.base_dist.scale

    @constraints.dependent_property(is_discrete=False, event_dim=1)
    def support(self) -> constraints.Constraint:
        return constraints.independent(constraints.interval(self.low, self.high), 1)

    def _squash(self, u: torch.Tensor) -> torch.Tensor:
        return self._center + self._half_range * torch.tanh(u)

    def rsample(self, sample_shape: torch.Size | tuple[int, ...] = ()) -> torch.Tensor:
        return self._squash(self.base_dist.rsample(torch.Size(sample_shape)))

    def sample(self, sample_shape: torch.Size | tuple[int, ...] = ()) -> torch.Tensor:
        with torch.no_grad():
            return self.rsample(sample_shape)

    @property
    def deterministic_sample(self) -> torch.Tensor:
        """c + h·tanh(μ): the evaluation action."""
        return self._squash(self.loc)

    def log_prob(self, value: torch.Tensor) -> torch.Tensor:
        y = (value - self._center) / self._half_range
        u = torch.atanh(y.clamp(-1.0 + ATANH_CLIP_EPS, 1.0 - ATANH_CLIP_EPS))
        # same operation order as SB3, so float32 results agree bit for bit on [−1, 1]
        log_prob = self.base_dist.log_prob(u).sum(-1) - torch.log(1 - y**2 + self.jacobian_eps).sum(-1)
        return log_prob - torch.log(self._half_range).expand(self.event_shape).sum(-1)

    def expand(self, batch_shape: torch.Size, _instance: SquashedNormal | None = None) -> SquashedNormal:
        batch_shape = torch.Size(batch_shape)
        shape = batch_shape + self.event_shape
        return SquashedNormal(
            self.loc.expand(shape),
            self.scale.expand(shape),
            self.low,
            self.high,
            jacobian_eps=self.jacobian_eps,
            validate_args=self._validate_args,
        )
