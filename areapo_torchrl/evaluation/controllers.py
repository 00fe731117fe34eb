"""Deployable controllers (batched ``state [N, 4] → torque [N, 2]``) and :func:`load_controller`.

A policy controller is the deterministic AR-EAPO controller of docs/realaigym.md#the-released-ar-eapo-controllers, run
from a policy bundle
(:mod:`areapo_torchrl.checkpoint`):

    o = encode_observation(x, encoding, v_max);  o = clip((o − μ)/sqrt(σ² + ε), ±clip)  (if normalised)
    a = tanh(μ_π(o))                                   (float32 network; observation maths in float64)
    τ = torque_limits · a                              (per joint, N m)

A one-output network drives the actuated joint (acrobot: joint 2, pendubot: joint 1): ``torque_limits`` is
``max_torque`` there and 0 on the other joint. A two-output network (the authors' hardware-stage weights) drives
both joints, each with its own limit, e.g. ``[0.5, 6]`` N m for the acrobot: the passive joint's motor gets a small
torque (friction compensation, allowed on the robot).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from areapo_torchrl.checkpoint import bundle_torque_limits, make_policy_bundle, validate_policy_bundle
from areapo_torchrl.envs.dynamics import PlantParams
from areapo_torchrl.modules.networks import PolicyNetwork
from areapo_torchrl.robots import AI_OLYMPICS_ROBOTS, actuated_joint, check_robot
from areapo_torchrl.transforms.functional import ENCODINGS, encode_observation, normalize_observation, observation_dim

__all__ = [
    "PRETRAINED_DIR",
    "PolicyController",
    "ZeroController",
    "available_pretrained",
    "check_robot",
    "load_controller",
    "pretrained_path",
]

PRETRAINED_DIR = Path(__file__).resolve().parents[1] / "pretrained"
# released npz key prefix -> PolicyNetwork submodule (v2/v3 name the std head "actor.std", the hardware weights
# "actor.log_std"; the deterministic controller does not use it)
_RELEASED_KEYS = {
    "actor.0.": "trunk.0.",
    "actor.2.": "trunk.2.",
    "actor.mean.": "mean.",
    "actor.std.": "std.",
    "actor.log_std.": "std.",
}
#: what a ``policy=<file>`` may be, for error messages
POLICY_FILE_KINDS = (
    "a released AR-EAPO policy (*.npz of named arrays, as the authors' converted v2/v3/v3hw weights) or a torch "
    "checkpoint / shipped policy file holding a policy bundle under 'policy' (*.pt)"
)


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


def _torque_limits(
    robot: str, action_dim: int, max_torque: float | None, torque_limits: Sequence[float] | None
) -> torch.Tensor:
    """The per-joint limits [2] of ``τ = limits · a`` (module docstring), checked against the network's outputs."""
    joint = actuated_joint(robot)
    if action_dim not in (1, 2):
        raise ValueError(
            f"a policy controller needs a network with 1 output (the actuated joint) or 2 (one per joint), "
            f"got action_dim={action_dim}"
        )
    if torque_limits is None:
        if action_dim == 2:
            raise ValueError("a two-output policy needs torque_limits (one limit per joint, N m)")
        max_torque = 6.0 if max_torque is None else max_torque
        if not (isinstance(max_torque, (int, float)) and math.isfinite(max_torque) and max_torque > 0):
            raise ValueError(f"max_torque must be a finite number > 0, got {max_torque!r}")
        limits = torch.zeros(2, dtype=torch.float64)
        limits[joint] = float(max_torque)
        return limits
    limits = _float64_vector(torque_limits)
    if limits.numel() != 2 or not bool(torch.isfinite(limits).all()) or bool((limits < 0).any()) or limits.max() <= 0:
        raise ValueError(f"torque_limits must be 2 finite numbers >= 0 (N m per joint, one > 0), got {torque_limits!r}")
    if max_torque is not None and not math.isclose(float(limits.max()), float(max_torque), rel_tol=1e-9):
        raise ValueError(f"max_torque={max_torque!r} disagrees with max(torque_limits)={float(limits.max())!r}")
    if action_dim == 1 and limits[1 - joint] != 0:
        raise ValueError(
            f"a one-output {robot} policy drives joint {joint + 1} only, but torque_limits={limits.tolist()} give "
            f"joint {2 - joint} a torque"
        )
    return limits


class ZeroController(nn.Module):
    """τ = 0 on both joints."""

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        return state.new_zeros(state.shape[0], 2)


class PolicyController(nn.Module):
    """The deterministic policy controller (module docstring) around a :class:`PolicyNetwork`.

    Args:
        network: the actor; its dtype (float32 for the released weights) sets the precision of the MLP (the
            observation is computed in the state's dtype and cast to it).
        robot: ``"acrobot"`` or ``"pendubot"``; which joint a one-output network drives.
        encoding: angle encoding of the observation (``"realaigym"``, ``"trig"`` or ``"trig_unwrapped"``).
        max_velocity: ``v_max`` of the velocity normalisation [rad/s].
        max_torque: a one-output network's torque at ``a = ±1`` [N m] (default 6; with ``torque_limits``, it
            must be their maximum).
        torque_limits: per-joint torque at ``a = ±1`` [N m], ``τ = torque_limits · a``; required for a two-output
            network; for a one-output network, 0 on the passive joint.
        obs_norm: ``None`` or ``{"mean", "var", "eps", "clip"[, "count"]}`` running-statistics normalisation.

    Attributes: ``torque_limits`` (float64 [2] buffer), ``max_torque`` (their maximum), ``action_dim`` (1 or 2).

    Example:
        >>> from areapo_torchrl.evaluation import load_controller
        >>> controller = load_controller("pretrained:pendubot", "pendubot")  # a PolicyController
        >>> controller.torque_limits  # one-output network: the shoulder only
        tensor([6., 0.], dtype=torch.float64)
    """

    def __init__(
        self,
        network: PolicyNetwork,
        robot: str,
        *,
        encoding: str = "realaigym",
        max_velocity: float = 30.0,
        max_torque: float | None = None,
        torque_limits: Sequence[float] | torch.Tensor | None = None,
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
        if not (isinstance(max_velocity, (int, float)) and math.isfinite(max_velocity) and max_velocity > 0):
            raise ValueError(f"max_velocity must be a finite number > 0, got {max_velocity!r}")
        limits = _torque_limits(robot, network.action_dim, max_torque, torque_limits)
        self.network = network.eval()
        self.robot = check_robot(robot)
        self.encoding = encoding
        self.max_velocity = float(max_velocity)
        self.action_dim = network.action_dim
        self.max_torque = float(limits.max())
        self.register_buffer("torque_limits", limits)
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
        return action.to(state.dtype) * self.torque_limits.to(state.dtype)  # [N, 1 or 2] · [2]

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
            torque_limits=bundle_torque_limits(bundle),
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
            torque_limits=self.torque_limits.tolist(),
            obs_norm=obs_norm,
        )

    @classmethod
    def from_released(cls, path: str | Path, robot: str) -> PolicyController:
        """From the authors' released weights in ``shared/reference/policies/*.npz`` format: v2 and v3 (one
        output, ``max_torque`` on the actuated joint) and the hardware-stage v3hw (two outputs, per-joint
        ``torque_limits``, std head ``actor.log_std``, ``max_velocity`` 20 / 25)."""
        check_robot(robot)
        arrays = _read_npz(path)
        required = ["actor.0.weight", "actor.mean.weight", "obs_norm.mean", "max_velocity", "actuated_joint"]
        missing = [k for k in required if k not in arrays]
        if missing:
            raise ValueError(
                f"{path} is no released AR-EAPO policy: it lacks {missing}; policy=<file> must be {POLICY_FILE_KINDS}"
            )
        joint = int(arrays["actuated_joint"])
        if joint != actuated_joint(robot):
            owner = next(r for r in AI_OLYMPICS_ROBOTS if actuated_joint(r) == joint)
            raise ValueError(f"{path} actuates joint {joint + 1} (a {owner} policy), not the {robot}'s")
        state_dict = {}
        for key, value in arrays.items():
            for prefix, target in _RELEASED_KEYS.items():
                if key.startswith(prefix):
                    state_dict[target + key[len(prefix) :]] = torch.from_numpy(value)
        hidden = [state_dict[f"trunk.{i}.weight"].shape[0] for i in (0, 2)]
        action_dim = state_dict["mean.weight"].shape[0]
        network = PolicyNetwork(state_dict["trunk.0.weight"].shape[1], action_dim, hidden, "relu")
        network.load_state_dict(state_dict)
        network.to(state_dict["trunk.0.weight"].dtype)
        obs_norm = {k: arrays[f"obs_norm.{k}"] for k in ("mean", "var", "eps", "clip")}
        torque_limits = arrays.get("torque_limits")
        return cls(
            network,
            robot,
            encoding="realaigym",
            max_velocity=float(arrays["max_velocity"]),
            max_torque=float(arrays["max_torque"]) if torque_limits is None else None,
            torque_limits=torque_limits,
            obs_norm=obs_norm,
        )


def _read_npz(path: str | Path) -> dict[str, np.ndarray]:
    """The arrays of an ``*.npz`` file (no pickles), or a ValueError naming the file and what is allowed."""
    try:
        data = np.load(path, allow_pickle=False)
        if not isinstance(data, np.lib.npyio.NpzFile):
            raise ValueError(f"it holds one {type(data).__name__}, not an archive of named arrays")
        with data:
            return {k: data[k] for k in data.files}
    except Exception as error:  # numpy raises ValueError, OSError, zipfile.BadZipFile, EOFError, ... here
        # numpy's own text for a pickle suggests loading it unsafely: say what it is instead
        reason = "it holds pickled data, which is never loaded" if "pickled" in str(error) else str(error)
        raise ValueError(
            f"cannot read {path} as a released policy ({reason}); policy=<file> must be {POLICY_FILE_KINDS}"
        ) from None


def available_pretrained() -> list[str]:
    """Robots with a policy shipped in ``areapo_torchrl/pretrained/<robot>.pt``."""
    return sorted(p.stem for p in PRETRAINED_DIR.glob("*.pt"))


def pretrained_path(spec: str) -> Path:
    """The file of ``"pretrained:<name>"``: ``areapo_torchrl/pretrained/<name>.pt``; a ValueError naming the shipped
    ones if there is none."""
    name = spec.split(":", 1)[1] if spec.startswith("pretrained:") else spec
    path = PRETRAINED_DIR / f"{name}.pt"
    if not path.is_file():
        available = [f"pretrained:{r}" for r in available_pretrained()]
        raise ValueError(
            f"no pretrained policy {spec!r} (looked for {path}); available: {available or 'none shipped yet'}"
        )
    return path


def _bundle_from_file(path: Path) -> Mapping[str, Any]:
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # torch raises several types for a file that is no torch checkpoint
        raise ValueError(
            f"cannot read {path} as a torch checkpoint ({error}); policy=<file> must be {POLICY_FILE_KINDS}"
        ) from None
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
    v2/v3 and the hardware-stage v3hw); a path to a checkpoint holding a policy bundle under key ``"policy"``; or a
    policy bundle dict. A file that is neither gives a ValueError naming it and the allowed kinds.

    Example:
        >>> import torch
        >>> from areapo_torchrl.evaluation import load_controller
        >>> controller = load_controller("pretrained:pendubot", "pendubot")  # or "zero", "lqr", a *.npz or a checkpoint
        >>> with torch.no_grad():
        ...     torque = controller(torch.zeros(3, 4, dtype=torch.float64))  # states [N, 4] → torques [N, 2]
        >>> torque.shape, bool((torque[:, 1] == 0).all())  # the elbow is passive
        (torch.Size([3, 2]), True)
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
        bundle = _bundle_from_file(pretrained_path(spec))
        return PolicyController.from_bundle(_check_bundle_robot(bundle, robot, spec))
    path = Path(spec).expanduser()
    if not path.is_file():
        raise ValueError(
            f"bad policy spec {spec!r}: not 'zero', 'lqr' or 'pretrained:<robot>', and no such file "
            "(a released *.npz policy or a checkpoint with a 'policy' bundle)"
        )
    if path.suffix == ".npz":
        return PolicyController.from_released(path, robot)
    return PolicyController.from_bundle(_check_bundle_robot(_bundle_from_file(path), robot, str(path)))
