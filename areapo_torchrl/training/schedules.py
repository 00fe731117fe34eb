"""Values that follow a schedule over the frames of a run: constant, linear, cosine or piecewise-constant steps.

A schedule is written in the config as a plain number (constant), a list of numbers (a constant vector, e.g. the
diagonal of Q), or a mapping with a ``kind``::

    {kind: constant, value: v}
    {kind: linear, start: a, end: b, begin: f0, until: f1}      # begin/until: frames, optional
    {kind: cosine, start: a, end: b, begin: f0, until: f1}
    {kind: steps, values: [v0, v1, v2], at: [f1, f2]}           # v0 before frame f1, v1 from f1, v2 from f2

With ``w = clip((f − f0) / (f1 − f0), 0, 1)`` at frame count ``f``:

- linear:  ``v(f) = a + (b − a)·w``
- cosine:  ``v(f) = b + (a − b)·½(1 + cos πw)`` (a at f0, b from f1 on; the half-cosine annealing of SGDR)
- steps:   ``v(f) = v_i`` with ``i`` the number of switch frames ``f_k ≤ f``

``begin`` / ``until`` default to the run's first and last frame (:func:`parse_schedule`'s ``begin``,
``until``). Values are floats or tuples of floats (element-wise: ``start``, ``end`` and every ``values`` entry
then have the same length), finite unless ``parse_schedule(infinite=True)``: then a constant or a step may be +∞
(a limit switched off until a frame, ``{kind: steps, values: [.inf, 11.0], at: [f1]}``), while a linear or cosine
schedule still needs finite ends. See ``docs/training.md``.

Everything here is pure: :func:`parse_schedule` checks a spec and returns a :class:`Schedule`, whose
``value(frames)`` (also ``schedule(frames)``) is a function of the frame count alone.
"""

from __future__ import annotations

import bisect
import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = [
    "SCHEDULE_KINDS",
    "Schedule",
    "ScheduleError",
    "Value",
    "checked_schedule",
    "parse_schedule",
]

SCHEDULE_KINDS = ("constant", "linear", "cosine", "steps")

Value = float | tuple[float, ...]

_KEYS = {
    "constant": ({"kind", "value"}, {"kind", "value"}),
    "linear": ({"kind", "start", "end"}, {"kind", "start", "end", "begin", "until"}),
    "cosine": ({"kind", "start", "end"}, {"kind", "start", "end", "begin", "until"}),
    "steps": ({"kind", "values", "at"}, {"kind", "values", "at"}),
}


_OR_INF = " or inf (off; .inf in YAML)"


class ScheduleError(ValueError):
    """A schedule spec that cannot be used; the message names the field and what it allows."""


@dataclass(frozen=True)
class Schedule:
    """A resolved schedule: ``kind`` and its values and frames (see the module docstring).

    ``start``/``end`` are the values at ``begin``/``until`` (a constant has ``start == end``); a ``steps``
    schedule holds ``values`` and the switch frames ``at`` (``len(at) == len(values) - 1``, increasing).
    """

    kind: str
    start: Value
    end: Value
    begin: int = 0
    until: int = 0
    values: tuple[Value, ...] = ()
    at: tuple[int, ...] = ()

    def value(self, frames: int) -> Value:
        """The value after ``frames`` frames of the run."""
        if self.kind == "constant":
            return self.start
        if self.kind == "steps":
            return self.values[bisect.bisect_right(self.at, frames)]
        w = min(max((frames - self.begin) / (self.until - self.begin), 0.0), 1.0)
        if self.kind == "cosine":
            w = 0.5 * (1.0 - math.cos(math.pi * w))  # 0 → 1 along a half cosine
        return _lerp(self.start, self.end, w)

    __call__ = value

    @property
    def is_constant(self) -> bool:
        """Whether the value never changes (a constant, or a schedule whose values are all equal)."""
        return len(set(self.extremes())) == 1

    def extremes(self) -> tuple[Value, ...]:
        """The values the schedule passes through at its ends and steps: every value it takes lies (element-wise)
        between their minimum and maximum."""
        return self.values if self.kind == "steps" else (self.start, self.end)

    def highest(self) -> Value:
        """The element-wise largest value the schedule takes."""
        return self._element_wise(max)

    def lowest(self) -> Value:
        """The element-wise smallest value the schedule takes."""
        return self._element_wise(min)

    def _element_wise(self, pick: Callable[[Sequence[float]], float]) -> Value:
        values = self.extremes()
        if isinstance(values[0], tuple):
            return tuple(pick(column) for column in zip(*values))
        return pick(values)

    def to_dict(self) -> dict[str, Any]:
        """A plain dict (lists, floats, ints: weights-only loadable) that :func:`parse_schedule` reads back."""
        if self.kind == "constant":
            return {"kind": "constant", "value": _plain(self.start)}
        if self.kind == "steps":
            return {"kind": "steps", "values": [_plain(v) for v in self.values], "at": list(self.at)}
        return {
            "kind": self.kind,
            "start": _plain(self.start),
            "end": _plain(self.end),
            "begin": self.begin,
            "until": self.until,
        }


def _lerp(a: Value, b: Value, w: float) -> Value:
    if isinstance(a, tuple):
        return tuple(x + (y - x) * w for x, y in zip(a, b))
    return a + (b - a) * w


def _plain(value: Value) -> float | list[float]:
    return list(value) if isinstance(value, tuple) else value


def _is_number(x: Any) -> bool:
    return not isinstance(x, bool) and isinstance(x, (int, float)) and math.isfinite(x)


def _is_frame(x: Any) -> bool:
    return not isinstance(x, bool) and isinstance(x, int) and x >= 0


def _as_value(name: str, x: Any, size: int | None, infinite: bool = False) -> Value:
    """A float (``size`` None; +∞ too if ``infinite``) or a tuple of ``size`` finite floats; raises ScheduleError
    naming ``name``."""
    if size is None:
        if infinite and not isinstance(x, bool) and isinstance(x, (int, float)) and x == math.inf:
            return math.inf
        if not _is_number(x):
            raise ScheduleError(f"{name}: must be a finite number{_OR_INF if infinite else ''}, got {x!r}")
        return float(x)
    if isinstance(x, (str, Mapping)) or not isinstance(x, Sequence) or len(x) != size:
        raise ScheduleError(f"{name}: must be a list of {size} finite numbers, got {x!r}")
    if not all(_is_number(v) for v in x):
        raise ScheduleError(f"{name}: must be a list of {size} finite numbers, got {list(x)!r}")
    return tuple(float(v) for v in x)


def parse_schedule(
    spec: Any,
    *,
    name: str,
    size: int | None = None,
    begin: int = 0,
    until: int | None = None,
    infinite: bool = False,
) -> Schedule:
    """The :class:`Schedule` of a config value ``spec`` (module docstring); ``name`` (the config field) starts
    every error message.

    Args:
        spec: a number, a list of ``size`` numbers, or a mapping with ``kind`` (plain containers; convert a
            ``DictConfig`` with ``OmegaConf.to_container`` first).
        size: None for a scalar value, else the length of a vector value.
        begin, until: the frames a linear/cosine schedule runs between when its spec leaves them out (the run's
            first frame and ``algo.total_frames``). ``until`` None makes them required.
        infinite: a scalar constant or step may also be +∞ (``.inf`` in YAML); a linear/cosine end may not.
    """
    if not isinstance(spec, Mapping):
        value = _as_value(name, spec, size, infinite)
        return Schedule("constant", value, value)
    kind = spec.get("kind")
    if kind not in SCHEDULE_KINDS:
        raise ScheduleError(f"{name}.kind: must be one of {list(SCHEDULE_KINDS)}, got {kind!r}")
    required, allowed = _KEYS[kind]
    missing = sorted(required - set(spec))
    unknown = sorted(set(spec) - allowed)
    if missing:
        raise ScheduleError(f"{name}: a {kind} schedule needs {missing}, got {dict(spec)!r}")
    if unknown:
        raise ScheduleError(f"{name}: a {kind} schedule takes only {sorted(allowed)}, got unknown keys {unknown}")
    if kind == "constant":
        value = _as_value(f"{name}.value", spec["value"], size, infinite)
        return Schedule("constant", value, value)
    if kind == "steps":
        values, at = spec["values"], spec["at"]
        if isinstance(values, (str, Mapping)) or not isinstance(values, Sequence) or len(values) < 1:
            raise ScheduleError(f"{name}.values: must be a non-empty list of values, got {values!r}")
        parsed = tuple(_as_value(f"{name}.values[{i}]", v, size, infinite) for i, v in enumerate(values))
        if isinstance(at, (str, Mapping)) or not isinstance(at, Sequence) or len(at) != len(parsed) - 1:
            raise ScheduleError(
                f"{name}.at: must be a list of {len(parsed) - 1} switch frames (one fewer than values), got {at!r}"
            )
        at = list(at)
        if not all(_is_frame(f) for f in at):
            raise ScheduleError(f"{name}.at: must be frame counts (integers >= 0), got {at!r}")
        if any(b <= a for a, b in itertools.pairwise(at)):
            raise ScheduleError(f"{name}.at: the switch frames must be strictly increasing, got {at!r}")
        return Schedule("steps", parsed[0], parsed[-1], values=parsed, at=tuple(at))
    start = _as_value(f"{name}.start", spec["start"], size)
    end = _as_value(f"{name}.end", spec["end"], size)
    first = spec.get("begin", begin)
    last = spec.get("until", until)
    if not _is_frame(first):
        raise ScheduleError(f"{name}.begin: must be a frame count (an integer >= 0), got {first!r}")
    if last is None:
        raise ScheduleError(f"{name}.until: must be given (the frame count where the {kind} schedule ends)")
    if not _is_frame(last) or last <= first:
        raise ScheduleError(f"{name}.until: must be a frame count > begin = {first}, got {last!r}")
    return Schedule(kind, start, end, begin=int(first), until=int(last))


def checked_schedule(
    spec: Any,
    *,
    name: str,
    size: int | None = None,
    ok: Callable[[float], bool],
    allowed: str,
    until: int | None = None,
    infinite: bool = False,
) -> tuple[Schedule | None, list[str]]:
    """The parsed schedule of ``spec`` (None when it has problems) and its config-validation lines (``name:
    problem, got value``): the spec's own problems, else each of its start/end/step values that fails ``ok``
    (``allowed`` says what that is). A linear or cosine schedule is monotone between its ends, so checking those
    suffices."""
    try:
        schedule = parse_schedule(spec, name=name, size=size, until=until, infinite=infinite)
    except ScheduleError as error:
        return None, [str(error)]
    problems = []
    for label, value in _labelled_extremes(schedule, name, spec):
        entries = value if isinstance(value, tuple) else (value,)
        if not all(ok(x) for x in entries):
            problems.append(f"{label}: must be {allowed}, got {_plain(value)!r}")
    return (None if problems else schedule), problems


def _labelled_extremes(schedule: Schedule, name: str, spec: Any) -> list[tuple[str, Value]]:
    if not isinstance(spec, Mapping):
        return [(name, schedule.start)]
    if schedule.kind == "constant":
        return [(f"{name}.value", schedule.start)]
    if schedule.kind == "steps":
        return [(f"{name}.values[{i}]", v) for i, v in enumerate(schedule.values)]
    return [(f"{name}.start", schedule.start), (f"{name}.end", schedule.end)]
