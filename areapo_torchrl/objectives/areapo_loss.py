"""``AREAPOLoss``: the AR-EAPO policy/critic loss as a torchrl ``LossModule`` (docs/algorithm.md#loss)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import ProbabilisticTensorDictSequential, TensorDictModuleBase
from tensordict.utils import NestedKey
from torch.nn import functional as F
from torchrl.objectives import LossModule
from torchrl.objectives.value import ValueEstimatorBase

from areapo_torchrl.objectives.ar_entropy_gae import AREntropyGAE, next_key
from areapo_torchrl.objectives.functional import (
    clipped_surrogate_loss,
    explained_variance,
    normalize_advantage,
)

# keys the loss shares with its value estimator (forwarded by set_keys)
_ESTIMATOR_KEYS = (
    "advantage",
    "value_target",
    "value",
    "entropy_value",
    "entropy_value_target",
    "reward_advantage",
    "entropy_advantage",
    "entropy_reward",
    "reward",
    "done",
    "terminated",
    "sample_log_prob",
)


def _non_negative(name: str, value: float) -> float:
    value = float(value)
    if not (math.isfinite(value) and value >= 0):
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    return value


def _mse(prediction: torch.Tensor, target: torch.Tensor, name: NestedKey) -> torch.Tensor:
    if prediction.shape != target.shape:
        raise ValueError(
            f"AREAPOLoss: {name!r} has shape {tuple(prediction.shape)} but its target {tuple(target.shape)}"
        )
    return F.mse_loss(prediction, target)


class AREAPOLoss(LossModule):
    """Clipped PPO on the soft advantage Â_r + Â_e plus the two critic regressions (docs/algorithm.md#loss).

    Per minibatch, with Â = advantage (= Â_r + Â_e, τ already inside Â_e) from :class:`AREntropyGAE`::

        Â ← (Â − mean Â) / (std Â + 1e−8)                 (unbiased std; ``normalize_advantage``)
        ratio = exp(log π_θ(a|s) − log π_old(a|s))
        loss_objective      = −mean(min(ratio·Â, clip(ratio, 1 − ε, 1 + ε)·Â))
        loss_critic         = vf_coef · MSE(V_r(s), R_r)
        loss_entropy_critic = vf_coef · c2 · MSE(V_e(s), R_e)
        loss_entropy        = −ent_coef · mean(−log π_θ(a|s))   (only when ``entropy_coeff`` > 0)

    The total loss is the sum of the ``loss_*`` entries. There is no value clipping and, by default, no
    entropy bonus: entropy enters through Â_e. Spec symbols: ε = ``clip_epsilon`` (0.05), vf_coef =
    ``critic_coeff`` (0.25), c2 = ``entropy_critic_coeff`` (0.5), ent_coef = ``entropy_coeff`` (0).

    Args:
        actor_network: a probabilistic actor (``get_dist``), e.g. :func:`areapo_torchrl.modules.make_actor`;
            its stored ``action_log_prob`` must not require grad.
        critic_network: writes ``state_value`` and, unless ``entropy_critic_network`` is given,
            ``entropy_value`` (shared-trunk two-head critic, :func:`areapo_torchrl.modules.make_critic`).
        entropy_critic_network: an optional separate critic writing ``entropy_value``.

    Besides the losses the output holds (detached) ``clip_fraction``, ``kl_approx`` (SB3's approx-KL),
    ``mean_ratio``, ``entropy`` (mean −log π_θ of the stored actions), ``explained_variance`` (V_r),
    ``entropy_explained_variance`` (V_e), ``reward_gain`` / ``entropy_gain`` (ρ_r / ρ_e of the estimator) and
    ``entropy_reward`` (mean e of the minibatch, when the estimator wrote it).

    When the minibatch has no ``advantage`` the value estimator runs on it (it must then keep its time dim);
    the gains are never updated from inside the loss. The default estimator is an :class:`AREntropyGAE` on
    the loss's critics; :meth:`make_value_estimator` configures it.

    Example:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from areapo_torchrl.modules import make_actor, make_critic
        >>> from areapo_torchrl.objectives import AREAPOLoss
        >>> actor, critic = make_actor(4, hidden_sizes=(16, 16)), make_critic(4, hidden_sizes=(16, 16))
        >>> loss = AREAPOLoss(actor, critic)  # its value estimator: AREntropyGAE on the same critic
        >>> with torch.no_grad():
        ...     batch = actor(TensorDict(observation=torch.randn(2, 5, 4), batch_size=[2, 5]))  # action, its log-prob
        >>> no = torch.zeros(2, 5, 1, dtype=torch.bool)
        >>> batch["next"] = TensorDict(observation=torch.randn(2, 5, 4), reward=-torch.rand(2, 5, 1), done=no,
        ...                            terminated=no, batch_size=[2, 5])
        >>> _ = loss.value_estimator(batch, update_gain=True)
        >>> out = loss(batch.reshape(-1))  # one minibatch
        >>> sorted(key for key in out.keys() if key.startswith("loss_"))
        ['loss_critic', 'loss_entropy_critic', 'loss_objective']
        >>> sum(value for key, value in out.items() if key.startswith("loss_")).backward()
    """

    @dataclass
    class _AcceptedKeys:
        """Tensordict keys (``set_keys(name=key)``); the estimator's keys are forwarded to it."""

        advantage: NestedKey = "advantage"
        value_target: NestedKey = "value_target"
        value: NestedKey = "state_value"
        entropy_value: NestedKey = "entropy_value"
        entropy_value_target: NestedKey = "entropy_value_target"
        reward_advantage: NestedKey = "reward_advantage"
        entropy_advantage: NestedKey = "entropy_advantage"
        entropy_reward: NestedKey = "entropy_reward"
        sample_log_prob: NestedKey = "action_log_prob"
        action: NestedKey = "action"
        reward: NestedKey = "reward"
        done: NestedKey = "done"
        terminated: NestedKey = "terminated"

    default_keys = _AcceptedKeys
    default_value_estimator = AREntropyGAE
    actor_network: TensorDictModuleBase
    critic_network: TensorDictModuleBase
    entropy_critic_network: TensorDictModuleBase | None

    def __init__(
        self,
        actor_network: TensorDictModuleBase,
        critic_network: TensorDictModuleBase,
        entropy_critic_network: TensorDictModuleBase | None = None,
        *,
        clip_epsilon: float = 0.05,
        critic_coeff: float = 0.25,
        entropy_critic_coeff: float = 0.5,
        entropy_coeff: float = 0.0,
        normalize_advantage: bool = True,
        advantage_eps: float = 1e-8,
    ) -> None:
        if not hasattr(actor_network, "get_dist"):
            raise TypeError(
                f"actor_network must be a probabilistic actor with get_dist(), got {type(actor_network).__name__}"
            )
        clip_epsilon = float(clip_epsilon)
        if not 0.0 < clip_epsilon < 1.0:
            raise ValueError(f"clip_epsilon (ε) must lie in (0, 1), got {clip_epsilon!r}")
        super().__init__()
        self.actor_network = actor_network
        self.critic_network = critic_network
        self.entropy_critic_network = entropy_critic_network
        self.register_buffer("clip_epsilon", torch.tensor(clip_epsilon))
        self.register_buffer("critic_coeff", torch.tensor(_non_negative("critic_coeff", critic_coeff)))
        self.register_buffer(
            "entropy_critic_coeff", torch.tensor(_non_negative("entropy_critic_coeff", entropy_critic_coeff))
        )
        self.register_buffer("entropy_coeff", torch.tensor(_non_negative("entropy_coeff", entropy_coeff)))
        self.normalize_advantage = bool(normalize_advantage)
        self.advantage_eps = _non_negative("advantage_eps", advantage_eps)
        if isinstance(actor_network, ProbabilisticTensorDictSequential):
            self.set_keys(sample_log_prob=actor_network.log_prob_keys[0], action=actor_network.dist_sample_keys[0])

    @property
    def functional(self) -> bool:
        """The networks are plain submodules (their parameters are ``loss.parameters()``)."""
        return False

    # ------------------------------------------------------------------ keys / estimator
    @property
    def in_keys(self) -> list[NestedKey]:
        keys = self.tensor_keys
        in_keys = [
            keys.action,
            keys.sample_log_prob,
            keys.advantage,
            keys.value_target,
            keys.entropy_value_target,
        ]
        for net in (self.actor_network, self.critic_network, self.entropy_critic_network):
            in_keys += list(getattr(net, "in_keys", []))
        return list(dict.fromkeys(in_keys))

    @property
    def out_keys(self) -> list[str]:
        keys = ["loss_objective", "loss_critic", "loss_entropy_critic"]
        if self.entropy_coeff > 0:
            keys.append("loss_entropy")
        return [
            *keys,
            "clip_fraction",
            "kl_approx",
            "mean_ratio",
            "entropy",
            "explained_variance",
            "entropy_explained_variance",
            "reward_gain",
            "entropy_gain",
        ]

    def _forward_value_estimator_keys(self, **kwargs) -> None:
        estimator = self._value_estimator
        if estimator is None:
            return
        accepted = estimator._AcceptedKeys.__dataclass_fields__
        estimator.set_keys(**{k: getattr(self.tensor_keys, k) for k in _ESTIMATOR_KEYS if k in accepted})

    def make_value_estimator(self, value_type: type | ValueEstimatorBase | None = None, **hyperparams) -> AREAPOLoss:
        """Sets the value estimator: ``None`` or a class → built on the loss's critics with ``hyperparams``
        (default :class:`AREntropyGAE`); an instance → used as is. It must write the keys the loss reads
        (``advantage``, ``value_target``, ``entropy_value_target``). Returns the loss.
        """
        if value_type is None:
            value_type = AREntropyGAE
        if isinstance(value_type, ValueEstimatorBase):
            estimator = value_type
        elif isinstance(value_type, type) and issubclass(value_type, ValueEstimatorBase):
            hyperparams.setdefault("value_network", self.critic_network)
            if issubclass(value_type, AREntropyGAE):
                hyperparams.setdefault("entropy_value_network", self.entropy_critic_network)
            if hyperparams.get("device") is None:
                hyperparams.pop("device", None)
                if self._default_device is not None:
                    hyperparams["device"] = self._default_device
            estimator = value_type(**hyperparams)
        else:
            raise NotImplementedError(
                f"AREAPOLoss needs a ValueEstimatorBase class or instance that writes entropy_value_target "
                f"(e.g. AREntropyGAE), got {value_type!r}"
            )
        self._value_estimator = estimator
        self.value_type = type(estimator)
        self._forward_value_estimator_keys()
        return self

    # ------------------------------------------------------------------ forward
    def _get(self, tensordict: TensorDictBase, key: NestedKey) -> torch.Tensor:
        value = tensordict.get(key, None)
        if value is None:
            raise KeyError(f"AREAPOLoss: the tensordict has no entry {key!r}")
        return value

    def _critic_values(self, tensordict: TensorDictBase) -> tuple[torch.Tensor, torch.Tensor]:
        keys = self.tensor_keys
        out = self.critic_network(tensordict.select(*self.critic_network.in_keys, strict=False))
        value = self._get(out, keys.value)
        if self.entropy_critic_network is None:
            return value, self._get(out, keys.entropy_value)
        out_e = self.entropy_critic_network(tensordict.select(*self.entropy_critic_network.in_keys, strict=False))
        return value, self._get(out_e, keys.entropy_value)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        keys = self.tensor_keys
        tensordict = tensordict.copy()  # the networks write loc/scale/values into this shallow copy only
        if tensordict.get(keys.advantage, None) is None:
            self.value_estimator(tensordict)
        advantage = self._get(tensordict, keys.advantage).detach()
        if self.normalize_advantage and advantage.numel() > 1:
            advantage = normalize_advantage(advantage, self.advantage_eps)

        old_log_prob = self._get(tensordict, keys.sample_log_prob)
        if old_log_prob.requires_grad:
            raise ValueError(f"AREAPOLoss: the stored {keys.sample_log_prob!r} requires grad; collect under no_grad")
        action = self._get(tensordict, keys.action)
        log_prob = self.actor_network.get_dist(tensordict).log_prob(action)
        if advantage.numel() != log_prob.numel():
            raise ValueError(
                f"AREAPOLoss: advantage of shape {tuple(advantage.shape)} does not match the log-prob shape "
                f"{tuple(log_prob.shape)}"
            )
        surrogate = clipped_surrogate_loss(
            log_prob,
            old_log_prob.reshape(log_prob.shape),
            advantage.reshape(log_prob.shape),
            self.clip_epsilon,
        )

        value, entropy_value = self._critic_values(tensordict)
        value_target = self._get(tensordict, keys.value_target).detach()
        entropy_value_target = self._get(tensordict, keys.entropy_value_target).detach()
        out = {
            "loss_objective": surrogate.loss,
            "loss_critic": self.critic_coeff * _mse(value, value_target, keys.value),
            "loss_entropy_critic": self.critic_coeff
            * self.entropy_critic_coeff
            * _mse(entropy_value, entropy_value_target, keys.entropy_value),
        }
        entropy = -log_prob.mean()
        if self.entropy_coeff > 0:
            out["loss_entropy"] = -self.entropy_coeff * entropy
        out.update(
            clip_fraction=surrogate.clip_fraction,
            kl_approx=surrogate.kl_approx,
            mean_ratio=surrogate.mean_ratio,
            entropy=entropy.detach(),
            explained_variance=explained_variance(value, value_target),
            entropy_explained_variance=explained_variance(entropy_value, entropy_value_target),
        )
        estimator = self.value_estimator
        for name in ("reward_gain", "entropy_gain"):
            gain = getattr(estimator, name, None)
            if isinstance(gain, torch.Tensor):
                out[name] = gain.detach().clone()
        entropy_reward = tensordict.get(next_key(keys.entropy_reward), None)
        if entropy_reward is not None:
            out["entropy_reward"] = entropy_reward.detach().mean()
        return TensorDict(out, batch_size=[])
