"""The impedance lander's two spaces: its parameters on a log-scaled box (:func:`impedance_space`, the
one :class:`~fllwr_gym.parameter_space.ParameterSpace` with ranges from the ``ImpedanceBounds``
declarations) and its conditions drawn and observed within ``ConditionBounds`` (:func:`condition_space`:
velocity linear, the others log-scaled)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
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
from fllwr_gym.parameter_space import ParameterSpace
from fllwr_gym.provenance import param_info
from fllwr_gym.task import ConditionRange, ConditionSpace, RangeField, condition_ranges

__all__ = [
    "ACTION_TOLERANCE",
    "BOUND_OF_PARAM",
    "GROUND_FIELDS",
    "OBSERVATION_NAMES",
    "PARAM_NAMES",
    "RANGE_FIELDS",
    "ImpedanceSpace",
    "action_ranges",
    "action_to_params",
    "condition_space",
    "condition_values",
    "conditions_to_observation",
    "impedance_space",
    "params_to_action",
    "replace_conditions",
    "unnest_ground",
]

PARAM_NAMES = ("m_fx", "m_fy", "b_fx", "b_fy", "k_fx", "k_fy")
"""Order of the action's components."""
OBSERVATION_NAMES = ("velocity", "gravity", "ground_stiffness", "ground_damping")
"""Order of the observation's components."""
BOUND_OF_PARAM = {
    "m_fx": "mass",
    "m_fy": "mass",
    "b_fx": "damping",
    "b_fy": "damping",
    "k_fx": "stiffness",
    "k_fy": "stiffness",
}
"""The ``ImpedanceBounds`` field that holds each parameter's action range."""
_LOG_CONDITIONS = (False, True, True, True)
ACTION_TOLERANCE = 1.0e-6
"""Actions may leave [−1, 1] by this much (float32 rounding) and are then clipped; beyond, ValueError."""


def action_ranges(names: Sequence[str], bounds: ImpedanceBounds) -> dict[str, tuple[float, float]]:
    """``{name: (low, high)}`` of each tuned name of :data:`PARAM_NAMES`, from ``bounds``' declaration of
    its kind (``mass``, ``damping``, ``stiffness``); other names are left to the space to refuse."""
    return {n: tuple(map(float, getattr(bounds, BOUND_OF_PARAM[n]))) for n in names if n in BOUND_OF_PARAM}


def impedance_space(
    names: Sequence[str] = PARAM_NAMES, base: ImpedanceParams = CASE_A, bounds: ImpedanceBounds | None = None
) -> ParameterSpace[ImpedanceParams]:
    """The impedance lander's :class:`~fllwr_gym.parameter_space.ParameterSpace`: ``names`` of
    :data:`PARAM_NAMES`, each log-scaled within its ``bounds`` range (:func:`action_ranges`), the rest at
    ``base``: ``a ∈ [−1, 1] ↦ low · (high / low)^((a + 1) / 2)`` (``centre="range"``), an action leaving
    [−1, 1] by float32 rounding (:data:`ACTION_TOLERANCE`) clipped."""
    bounds = ImpedanceBounds() if bounds is None else bounds
    if not isinstance(bounds, ImpedanceBounds):
        raise ValueError(f"action_bounds must be an ImpedanceBounds, got {bounds!r}")
    if not isinstance(base, ImpedanceParams):
        raise ValueError(f"base must be an ImpedanceParams, got {type(base).__name__}")
    tuned = () if isinstance(names, str) else tuple(names)
    return ParameterSpace(
        names if isinstance(names, str) else tuned,
        base,
        ranges=action_ranges(tuned, bounds),
        floors={},
        log=True,
        centre="range",
        tolerance=ACTION_TOLERANCE,
    )


ImpedanceSpace = impedance_space
"""The former name of :func:`impedance_space` (once a class of its own; it now returns the one
:class:`~fllwr_gym.parameter_space.ParameterSpace`)."""


def action_to_params(action: Any, bounds: ImpedanceBounds | None = None) -> ImpedanceParams:
    """The impedance parameters of an action in [−1, 1]⁶ (order :data:`PARAM_NAMES`, log-scaled)."""
    return impedance_space(PARAM_NAMES, CASE_A, bounds).to_params(action)


def params_to_action(params: ImpedanceParams, bounds: ImpedanceBounds | None = None) -> NDArray[np.float32]:
    """The action of ``params``, the inverse of :func:`action_to_params`; ``ValueError`` outside bounds."""
    return impedance_space(PARAM_NAMES, CASE_A, bounds).to_action(params)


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


RANGE_FIELDS: dict[str, RangeField] = {
    name: RangeField(
        f"ImpedanceConditions.{name}", param_info(ImpedanceConditions, name), log=name in _LOG_FIELDS
    )
    for name in _CONDITION_FIELDS
}
"""What a ``{field: (low, high)}`` mapping of conditions takes, in ``ImpedanceConditions`` order (log-scaled
where ``ConditionBounds`` log-scales the field and low > 0)."""


def condition_space(
    bounds: ConditionBounds | Mapping[str, Any] | None = None,
) -> ConditionSpace[ImpedanceConditions]:
    """The conditions drawn and observed within ``bounds`` (velocity linear, the others log-scaled).

    ``bounds`` a ``ConditionBounds`` (None: the defaults): the env's four observed fields, each drawn;
    a ``{field: (low, high)}`` mapping of ``ImpedanceConditions`` fields (what ``--ranges`` gives, as
    for the FLLWR): only those fields drawn, the others left at the base conditions."""
    if isinstance(bounds, Mapping):
        ranges = condition_ranges(bounds, RANGE_FIELDS, "ImpedanceConditions")
        return ConditionSpace(ranges, _all_values, replace_conditions, tolerance=1e-12)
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
