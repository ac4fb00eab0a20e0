"""The tuned subset of :class:`~fllwr_gym.params.ComplianceParams` and its map onto actions in [−1, 1]ⁿ.

:class:`ParameterSpace` is shared by the environment (``FLLWRLanding-v0``'s action) and by Optuna
sweeps (``bounds`` → ``trial.suggest_float(name, low, high, log=log)``, then ``from_values``). The
untuned fields stay at ``base`` (by default the calibrated :data:`~fllwr_gym.params.BASELINE_PARAMS`).

Bounds. Each tuned field's range is its ``ComplianceParams`` range (``low``/``high`` of its
provenance), or a narrower one given in ``ranges``. A range is log-scaled when its low end is > 0 and
it spans at least a decade (``high / low >= 10``). The stiffness and damping gains may be 0 in
``ComplianceParams`` but span decades, so their action range starts at the floors of
:class:`LogFloors` instead of 0.

Action map. Component ``i`` of an action ``a`` maps to the field's value ``v`` with ``a = −1`` → low,
``a = 0`` → the base value, ``a = +1`` → high, on each side linearly or, for log-scaled fields,
geometrically: ``v = b · (h / b)^a`` for ``a ≥ 0`` and ``v = b · (b / l)^a`` for ``a < 0`` (linear:
``v = b + a (h − b)`` and ``v = b + a (b − l)``). Centring the base on ``a = 0`` makes the base's action
exactly zero, a value float32 holds exactly, so the baseline round-trips bit for bit through the
float32 action space; any other value round-trips to within float32 resolution (a float32 action →
parameters → action returns the same float32 action). A policy whose mean action starts at 0 starts at
the calibrated baseline.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fllwr_gym.params import BASELINE_PARAMS, ComplianceParams
from fllwr_gym.provenance import check_type, param, param_info, validate

__all__ = ["DEFAULT_TUNED", "LOG_DECADE", "LogFloors", "ParameterSpace", "tunable_fields"]

DEFAULT_TUNED: tuple[str, ...] = (
    "k0",
    "b0",
    "k2",
    "b2",
    "b3",
    "transition1_duration",
    "transition2_duration",
    "transition3_start",
    "transition3_duration",
    "compression",
    "compression_duration",
)
"""The compliance set of 000 Sec. 4 that the user tunes (K0, B0, K2, B2, B3, the transition times, d and
its duration T). The PID gains, virtual spring and touchdown threshold stay at the base: they shape the
attitude loop and the touchdown detection rather than the legs' compliance."""

LOG_DECADE = 10.0
"""A range is log-scaled when it starts above 0 and high / low is at least this ratio [-]."""

_STIFFNESS_FIELDS = ("k0", "k2")
_DAMPING_FIELDS = ("b0", "b2", "b3")


@dataclass(frozen=True)
class LogFloors:
    """Low ends of the action ranges of the gains whose ``ComplianceParams`` range starts at 0."""

    stiffness: float = param(
        10.0,
        unit="N·m/rad",
        source="assumed (limp: a quarter of the 180 kg lunar weight, ≈ 73 N on a ≈ 0.5 m lever, would "
        "deflect such a joint by ≈ 3.7 rad; 2.7 decades below the 5000 N·m/rad top)",
        doc="lowest K0 / K2 of the action range (log-scaled)",
        positive=True,
    )
    damping: float = param(
        0.1,
        unit="N·m·s/rad",
        source="assumed (at the 5.24 rad/s IDU speed limit it gives 0.5 N·m, 0.26 % of the 200 N·m "
        "rating; 3.3 decades below the 200 N·m·s/rad top)",
        doc="lowest B0 / B2 / B3 of the action range (log-scaled)",
        positive=True,
    )

    def __post_init__(self) -> None:
        validate(self)


def tunable_fields() -> tuple[str, ...]:
    """The ``ComplianceParams`` fields with a bounded range, which ``ParameterSpace`` tunes without
    ``ranges`` (the names a ``--tune`` flag accepts), in field order."""
    names = []
    for f in dataclasses.fields(ComplianceParams):
        info = param_info(ComplianceParams, f.name)
        if info.low is not None and info.high is not None:
            names.append(f.name)
    return tuple(names)


def _field_range(name: str, floors: LogFloors) -> tuple[float, float]:
    info = param_info(ComplianceParams, name)
    if info.low is None or info.high is None:
        raise ValueError(
            f"ComplianceParams.{name} has no bounded range ({info.low}, {info.high}); give one in ranges"
        )
    low = float(info.low)
    if low == 0.0 and name in _STIFFNESS_FIELDS:
        low = floors.stiffness
    elif low == 0.0 and name in _DAMPING_FIELDS:
        low = floors.damping
    return low, float(info.high)


@dataclass(frozen=True)
class ParameterSpace:
    """Which ``ComplianceParams`` fields are tuned, their bounds, and the action map (module docstring).

    ``names``: the tuned fields, in action order. ``base``: the values of everything else, and the
    centre ``a = 0`` of each tuned field. ``ranges``: optional ``{name: (low, high)}`` narrowing a
    field's range (it must lie inside the ``ComplianceParams`` range). ``floors``: see
    :class:`LogFloors`. Raises ``ValueError`` naming an unknown or repeated name, a bad range, or a base
    value not strictly inside its range.
    """

    names: tuple[str, ...] = DEFAULT_TUNED
    base: ComplianceParams = BASELINE_PARAMS
    ranges: Any = ()  # Mapping[str, tuple[float, float]]; stored as a sorted tuple of (name, low, high)
    floors: LogFloors = field(default_factory=LogFloors)
    _low: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _high: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _log: tuple[bool, ...] = field(init=False, repr=False, compare=False)
    _centre: tuple[float, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if isinstance(self.names, str) or not all(isinstance(n, str) for n in self.names):
            raise ValueError(f"names must be a sequence of ComplianceParams field names, got {self.names!r}")
        names = tuple(self.names)
        if not names:
            raise ValueError("names must name at least one ComplianceParams field")
        known = {f.name for f in dataclasses.fields(ComplianceParams)}
        for name in names:
            if name not in known:
                raise ValueError(f"unknown ComplianceParams field {name!r}; known: {sorted(known)}")
        repeated = sorted({n for n in names if names.count(n) > 1})
        if repeated:
            raise ValueError(f"names repeats {repeated}")
        if not isinstance(self.base, ComplianceParams):
            raise ValueError(f"base must be a ComplianceParams, got {type(self.base).__name__}")
        if not isinstance(self.floors, LogFloors):
            raise ValueError(f"floors must be a LogFloors, got {type(self.floors).__name__}")
        overrides = self._ranges_mapping(self.ranges)
        for name in overrides:
            if name not in names:
                raise ValueError(f"ranges names {name!r}, which is not tuned (names: {names})")
        lows, highs, logs, centres = [], [], [], []
        for name in names:
            info = param_info(ComplianceParams, name)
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
                        f"ranges[{name!r}] = {(low, high)} leaves ComplianceParams.{name}'s admissible "
                        f"range [{info.low}, {info.high}] {info.unit}"
                    )
            else:
                low, high = _field_range(name, self.floors)
            centre = float(getattr(self.base, name))
            if not low < centre < high:
                raise ValueError(
                    f"base.{name} = {centre!r} must lie strictly inside the tuned range ({low}, {high}) "
                    f"{info.unit}: it is the action's centre a = 0"
                )
            lows.append(low)
            highs.append(high)
            logs.append(bool(low > 0.0 and high / low >= LOG_DECADE))
            centres.append(centre)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "ranges", tuple(sorted((n, lo, hi) for n, (lo, hi) in overrides.items())))
        object.__setattr__(self, "_low", tuple(lows))
        object.__setattr__(self, "_high", tuple(highs))
        object.__setattr__(self, "_log", tuple(logs))
        object.__setattr__(self, "_centre", tuple(centres))

    @staticmethod
    def _ranges_mapping(ranges: Any) -> dict[str, tuple[float, float]]:
        if isinstance(ranges, Mapping):
            items = [(name, *bounds) for name, bounds in ranges.items()]
        else:
            items = list(ranges)
        out: dict[str, tuple[float, float]] = {}
        for item in items:
            if len(item) != 3 or not isinstance(item[0], str):
                raise ValueError(f"ranges must map field names to (low, high), got {ranges!r}")
            name, low, high = item
            out[name] = (
                check_type(f"ranges[{name!r}]", float, low),
                check_type(f"ranges[{name!r}]", float, high),
            )
        return out

    def __len__(self) -> int:
        return len(self.names)

    def bounds(self, name: str) -> tuple[float, float, bool]:
        """``(low, high, log)`` of tuned field ``name`` (units of the ``ComplianceParams`` field)."""
        i = self._index(name)
        return self._low[i], self._high[i], self._log[i]

    def _index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise ValueError(
                f"{name!r} is not a tuned parameter of this space (names: {self.names})"
            ) from None

    def to_params(self, action: Any) -> ComplianceParams:
        """The ``ComplianceParams`` of an action in [−1, 1]ⁿ (order ``names``); the rest is ``base``.

        Raises ``TypeError`` for an action that is not real numbers (strings, bools, ``None``, complex),
        ``ValueError`` for a wrong shape, or naming the first component that is not finite or lies outside
        [−1, 1].
        """
        raw = np.asarray(action)
        if raw.dtype.kind not in "fiu":
            raise TypeError(
                f"action must be {len(self.names)} real numbers, got {action!r} (dtype {raw.dtype})"
            )
        a = raw.astype(np.float64)
        if a.shape != (len(self.names),):
            raise ValueError(f"action must have shape ({len(self.names)},), got {a.shape}")
        values: dict[str, float] = {}
        for i, name in enumerate(self.names):
            x = float(a[i])
            if not math.isfinite(x):
                raise ValueError(f"action[{i}] ({name}) must be finite, got {x!r}")
            if not -1.0 <= x <= 1.0:
                raise ValueError(f"action[{i}] ({name}) must lie in [-1, 1], got {x!r}")
            low, high, centre = self._low[i], self._high[i], self._centre[i]
            if self._log[i]:
                v = centre * (high / centre) ** x if x >= 0.0 else centre * (centre / low) ** x
            else:
                v = centre + x * (high - centre) if x >= 0.0 else centre + x * (centre - low)
            values[name] = min(max(v, low), high)  # pow/rounding may overshoot an end by an ulp
        return dataclasses.replace(self.base, **values)

    def to_action(self, params: ComplianceParams) -> NDArray[np.float32]:
        """The float32 action of ``params``' tuned fields, the inverse of :meth:`to_params`.

        Raises ``ValueError`` naming a field that lies outside its tuned range.
        """
        return self.unit_action(params).astype(np.float32)

    def unit_action(self, params: ComplianceParams) -> NDArray[np.float64]:
        """:meth:`to_action` in float64, before the float32 rounding of the action space."""
        if not isinstance(params, ComplianceParams):
            raise ValueError(f"params must be a ComplianceParams, got {type(params).__name__}")
        out = np.empty(len(self.names), dtype=np.float64)
        for i, name in enumerate(self.names):
            v = float(getattr(params, name))
            low, high, centre = self._low[i], self._high[i], self._centre[i]
            if not low <= v <= high:
                raise ValueError(
                    f"ComplianceParams.{name} = {v!r} lies outside the tuned range [{low}, {high}]"
                )
            if self._log[i]:
                x = math.log(v / centre) / math.log(high / centre if v >= centre else centre / low)
            else:
                x = (v - centre) / ((high - centre) if v >= centre else (centre - low))
            out[i] = min(max(x, -1.0), 1.0)
        return out

    def from_values(self, values: Mapping[str, float]) -> ComplianceParams:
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
        return dataclasses.replace(self.base, **replaced)

    def values(self, params: ComplianceParams) -> dict[str, float]:
        """The tuned fields of ``params``, ``{name: value}`` in ``names`` order."""
        if not isinstance(params, ComplianceParams):
            raise ValueError(f"params must be a ComplianceParams, got {type(params).__name__}")
        return {name: float(getattr(params, name)) for name in self.names}

    def table(self) -> str:
        """A Markdown table of the action components: index, field, low, base, high, unit, scale."""
        rows = [
            "| Num | Parameter | Min (a = −1) | Base (a = 0) | Max (a = +1) | Unit | Scale |",
            "|-----|-----------|--------------|--------------|--------------|------|-------|",
        ]
        for i, name in enumerate(self.names):
            info = param_info(ComplianceParams, name)
            rows.append(
                f"| {i} | `{name}`, {info.doc} | {self._low[i]:g} | {self._centre[i]:g} | {self._high[i]:g} "
                f"| {info.unit} | {'log' if self._log[i] else 'linear'} |"
            )
        return "\n".join(rows)
