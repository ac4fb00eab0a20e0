"""The FLLWR's dict forms: its conditions, parameters and options as JSON values and back (parameter-set
files, study attributes, the atlas), and :class:`FllwrForms`, the part ``FllwrSystem.forms`` that the
files front reads (:class:`fllwr_gym.param_sets.SystemForms`).

The forms are those of the dataclasses' fields (tuples as lists); ``faults`` is one object of
:class:`~fllwr_gym.fllwr.params.faults.Faults` fields."""

from __future__ import annotations

import dataclasses
import typing
from collections.abc import Mapping
from typing import Any, ClassVar, TypeVar

from fllwr_gym.fllwr.params import BASELINE_PARAMS, ComplianceParams, DescentConditions
from fllwr_gym.fllwr.params.faults import Faults
from fllwr_gym.fllwr.simulation.simulate import SimulationOptions

__all__ = [
    "RETIRED_OPTIONS",
    "FllwrForms",
    "coerce_options",
    "conditions_from_dict",
    "conditions_to_dict",
    "faults_from_dict",
    "faults_to_dict",
    "options_from_dict",
    "params_from_dict",
    "params_to_dict",
]

T = TypeVar("T")
_FAULT_FIELDS = tuple(f.name for f in dataclasses.fields(Faults))


def coerce_options(options: object) -> SimulationOptions:
    """``SimulationOptions`` from None (the defaults), an instance or a dict of fields."""
    if options is None:
        return SimulationOptions()
    if isinstance(options, SimulationOptions):
        return options
    if isinstance(options, Mapping):
        known = {f.name for f in dataclasses.fields(SimulationOptions)}
        unknown = sorted(set(options) - known)
        if unknown:
            raise ValueError(f"unknown SimulationOptions fields {unknown}; known: {sorted(known)}")
        return SimulationOptions(**options)
    raise ValueError(f"sim_options must be a SimulationOptions or a dict, got {options!r}")


def _from_dict(
    cls: type[T], values: object, what: str, *, complete: bool = False, fill: T | None = None
) -> T:
    """``cls(**values)`` with every problem named after ``what`` (the key path, e.g. ``sets[2].params``):
    ``values`` not an object, unknown fields, and (``complete``, no ``fill``) missing ones; the fields'
    own checks (types, ranges) name the field. ``fill``: an instance that supplies missing fields."""
    if not isinstance(values, Mapping):
        raise ValueError(f"{what} must be an object of {cls.__name__} fields, got {values!r}")
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(values) - set(names))
    if unknown:
        raise ValueError(f"{what}: unknown {cls.__name__} fields {unknown}; known: {names}")
    missing = [name for name in names if name not in values]
    if complete and missing and fill is None:
        raise ValueError(
            f"{what} is a partial set, missing {missing}: give every field, or fill the missing ones "
            "from the baseline (fill_from_baseline=True, --fill-from-baseline)"
        )
    hints = typing.get_type_hints(cls)
    fields = {
        k: tuple(v) if isinstance(v, list) and typing.get_origin(hints[k]) is tuple else v
        for k, v in values.items()
    }
    try:
        return cls(**fields) if fill is None else dataclasses.replace(fill, **fields)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{what}: {error}") from None


def params_to_dict(params: ComplianceParams) -> dict[str, float]:
    return dataclasses.asdict(params)


def params_from_dict(
    values: Mapping[str, Any], *, fill_from_baseline: bool = False, what: str = "params"
) -> ComplianceParams:
    """A :class:`ComplianceParams` from a dict of all its fields (``ValueError`` naming ``what`` and the
    field otherwise); ``fill_from_baseline``: missing fields take :data:`BASELINE_PARAMS`' values."""
    fill = BASELINE_PARAMS if fill_from_baseline else None
    return _from_dict(ComplianceParams, values, what, complete=True, fill=fill)


def conditions_to_dict(conditions: DescentConditions) -> dict[str, Any]:
    """Every field as JSON values (tuples as lists; ``faults`` as :func:`faults_to_dict`'s object)."""
    values = dataclasses.asdict(conditions)
    values["foot_offsets"] = list(values["foot_offsets"])
    values["faults"] = faults_to_dict(conditions.faults)
    return values


def conditions_from_dict(values: Mapping[str, Any], what: str = "conditions") -> DescentConditions:
    """A :class:`DescentConditions` from a dict of its fields (missing ones: the defaults; ``faults`` an
    object of :class:`~fllwr_gym.fllwr.params.faults.Faults` fields, missing ones the perfect robot's)."""
    if isinstance(values, Mapping) and isinstance(values.get("faults"), Mapping):
        values = {**values, "faults": faults_from_dict(values["faults"], f"{what}.faults")}
    return _from_dict(DescentConditions, values, what)


def faults_to_dict(faults: Faults) -> dict[str, Any]:
    """Every :class:`~fllwr_gym.fllwr.params.faults.Faults` field as JSON values (nested tuples as lists)."""

    def plain(value: Any) -> Any:
        return [plain(v) for v in value] if isinstance(value, tuple) else value

    return {name: plain(getattr(faults, name)) for name in _FAULT_FIELDS}


def faults_from_dict(values: Mapping[str, Any], what: str = "faults") -> Faults:
    """A :class:`~fllwr_gym.fllwr.params.faults.Faults` from a dict of its fields (missing ones: the perfect
    robot's)."""
    return _from_dict(Faults, values, what)


RETIRED_OPTIONS: dict[str, Any] = {"controller": "compiled"}
"""``SimulationOptions`` fields that files and studies of 0.1.0 may hold and that are gone, with the one
value that stays what they meant: ``controller`` (the compiled tick is the only controller; the Python
reference controller is gone)."""


def options_from_dict(values: Mapping[str, Any], what: str = "options") -> SimulationOptions:
    """A :class:`SimulationOptions` from a dict of its fields (missing ones: the defaults); a retired
    field (:data:`RETIRED_OPTIONS`) at the value that remains is dropped, at any other refused."""
    if isinstance(values, Mapping) and RETIRED_OPTIONS.keys() & values.keys():
        for name, kept in RETIRED_OPTIONS.items():
            if name in values and values[name] != kept:
                raise ValueError(
                    f"{what}: {name}={values[name]!r} is no longer available (only {kept!r}, now the "
                    f"only behaviour); the file or study was made by an older fllwr_gym"
                )
        values = {k: v for k, v in values.items() if k not in RETIRED_OPTIONS}
    return _from_dict(SimulationOptions, values, what)


class FllwrForms:
    """The FLLWR's dict forms as the files front reads them (:class:`fllwr_gym.param_sets.SystemForms`)."""

    env_id: ClassVar[str] = "FLLWRLanding-v0"

    def conditions_to_dict(self, conditions: DescentConditions) -> dict[str, Any]:
        return conditions_to_dict(conditions)

    def conditions_from_dict(self, values: Mapping[str, Any]) -> DescentConditions:
        return conditions_from_dict(values)

    def params_to_dict(self, params: ComplianceParams) -> dict[str, Any]:
        return params_to_dict(params)

    def params_from_dict(self, values: Mapping[str, Any], fill_from_base: bool = False) -> ComplianceParams:
        return params_from_dict(values, fill_from_baseline=fill_from_base)

    def options_to_dict(self, options: SimulationOptions) -> dict[str, Any]:
        return dataclasses.asdict(options)

    def options_from_dict(self, values: Mapping[str, Any]) -> SimulationOptions:
        return options_from_dict(values)
