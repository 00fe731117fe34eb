"""Deployable controllers (batched ``state [N, 4] → torque [N, 2]``) and :func:`load_controller`.

A policy controller is the deterministic AR-EAPO controller of spec §5.2, run from a policy bundle
(:mod:`areapo_torchrl.checkpoint`):

    o = encode_observation(x, encoding, v_max);  o = clip((o − μ)/sqrt(σ² + ε), ±clip)  (if normalised)
    a = tanh(μ_π(o))                                   (float32 network; observation maths in float64)
    τ = max_torque·a on the actuated joint (acrobot: joint 2, pendubot: joint 1), 0 on the other.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from areapo_torchrl.checkpoint import make_policy_bundle, validate_policy_bundle
from areapo_torchrl.envs.dynamics import PlantParams
from areapo_torchrl.modules.networks import PolicyNetwork
from areapo_torchrl.robots import AI_OLYMPICS_ROBOTS, actuated_joint
from areapo_torchrl.transforms.functional import ENCODINGS, encode_observation, normalize_observation, observation_dim

__all__ = [
    "ACTUATED_JOINT",
    "PRETRAINED_DIR",
    "ROBOTS",
    "PolicyController",
    "ZeroController",
    "available_pretrained",
    "check_robot",
    "load_controller",
]

ROBOTS: tuple[str, ...] = AI_OLYMPICS_ROBOTS
#: index of the actuated joint: the acrobot drives the elbow (joint 2), the pendubot the shoulder (joint 1)
ACTUATED_JOINT: dict[str, int] = {robot: actuated_joint(robot) for robot in ROBOTS}
PRETRAINED_DIR = Path(__file__).resolve().parents[1] / "pretrained"
# released npz key prefix -> PolicyNetwork submodule
_RELEASED_KEYS = {"actor.0.": "trunk.0.", "actor.2.": "trunk.2.", "actor.mean.": "mean.", "actor.std.": "std."}


# activations the policy's fast path applies in place to the fresh Linear output (other layer types are called)
_FUNCTIONAL_ACTIVATIONS: dict[type[nn.Module], Any] = {nn.ReLU: torch.relu_, nn.Tanh: torch.tanh_}


def _flatten_mlp(network: PolicyNetwork) -> list[tuple[torch.Tensor, torch.Tensor, Any]]:
    """``[(weight, bias, activation or None), ...]`` of trunk + mean head, ending in tanh (the deterministic action)."""
    layers: list[tuple[torch.Tensor, torch.Tensor, Any]] = []
    for module in network.trunk:
        if type(module) is nn.Linear:
            layers.append((module.weight, module.bias, None))
        elif layers and layers[-1][2] is None:
            w, b, _ = layers[-1]
            layers[-1] = (w, b, _FUNCTIONAL_ACTIVATIONS.get(type(module), module))
        else:
            raise ValueError(f"unexpected policy trunk layout {network.trunk}: expected Linear, activation, ...")
    layers.append((network.mean.weight, network.mean.bias, torch.tanh_))
    return layers


def _float64_vector(value: Any) -> torch.Tensor:
    """A flat float64 CPU tensor from a tensor (any device) or an array-like."""
    if isinstance(value, torch.Tensor):
        return value.detach().to("cpu", torch.float64).reshape(-1)
    return torch.as_tensor(np.asarray(value, dtype=np.float64)).reshape(-1)


def check_robot(robot: str) -> str:
    """``robot`` if it is one of :data:`ROBOTS`, else a ValueError naming the allowed ones."""
    if robot not in ROBOTS:
        raise ValueError(f"unknown robot {robot!r}; allowed: {list(ROBOTS)}")
    return robot


def _torque_vector(robot: str, max_torque: float) -> torch.Tensor:
    vector = torch.zeros(2, dtype=torch.float64)
    vector[ACTUATED_JOINT[check_robot(robot)]] = max_torque
    return vector


class ZeroController(nn.Module):
    """τ = 0 on both joints."""

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        return state.new_zeros(state.shape[0], 2)


class PolicyController(nn.Module):
    """The deterministic policy controller (module docstring) around a :class:`PolicyNetwork`.

    Args:
        network: the actor; its dtype (float32 for the released weights) sets the precision of the MLP (the
            observation is computed in the state's dtype and cast to it).
        robot: ``"acrobot"`` or ``"pendubot"``; which joint receives ``max_torque·a``.
        encoding: angle encoding of the observation (``"realaigym"`` or ``"trig"``).
        max_velocity: ``v_max`` of the velocity normalisation [rad/s].
        max_torque: torque at ``a = ±1`` [N m].
        obs_norm: ``None`` or ``{"mean", "var", "eps", "clip"[, "count"]}`` running-statistics normalisation.
    """

    def __init__(
        self,
        network: PolicyNetwork,
        robot: str,
        *,
        encoding: str = "realaigym",
        max_velocity: float = 30.0,
        max_torque: float = 6.0,
        obs_norm: Mapping[str, Any] | None = None,
    ) -> None:
        super().__init__()
        if not isinstance(network, PolicyNetwork):
            raise TypeError(f"network must be a PolicyNetwork, got {type(network).__name__}")
        if encoding not in ENCODINGS:
            raise ValueError(f"unknown angle encoding {encoding!r}; allowed: {list(ENCODINGS)}")
        if network.obs_dim != observation_dim(encoding):
            raise ValueError(
                f"the network takes {network.obs_dim} inputs, but encoding {encoding!r} gives "
                f"{observation_dim(encoding)}"
            )
        if network.action_dim != 1:
            raise ValueError(f"a policy controller needs a 1-dimensional action, got action_dim={network.action_dim}")
        for name, value in (("max_velocity", max_velocity), ("max_torque", max_torque)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        self.network = network.eval()
        self.robot = check_robot(robot)
        self.encoding = encoding
        self.max_velocity = float(max_velocity)
        self.max_torque = float(max_torque)
        self.register_buffer("torque_vector", _torque_vector(robot, self.max_torque))
        self.normalize = obs_norm is not None
        if obs_norm is not None:
            missing = {"mean", "var", "eps", "clip"} - set(obs_norm)
            if missing:
                raise ValueError(f"obs_norm lacks {sorted(missing)}; it needs mean, var, eps and clip")
            dim = network.obs_dim
            mean, var = (_float64_vector(obs_norm[key]) for key in ("mean", "var"))
            if mean.numel() != dim or var.numel() != dim:
                raise ValueError(f"obs_norm mean/var must have {dim} entries, got {mean.numel()} and {var.numel()}")
            self.register_buffer("obs_mean", mean)
            self.register_buffer("obs_var", var)
            self.obs_eps = float(obs_norm["eps"])
            self.obs_clip = float(obs_norm["clip"])
            self.obs_count = float(obs_norm.get("count", 0.0))
        self._layers: list | None = None
        if encoding == "realaigym":
            std = torch.sqrt(self.obs_var + self.obs_eps) if self.normalize else torch.ones(4, dtype=torch.float64)
            mean = self.obs_mean if self.normalize else torch.zeros(4, dtype=torch.float64)
            period_scale = torch.tensor([math.pi, math.pi, self.max_velocity, self.max_velocity], dtype=torch.float64)
            offset = torch.tensor([1.0, 1.0, 0.0, 0.0], dtype=torch.float64)
            self.register_buffer("obs_scale", 1.0 / (period_scale * std))
            self.register_buffer("obs_shift", -(offset + mean) / std)

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        if self._layers is None:
            self._layers = _flatten_mlp(self.network)
        action = self.deterministic_action(self.observation(state).to(self._layers[0][0].dtype))
        return action.to(state.dtype) * self.torque_vector.to(state.dtype)

    def observation(self, state: torch.Tensor) -> torch.Tensor:
        """The (normalised) observation [..., D] of ``state`` [..., 4], in the state's dtype.

        For the ``"realaigym"`` encoding the scaling and the normalisation are folded into one affine map,
        ``o = clip(s·[q mod 2π, clip(q̇, ±v_max)] + b, ±clip)`` with ``s = 1/(π σ), 1/(v_max σ)`` and
        ``b = −(1 + μ)/σ, −μ/σ`` (σ = sqrt(var + ε)): the functional maths to round-off, in 5 operations instead
        of 14 (this runs 30000 times per trial).
        """
        if self.encoding == "realaigym":
            angles = torch.remainder(state[..., :2], 2 * math.pi)
            velocities = state[..., 2:].clamp(-self.max_velocity, self.max_velocity)
            obs = torch.addcmul(self.obs_shift, torch.cat((angles, velocities), -1), self.obs_scale)
            return obs.clamp(-self.obs_clip, self.obs_clip) if self.normalize else obs
        obs = encode_observation(state, self.encoding, self.max_velocity)
        if self.normalize:
            obs = normalize_observation(obs, self.obs_mean, self.obs_var, self.obs_eps, self.obs_clip)
        return obs

    def deterministic_action(self, obs: torch.Tensor) -> torch.Tensor:
        """``PolicyNetwork.deterministic_action`` (tanh(μ(o))) without the per-module call overhead, which is a
        large share of a small batch's step: the trunk's ``Linear`` and activation layers are applied directly."""
        if self._layers is None:
            self._layers = _flatten_mlp(self.network)
        h = obs
        for weight, bias, activation in self._layers:
            h = F.linear(h, weight, bias)
            if activation is not None:
                h = activation(h)
        return h

    def _apply(self, fn, *args, **kwargs):
        self._layers = None  # .to()/.float()/... may give the parameters new storage: rebuild the layer list
        return super()._apply(fn, *args, **kwargs)

    # ----------------------------------------------------------------------------------------------- formats
    @classmethod
    def from_bundle(cls, bundle: Mapping[str, Any]) -> PolicyController:
        """From a policy bundle (:mod:`areapo_torchrl.checkpoint`)."""
        bundle = validate_policy_bundle(bundle)
        network = PolicyNetwork(**bundle["network"])
        network.load_state_dict({k: torch.as_tensor(v) for k, v in bundle["state_dict"].items()})
        return cls(
            network,
            bundle["robot"],
            encoding=bundle["encoding"],
            max_velocity=float(bundle["max_velocity"]),
            max_torque=float(bundle["max_torque"]),
            obs_norm=bundle["obs_norm"],
        )

    def to_bundle(self) -> dict[str, Any]:
        """The policy bundle (:mod:`areapo_torchrl.checkpoint`) :meth:`from_bundle` rebuilds this controller from."""
        obs_norm = None
        if self.normalize:
            obs_norm = {
                "mean": self.obs_mean.detach().cpu().clone(),
                "var": self.obs_var.detach().cpu().clone(),
                "count": self.obs_count,
                "eps": self.obs_eps,
                "clip": self.obs_clip,
            }
        return make_policy_bundle(
            self.network,
            robot=self.robot,
            encoding=self.encoding,
            max_velocity=self.max_velocity,
            max_torque=self.max_torque,
            obs_norm=obs_norm,
        )

    @classmethod
    def from_released(cls, path: str | Path, robot: str) -> PolicyController:
        """From the authors' released weights in ``shared/reference/policies/*.npz`` format (v2 and v3)."""
        check_robot(robot)
        with np.load(path) as data:
            arrays = {k: data[k] for k in data.files}
        required = ["actor.0.weight", "actor.mean.weight", "obs_norm.mean", "max_velocity", "actuated_joint"]
        missing = [k for k in required if k not in arrays]
        if missing:
            raise ValueError(f"{path} is no released AR-EAPO policy: it lacks {missing}")
        joint = int(arrays["actuated_joint"])
        if joint != ACTUATED_JOINT[robot]:
            owner = next(r for r, j in ACTUATED_JOINT.items() if j == joint)
            raise ValueError(f"{path} actuates joint {joint + 1} (a {owner} policy), not the {robot}'s")
        state_dict = {}
        for key, value in arrays.items():
            for prefix, target in _RELEASED_KEYS.items():
                if key.startswith(prefix):
                    state_dict[target + key[len(prefix) :]] = torch.from_numpy(value)
        hidden = [state_dict[f"trunk.{i}.weight"].shape[0] for i in (0, 2)]
        network = PolicyNetwork(state_dict["trunk.0.weight"].shape[1], 1, hidden, "relu")
        network.load_state_dict(state_dict)
        network.to(state_dict["trunk.0.weight"].dtype)
        obs_norm = {k: arrays[f"obs_norm.{k}"] for k in ("mean", "var", "eps", "clip")}
        return cls(
            network,
            robot,
            encoding="realaigym",
            max_velocity=float(arrays["max_velocity"]),
            max_torque=float(arrays["max_torque"]),
            obs_norm=obs_norm,
        )


def available_pretrained() -> list[str]:
    """Robots with a policy shipped in ``areapo_torchrl/pretrained/<robot>.pt``."""
    return sorted(p.stem for p in PRETRAINED_DIR.glob("*.pt"))


def _bundle_from_file(path: Path) -> Mapping[str, Any]:
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # torch raises several types for a file that is no torch checkpoint
        raise ValueError(f"cannot read {path} as a torch checkpoint: {error}") from None
    if isinstance(data, Mapping) and "policy" in data:
        return data["policy"]
    if isinstance(data, Mapping) and "state_dict" in data and "network" in data:
        return data
    keys = list(data) if isinstance(data, Mapping) else type(data).__name__
    raise ValueError(f"{path} holds no policy bundle (expected a dict with key 'policy'); found {keys}")


def _check_bundle_robot(bundle: Mapping[str, Any], robot: str, source: str) -> Mapping[str, Any]:
    if isinstance(bundle, Mapping) and bundle.get("robot") not in (None, robot):
        raise ValueError(f"{source} is a {bundle['robot']} policy, but robot={robot!r}")
    return bundle


def load_controller(
    spec: str | Path | Mapping[str, Any],
    robot: str,
    *,
    device: torch.device | str | None = None,
    plant: PlantParams | str = "design_C.1/model_1.1",
) -> nn.Module:
    """A batched controller ``state [N, 4] → torque [N, 2]`` from a spec.

    ``spec`` is one of: ``"zero"``; ``"lqr"`` (LQR around the upright of ``plant``, see :mod:`.lqr`);
    ``"pretrained:<robot>"`` (``areapo_torchrl/pretrained/<robot>.pt``); a path to released weights (``*.npz``,
    v2/v3); a path to a checkpoint holding a policy bundle under key ``"policy"``; or a policy bundle dict.
    """
    check_robot(robot)
    if isinstance(spec, Mapping):
        controller: nn.Module = PolicyController.from_bundle(_check_bundle_robot(spec, robot, "the policy bundle"))
    elif isinstance(spec, (str, Path)):
        controller = _controller_from_string(str(spec), robot, plant)
    else:
        raise TypeError(f"a controller spec must be a str, a path or a policy bundle dict, got {type(spec).__name__}")
    return controller.to(device) if device is not None else controller


def _controller_from_string(spec: str, robot: str, plant: PlantParams | str) -> nn.Module:
    if spec == "zero":
        return ZeroController()
    if spec == "lqr":
        from areapo_torchrl.evaluation.lqr import LQRController

        return LQRController.upright(robot, plant)
    if spec.startswith("pretrained:"):
        name = spec.split(":", 1)[1]
        path = PRETRAINED_DIR / f"{name}.pt"
        if not path.is_file():
            available = [f"pretrained:{r}" for r in available_pretrained()]
            raise ValueError(
                f"no pretrained policy {spec!r} (looked for {path}); available: {available or 'none shipped yet'}"
            )
        return PolicyController.from_bundle(_check_bundle_robot(_bundle_from_file(path), robot, spec))
    path = Path(spec).expanduser()
    if not path.is_file():
        raise ValueError(
            f"bad policy spec {spec!r}: not 'zero', 'lqr' or 'pretrained:<robot>', and no such file "
            "(a released *.npz policy or a checkpoint with a 'policy' bundle)"
        )
    if path.suffix == ".npz":
        return PolicyController.from_released(path, robot)
    return PolicyController.from_bundle(_check_bundle_robot(_bundle_from_file(path), robot, str(path)))
