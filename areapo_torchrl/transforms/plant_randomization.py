"""Domain randomisation of the plant: per-env parameters drawn at every reset, as factors on a nominal plant.

For each randomised field f with factor range [lo, hi] and each env (and each joint of a per-joint field),

    f_env = f_nominal · u,   u ~ U[lo, hi]

drawn at every reset of that env, and written to the base env's ``"plant_params"`` (a
:class:`~areapo_torchrl.envs.DoublePendulumEnv` made with ``per_env_params=True``), which steps every env with its
own parameters in one batched call (no loop over envs). Fields: masses ``m``, centre-of-mass distances ``r``, link
inertias ``I``, motor inertia ``Ir``, viscous damping ``b``, Coulomb friction ``cf`` and the torque gain
``torque_gain`` (nominal 1: the motors apply k·τ). Link lengths, gear ratio and gravity stay nominal.

A scale s ∈ [0, 1] (:meth:`PlantRandomization.set_scale`, e.g. from a schedule over training frames) shrinks every
range towards the nominal plant, ``u_s = 1 + s·(u − 1)``: s = 1 draws from the ranges as given, s = 0 gives the
nominal plant exactly. The uniform draws are the same whatever s, so a scale changes the plants, not the random
stream (docs/hardware_stage.md#randomisation-from-a-frame-on).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey
from torchrl.envs import Transform

from areapo_torchrl.envs.dynamics import PLANT_VECTOR_FIELDS, PlantParams
from areapo_torchrl.transforms._common import RandomTransformMixin, _is_number, partial_reset_rows

__all__ = [
    "RANDOMIZATION_PRESETS",
    "RANDOMIZED_FIELDS",
    "PlantRandomization",
    "check_randomization_ranges",
    "check_randomization_scale",
    "resolve_randomization",
]

#: field -> (its PLANT_VECTOR_FIELDS columns, whether its factor must be > 0 (else >= 0))
RANDOMIZED_FIELDS: dict[str, tuple[tuple[str, ...], bool]] = {
    "m": (("m1", "m2"), True),
    "r": (("r1", "r2"), True),
    "I": (("I1", "I2"), True),
    "Ir": (("Ir",), False),
    "b": (("b1", "b2"), False),
    "cf": (("cf1", "cf2"), False),
    "torque_gain": (("torque_gain",), True),
}

#: named factor ranges. ``robustness_2025``: each parameter ±20 %, Coulomb friction ×0.5–2, torque gain ±20 % (the
#: ranges of the robustness evaluation, ``docs/hardware_stage.md``)
RANDOMIZATION_PRESETS: dict[str, dict[str, tuple[float, float]]] = {
    "robustness_2025": {
        "m": (0.8, 1.2),
        "r": (0.8, 1.2),
        "I": (0.8, 1.2),
        "Ir": (0.8, 1.2),
        "b": (0.8, 1.2),
        "cf": (0.5, 2.0),
        "torque_gain": (0.8, 1.2),
    },
}

Range = Sequence[float] | None


def check_randomization_ranges(ranges: Mapping[str, Range], prefix: str = "") -> dict[str, tuple[float, float]]:
    """The non-null ranges of ``ranges`` as ``{field: (lo, hi)}``; raises ValueError naming the field and what is
    allowed: a known field, two finite numbers with lo <= hi, lo > 0 for m, r, I, torque_gain (a zero mass,
    length or inertia is no plant) and lo >= 0 for Ir, b, cf. ``prefix`` is put before the field names."""
    out: dict[str, tuple[float, float]] = {}
    for name, value in ranges.items():
        if name not in RANDOMIZED_FIELDS:
            raise ValueError(f"unknown randomised field {prefix}{name!r}; allowed: {list(RANDOMIZED_FIELDS)}")
        if value is None:
            continue
        positive = RANDOMIZED_FIELDS[name][1]
        allowed = f"a factor range [low, high] with {'0 < low' if positive else '0 <= low'} <= high (finite)"
        try:
            lo, hi = (float(v) if _is_number(v) else math.nan for v in value)
        except (TypeError, ValueError):
            raise ValueError(f"{prefix}{name}: must be {allowed}, got {value!r}") from None
        if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi or (lo <= 0 if positive else lo < 0):
            raise ValueError(f"{prefix}{name}: must be {allowed}, got {list(value)!r}")
        out[name] = (lo, hi)
    return out


def check_randomization_scale(scale: float, name: str = "scale") -> float:
    """``scale`` as a float; raises ValueError naming ``name`` unless it is a finite number in [0, 1]."""
    if not _is_number(scale) or not (math.isfinite(scale) and 0 <= scale <= 1):
        raise ValueError(
            f"{name}: must be a number in [0, 1] (the fraction of each factor range; 0 = nominal), got {scale!r}"
        )
    return float(scale)


def resolve_randomization(
    preset: str | None = None, ranges: Mapping[str, Range] | None = None, prefix: str = ""
) -> dict[str, tuple[float, float]]:
    """The factor ranges of ``preset`` (a :data:`RANDOMIZATION_PRESETS` name, or None for none) with the non-null
    ``ranges`` replacing its entries; checked by :func:`check_randomization_ranges`."""
    if preset is not None and preset not in RANDOMIZATION_PRESETS:
        raise ValueError(f"unknown {prefix}preset {preset!r}; allowed: {sorted(RANDOMIZATION_PRESETS)} or null")
    merged: dict[str, Range] = dict(RANDOMIZATION_PRESETS[preset]) if preset is not None else {}
    for name, value in (ranges or {}).items():
        if value is not None or name not in RANDOMIZED_FIELDS:
            merged[name] = value
    return check_randomization_ranges(merged, prefix)


class PlantRandomization(RandomTransformMixin, Transform):
    """At every reset, draws each env's plant as factors on ``nominal`` (module docstring) into ``"plant_params"``.

    Args:
        nominal: the plant the factors scale (the base env's ``plant``).
        ranges: ``{field: (low, high)}`` factor ranges for fields of :data:`RANDOMIZED_FIELDS` (entries may be
            None: nominal); see :func:`check_randomization_ranges` for what is allowed.
        params_key: the base env's per-env parameter entry.
        scale: s ∈ [0, 1], the fraction of each range drawn from (module docstring; :meth:`set_scale`).
        seed / generator: the transform's own random stream; without either it draws from its base env's
            ``generator`` (so ``env.set_seed`` reseeds it), else from torch's global RNG.

    The base env must be made with ``per_env_params=True``. A partial reset draws only for the rows flagged by
    ``"_reset"`` (torchrl keeps only those rows of the reset data; the others are placeholders), so every env keeps
    its plant for a whole episode.

    Example:
        >>> from areapo_torchrl.envs import PLANT_VECTOR_FIELDS, make_training_env
        >>> env = make_training_env("acrobot", 3, plant="design_C.1/model_1.0", passive_torque_limit=0.5,
        ...                         randomization="robustness_2025", seed=0)
        >>> randomization = env.transform[0]  # PlantRandomization, first in the training env's transforms
        >>> m1 = PLANT_VECTOR_FIELDS.index("m1")
        >>> m1_factor = lambda td: td.get("plant_params").select(-1, m1) / env.base_env.plant.m[0]
        >>> factors = m1_factor(env.reset())  # one per env, in [0.8, 1.2]
        >>> bool(((factors >= 0.8) & (factors <= 1.2)).all()), len(set(factors.tolist()))
        (True, 3)
        >>> randomization.set_scale(0.0)  # e.g. a schedule's value before its frame: the nominal plant
        >>> m1_factor(env.reset())
        tensor([1., 1., 1.])
    """

    def __init__(
        self,
        nominal: PlantParams,
        ranges: Mapping[str, Range],
        *,
        params_key: NestedKey = "plant_params",
        scale: float = 1.0,
        seed: int | None = None,
        generator: torch.Generator | None = None,
    ):
        if not isinstance(nominal, PlantParams):
            raise TypeError(f"nominal must be a PlantParams, got {type(nominal).__name__}")
        self.ranges = check_randomization_ranges(ranges)
        super().__init__(in_keys=[], out_keys=[])
        self.nominal, self.params_key = nominal, params_key
        low = torch.ones(len(PLANT_VECTOR_FIELDS), dtype=torch.float64)
        high = low.clone()
        for name, (lo, hi) in self.ranges.items():
            for column in RANDOMIZED_FIELDS[name][0]:
                j = PLANT_VECTOR_FIELDS.index(column)
                low[j], high[j] = lo, hi
        self.register_buffer("nominal_values", torch.tensor(nominal.as_batch_vector(), dtype=torch.float64))
        self.register_buffer("factor_low", low)
        self.register_buffer("factor_width", high - low)
        self.set_scale(scale)
        self.init_random_stream(seed, generator)

    def set_scale(self, scale: float) -> None:
        """Sets s ∈ [0, 1] (e.g. from a schedule, between batches): later resets draw ``u_s = 1 + s·(u − 1)``."""
        self.scale = check_randomization_scale(scale)

    def sample(self, shape: Sequence[int], device: torch.device) -> torch.Tensor:
        """Plant rows [*shape, 16] (float64): ``nominal · (low_s + width_s·u)``, u ~ U[0, 1) per entry, with
        ``low_s = 1 + s·(low − 1)`` and ``width_s = s·(high − low)`` (at s = 1 the ranges' own ``low`` and
        ``high − low``, bit for bit; at s = 0 exactly 1). The env stores the rows in its dtype."""
        u = torch.rand(
            (*shape, self.nominal_values.numel()),
            generator=self.random_generator(device),
            dtype=torch.float64,
            device=device,
        )
        low, width = self.factor_low.to(device), self.factor_width.to(device)
        if self.scale != 1:
            low, width = 1 + self.scale * (low - 1), self.scale * width
        return self.nominal_values.to(device) * (low + width * u)

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        params = tensordict_reset.get(self.params_key, None)
        if params is None:
            raise KeyError(
                f"{type(self).__name__} needs the base env's {self.params_key!r} entry: make the env with "
                "per_env_params=True"
            )
        rows = partial_reset_rows(tensordict)
        if rows is None:
            return tensordict_reset.set(self.params_key, self.sample(params.shape[:-1], params.device).to(params.dtype))
        drawn = params.reshape(-1, params.shape[-1]).clone()
        drawn[rows] = self.sample((rows.numel(),), params.device).to(params.dtype)
        return tensordict_reset.set(self.params_key, drawn.reshape(params.shape))

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        raise RuntimeError(f"{type(self).__name__} acts at env resets only; use it inside a TransformedEnv")

    def __repr__(self) -> str:
        return f"{type(self).__name__}(ranges={self.ranges}, scale={self.scale})"
