"""Compliance parameter sets as JSON: what sweeps write and what every front loads.

A *parameter-set file* holds one set (``{"params": {...}, "conditions": {...}, "options": {...},
"metrics": {...}}``) or several (``{"sets": [{"params": ..., "metrics": ...}, ...], "conditions": ...}``,
e.g. a Pareto front); a bare ``{field: value}`` dict of :class:`ComplianceParams` fields (what
``evaluate/calibrate_baseline.py`` writes) loads too. ``params`` always holds every field, so a file
does not depend on the defaults of the version that reads it. Floats are written with ``repr``
precision, so a set read back is bit-identical to the one simulated::

    params = load_params("runs/sweeps/parabolic/best.json")
    result = simulate_landing(
        load_conditions("runs/sweeps/parabolic/best.json"),
        params,
        options=load_options("runs/sweeps/parabolic/best.json"),
    )
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from fllwr_gym.params import ComplianceParams, DescentConditions
from fllwr_gym.simulate import SimulationOptions

__all__ = [
    "FORMAT",
    "conditions_from_dict",
    "conditions_to_dict",
    "load_conditions",
    "load_options",
    "load_param_sets",
    "load_params",
    "options_from_dict",
    "params_from_dict",
    "params_to_dict",
    "save_param_sets",
    "save_params",
]

FORMAT = "fllwr_gym.param_sets/1"
"""Value of the ``format`` key of the files written here."""


def _from_dict(cls: type, values: Mapping[str, Any], what: str) -> Any:
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - names)
    if unknown:
        raise ValueError(f"{what}: unknown {cls.__name__} fields {unknown}")
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})


def params_to_dict(params: ComplianceParams) -> dict[str, float]:
    return dataclasses.asdict(params)


def params_from_dict(values: Mapping[str, Any]) -> ComplianceParams:
    """A :class:`ComplianceParams` from a dict of (some of) its fields; the others keep their defaults."""
    return _from_dict(ComplianceParams, values, "params")


def conditions_to_dict(conditions: DescentConditions) -> dict[str, Any]:
    values = dataclasses.asdict(conditions)
    values["foot_offsets"] = list(values["foot_offsets"])
    return values


def conditions_from_dict(values: Mapping[str, Any]) -> DescentConditions:
    return _from_dict(DescentConditions, values, "conditions")


def options_from_dict(values: Mapping[str, Any]) -> SimulationOptions:
    return _from_dict(SimulationOptions, values, "options")


def _clean(value: Any) -> Any:
    """JSON-safe: finite floats stay floats (repr precision), non-finite ones become strings."""
    if isinstance(value, float) and not math.isfinite(value):
        return repr(value)
    if isinstance(value, Mapping):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    return value


def _entry(
    params: ComplianceParams, metrics: Mapping[str, Any] | None, extra: Mapping[str, Any] | None
) -> dict[str, Any]:
    entry: dict[str, Any] = {"params": params_to_dict(params)}
    if metrics is not None:
        entry["metrics"] = dict(metrics)
    if extra:
        entry.update(extra)
    return entry


def _header(
    conditions: DescentConditions | None, options: SimulationOptions | None, source: Mapping[str, Any] | None
) -> dict[str, Any]:
    header: dict[str, Any] = {"format": FORMAT}
    if conditions is not None:
        header["conditions"] = conditions_to_dict(conditions)
    if options is not None:
        header["options"] = dataclasses.asdict(options)
    if source:
        header["source"] = dict(source)
    return header


def _write(path: str | Path, document: dict[str, Any]) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(_clean(document), indent=2) + "\n")
    return path


def save_params(
    path: str | Path,
    params: ComplianceParams,
    *,
    conditions: DescentConditions | None = None,
    options: SimulationOptions | None = None,
    metrics: Mapping[str, Any] | None = None,
    source: Mapping[str, Any] | None = None,
    extra: Mapping[str, Any] | None = None,
) -> Path:
    """Write one parameter set (with, optionally, the landing it was measured on and its metrics)."""
    return _write(path, {**_header(conditions, options, source), **_entry(params, metrics, extra)})


def save_param_sets(
    path: str | Path,
    sets: Sequence[tuple[ComplianceParams, Mapping[str, Any] | None, Mapping[str, Any] | None]],
    *,
    conditions: DescentConditions | None = None,
    options: SimulationOptions | None = None,
    source: Mapping[str, Any] | None = None,
) -> Path:
    """Write several sets, each given as ``(params, metrics or None, extra keys or None)``."""
    document = _header(conditions, options, source)
    document["sets"] = [_entry(p, m, e) for p, m, e in sets]
    return _write(path, document)


def _read(path: str | Path) -> dict[str, Any]:
    document = json.loads(Path(path).read_text())
    if not isinstance(document, dict):
        raise ValueError(f"{path}: expected a JSON object, got {type(document).__name__}")
    return document


def _entries(document: dict[str, Any], path: str | Path) -> list[dict[str, Any]]:
    if "sets" in document:
        return list(document["sets"])
    if "params" in document:
        return [document]
    return [{"params": document}]  # a bare dict of ComplianceParams fields


def load_param_sets(path: str | Path) -> list[ComplianceParams]:
    """Every parameter set of a file, in its order."""
    document = _read(path)
    return [params_from_dict(entry["params"]) for entry in _entries(document, path)]


def load_params(path: str | Path, index: int = 0) -> ComplianceParams:
    """The ``index``-th parameter set of a file (the only one of a single-set file)."""
    sets = _entries(_read(path), path)
    if not -len(sets) <= index < len(sets):
        raise IndexError(f"{path} holds {len(sets)} parameter sets, asked for index {index}")
    return params_from_dict(sets[index]["params"])


def load_conditions(path: str | Path) -> DescentConditions | None:
    """The descent conditions a file's sets were measured on, or None if it records none."""
    document = _read(path)
    return conditions_from_dict(document["conditions"]) if "conditions" in document else None


def load_options(path: str | Path) -> SimulationOptions | None:
    """The simulation options a file's metrics were measured with, or None if it records none."""
    document = _read(path)
    return options_from_dict(document["options"]) if "options" in document else None
