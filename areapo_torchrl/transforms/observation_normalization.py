"""Running observation normalisation with cumulative statistics (SB3 ``VecNormalize``, ``RunningMeanStd``)."""

from __future__ import annotations

import math
from collections.abc import Mapping

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.data import Composite
from torchrl.envs import Transform

from areapo_torchrl.transforms._common import apply_to_rows, partial_reset_rows
from areapo_torchrl.transforms.functional import batch_moments, combine_moments, normalize_observation

__all__ = ["RunningObservationNorm"]


def _positive(name: str, value: float, *, allow_zero: bool = False) -> float:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or value < 0 or (value == 0 and not allow_zero):
        raise ValueError(f"{name} must be a finite number {'>=' if allow_zero else '>'} 0, got {value!r}")
    return float(value)


class RunningObservationNorm(Transform):
    """``o ← clip((o − μ)/sqrt(σ² + ε), ±clip)`` with the cumulative mean μ and population variance σ² of
    every observation the policy has seen (docs/algorithm.md#observation-normalisation; SB3 ``RunningMeanStd``:
    count starts at 1e-4, ε = 1e-8, clip = 10, float64 statistics, exact parallel update by
    :func:`~areapo_torchrl.transforms.functional.update_running_moments`).

    What updates the statistics (unless :attr:`frozen`): at a step, the new observations of the envs that are
    not done; at a reset, the reset observations of the envs being reset (all of them at a full reset). So
    each step of a batched env adds one observation per env — the one the policy acts on, as in SB3, where an
    episode's final observation is normalised but not counted. The final (pre-reset) observation at a done
    step is normalised with the statistics before that step's reset observations are added (SB3 adds the
    whole batch first; the accumulated moments are the same).

    Put it after every transform that sets ``done`` (truncations), since it reads ``done`` to skip the final
    observations, and after the observation encoders (it normalises ``key`` in place).

    State (``state_dict``): buffers ``mean`` [D], ``var`` [D], ``count``, ``eps``, ``clip`` (float64).
    :meth:`freeze` for evaluation, :meth:`export_statistics` / :meth:`load_statistics` for the policy bundle.

    Example:
        >>> from torchrl.envs import Compose, TransformedEnv
        >>> from areapo_torchrl.envs import DoublePendulumEnv
        >>> from areapo_torchrl.transforms import AngleEncoding, GaussianReset, VelocityNormalization
        >>> from areapo_torchrl.transforms import RunningObservationNorm
        >>> norm = RunningObservationNorm(dim=4)
        >>> base = DoublePendulumEnv("acrobot", batch_size=[8])
        >>> env = TransformedEnv(base, Compose(GaussianReset(seed=0), AngleEncoding(), VelocityNormalization(), norm))
        >>> rollout = env.rollout(10, break_when_any_done=False)
        >>> float(norm.count)  # 1e-4 + 8 reset observations + 8 × 10 step observations
        88.0001
        >>> sorted(norm.export_statistics())  # what a policy bundle stores
        ['clip', 'count', 'eps', 'mean', 'var']
        >>> norm.freeze()  # evaluation: the statistics stop moving
        RunningObservationNorm(dim=4, key='observation', count=88.0001, eps=1e-08, clip=10, frozen=True)
    """

    def __init__(
        self,
        dim: int,
        key: NestedKey = "observation",
        *,
        eps: float = 1e-8,
        clip: float = 10.0,
        count_init: float = 1e-4,
        frozen: bool = False,
        done_key: NestedKey = "done",
    ):
        if isinstance(dim, bool) or not isinstance(dim, int) or dim <= 0:
            raise ValueError(f"dim (the observation size) must be a positive int, got {dim!r}")
        super().__init__(in_keys=[key], out_keys=[key])
        self.done_key = done_key
        f64 = torch.float64
        self.register_buffer("mean", torch.zeros(dim, dtype=f64))
        self.register_buffer("var", torch.ones(dim, dtype=f64))
        self.register_buffer("count", torch.tensor(_positive("count_init", count_init), dtype=f64))
        self.register_buffer("eps", torch.tensor(_positive("eps", eps, allow_zero=True), dtype=f64))
        self.register_buffer("clip", torch.tensor(_positive("clip", clip), dtype=f64))
        self.frozen = bool(frozen)

    # -------------------------------------------------------------------------------------- API
    @property
    def dim(self) -> int:
        return self.mean.shape[0]

    def freeze(self) -> RunningObservationNorm:
        """Stop updating the statistics (evaluation); returns self."""
        self.frozen = True
        return self

    def unfreeze(self) -> RunningObservationNorm:
        """Resume updating the statistics (training); returns self."""
        self.frozen = False
        return self

    def normalize(self, obs: torch.Tensor) -> torch.Tensor:
        """The normalised observation (computed in float64, returned in ``obs``'s dtype); no update."""
        self._check_obs(obs)
        eps, clip = self._eps_clip()
        return normalize_observation(obs, self.mean, self.var, eps, clip).to(obs.dtype)

    def update(self, obs: torch.Tensor, mask: torch.Tensor | None = None) -> None:
        """Add the rows of ``obs`` [..., D] (where ``mask`` is True, if given) to the moments."""
        self._check_obs(obs)
        self._update_rows(obs, None if mask is None else mask.reshape(-1).nonzero().squeeze(1))

    def _update_rows(self, obs: torch.Tensor, rows: torch.Tensor | None) -> None:
        """Add the flat batch ``rows`` of ``obs`` (all when None) to the moments."""
        flat = obs.reshape(-1, self.dim)
        if rows is not None:
            if rows.numel() == 0:
                return
            if rows.numel() < flat.shape[0]:  # (all rows: the same data without the copy)
                flat = flat.index_select(0, rows)  # == flat[mask], ~2x faster than boolean indexing on CPU
        batch_mean, batch_var, n_b = batch_moments(flat, self.mean.dtype)
        if self.mean.device.type == "cpu" and not torch.compiler.is_compiling():
            # the D-vector update in numpy on the buffers' memory: the same IEEE maths as in torch, without a
            # torch dispatch (~5 us on this CPU) for each of its ~15 operations
            mean, var, count = self.mean.numpy(), self.var.numpy(), self.count.numpy()
            new = combine_moments(mean, var, count.item(), batch_mean.numpy(), batch_var.numpy(), n_b)
            mean[...], var[...], count[...] = new
            return
        new_mean, new_var, new_count = combine_moments(self.mean, self.var, self.count, batch_mean, batch_var, n_b)
        self.mean.copy_(new_mean)
        self.var.copy_(new_var)
        self.count.copy_(new_count)

    def export_statistics(self) -> dict[str, torch.Tensor | float]:
        """``{"mean", "var", "count", "eps", "clip"}``: the policy bundle's ``obs_norm`` (tensor copies)."""
        return {
            "mean": self.mean.detach().clone(),
            "var": self.var.detach().clone(),
            "count": float(self.count),
            "eps": float(self.eps),
            "clip": float(self.clip),
        }

    def load_statistics(self, stats: Mapping[str, object]) -> RunningObservationNorm:
        """Load ``mean``, ``var`` and optionally ``count``, ``eps``, ``clip`` (e.g. a bundle's ``obs_norm`` or
        the released npz's ``obs_norm.*`` arrays); returns self."""
        mean = torch.as_tensor(stats["mean"], dtype=torch.float64).reshape(-1)
        var = torch.as_tensor(stats["var"], dtype=torch.float64).reshape(-1)
        if mean.shape != (self.dim,) or var.shape != (self.dim,):
            raise ValueError(
                f"statistics need {self.dim} entries, got mean {tuple(mean.shape)}, var {tuple(var.shape)}"
            )
        if not (torch.isfinite(mean).all() and torch.isfinite(var).all() and (var >= 0).all()):
            raise ValueError("statistics must be finite with var >= 0")
        self.mean.copy_(mean)
        self.var.copy_(var)
        for name in ("count", "eps", "clip"):
            if name in stats and stats[name] is not None:
                value = float(torch.as_tensor(stats[name]))
                getattr(self, name).fill_(_positive(name, value, allow_zero=name == "eps"))
        return self

    def _eps_clip(self) -> tuple[float, float] | tuple[torch.Tensor, torch.Tensor]:
        """(ε, clip) as numbers on CPU (clamp with tensor bounds is ~4x slower there, and reading a CPU scalar
        costs nothing); as tensors elsewhere and under torch.compile (no host sync, no graph break). Same values."""
        if self.eps.device.type == "cpu" and not torch.compiler.is_compiling():
            return float(self.eps), float(self.clip)
        return self.eps, self.clip

    # -------------------------------------------------------------------------------- torchrl hooks
    def _check_obs(self, obs: torch.Tensor) -> None:
        if obs.ndim == 0 or obs.shape[-1] != self.dim:
            raise ValueError(f"{self.in_keys[0]!r} must have shape [..., {self.dim}], got {tuple(obs.shape)}")

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        key = self.in_keys[0]
        obs = next_tensordict.get(key)
        self._check_obs(obs)
        if not self.frozen:
            done = next_tensordict.get(self.done_key, None)
            self._update_rows(obs, None if done is None else done.reshape(-1).logical_not().nonzero().squeeze(1))
        next_tensordict.set(key, self.normalize(obs))
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        # a partial reset adds and normalises the reset rows only (torchrl keeps only those; see apply_to_rows)
        key = self.in_keys[0]
        obs = tensordict_reset.get(key)
        self._check_obs(obs)
        rows = partial_reset_rows(tensordict)
        if not self.frozen:
            self._update_rows(obs, rows)
        tensordict_reset.set(key, apply_to_rows(self.normalize, obs, rows))
        return tensordict_reset

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        """Normalise ``key`` of a tensordict outside an env (e.g. replayed data), without updating."""
        key = self.in_keys[0]
        return tensordict.set(key, self.normalize(tensordict.get(key)))

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        spec = observation_spec[self.in_keys[0]]
        if spec.shape[-1] != self.dim:
            raise ValueError(f"{self.in_keys[0]!r} has size {spec.shape[-1]} but the normaliser has dim={self.dim}")
        return observation_spec

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(dim={self.dim}, key={self.in_keys[0]!r}, count={float(self.count):.6g}, "
            f"eps={float(self.eps):g}, clip={float(self.clip):g}, frozen={self.frozen})"
        )
