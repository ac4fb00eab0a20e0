"""The impedance lander's two spaces: its parameters on a log-scaled box (:class:`ImpedanceSpace`,
ranges from the ``ImpedanceBounds`` declarations) and its conditions drawn and observed within
``ConditionBounds`` (:func:`condition_space`: velocity linear, the others log-scaled)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fllwr_gym.impedance_leg.params import (
    CASE_A,
    ConditionBounds,
    ImpedanceBounds,
    ImpedanceConditions,
    ImpedanceParams,
)
from fllwr_gym.landing_system import ConditionRange, ConditionSpace

__all__ = [
    "GROUND_FIELDS",
    "OBSERVATION_NAMES",
    "PARAM_NAMES",
    "ImpedanceSpace",
    "action_to_params",
    "condition_space",
    "condition_values",
    "conditions_to_observation",
    "params_to_action",
    "replace_conditions",
    "unnest_ground",
]

PARAM_NAMES = ("m_fx", "m_fy", "b_fx", "b_fy", "k_fx", "k_fy")
"""Order of the action's components."""
OBSERVATION_NAMES = ("velocity", "gravity", "ground_stiffness", "ground_damping")
"""Order of the observation's components."""
_BOUND_OF_PARAM = {"m": "mass", "b": "damping", "k": "stiffness"}
_LOG_CONDITIONS = (False, True, True, True)
_ACTION_TOLERANCE = 1.0e-6
"""Actions may leave [−1, 1] by this much (float32 rounding) and are then clipped; beyond, ValueError."""


@dataclass(frozen=True)
class ImpedanceSpace:
    """The tuned impedance parameters, log-scaled within ``bounds`` (``ImpedanceBounds``), the rest at
    ``base``: ``a ∈ [−1, 1] ↦ low · (high / low)^((a + 1) / 2)``."""

    names: tuple[str, ...]
    base: ImpedanceParams = CASE_A
    bounds_: ImpedanceBounds = field(default_factory=ImpedanceBounds)

    def __post_init__(self) -> None:
        object.__setattr__(self, "names", tuple(self.names))
        unknown = [n for n in self.names if n not in PARAM_NAMES]
        if unknown or not self.names or len(set(self.names)) != len(self.names):
            raise ValueError(
                f"tuned impedance parameters must be distinct names of {PARAM_NAMES}, got {self.names}"
            )
        if not isinstance(self.base, ImpedanceParams):
            raise ValueError(f"base must be an ImpedanceParams, got {type(self.base).__name__}")
        if not isinstance(self.bounds_, ImpedanceBounds):
            raise ValueError(f"action_bounds must be an ImpedanceBounds, got {self.bounds_!r}")
        self.to_action(self.base)  # raises if the base leaves the action range

    def __len__(self) -> int:
        return len(self.names)

    def bounds(self, name: str) -> tuple[float, float, bool]:
        low, high = getattr(self.bounds_, _BOUND_OF_PARAM[name[0]])
        return float(low), float(high), True

    def to_params(self, action: Any) -> ImpedanceParams:
        """The parameters of an action in [−1, 1]ⁿ (order :attr:`names`; ``ValueError`` otherwise)."""
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (len(self.names),):
            raise ValueError(f"action must have shape ({len(self.names)},), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite, got {action!r}")
        if np.any(np.abs(a) > 1.0 + _ACTION_TOLERANCE):
            raise ValueError(f"action must lie in [-1, 1], got {action!r}")
        a = np.clip(a, -1.0, 1.0)
        values = {}
        for name, x in zip(self.names, a, strict=True):
            low, high, _ = self.bounds(name)
            values[name] = float(low * (high / low) ** (0.5 * (x + 1.0)))
        return dataclasses.replace(self.base, **values)

    def to_action(self, params: ImpedanceParams) -> NDArray[np.float32]:
        """The action of ``params``, the inverse of :meth:`to_params`; ``ValueError`` outside the bounds."""
        if not isinstance(params, ImpedanceParams):
            raise ValueError(f"params must be an ImpedanceParams, got {params!r}")
        action = np.empty(len(self.names), dtype=np.float32)
        for i, name in enumerate(self.names):
            low, high, _ = self.bounds(name)
            value = getattr(params, name)
            if not low <= value <= high:
                raise ValueError(
                    f"ImpedanceParams.{name} = {value!r} lies outside the action range [{low}, {high}]"
                )
            action[i] = 2.0 * math.log(value / low) / math.log(high / low) - 1.0
        return action

    def from_values(self, values: Mapping[str, float]) -> ImpedanceParams:
        replaced: dict[str, float] = {}
        for name, value in values.items():
            if name not in self.names:
                raise ValueError(f"{name!r} is not a tuned parameter ({self.names})")
            v = float(value)
            low, high, _ = self.bounds(name)
            if not (math.isfinite(v) and low <= v <= high):
                raise ValueError(f"{name} = {v!r} lies outside the tuned range [{low}, {high}]")
            replaced[name] = v
        return dataclasses.replace(self.base, **replaced)

    def values(self, params: ImpedanceParams) -> dict[str, float]:
        if not isinstance(params, ImpedanceParams):
            raise ValueError(f"params must be an ImpedanceParams, got {type(params).__name__}")
        return {name: float(getattr(params, name)) for name in self.names}


def action_to_params(action: Any, bounds: ImpedanceBounds | None = None) -> ImpedanceParams:
    """The impedance parameters of an action in [−1, 1]⁶ (order :data:`PARAM_NAMES`, log-scaled)."""
    return ImpedanceSpace(PARAM_NAMES, CASE_A, bounds or ImpedanceBounds()).to_params(action)


def params_to_action(params: ImpedanceParams, bounds: ImpedanceBounds | None = None) -> NDArray[np.float32]:
    """The action of ``params``, the inverse of :func:`action_to_params`; ``ValueError`` outside bounds."""
    return ImpedanceSpace(PARAM_NAMES, CASE_A, bounds or ImpedanceBounds()).to_action(params)


def condition_values(conditions: ImpedanceConditions) -> dict[str, float]:
    return {name: float(getattr(conditions, name)) for name in OBSERVATION_NAMES}


GROUND_FIELDS = {"stiffness": "ground_stiffness", "damping": "ground_damping", "friction": "friction"}


def unnest_ground(values: Mapping[str, Any]) -> dict[str, Any]:
    """``values`` with a nested ``ground`` dict (``{"stiffness", "damping", "friction"}``: how files and
    studies held the ground before it became the flat ``ground_*`` fields) spread into those fields."""
    values = dict(values)
    ground = values.pop("ground", None)
    if ground is not None:
        if not isinstance(ground, Mapping) or set(ground) - set(GROUND_FIELDS):
            raise ValueError(f"ground must be an object of {sorted(GROUND_FIELDS)}, got {ground!r}")
        values = {**{GROUND_FIELDS[k]: v for k, v in ground.items()}, **values}
    return values


def replace_conditions(base: ImpedanceConditions, values: Mapping[str, Any]) -> ImpedanceConditions:
    """``base`` with the fields in ``values`` replaced (the ground's as floats)."""
    ground = set(GROUND_FIELDS.values())
    return dataclasses.replace(base, **{k: float(v) if k in ground else v for k, v in values.items()})


_CONDITION_FIELDS = tuple(f.name for f in dataclasses.fields(ImpedanceConditions))
_LOG_FIELDS = frozenset(name for name, log in zip(OBSERVATION_NAMES, _LOG_CONDITIONS, strict=True) if log)


def _all_values(conditions: ImpedanceConditions) -> dict[str, float]:
    return {name: float(getattr(conditions, name)) for name in _CONDITION_FIELDS}


def _mapped_ranges(ranges: Mapping[str, Any]) -> list[ConditionRange]:
    """The :class:`ConditionRange` of each field of ``{field: (low, high)}``, in ``ImpedanceConditions``
    order (log-scaled where ``ConditionBounds`` log-scales the field and low > 0), each bound checked
    against the field's admissible range (``ValueError`` naming the field)."""
    if not ranges:
        raise ValueError("condition ranges must map at least one ImpedanceConditions field to (low, high)")
    out = {}
    for name, bounds in ranges.items():
        if name not in _CONDITION_FIELDS:
            raise ValueError(
                f"condition ranges name unknown ImpedanceConditions field {name!r}; known: "
                f"{sorted(_CONDITION_FIELDS)}"
            )
        if not isinstance(bounds, tuple | list) or len(bounds) != 2:
            raise ValueError(f"condition ranges[{name!r}] must be (low, high), got {bounds!r}")
        low, high = (float(b) for b in bounds)
        if not (math.isfinite(low) and math.isfinite(high) and low <= high):
            raise ValueError(
                f"condition ranges[{name!r}] must be finite (low, high) with low <= high, got {bounds!r}"
            )
        for value in (low, high):  # the field's own declaration checks it (ValueError naming it)
            replace_conditions(ImpedanceConditions(), {name: value})
        out[name] = ConditionRange(name, low, high, log=name in _LOG_FIELDS and low > 0.0)
    return [out[name] for name in _CONDITION_FIELDS if name in out]


def condition_space(
    bounds: ConditionBounds | Mapping[str, Any] | None = None,
) -> ConditionSpace[ImpedanceConditions]:
    """The conditions drawn and observed within ``bounds`` (velocity linear, the others log-scaled).

    ``bounds`` a ``ConditionBounds`` (None: the defaults): the env's four observed fields, each drawn;
    a ``{field: (low, high)}`` mapping of ``ImpedanceConditions`` fields (what ``--ranges`` gives, as
    for the FLLWR): only those fields drawn, the others left at the base conditions."""
    if isinstance(bounds, Mapping):
        return ConditionSpace(_mapped_ranges(bounds), _all_values, replace_conditions, tolerance=1e-12)
    bounds = ConditionBounds() if bounds is None else bounds
    if not isinstance(bounds, ConditionBounds):
        raise ValueError(f"condition_bounds must be a ConditionBounds or a mapping, got {bounds!r}")
    ranges = [
        ConditionRange(name, *map(float, getattr(bounds, name)), log=log)
        for name, log in zip(OBSERVATION_NAMES, _LOG_CONDITIONS, strict=True)
    ]
    return ConditionSpace(ranges, condition_values, replace_conditions, tolerance=1e-12)


def conditions_to_observation(
    conditions: ImpedanceConditions, bounds: ConditionBounds | None = None
) -> NDArray[np.float32]:
    """The normalised observation of ``conditions`` (order :data:`OBSERVATION_NAMES`), in [−1, 1]⁴;
    ``ValueError`` for conditions outside ``bounds``."""
    return condition_space(bounds).observe(conditions)
