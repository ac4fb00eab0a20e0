"""The one parameter box: the tuned fields of a parameter set and their map onto actions in [−1, 1]ⁿ.

:class:`ParameterSpace` is the parameter space of every landing system: ``FLLWRLanding-v0``'s action over
``ComplianceParams`` (:func:`fllwr_gym.fllwr.spaces.compliance_space`: ``DEFAULT_TUNED`` around the
calibrated ``BASELINE_PARAMS``, the gains' ``LogFloors``) and the impedance envs' over
``ImpedanceParams`` (:func:`fllwr_gym.impedance_leg.spaces.impedance_space`), and Optuna sweeps of
both (``bounds`` → ``trial.suggest_float(name, low, high, log=log)``, then ``from_values``). What differs
between the systems is data given to the one class: the parameter type (that of ``base``), the tuned
names, ``ranges``, ``floors``, ``log``, ``centre`` and ``tolerance``. The untuned fields stay at ``base``.

Bounds. Each tuned field's range is its ``param(low=..., high=...)`` declaration in the parameter
dataclass, or one given in ``ranges`` (which must lie inside the declared admissible range; the
impedance lander's come from its ``ImpedanceBounds``). A declared range that starts at 0 starts at the
field's entry of ``floors`` instead (the FLLWR's stiffness and damping gains, ``LogFloors``: they
may be 0 but span decades). A range is log-scaled when its low end is > 0 and it spans at least a decade
(``high / low >= 10``), unless ``log`` says otherwise (``True``: every field, as the impedance lander's).

Action map, ``centre="base"`` (the FLLWR's). Component ``i`` of an action ``a`` maps to the field's value
``v`` with ``a = −1`` → low, ``a = 0`` → the base value, ``a = +1`` → high, on each side linearly or, for
log-scaled fields, geometrically: ``v = b · (h / b)^a`` for ``a ≥ 0`` and ``v = b · (b / l)^a`` for
``a < 0`` (linear: ``v = b + a (h − b)`` and ``v = b + a (b − l)``). Centring the base on ``a = 0``
makes the base's action exactly zero, a value float32 holds exactly, so the baseline round-trips bit for
bit through the float32 action space; any other value round-trips to within float32 resolution (a
float32 action → parameters → action returns the same float32 action). A policy whose mean action
starts at 0 starts at the calibrated baseline.

Action map, ``centre="range"`` (the impedance lander's). ``a = −1`` → low and ``a = +1`` → high whatever
the base: ``v = l · (h / l)^((a + 1) / 2)`` (linear: ``v = l + (h − l)(a + 1) / 2``), so ``a = 0`` is
the range's geometric (arithmetic) middle; the base need only lie within the range.

Either way a value is clipped to its range (pow may overshoot an end by an ulp), and an action may leave
[−1, 1] by ``tolerance`` (float32 rounding of a computed action; clipped) before it is refused.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Generic, Literal, Protocol, TypeVar, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from fllwr_gym.provenance import ParamInfo, check_type

__all__ = ["CENTRES", "LOG_DECADE", "FieldFloors", "ParameterSpace", "tunable_fields"]

P = TypeVar("P")
"""A parameter set (``ComplianceParams``, ``ImpedanceParams``)."""

LOG_DECADE = 10.0
"""A range is log-scaled when it starts above 0 and high / low is at least this ratio [-]."""

CENTRES = ("base", "range")
"""What ``a = 0`` maps to (:class:`ParameterSpace`'s ``centre``): the base value, or the range's middle."""


@runtime_checkable
class FieldFloors(Protocol):
    """Floors kept as one declared object (the FLLWR's ``LogFloors``): ``{field: low}`` by ``by_field``."""

    def by_field(self) -> dict[str, float]: ...


def tunable_fields(cls: type) -> tuple[str, ...]:
    """The fields of the parameter dataclass ``cls`` with a bounded ``param`` range, which
    :class:`ParameterSpace` tunes without ``ranges`` (for ``ComplianceParams``, the names a ``--tune``
    flag accepts), in field order."""
    names = []
    for f in dataclasses.fields(cls):
        info = f.metadata.get("info")
        if info is not None and info.low is not None and info.high is not None:
            names.append(f.name)
    return tuple(names)


def _info(cls: type, name: str) -> ParamInfo:
    """The ``param`` declaration of field ``name`` of ``cls`` (``ValueError`` where it has none)."""
    info = next((f.metadata.get("info") for f in dataclasses.fields(cls) if f.name == name), None)
    if not isinstance(info, ParamInfo):
        raise ValueError(f"{cls.__name__}.{name} has no param(...) declaration (unit, source, range)")
    return info


def _pairs(what: str, value: Any, arity: int) -> dict[str, tuple[Any, ...]]:
    """``{name: (x, ...)}`` of a mapping or of the sorted ``(name, x, ...)`` tuples it is stored as."""
    shape = "(low, high)" if arity == 2 else "a value"
    if isinstance(value, Mapping):
        items = []
        for name, v in value.items():
            spread = arity > 1 and isinstance(v, tuple | list | np.ndarray)
            items.append((name, *v) if spread else (name, v))
    elif isinstance(value, tuple | list):
        items = list(value)
    else:
        raise ValueError(f"{what} must map field names to {shape}, got {value!r}")
    out: dict[str, tuple[Any, ...]] = {}
    for item in items:
        if not isinstance(item, tuple | list) or len(item) != arity + 1 or not isinstance(item[0], str):
            raise ValueError(f"{what} must map field names to {shape}, got {value!r}")
        out[item[0]] = tuple(item[1:])
    return out


@dataclass(frozen=True)
class ParameterSpace(Generic[P]):
    """Which fields of a parameter set are tuned, their bounds, and the action map (module docstring).

    ``names``: the tuned fields, in action order. ``base``: a parameter dataclass instance (its type is
    the space's: ``ComplianceParams``, ``ImpedanceParams``, ...) holding the values of everything else,
    and, with ``centre="base"``, the centre ``a = 0`` of each tuned field. ``ranges``: optional ``{name:
    (low, high)}`` replacing a field's declared range (it must lie inside it). ``floors``: ``{name:
    low}`` or a :class:`FieldFloors` (the FLLWR's ``LogFloors``), the low end of a tuned field whose
    declared range starts at 0 (entries for fields that are not tuned are ignored). ``log``: ``None``
    (each field log-scaled where its range starts above 0 and spans a decade), ``True`` / ``False``
    (every field) or ``{name: bool}`` (those fields; the others by the decade rule). ``centre``: one
    of :data:`CENTRES`. ``tolerance``: how far an action may leave [−1, 1] (then clipped) before
    ``to_params`` refuses it.

    The FLLWR's space is :func:`fllwr_gym.fllwr.spaces.compliance_space`. Raises ``ValueError`` naming
    an unknown or repeated name, a bad range, or a base value not inside its range (strictly, with
    ``centre="base"``).
    """

    names: tuple[str, ...]
    base: P
    ranges: Any = ()  # Mapping[str, tuple[float, float]]; stored as a sorted tuple of (name, low, high)
    floors: Any = ()  # FieldFloors | Mapping[str, float]; a mapping: stored as a sorted tuple of (name, low)
    log: Any = None  # None | bool | Mapping[str, bool]; a mapping is stored as a sorted tuple of (name, log)
    centre: Literal["base", "range"] = "base"
    tolerance: float = 0.0
    _low: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _high: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _log: tuple[bool, ...] = field(init=False, repr=False, compare=False)
    _centre: tuple[float, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        base = self.base
        if not dataclasses.is_dataclass(base) or isinstance(base, type):
            raise ValueError(
                "base must be a parameter dataclass instance (ComplianceParams, ImpedanceParams, ...), "
                f"got {type(base).__name__}"
            )
        cls = type(base).__name__
        if isinstance(self.names, str) or not all(isinstance(n, str) for n in self.names):
            raise ValueError(f"names must be a sequence of {cls} field names, got {self.names!r}")
        names = tuple(self.names)
        if not names:
            raise ValueError(f"names must name at least one {cls} field")
        known = {f.name for f in dataclasses.fields(base)}
        for name in names:
            if name not in known:
                raise ValueError(f"unknown {cls} field {name!r} in the tuned names; known: {sorted(known)}")
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            raise ValueError(f"names repeats {repeated}")
        if self.centre not in CENTRES:
            raise ValueError(f"centre must be one of {CENTRES}, got {self.centre!r}")
        tolerance = check_type("tolerance", float, self.tolerance)
        if not (math.isfinite(tolerance) and tolerance >= 0.0):
            raise ValueError(f"tolerance must be a finite number >= 0, got {self.tolerance!r}")
        overrides = self._ranges_mapping(self.ranges)
        floors = self._floors_mapping(self.floors)
        logs_given = self._log_mapping(self.log, names)
        for what, given in (("ranges", overrides), ("log", logs_given or {})):
            for name in given:
                if name not in names:
                    raise ValueError(f"{what} names {name!r}, which is not tuned (names: {names})")
        lows, highs, logs, centres = [], [], [], []
        for name in names:
            info = _info(type(base), name)
            if name in overrides:
                low, high = overrides[name]
                if not (math.isfinite(low) and math.isfinite(high) and low < high):
                    raise ValueError(
                        f"ranges[{name!r}] must be finite (low, high) with low < high, got {(low, high)}"
                    )
                admissible_low = -math.inf if info.low is None else info.low
                admissible_high = math.inf if info.high is None else info.high
                if low < admissible_low or high > admissible_high or (low == 0.0 and not info.low_inclusive):
                    raise ValueError(
                        f"ranges[{name!r}] = {(low, high)} leaves {cls}.{name}'s admissible "
                        f"range [{info.low}, {info.high}] {info.unit}"
                    )
            else:
                if info.low is None or info.high is None:
                    raise ValueError(
                        f"{cls}.{name} has no bounded range ({info.low}, {info.high}); give one in ranges"
                    )
                low, high = float(info.low), float(info.high)
                if low == 0.0 and name in floors:
                    low = floors[name]
            if logs_given is not None and name in logs_given:
                log = logs_given[name]
                if log and not low > 0.0:
                    raise ValueError(f"{name} cannot be log-scaled: its range ({low}, {high}) reaches 0")
            else:
                log = bool(low > 0.0 and high / low >= LOG_DECADE)
            value = float(getattr(base, name))
            if self.centre == "base":
                if not low < value < high:
                    raise ValueError(
                        f"base.{name} = {value!r} must lie strictly inside the tuned range ({low}, {high}) "
                        f"{info.unit}: it is the action's centre a = 0"
                    )
                centre = value
            else:
                if not low <= value <= high:
                    raise ValueError(
                        f"base.{name} = {value!r} lies outside the tuned range [{low}, {high}] {info.unit}"
                    )
                centre = low * (high / low) ** 0.5 if log else low + 0.5 * (high - low)
            lows.append(low)
            highs.append(high)
            logs.append(log)
            centres.append(centre)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "ranges", tuple(sorted((n, lo, hi) for n, (lo, hi) in overrides.items())))
        if not isinstance(self.floors, FieldFloors):
            object.__setattr__(self, "floors", tuple(sorted(floors.items())))
        if logs_given is not None and not isinstance(self.log, bool):
            object.__setattr__(self, "log", tuple(sorted(logs_given.items())))
        object.__setattr__(self, "tolerance", tolerance)
        object.__setattr__(self, "_low", tuple(lows))
        object.__setattr__(self, "_high", tuple(highs))
        object.__setattr__(self, "_log", tuple(logs))
        object.__setattr__(self, "_centre", tuple(centres))

    @staticmethod
    def _ranges_mapping(ranges: Any) -> dict[str, tuple[float, float]]:
        out = {}
        for name, (low, high) in _pairs("ranges", ranges, 2).items():
            out[name] = (
                check_type(f"ranges[{name!r}]", float, low),
                check_type(f"ranges[{name!r}]", float, high),
            )
        return out

    @staticmethod
    def _floors_mapping(floors: Any) -> dict[str, float]:
        if isinstance(floors, FieldFloors):
            return floors.by_field()
        if not isinstance(floors, Mapping | tuple):
            raise ValueError(f"floors must be a FieldFloors or map field names to lows, got {floors!r}")
        out = {}
        for name, (low,) in _pairs("floors", floors, 1).items():
            low = check_type(f"floors[{name!r}]", float, low)
            if not (math.isfinite(low) and low > 0.0):
                raise ValueError(f"floors[{name!r}] must be a finite number > 0, got {low!r}")
            out[name] = low
        return out

    @staticmethod
    def _log_mapping(log: Any, names: tuple[str, ...]) -> dict[str, bool] | None:
        if log is None:
            return None
        if isinstance(log, bool):
            return dict.fromkeys(names, log)
        return {name: check_type(f"log[{name!r}]", bool, v) for name, (v,) in _pairs("log", log, 1).items()}

    def __len__(self) -> int:
        return len(self.names)

    def bounds(self, name: str) -> tuple[float, float, bool]:
        """``(low, high, log)`` of tuned field ``name`` (units of the parameter field)."""
        i = self._index(name)
        return self._low[i], self._high[i], self._log[i]

    def _index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise ValueError(
                f"{name!r} is not a tuned parameter of this space (names: {self.names})"
            ) from None

    def _check_params(self, params: Any) -> None:
        if not isinstance(params, type(self.base)):
            raise ValueError(f"params must be a {type(self.base).__name__}, got {type(params).__name__}")

    def to_params(self, action: Any) -> P:
        """The parameter set of an action in [−1, 1]ⁿ (order ``names``); the rest is ``base``.

        Raises ``TypeError`` for an action that is not real numbers (strings, bools, ``None``, complex),
        ``ValueError`` for a wrong shape, or naming the first component that is not finite or lies outside
        [−1, 1] (by more than ``tolerance``).
        """
        raw = np.asarray(action)
        if raw.dtype.kind not in "fiu":
            raise TypeError(
                f"action must be {len(self.names)} real numbers, got {action!r} (dtype {raw.dtype})"
            )
        a = raw.astype(np.float64)
        if a.shape != (len(self.names),):
            raise ValueError(f"action must have shape ({len(self.names)},), got {a.shape}")
        lowest, highest = -1.0 - self.tolerance, 1.0 + self.tolerance
        by_range = self.centre == "range"
        values: dict[str, float] = {}
        for i, name in enumerate(self.names):
            x = float(a[i])
            if not math.isfinite(x):
                raise ValueError(f"action[{i}] ({name}) must be finite, got {x!r}")
            if not lowest <= x <= highest:
                raise ValueError(f"action[{i}] ({name}) must lie in [-1, 1], got {x!r}")
            x = min(max(x, -1.0), 1.0)
            low, high, centre = self._low[i], self._high[i], self._centre[i]
            if by_range:
                t = 0.5 * (x + 1.0)
                v = low * (high / low) ** t if self._log[i] else low + (high - low) * t
            elif self._log[i]:
                v = centre * (high / centre) ** x if x >= 0.0 else centre * (centre / low) ** x
            else:
                v = centre + x * (high - centre) if x >= 0.0 else centre + x * (centre - low)
            values[name] = min(max(v, low), high)  # pow/rounding may overshoot an end by an ulp
        return dataclasses.replace(self.base, **values)  # type: ignore[type-var]

    def to_action(self, params: P) -> NDArray[np.float32]:
        """The float32 action of ``params``' tuned fields, the inverse of :meth:`to_params`.

        Raises ``ValueError`` naming a field that lies outside its tuned range.
        """
        return self.unit_action(params).astype(np.float32)

    def unit_action(self, params: P) -> NDArray[np.float64]:
        """:meth:`to_action` in float64, before the float32 rounding of the action space."""
        self._check_params(params)
        cls = type(self.base).__name__
        by_range = self.centre == "range"
        out = np.empty(len(self.names), dtype=np.float64)
        for i, name in enumerate(self.names):
            v = float(getattr(params, name))
            low, high, centre = self._low[i], self._high[i], self._centre[i]
            if not low <= v <= high:
                raise ValueError(f"{cls}.{name} = {v!r} lies outside the tuned range [{low}, {high}]")
            if by_range:
                x = (
                    2.0 * math.log(v / low) / math.log(high / low) - 1.0
                    if self._log[i]
                    else 2.0 * (v - low) / (high - low) - 1.0
                )
            elif self._log[i]:
                x = math.log(v / centre) / math.log(high / centre if v >= centre else centre / low)
            else:
                x = (v - centre) / ((high - centre) if v >= centre else (centre - low))
            out[i] = min(max(x, -1.0), 1.0)
        return out

    def from_values(self, values: Mapping[str, float]) -> P:
        """``base`` with the given tuned fields replaced (e.g. an Optuna trial's ``params``).

        Raises ``ValueError`` naming a field that is not tuned, not finite, or outside its range.
        """
        if not isinstance(values, Mapping):
            raise ValueError(f"values must be a mapping of field names to numbers, got {values!r}")
        replaced: dict[str, float] = {}
        for name, value in values.items():
            i = self._index(name)
            try:
                v = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"{name} must be a number, got {value!r}") from None
            if not math.isfinite(v):
                raise ValueError(f"{name} must be finite, got {value!r}")
            if not self._low[i] <= v <= self._high[i]:
                raise ValueError(
                    f"{name} = {v!r} lies outside the tuned range [{self._low[i]}, {self._high[i]}]"
                )
            replaced[name] = v
        return dataclasses.replace(self.base, **replaced)  # type: ignore[type-var]

    def values(self, params: P) -> dict[str, float]:
        """The tuned fields of ``params``, ``{name: value}`` in ``names`` order."""
        self._check_params(params)
        return {name: float(getattr(params, name)) for name in self.names}

    def table(self) -> str:
        """A Markdown table of the action components: index, field, low, value at a = 0, high, unit,
        scale."""
        centre = "Base (a = 0)" if self.centre == "base" else "Centre (a = 0)"
        rows = [
            f"| Num | Parameter | Min (a = −1) | {centre} | Max (a = +1) | Unit | Scale |",
            f"|-----|-----------|--------------|-{'-' * len(centre)}-|--------------|------|-------|",
        ]
        for i, name in enumerate(self.names):
            info = _info(type(self.base), name)
            rows.append(
                f"| {i} | `{name}`, {info.doc} | {self._low[i]:g} | {self._centre[i]:g} | {self._high[i]:g} "
                f"| {info.unit} | {'log' if self._log[i] else 'linear'} |"
            )
        return "\n".join(rows)
