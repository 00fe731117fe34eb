"""The AR-EAPO networks (docs/algorithm.md#networks): a tanh-squashed Gaussian policy with a state-dependent std head
and a
two-head critic (reward bias V_r and entropy bias V_e on one trunk).

Submodule names follow the released checkpoints (``actor.0/actor.2/actor.mean/actor.std`` and
``critic.0/critic.2/critic.value/critic.entropy`` map 1:1 onto ``trunk.0/trunk.2/mean/std`` and
``trunk.0/trunk.2/value/entropy``), so released weights load with a plain key rename.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import torch
from tensordict.nn import TensorDictModule
from torch import nn
from torch.nn import functional as F
from torchrl.data import Bounded, TensorSpec
from torchrl.envs import ExplorationType
from torchrl.modules import ProbabilisticActor, TanhNormal

from areapo_torchrl.modules.distributions import SquashedNormal

ACTIVATIONS: dict[str, type[nn.Module]] = {
    "relu": nn.ReLU,
    "tanh": nn.Tanh,
    "elu": nn.ELU,
    "silu": nn.SiLU,
    "leaky_relu": nn.LeakyReLU,
}
LOG_PROB_MODES = ("sb3", "torchrl")

# SB3's clamp of the state-dependent log std: log σ ∈ [−20, 2]
LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0
HIDDEN_GAIN = math.sqrt(2.0)
POLICY_MEAN_GAIN = 0.01
VALUE_HEAD_GAIN = 1.0
STD_HEAD_WEIGHT_STD = 0.01


def _positive_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return value


def _hidden_sizes(value: Sequence[int]) -> tuple[int, ...]:
    if isinstance(value, int) or not isinstance(value, Sequence) or len(value) == 0:
        raise ValueError(f"hidden_sizes must be a non-empty sequence of positive integers, got {value!r}")
    return tuple(_positive_int("hidden_sizes entry", v) for v in value)


def _activation(name: str) -> type[nn.Module]:
    if name not in ACTIVATIONS:
        raise ValueError(f"activation must be one of {sorted(ACTIVATIONS)}, got {name!r}")
    return ACTIVATIONS[name]


def orthogonal_init_(layer: nn.Linear, gain: float) -> nn.Linear:
    """Orthogonal weight with ``gain``, zero bias (SB3 ``ortho_init``). Returns the layer."""
    nn.init.orthogonal_(layer.weight, gain=gain)
    nn.init.zeros_(layer.bias)
    return layer


def inverse_softplus(y: float) -> float:
    """softplus⁻¹(y) = log(e^y − 1), for y > 0."""
    if not y > 0:
        raise ValueError(f"inverse_softplus needs y > 0, got {y!r}")
    return y + math.log(-math.expm1(-y))  # = log(expm1(y)), stable for large y


def make_trunk(in_features: int, hidden_sizes: Sequence[int], activation: str) -> nn.Sequential:
    """``Linear, act, Linear, act, ...`` with orthogonal √2 init and zero biases (docs/algorithm.md#networks)."""
    act = _activation(activation)
    layers: list[nn.Module] = []
    for width in hidden_sizes:
        layers += [orthogonal_init_(nn.Linear(in_features, width), HIDDEN_GAIN), act()]
        in_features = width
    return nn.Sequential(*layers)


class PolicyNetwork(nn.Module):
    """Actor MLP with a mean head and a state-dependent std head (docs/algorithm.md#networks).

    h = trunk(o); μ = mean(h); σ = softplus(std(h)) with log σ clamped to [−20, 2].
    The squashed action is a = tanh(u), u ~ N(μ, σ²); the deterministic action is tanh(μ).

    Init: trunk orthogonal √2, ``mean`` orthogonal 0.01, zero biases; ``std`` weight ~ N(0, 0.01²) and bias
    softplus⁻¹(exp(log_std_init)), so the initial pre-tanh σ ≈ exp(log_std_init) everywhere.
    """

    def __init__(
        self,
        obs_dim: int,
        action_dim: int = 1,
        hidden_sizes: Sequence[int] = (256, 256),
        activation: str = "relu",
        log_std_init: float = 0.5,
    ) -> None:
        super().__init__()
        self.obs_dim = _positive_int("obs_dim", obs_dim)
        self.action_dim = _positive_int("action_dim", action_dim)
        self.hidden_sizes = _hidden_sizes(hidden_sizes)
        self.activation = activation
        self.log_std_init = float(log_std_init)
        if not LOG_STD_MIN <= self.log_std_init <= LOG_STD_MAX:
            raise ValueError(f"log_std_init must lie in [{LOG_STD_MIN}, {LOG_STD_MAX}], got {log_std_init!r}")
        self.trunk = make_trunk(self.obs_dim, self.hidden_sizes, activation)
        width = self.hidden_sizes[-1]
        self.mean = orthogonal_init_(nn.Linear(width, self.action_dim), POLICY_MEAN_GAIN)
        self.std = nn.Linear(width, self.action_dim)
        nn.init.normal_(self.std.weight, mean=0.0, std=STD_HEAD_WEIGHT_STD)
        nn.init.constant_(self.std.bias, inverse_softplus(math.exp(self.log_std_init)))

    def config(self) -> dict[str, Any]:
        """The constructor kwargs (json-able): ``PolicyNetwork(**net.config())`` rebuilds the architecture."""
        return {
            "obs_dim": self.obs_dim,
            "action_dim": self.action_dim,
            "hidden_sizes": list(self.hidden_sizes),
            "activation": self.activation,
            "log_std_init": self.log_std_init,
        }

    def forward(self, observation: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Returns (loc, scale) = (μ(o), σ(o)) of the pre-tanh Gaussian."""
        h = self.trunk(observation)
        scale = F.softplus(self.std(h)).clamp(math.exp(LOG_STD_MIN), math.exp(LOG_STD_MAX))
        return self.mean(h), scale

    def deterministic_action(self, observation: torch.Tensor) -> torch.Tensor:
        """a = tanh(μ(o)) ∈ (−1, 1): the evaluation action."""
        return torch.tanh(self.mean(self.trunk(observation)))


class CriticNetwork(nn.Module):
    """Critic MLP with two linear heads on one trunk: V_r (``value``) and V_e (``entropy``)
    (docs/algorithm.md#networks).

    Init: trunk orthogonal √2, both heads orthogonal 1.0, zero biases.
    """

    def __init__(self, obs_dim: int, hidden_sizes: Sequence[int] = (512, 512), activation: str = "relu") -> None:
        super().__init__()
        self.obs_dim = _positive_int("obs_dim", obs_dim)
        self.hidden_sizes = _hidden_sizes(hidden_sizes)
        self.activation = activation
        self.trunk = make_trunk(self.obs_dim, self.hidden_sizes, activation)
        width = self.hidden_sizes[-1]
        self.value = orthogonal_init_(nn.Linear(width, 1), VALUE_HEAD_GAIN)
        self.entropy = orthogonal_init_(nn.Linear(width, 1), VALUE_HEAD_GAIN)

    def config(self) -> dict[str, Any]:
        """The constructor kwargs (json-able)."""
        return {
            "obs_dim": self.obs_dim,
            "hidden_sizes": list(self.hidden_sizes),
            "activation": self.activation,
        }

    def forward(self, observation: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Returns (V_r(o), V_e(o)), each ``[..., 1]``."""
        h = self.trunk(observation)
        return self.value(h), self.entropy(h)


def _default_action_spec(action_dim: int) -> Bounded:
    return Bounded(low=-1.0, high=1.0, shape=(action_dim,), dtype=torch.float32)


def make_actor(
    policy: int | PolicyNetwork,
    action_spec: TensorSpec | None = None,
    *,
    action_dim: int = 1,
    hidden_sizes: Sequence[int] = (256, 256),
    activation: str = "relu",
    log_std_init: float = 0.5,
    log_prob: str = "sb3",
    observation_key: str = "observation",
) -> ProbabilisticActor:
    """A ``ProbabilisticActor`` around a :class:`PolicyNetwork` (built here when ``policy`` is an obs_dim).

    Reads ``observation``; writes ``loc``, ``scale``, ``action`` and ``action_log_prob``. The action is
    tanh-squashed into the bounds of ``action_spec`` (an unbatched ``Bounded`` spec; default
    [−1, 1]^action_dim).
    ``log_prob="sb3"`` uses :class:`SquashedNormal` (SB3 numerics, ε = 1e−6 Jacobian term, as the authors);
    ``"torchrl"`` uses torchrl's ``TanhNormal``. Default interaction: RANDOM (sample); evaluate under
    ``set_exploration_type(ExplorationType.DETERMINISTIC)`` to get tanh(μ).

    Example:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from areapo_torchrl.modules import make_actor
        >>> actor = make_actor(4, hidden_sizes=(16, 16))  # SB3 log-prob, actions in [−1, 1]
        >>> td = actor(TensorDict(observation=torch.zeros(3, 4), batch_size=[3]))
        >>> sorted(td.keys())
        ['action', 'action_log_prob', 'loc', 'observation', 'scale']
        >>> bool(td["action"].abs().max() <= 1)
        True
    """
    if log_prob not in LOG_PROB_MODES:
        raise ValueError(f"log_prob must be one of {LOG_PROB_MODES}, got {log_prob!r}")
    if isinstance(policy, PolicyNetwork):
        net = policy
    else:
        net = PolicyNetwork(policy, action_dim, hidden_sizes, activation, log_std_init)
    if action_spec is None:
        action_spec = _default_action_spec(net.action_dim)
    if not isinstance(action_spec, Bounded):
        raise TypeError(f"action_spec must be a torchrl Bounded spec, got {type(action_spec).__name__}")
    if action_spec.shape[-1:] != (net.action_dim,):
        raise ValueError(
            f"action_spec shape {tuple(action_spec.shape)} does not end in the policy's action_dim {net.action_dim}"
        )
    low, high = action_spec.space.low, action_spec.space.high
    if log_prob == "sb3":
        distribution_class, distribution_kwargs = SquashedNormal, {"low": low, "high": high}
    else:
        distribution_class, distribution_kwargs = TanhNormal, {"low": low, "high": high, "tanh_loc": False}
    module = TensorDictModule(net, in_keys=[observation_key], out_keys=["loc", "scale"])
    return ProbabilisticActor(
        module,
        in_keys=["loc", "scale"],
        spec=action_spec,
        distribution_class=distribution_class,
        distribution_kwargs=distribution_kwargs,
        return_log_prob=True,
        default_interaction_type=ExplorationType.RANDOM,
    )


def make_critic(
    critic: int | CriticNetwork,
    *,
    hidden_sizes: Sequence[int] = (512, 512),
    activation: str = "relu",
    observation_key: str = "observation",
) -> TensorDictModule:
    """A ``TensorDictModule`` around a :class:`CriticNetwork` (built here when ``critic`` is an obs_dim).

    Reads ``observation``; writes ``state_value`` (V_r) and ``entropy_value`` (V_e).

    Example:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from areapo_torchrl.modules import make_critic
        >>> critic = make_critic(4, hidden_sizes=(16, 16))  # one trunk, two heads: V_r and V_e
        >>> sorted(critic(TensorDict(observation=torch.zeros(3, 4), batch_size=[3])).keys())
        ['entropy_value', 'observation', 'state_value']
    """
    net = critic if isinstance(critic, CriticNetwork) else CriticNetwork(critic, hidden_sizes, activation)
    return TensorDictModule(net, in_keys=[observation_key], out_keys=["state_value", "entropy_value"])
