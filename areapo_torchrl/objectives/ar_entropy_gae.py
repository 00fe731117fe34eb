"""``AREntropyGAE``: the AR-EAPO value estimator as a torchrl ``ValueEstimatorBase`` (docs/algorithm.md#estimator)."""

from __future__ import annotations

from contextlib import nullcontext
from dataclasses import dataclass

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from tensordict.utils import NestedKey
from torchrl.objectives.utils import register_value_estimator
from torchrl.objectives.value import ValueEstimatorBase

from areapo_torchrl.objectives.functional import (
    ar_entropy_gae,
    check_gain_step_size,
    check_temperature,
    check_unit_interval,
    entropy_reward,
    update_gains,
)


def next_key(key: NestedKey) -> tuple[str, ...]:
    """``("next", *key)`` for a str or tuple key."""
    return ("next", *key) if isinstance(key, tuple) else ("next", key)


#: name under which the estimator is registered in torchrl's value-estimator registry
REGISTRY_NAME = "ar_entropy_gae"

_NO_VALUE_NETWORK_GIVEN = object()


def _require(tensordict: TensorDictBase, key: NestedKey, why: str) -> torch.Tensor:
    value = tensordict.get(key, None)
    if value is None:
        raise KeyError(f"AREntropyGAE: the tensordict has no entry {key!r} ({why})")
    return value


@register_value_estimator(REGISTRY_NAME)
class AREntropyGAE(ValueEstimatorBase):
    """Average-reward GAE of the task reward plus GAE of the entropy reward, with learned gains
    (docs/algorithm.md#estimator).

    For every collected batch ``[*B, T]`` (done cuts the λ-trace, terminated removes the bootstrap, a
    truncation bootstraps from the true final observation in ``("next", obs)``)::

        e_t   = −τ·log π_old(a_t|s_t)                        (from the stored ``action_log_prob``)
        δ^r_t = (r_t − ρ_r) + γ·k_t·V_r(s'_t) − V_r(s_t),    Â_r = GAE_λ(δ^r),     R_r = Â_r + V_r
        δ^e_t = (e_t − ρ_e) + γ_e·k_t·V_e(s'_t) − V_e(s_t),  Â_e = GAE_λe(δ^e),    R_e = Â_e + V_e
        advantage = Â_r + Â_e

    and, once per batch, *after* the advantages are formed with the previous gains (``update_gain=True`` or
    :meth:`update_gain`)::

        o ← o + η(1 − o);  β = η/o;  ρ_r ← ρ_r + β·mean(Â_r);  ρ_e ← ρ_e + β·mean(Â_e)

    Spec symbols: λ = ``lmbda``, λ_e = ``entropy_lmbda``, τ = ``tau``, η = ``gain_step_size``, ρ_r / ρ_e =
    ``reward_gain`` / ``entropy_gain`` and o = ``gain_trace`` (buffers, saved in the ``state_dict``).
    The defaults are the ICRA 2025 settings (λ 0.8, λ_e 0.6, τ 1.5, η 0.01, γ = γ_e = 1). The discounted EAPO
    variant is ``gamma < 1, entropy_gamma < 1, gain_step_size=None`` (gains fixed at zero).

    Inside torchrl's own losses (``ClipPPOLoss``, ``KLPENPPOLoss``, ``A2CLoss``) it replaces ``GAE``: pass an
    instance (``loss.make_value_estimator(AREntropyGAE(value_network=critic, tau=0.0))``) or the class with its
    arguments (``loss.make_value_estimator(AREntropyGAE, value_network=critic, tau=0.0)``). With τ = 0 and a
    critic that writes only ``state_value`` the entropy stream is off: the estimator is plain average-reward
    GAE (``advantage`` = Â_r with γ = 1 and the learned gain ρ_r) and needs neither ``entropy_value`` nor the
    ``action_log_prob``. It is also registered in torchrl's value-estimator registry under
    ``"ar_entropy_gae"`` (:func:`torchrl.objectives.utils.build_value_estimator`), see ``docs/ar_gae_ppo.md``.
    The gains move only when asked (``update_gain=True``, once per collected batch).

    Args (keyword only):
        value_network: a module writing ``state_value`` and, for the shared-trunk critic, ``entropy_value``.
            ``None``: the values must already be in the tensordict (root and ``"next"``).
        entropy_value_network: a separate module writing ``entropy_value`` (two-critic layout), or ``None``.
            With τ > 0 an entropy value is needed: from this module, from a two-headed ``value_network`` or,
            with ``value_network=None``, from the tensordict.
        lmbda, entropy_lmbda: λ, λ_e ∈ [0, 1] (``entropy_lmbda=None`` → λ).
        tau: τ ≥ 0 (τ = 0 switches the entropy stream off: e = 0).
        gain_step_size: η ∈ (0, 1], or ``None`` to keep the gains fixed (no learning).
        gamma, entropy_gamma: γ, γ_e ∈ [0, 1] (``entropy_gamma=None`` → γ).
        skip_existing: reuse ``state_value``/``entropy_value`` (root and next) found in the tensordict instead
            of running the networks. ``False`` (default) recomputes them, as torchrl's ``GAE`` does.
        shifted: evaluate each network once over the batch's distinct observations, as torchrl's
            ``GAE(shifted=True)`` does: the roots s_t plus ``("next", obs)`` only where s'_t ≠ s_{t+1}, i.e.
            where ``done`` and at the last step along the time dim (for 64 × 128 frames with few episode ends
            ≈ 8.3k rows instead of the 16.4k of root and next stacked), and V(s'_t) = V(s_{t+1}) elsewhere.
            The same values as ``False`` (up to the last bit of the matmul). It assumes collector-layout
            batches (``("next", obs)`` at t is the root obs at t + 1 unless done) and one parameter set
            (``target_params`` raise ``ValueError``).
        time_dim: the tensordict's time dimension; default: the dim named ``"time"``, else the last one.
        device: device of the gain buffers.

    The estimator never builds a graph: values, targets and advantages carry no gradient.
    Writes ``advantage``, ``value_target``, ``entropy_value_target``, ``reward_advantage``,
    ``entropy_advantage``, the four values and ``("next", "entropy_reward")``; with the entropy stream off only
    ``advantage``, ``value_target``, ``reward_advantage`` and the reward values. Keys are changed with
    :meth:`set_keys` (names of :class:`AREntropyGAE._AcceptedKeys`).

    Example:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> from areapo_torchrl.modules import make_critic
        >>> from areapo_torchrl.objectives import AREntropyGAE
        >>> _ = torch.manual_seed(0)
        >>> critic = make_critic(4, hidden_sizes=(16, 16))  # writes state_value and entropy_value
        >>> estimator = AREntropyGAE(value_network=critic, tau=1.5)
        >>> no = torch.zeros(2, 5, 1, dtype=torch.bool)
        >>> batch = TensorDict(  # 2 envs × 5 steps
        ...     observation=torch.randn(2, 5, 4), action_log_prob=torch.randn(2, 5),
        ...     next=TensorDict(observation=torch.randn(2, 5, 4), reward=-torch.rand(2, 5, 1), done=no, terminated=no,
        ...                     batch_size=[2, 5]),
        ...     batch_size=[2, 5])
        >>> _ = estimator(batch, update_gain=True)  # advantages with the gains ρ = 0, then one gain step
        >>> batch["advantage"].shape  # Â_r + Â_e
        torch.Size([2, 5, 1])
        >>> bool(torch.isclose(estimator.reward_gain, batch["reward_advantage"].mean()))  # first step: β = 1
        True
    """

    @dataclass
    class _AcceptedKeys(ValueEstimatorBase._AcceptedKeys):
        """Tensordict keys (``set_keys(name=key)``).

        Beyond torchrl's ``advantage``, ``value_target``, ``value``, ``reward``, ``done``, ``terminated`` and
        ``sample_log_prob``: ``entropy_value`` (V_e), ``entropy_value_target`` (R_e), ``reward_advantage``
        (Â_r), ``entropy_advantage`` (Â_e) and ``entropy_reward`` (e, stored under "next").
        """

        entropy_value: NestedKey = "entropy_value"
        entropy_value_target: NestedKey = "entropy_value_target"
        reward_advantage: NestedKey = "reward_advantage"
        entropy_advantage: NestedKey = "entropy_advantage"
        entropy_reward: NestedKey = "entropy_reward"

    default_keys = _AcceptedKeys
    entropy_value_network: TensorDictModuleBase | None

    def __init__(
        self,
        *,
        value_network: TensorDictModuleBase | None = _NO_VALUE_NETWORK_GIVEN,  # type: ignore[assignment]
        entropy_value_network: TensorDictModuleBase | None = None,
        lmbda: float = 0.8,
        entropy_lmbda: float | None = 0.6,
        tau: float = 1.5,
        gain_step_size: float | None = 0.01,
        gamma: float = 1.0,
        entropy_gamma: float | None = None,
        skip_existing: bool = False,
        shifted: bool = False,
        time_dim: int | None = None,
        device: torch.device | None = None,
    ) -> None:
        if value_network is _NO_VALUE_NETWORK_GIVEN:
            raise TypeError(
                "AREntropyGAE needs value_network=: the reward critic (a module writing 'state_value'), or None "
                "when the values are already in the tensordict. Through a torchrl loss pass it explicitly, "
                "loss.make_value_estimator(AREntropyGAE, value_network=loss.critic_network, ...), or build it "
                f"on the loss's critic with torchrl.objectives.utils.build_value_estimator(loss, {REGISTRY_NAME!r})"
            )
        if value_network is None and entropy_value_network is not None:
            raise ValueError("entropy_value_network needs a value_network for the reward values as well")
        super().__init__(value_network=value_network, shifted=shifted, differentiable=False, device=device)
        # kept out of the module tree, as the base class does with value_network (the loss owns the critics)
        self.__dict__["entropy_value_network"] = entropy_value_network
        self.lmbda = check_unit_interval("lmbda", lmbda)
        self.entropy_lmbda = check_unit_interval("entropy_lmbda", lmbda if entropy_lmbda is None else entropy_lmbda)
        self.gamma = check_unit_interval("gamma", gamma)
        self.entropy_gamma = check_unit_interval("entropy_gamma", gamma if entropy_gamma is None else entropy_gamma)
        self.tau = check_temperature(tau)
        self.gain_step_size = None if gain_step_size is None else check_gain_step_size(gain_step_size)
        self.skip_existing = bool(skip_existing)  # torchrl's attribute name (ValueEstimatorBase)
        self.time_dim = time_dim
        for name in ("reward_gain", "entropy_gain", "gain_trace"):
            self.register_buffer(name, torch.zeros((), device=self._device))

    # ------------------------------------------------------------------ keys
    def set_keys(self, **kwargs) -> None:
        super().set_keys(**kwargs)
        entropy_net = self.entropy_value_network or self.value_network
        entropy_key = self.tensor_keys.entropy_value
        if "entropy_value" in kwargs and hasattr(entropy_net, "out_keys") and entropy_key not in entropy_net.out_keys:
            raise KeyError(
                f"entropy_value key {entropy_key!r} not found in the network out_keys {entropy_net.out_keys}"
            )

    @classmethod
    def for_loss(cls, loss_module, **hyperparams) -> AREntropyGAE:
        """Builds the estimator on a loss's critics (torchrl's registry hook, ``build_value_estimator``).

        ``value_network`` defaults to the loss's ``critic_network`` (else ``value_network``) and
        ``entropy_value_network`` to its ``entropy_critic_network`` when it has one (``AREAPOLoss``).
        """
        if "value_network" not in hyperparams:
            critic = getattr(loss_module, "critic_network", None)
            hyperparams["value_network"] = critic if critic is not None else getattr(loss_module, "value_network", None)
        hyperparams.setdefault("entropy_value_network", getattr(loss_module, "entropy_critic_network", None))
        return cls(**hyperparams)

    def _networks_write_entropy_value(self) -> bool | None:
        """Whether the critics write ``entropy_value``; ``None`` when no network is given (ask the tensordict)."""
        if self.value_network is None:
            return None
        if self.entropy_value_network is not None:
            return True
        out_keys = getattr(self.value_network, "out_keys", None)
        return out_keys is None or self.tensor_keys.entropy_value in out_keys

    def _entropy_stream_on(self, tensordict: TensorDictBase) -> bool:
        """False only for τ = 0 without any entropy value (plain average-reward GAE); raises for τ > 0 then."""
        keys = self.tensor_keys
        available = self._networks_write_entropy_value()
        if available is None:
            available = all(
                tensordict.get(k, None) is not None for k in (keys.entropy_value, next_key(keys.entropy_value))
            )
        if available:
            return True
        if self.tau > 0:
            where = (
                f"the value network writes only {list(getattr(self.value_network, 'out_keys', []))}"
                if self.value_network is not None
                else f"the tensordict has no {keys.entropy_value!r} at the root and under 'next'"
            )
            # a missing tensordict entry is a KeyError, as everywhere in this module; a critic that cannot
            # give V_e is a configuration error
            error = ValueError if self.value_network is not None else KeyError
            raise error(
                f"AREntropyGAE(tau={self.tau}) needs the entropy value {keys.entropy_value!r} V_e, but {where}. "
                f"Supply it with a second critic, entropy_value_network=<module writing {keys.entropy_value!r}>, "
                f"or with a two-headed value_network writing both {keys.value!r} and {keys.entropy_value!r} "
                "(or, with value_network=None, both values in the tensordict). "
                "tau=0 needs no entropy value: plain average-reward GAE"
            )
        return False

    @property
    def in_keys(self) -> list[NestedKey]:
        keys = self.tensor_keys
        in_keys: list[NestedKey] = [
            next_key(keys.reward),
            next_key(keys.done),
            next_key(keys.terminated),
        ]
        if self.tau > 0 or self._networks_write_entropy_value() is not False:
            in_keys.insert(0, keys.sample_log_prob)
        for net in (self.value_network, self.entropy_value_network):
            for key in getattr(net, "in_keys", []):
                in_keys += [key, next_key(key)]
        if self.value_network is None:
            for key in (keys.value, keys.entropy_value):
                in_keys += [key, next_key(key)]
        return list(dict.fromkeys(in_keys))

    @property
    def out_keys(self) -> list[NestedKey]:
        keys = self.tensor_keys
        if self.tau == 0 and self._networks_write_entropy_value() is False:
            return [keys.advantage, keys.value_target, keys.reward_advantage]
        return [
            keys.advantage,
            keys.value_target,
            keys.entropy_value_target,
            keys.reward_advantage,
            keys.entropy_advantage,
        ]

    # ------------------------------------------------------------------ gains
    @property
    def learns_gains(self) -> bool:
        """False for the discounted variant (``gain_step_size=None``): the gains then stay fixed."""
        return self.gain_step_size is not None

    @torch.no_grad()
    def update_gain(self, tensordict: TensorDictBase) -> None:
        """One gain step from the component advantages that :meth:`forward` wrote into ``tensordict``.

        Call it once per collected batch (not per minibatch). No-op when ``gain_step_size`` is None.
        With the entropy stream off (τ = 0, no entropy value) Â_e = 0, so ρ_e stays where it is.
        """
        keys = self.tensor_keys
        reward_advantage = _require(tensordict, keys.reward_advantage, "run the estimator on the batch first")
        entropy_advantage = tensordict.get(keys.entropy_advantage, None)
        if entropy_advantage is None:
            if self.tau > 0 or self._networks_write_entropy_value():
                _require(tensordict, keys.entropy_advantage, "run the estimator on the batch first")
            entropy_advantage = torch.zeros_like(reward_advantage)
        self._apply_gain_update(reward_advantage, entropy_advantage)

    def _apply_gain_update(self, reward_advantage: torch.Tensor, entropy_advantage: torch.Tensor) -> None:
        if not self.learns_gains:
            return
        new = update_gains(
            reward_gain=self.reward_gain,
            entropy_gain=self.entropy_gain,
            trace=self.gain_trace,
            reward_advantage=reward_advantage.to(self.reward_gain.device),
            entropy_advantage=entropy_advantage.to(self.entropy_gain.device),
            step_size=self.gain_step_size,
        )
        self.reward_gain.copy_(new.reward_gain)
        self.entropy_gain.copy_(new.entropy_gain)
        self.gain_trace.copy_(new.trace)

    # ------------------------------------------------------------------ values
    def _distinct_next(self, tensordict: TensorDictBase, time_dim: int) -> torch.Tensor:
        """Boolean ``[*B, T]`` mask of the steps whose s'_t is not the next root s_{t+1}: done and the last step."""
        done = _require(tensordict, next_key(self.tensor_keys.done), "marks where s'_t is not s_{t+1}")
        distinct = done.reshape(*tensordict.batch_size, -1).any(-1)
        distinct.select(time_dim, -1).fill_(True)
        return distinct

    def _network_values(
        self,
        tensordict: TensorDictBase,
        net: TensorDictModuleBase,
        out_keys: list[NestedKey],
        params: TensorDictBase | None,
        target_params: TensorDictBase | None,
        time_dim: int,
    ) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """[(V(s_t), V(s'_t)) for each out key] from one forward: over root and "next" stacked, or with
        ``shifted`` over the roots plus the distinct next rows (two forwards with ``target_params``)."""
        for key in net.in_keys:
            _require(tensordict, key, "input of the value network")
            _require(tensordict, next_key(key), "input of the value network at the next step")
        root = tensordict.select(*net.in_keys)
        nxt = tensordict.get("next").select(*net.in_keys)

        def run(data: TensorDictBase, p: TensorDictBase | None) -> TensorDictBase:
            with p.to_module(net) if p is not None else nullcontext():
                return net(data)

        if self.shifted:
            distinct = self._distinct_next(tensordict, time_dim)
            out = run(torch.cat([root.reshape(-1), nxt[distinct]]), params)
            num_roots = root.numel()
            pairs = []
            for key in out_keys:
                values = out.get(key)
                value = values[:num_roots].reshape(*root.batch_size, *values.shape[1:])
                next_value = value.roll(-1, time_dim)  # V(s_{t+1}); the wrapped last step is distinct
                next_value[distinct] = values[num_roots:]
                pairs.append((value, next_value))
            return pairs
        if target_params is None:
            out = run(torch.stack([root, nxt], 0), params)
            return [(out.get(k)[0], out.get(k)[1]) for k in out_keys]
        out_root, out_next = run(root, params), run(nxt, target_params)
        return [(out_root.get(k), out_next.get(k)) for k in out_keys]

    def _values(
        self,
        tensordict: TensorDictBase,
        params: TensorDictBase | None,
        target_params: TensorDictBase | None,
        time_dim: int,
        entropy_stream: bool = True,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """(V_r(s), V_r(s'), V_e(s), V_e(s')); with ``entropy_stream=False`` V_e ≡ 0 (the stream is off)."""
        keys = self.tensor_keys
        if not entropy_stream:
            ((v, v_next),) = self._reward_values(tensordict, params, target_params, time_dim)
            zero = torch.zeros_like(v)
            return v, v_next, zero, zero
        value_keys = (keys.value, next_key(keys.value), keys.entropy_value, next_key(keys.entropy_value))
        present = all(tensordict.get(k, None) is not None for k in value_keys)
        if self.value_network is None or (self.skip_existing and present):
            v, v_next, h, h_next = (_require(tensordict, k, "no value network given") for k in value_keys)
            return v, v_next, h, h_next
        self._check_shifted_params(params, target_params)
        if self.entropy_value_network is None:  # shared trunk, both heads in one call
            (v, v_next), (h, h_next) = self._network_values(
                tensordict, self.value_network, [keys.value, keys.entropy_value], params, target_params, time_dim
            )
        else:
            ((v, v_next),) = self._network_values(
                tensordict, self.value_network, [keys.value], params, target_params, time_dim
            )
            ((h, h_next),) = self._network_values(
                tensordict, self.entropy_value_network, [keys.entropy_value], None, None, time_dim
            )
        for key, value in zip(value_keys, (v, v_next, h, h_next)):
            tensordict.set(key, value)
        return v, v_next, h, h_next

    def _check_shifted_params(self, params: TensorDictBase | None, target_params: TensorDictBase | None) -> None:
        if self.shifted and target_params is not None and target_params is not params:
            raise ValueError(
                "AREntropyGAE(shifted=True) computes V(s_t) and V(s'_t) in one forward with one parameter set: "
                "target_params cannot be used (build the estimator with shifted=False)"
            )

    def _reward_values(
        self,
        tensordict: TensorDictBase,
        params: TensorDictBase | None,
        target_params: TensorDictBase | None,
        time_dim: int,
    ) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """[(V_r(s_t), V_r(s'_t))] alone (entropy stream off), from the tensordict or the reward critic."""
        keys = self.tensor_keys
        value_keys = (keys.value, next_key(keys.value))
        present = all(tensordict.get(k, None) is not None for k in value_keys)
        if self.value_network is None or (self.skip_existing and present):
            return [tuple(_require(tensordict, k, "no value network given") for k in value_keys)]
        self._check_shifted_params(params, target_params)
        pair = self._network_values(tensordict, self.value_network, [keys.value], params, target_params, time_dim)
        for key, value in zip(value_keys, pair[0]):
            tensordict.set(key, value)
        return pair

    # ------------------------------------------------------------------ forward
    @torch.no_grad()
    def forward(
        self,
        tensordict: TensorDictBase,
        *,
        params: TensorDictBase | None = None,
        target_params: TensorDictBase | None = None,
        time_dim: int | None = None,
        update_gain: bool = False,
    ) -> TensorDictBase:
        """Computes the advantages of a ``[*B, T]`` batch in place (see the class docstring).

        ``update_gain=True`` then moves the gains by one step (once per collected batch). ``params`` /
        ``target_params`` are functional parameters of ``value_network`` for the root / next values.
        """
        if tensordict.batch_dims < 1:
            raise ValueError(f"AREntropyGAE needs a [*B, T] tensordict, got batch_size {tensordict.batch_size}")
        keys = self.tensor_keys
        reward = _require(tensordict, next_key(keys.reward), "the task reward")
        done = _require(tensordict, next_key(keys.done), "cuts the λ-trace")
        terminated = _require(tensordict, next_key(keys.terminated), "removes the bootstrap")
        entropy_stream = self._entropy_stream_on(tensordict)
        time_dim = self._get_time_dim(time_dim, tensordict)
        if not 0 <= time_dim < tensordict.batch_dims:
            raise ValueError(
                f"AREntropyGAE: time_dim={time_dim} is not a batch dimension of batch_size "
                f"{tuple(tensordict.batch_size)}"
            )
        v, v_next, h, h_next = self._values(tensordict, params, target_params, time_dim, entropy_stream)
        if entropy_stream:
            log_prob = _require(tensordict, keys.sample_log_prob, "log π_old(a|s) of the sampled action")
            if log_prob.shape == tensordict.batch_size:
                log_prob = log_prob.unsqueeze(-1)
            if log_prob.shape != h.shape:
                raise ValueError(
                    f"AREntropyGAE: {keys.sample_log_prob!r} has shape {tuple(log_prob.shape)}, expected "
                    f"{tuple(tensordict.batch_size)} or the entropy-value shape {tuple(h.shape)}"
                )
            ent_reward = entropy_reward(log_prob, self.tau)
        else:
            ent_reward = torch.zeros_like(h)
        out = ar_entropy_gae(
            reward=reward,
            entropy_reward=ent_reward,
            state_value=v,
            next_state_value=v_next,
            entropy_value=h,
            next_entropy_value=h_next,
            done=done,
            terminated=terminated,
            reward_gain=self.reward_gain.to(reward.device),
            entropy_gain=self.entropy_gain.to(reward.device),
            lmbda=self.lmbda,
            entropy_lmbda=self.entropy_lmbda,
            gamma=self.gamma,
            entropy_gamma=self.entropy_gamma,
            time_dim=time_dim,
        )
        tensordict.set(keys.reward_advantage, out.reward_advantage)
        tensordict.set(keys.value_target, out.value_target)
        if entropy_stream:
            tensordict.set(next_key(keys.entropy_reward), ent_reward)
            tensordict.set(keys.entropy_advantage, out.entropy_advantage)
            tensordict.set(keys.advantage, out.reward_advantage + out.entropy_advantage)
            tensordict.set(keys.entropy_value_target, out.entropy_value_target)
        else:
            tensordict.set(keys.advantage, out.reward_advantage)
        if update_gain:
            self._apply_gain_update(out.reward_advantage, out.entropy_advantage)
        return tensordict

    def value_estimate(
        self, tensordict: TensorDictBase, target_params: TensorDictBase | None = None, **kwargs
    ) -> torch.Tensor:
        """R_r, the reward value target (no gain update)."""
        return self.forward(tensordict.copy(), target_params=target_params, **kwargs).get(self.tensor_keys.value_target)

    def extra_repr(self) -> str:
        return (
            f"lmbda={self.lmbda}, entropy_lmbda={self.entropy_lmbda}, tau={self.tau}, "
            f"gain_step_size={self.gain_step_size}, gamma={self.gamma}, entropy_gamma={self.entropy_gamma}, "
            f"shifted={self.shifted}"
        )
