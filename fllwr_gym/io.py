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

Reading checks the file against that layout and raises :class:`ParamFileError` (a ``ValueError``)
naming the path and the offending key: an empty, truncated or damaged file, a document that is not an
object, ``"params"``/``"conditions"``/``"options"`` that are not objects, ``"sets"`` that is not a
non-empty list of them, an unknown field, a value of the wrong type (``null``, ``"nan"``, a bool or a
string where a number belongs) or outside its range. A parameter set must name every
:class:`ComplianceParams` field: a partial one (``{}`` included) is refused unless the caller passes
``fill_from_baseline=True``, which takes the missing ones from :data:`BASELINE_PARAMS` (the
``--fill-from-baseline`` flag of the commands that load sets). Conditions and options may leave fields
out: those take the dataclass defaults, so that files written before a field existed still load.
"""

from __future__ import annotations

import dataclasses
import json
import math
import typing
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from fllwr_gym.errors import UserError
from fllwr_gym.params import BASELINE_PARAMS, ComplianceParams, DescentConditions
from fllwr_gym.simulate import SimulationOptions

__all__ = [
    "FORMAT",
    "ParamFileError",
    "conditions_from_dict",
    "conditions_to_dict",
    "load_conditions",
    "load_options",
    "load_param_sets",
    "load_params",
    "options_from_dict",
    "params_from_dict",
    "params_to_dict",
    "read_json",
    "save_param_sets",
    "save_params",
]

FORMAT = "fllwr_gym.param_sets/1"
"""Value of the ``format`` key of the files written here."""


class ParamFileError(UserError, ValueError):
    """A parameter-set file that cannot be used: the message names the path and the offending key."""


def _from_dict(cls: type, values: Any, what: str, *, complete: bool = False, fill: Any = None) -> Any:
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
    values = dataclasses.asdict(conditions)
    values["foot_offsets"] = list(values["foot_offsets"])
    return values


def conditions_from_dict(values: Mapping[str, Any], what: str = "conditions") -> DescentConditions:
    """A :class:`DescentConditions` from a dict of its fields (missing ones: the defaults)."""
    return _from_dict(DescentConditions, values, what)


def options_from_dict(values: Mapping[str, Any], what: str = "options") -> SimulationOptions:
    """A :class:`SimulationOptions` from a dict of its fields (missing ones: the defaults)."""
    return _from_dict(SimulationOptions, values, what)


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


_HEADER_KEYS = ("format", "conditions", "options", "source", "metrics")


def read_json(path: str | Path, error: type[Exception] = ValueError) -> Any:
    """The JSON document of a file; ``error`` (a ``ValueError`` by default) naming the path where the
    file is empty, truncated or otherwise not JSON; a missing file is a ``FileNotFoundError`` naming it."""
    text = Path(path).read_text()
    if not text.strip():
        raise error(f"{path}: the file is empty (a JSON document was expected)")
    try:
        return json.loads(text)
    except json.JSONDecodeError as decode:
        raise error(
            f"{path}: not valid JSON, truncated or damaged ({decode.msg} at line {decode.lineno} "
            f"column {decode.colno})"
        ) from None


def _read(path: str | Path) -> dict[str, Any]:
    """The JSON object of a parameter-set file (``ParamFileError`` naming the path otherwise)."""
    document = read_json(path, ParamFileError)
    if not isinstance(document, dict):
        raise ParamFileError(f"{path}: expected a JSON object, got {type(document).__name__}")
    if "format" in document and document["format"] != FORMAT:
        raise ParamFileError(f"{path}: 'format' is {document['format']!r}, not {FORMAT!r}")
    return document


def _entries(document: dict[str, Any], path: str | Path) -> list[tuple[str, Any]]:
    """``(key path, params object)`` of each set of a file."""
    if "sets" in document:
        sets = document["sets"]
        if not isinstance(sets, list) or not sets:
            raise ParamFileError(f"{path}: 'sets' must be a non-empty list of sets, got {sets!r}")
        entries = []
        for i, entry in enumerate(sets):
            if not isinstance(entry, dict) or "params" not in entry:
                raise ParamFileError(f"{path}: 'sets[{i}]' must be an object with 'params', got {entry!r}")
            entries.append((f"sets[{i}].params", entry["params"]))
        return entries
    if "params" in document:
        return [("params", document["params"])]
    header = [key for key in _HEADER_KEYS if key in document]
    if header:
        raise ParamFileError(f"{path}: holds {header} but no 'params' or 'sets'")
    return [("params (the whole file)", document)]  # a bare dict of ComplianceParams fields


def _params(path: str | Path, what: str, values: Any, fill_from_baseline: bool) -> ComplianceParams:
    try:
        return params_from_dict(values, fill_from_baseline=fill_from_baseline, what=what)
    except ValueError as error:
        raise ParamFileError(f"{path}: {error}") from None


def load_param_sets(path: str | Path, *, fill_from_baseline: bool = False) -> list[ComplianceParams]:
    """Every parameter set of a file, in its order (``fill_from_baseline``: see the module docstring)."""
    entries = _entries(_read(path), path)
    return [_params(path, what, values, fill_from_baseline) for what, values in entries]


def load_params(path: str | Path, index: int = 0, *, fill_from_baseline: bool = False) -> ComplianceParams:
    """The ``index``-th parameter set of a file (the only one of a single-set file)."""
    sets = _entries(_read(path), path)
    if isinstance(index, bool) or not isinstance(index, int):
        raise TypeError(f"index must be an int, got {index!r}")
    if not -len(sets) <= index < len(sets):
        raise IndexError(f"{path} holds {len(sets)} parameter sets, asked for index {index}")
    return _params(path, *sets[index], fill_from_baseline)


def load_conditions(path: str | Path) -> DescentConditions | None:
    """The descent conditions a file's sets were measured on, or None if it records none."""
    document = _read(path)
    if "conditions" not in document:
        return None
    try:
        return conditions_from_dict(document["conditions"])
    except ValueError as error:
        raise ParamFileError(f"{path}: {error}") from None


def load_options(path: str | Path) -> SimulationOptions | None:
    """The simulation options a file's metrics were measured with, or None if it records none."""
    document = _read(path)
    if "options" not in document:
        return None
    try:
        return options_from_dict(document["options"])
    except ValueError as error:
        raise ParamFileError(f"{path}: {error}") from None
