"""Policy and critic networks and the SB3-compatible squashed Gaussian (docs/algorithm.md#networks)."""

from areapo_torchrl.modules.distributions import SquashedNormal
from areapo_torchrl.modules.networks import (
    CriticNetwork,
    PolicyNetwork,
    inverse_softplus,
    make_actor,
    make_critic,
    orthogonal_init_,
)

__all__ = [
    "CriticNetwork",
    "PolicyNetwork",
    "SquashedNormal",
    "inverse_softplus",
    "make_actor",
    "make_critic",
    "orthogonal_init_",
]
