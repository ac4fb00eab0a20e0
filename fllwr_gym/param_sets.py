"""Compliance parameter sets as JSON: what sweeps write and what every front loads.

A *parameter-set file* holds one set (``{"params": {...}, "conditions": {...}, "options": {...},
"metrics": {...}}``) or several (``{"sets": [{"params": ..., "metrics": ...}, ...], "conditions": ...}``,
e.g. a Pareto front); a bare ``{field: value}`` dict of :class:`ComplianceParams` fields (what
``evaluate/calibrate_baseline.py`` writes) loads too. The top level holds :data:`HEADER_KEYS`
(``format``, ``system``, ``env``, ``conditions``, ``options``, ``source``) and either ``sets`` or the
one set's :data:`ENTRY_KEYS` (``params``, ``action``, ``metrics``, ``extra``); a set holds
:data:`ENTRY_KEYS`. Whatever else a writer records with a set (a trial number, a label) goes in its
``extra`` object, which may hold any keys. ``params`` always holds every field, so a file
does not depend on the defaults of the version that reads it. Floats are written with ``repr``
precision, so a set read back is bit-identical to the one simulated::

    params = load_params("runs/sweeps/parabolic/best.json")
    result = simulate_landing(
        load_conditions("runs/sweeps/parabolic/best.json"),
        params,
        options=load_options("runs/sweeps/parabolic/best.json"),
    )

Reading checks the file against that layout and raises :class:`ParamFileError` (a ``ValueError``)
naming the path and the offending key: an empty, truncated or damaged file, one that is not UTF-8 text
or nests deeper than :data:`MAX_JSON_DEPTH` (:func:`read_json`, which every reader of the package
uses), a document that is not an object, a key outside the layout (a typo such as ``"condtions"``; the
message lists the allowed keys), ``"params"``/``"conditions"``/``"options"``/``"extra"`` that are not
objects, ``"sets"`` that is not a non-empty list of them, an unknown field, a value of the wrong type
(``null``, ``"nan"``, a bool or a string where a number belongs) or outside its range. A parameter set
must name every :class:`ComplianceParams` field: a partial one (``{}`` included) is refused unless the
caller passes ``fill_from_baseline=True``, which takes the missing ones from :data:`BASELINE_PARAMS` (the
``--fill-from-baseline`` flag of the commands that load sets). Conditions and options may leave fields
out: those take the dataclass defaults, so that files written before a field existed still load.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from fllwr_gym.atomic import atomic_path, save_figure, write_atomic, write_json_atomic, write_text_atomic
from fllwr_gym.errors import UserError
from fllwr_gym.fllwr.forms import (
    conditions_from_dict,
    conditions_to_dict,
    options_from_dict,
    params_from_dict,
    params_to_dict,
)
from fllwr_gym.fllwr.params import ComplianceParams, DescentConditions
from fllwr_gym.fllwr.simulation.simulate import SimulationOptions
from fllwr_gym.registry import DEFAULT_SYSTEM, get_system
from fllwr_gym.task import C, LandingSystem, O, P

__all__ = [
    "ENTRY_KEYS",
    "FORMAT",
    "HEADER_KEYS",
    "MAX_JSON_DEPTH",
    "ParamFileError",
    "ParamSetFile",
    "SetIndexError",
    "StoredSystem",
    "SystemForms",
    "atomic_path",
    "conditions_from_dict",
    "conditions_to_dict",
    "load_conditions",
    "load_options",
    "load_param_file",
    "load_param_sets",
    "load_params",
    "options_from_dict",
    "params_from_dict",
    "params_to_dict",
    "read_json",
    "read_json_or",
    "refuse_unknown_keys",
    "save_figure",
    "save_param_file",
    "save_param_sets",
    "save_params",
    "write_atomic",
    "write_json_atomic",
    "write_text_atomic",
]

FORMAT = "fllwr_gym.param_sets/1"
"""Value of the ``format`` key of the files written here."""


class ParamFileError(UserError, ValueError):
    """A parameter-set file that cannot be used: the message names the path and the offending key."""


class SetIndexError(ParamFileError, IndexError):
    """A set asked for by an index that the file does not hold (an ``IndexError`` too)."""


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
        entry["extra"] = dict(extra)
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
    return write_atomic(path, json.dumps(_clean(document), indent=2) + "\n")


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
    """Write one parameter set (with, optionally, the landing it was measured on and its metrics;
    ``extra``: any further JSON values, kept as the set's ``"extra"`` object)."""
    return _write(path, {**_header(conditions, options, source), **_entry(params, metrics, extra)})


def save_param_sets(
    path: str | Path,
    sets: Sequence[tuple[ComplianceParams, Mapping[str, Any] | None, Mapping[str, Any] | None]],
    *,
    conditions: DescentConditions | None = None,
    options: SimulationOptions | None = None,
    source: Mapping[str, Any] | None = None,
) -> Path:
    """Write several sets, each given as ``(params, metrics or None, extra or None)`` (``extra``: the
    set's ``"extra"`` object)."""
    document = _header(conditions, options, source)
    document["sets"] = [_entry(p, m, e) for p, m, e in sets]
    return _write(path, document)


HEADER_KEYS = ("format", "system", "env", "conditions", "options", "source")
"""The top-level keys of a parameter-set file that describe its sets: what, on which landing, made how."""
ENTRY_KEYS = ("params", "action", "metrics", "extra")
"""The keys of one set: at the top level of a single-set file, in each object of a file's ``sets``.
``extra`` is an object of anything else a writer records with the set (a trial number, a label)."""
_LEGACY_EXTRA_KEYS = ("trial", "label", "landings_spent")
"""Extras the package wrote as keys of their own before ``extra`` held them: still read, as extras."""

MAX_JSON_DEPTH = 100
"""The deepest nesting of arrays and objects :func:`read_json` accepts (the package's files nest 6 deep)."""


def _depth(document: Any) -> int:
    """How deep the arrays and objects of a parsed document nest (iteratively: no recursion limit)."""
    deepest, stack = 0, [(document, 1)]
    while stack:
        value, depth = stack.pop()
        children = value.values() if isinstance(value, dict) else value if isinstance(value, list) else None
        if children is None:
            continue
        deepest = max(deepest, depth)
        if depth <= MAX_JSON_DEPTH:
            stack.extend((child, depth + 1) for child in children)
    return deepest


def read_json(path: str | Path, error: type[Exception] = ValueError) -> Any:
    """The JSON document of a file; ``error`` (a ``ValueError`` by default) naming the path where the
    file is empty, truncated or otherwise not JSON, not UTF-8 text, or nested deeper than
    :data:`MAX_JSON_DEPTH`; a missing file is a ``FileNotFoundError`` naming it."""
    data = Path(path).read_bytes()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as decode:
        raise error(
            f"{path}: not UTF-8 text (byte 0x{data[decode.start]:02x} at offset {decode.start}); a JSON "
            "file is UTF-8"
        ) from None
    if not text.strip():
        raise error(f"{path}: the file is empty (a JSON document was expected)")
    try:
        document = json.loads(text)
    except json.JSONDecodeError as decode:
        raise error(
            f"{path}: not valid JSON, truncated or damaged ({decode.msg} at line {decode.lineno} "
            f"column {decode.colno})"
        ) from None
    except RecursionError:
        document = None
        deep = True
    else:
        deep = _depth(document) > MAX_JSON_DEPTH
    if deep:
        raise error(f"{path}: arrays and objects nested more than {MAX_JSON_DEPTH} deep (not read)")
    return document


def read_json_or(path: str | Path, default: Any) -> Any:
    """:func:`read_json` of ``path``, or ``default`` where there is no such file (a job's first run)."""
    return read_json(path) if Path(path).exists() else default


def refuse_unknown_keys(
    document: Mapping[str, Any], allowed: Sequence[str], where: str, error: type[Exception] = ValueError
) -> None:
    """``error`` naming ``where`` (the file, and the object in it), every key of ``document`` that
    ``allowed`` lacks and the allowed keys, where there is one (a typo is not silently ignored)."""
    unknown = [key for key in document if key not in allowed]
    if unknown:
        names = ", ".join(repr(key) for key in unknown)
        plural = "s" if len(unknown) > 1 else ""
        raise error(f"{where}: unknown key{plural} {names}; allowed: {', '.join(allowed)}")


def _check_keys(document: dict[str, Any], path: str | Path) -> None:
    """Refuse a key that no writer writes, at the top level and in each set, and an ``extra`` that is not
    an object (``ParamFileError``). A bare ``{field: value}`` file is checked by its fields."""

    def check_entry(entry: Mapping[str, Any], allowed: Sequence[str], where: str) -> None:
        ours = {k: v for k, v in entry.items() if k not in _LEGACY_EXTRA_KEYS}
        refuse_unknown_keys(ours, allowed, where, ParamFileError)
        if "extra" in entry and not isinstance(entry["extra"], dict):
            raise ParamFileError(f"{where}: 'extra' must be an object, got {entry['extra']!r}")

    if "sets" in document:
        both = [key for key in ENTRY_KEYS if key in document]
        if both:
            raise ParamFileError(f"{path}: holds 'sets' and {both}: a file holds one set or a list of sets")
        refuse_unknown_keys(document, (*HEADER_KEYS, "sets"), str(path), ParamFileError)
        if isinstance(document["sets"], list):
            for i, entry in enumerate(document["sets"]):
                if isinstance(entry, dict):
                    check_entry(entry, ENTRY_KEYS, f"{path}: sets[{i}]")
    elif "params" in document:
        check_entry(document, (*HEADER_KEYS, *ENTRY_KEYS, "sets"), str(path))


def _extras(entry: Mapping[str, Any]) -> dict[str, Any]:
    """A set's extras: its ``extra`` object, with the extras older files kept as keys of their own."""
    return {**{k: entry[k] for k in _LEGACY_EXTRA_KEYS if k in entry}, **entry.get("extra", {})}


def _read(path: str | Path) -> dict[str, Any]:
    """The JSON object of a parameter-set file (``ParamFileError`` naming the path otherwise)."""
    document = read_json(path, ParamFileError)
    if not isinstance(document, dict):
        raise ParamFileError(f"{path}: expected a JSON object, got {type(document).__name__}")
    if "format" in document and document["format"] != FORMAT:
        raise ParamFileError(f"{path}: 'format' is {document['format']!r}, not {FORMAT!r}")
    _check_keys(document, path)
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
    header = [key for key in (*HEADER_KEYS, "metrics") if key in document]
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
        raise SetIndexError(f"{path} holds {len(sets)} parameter sets, asked for index {index}")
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


class SystemForms(Protocol[C, P, O]):
    """A system's conditions, parameters and options as the JSON values of files and study attributes,
    and back (``system.forms``); the round trip is exact, so what a file or a study holds lands the same."""

    env_id: str
    """The Gymnasium id of the system's env (the ``env`` of a file)."""

    def conditions_to_dict(self, conditions: C) -> dict[str, Any]: ...

    def conditions_from_dict(self, values: Mapping[str, Any]) -> C: ...

    def params_to_dict(self, params: P) -> dict[str, Any]: ...

    def params_from_dict(self, values: Mapping[str, Any], fill_from_base: bool = False) -> P: ...

    def options_to_dict(self, options: O) -> dict[str, Any]: ...

    def options_from_dict(self, values: Mapping[str, Any]) -> O: ...


class StoredSystem(LandingSystem[C, P, O], Protocol):
    """A system whose sets, conditions and options files and studies hold."""

    @property
    def forms(self) -> SystemForms[C, P, O]: ...


# --- every system: one format -----------------------------------------------------------------------


@dataclass(frozen=True)
class ParamSetFile:
    """A parameter-set file of any system: the system, the landing's conditions and options (None where
    the file records none), and per set the parameters, the action that landed them (None where the
    system's sets are not rounded through an action), the metrics recorded (None where absent) and the
    set's ``extra`` object (``{}`` where absent)."""

    system: str
    conditions: Any
    options: Any
    params: list[Any]
    actions: list[list[float] | None]
    metrics: list[dict[str, Any] | None]
    extras: list[dict[str, Any]] = dataclasses.field(default_factory=list)


def save_param_file(
    path: str | Path,
    system: StoredSystem[Any, Any, Any],
    sets: Sequence[tuple[Any, Sequence[float] | None, Mapping[str, Any] | None, Mapping[str, Any] | None]],
    *,
    conditions: Any = None,
    options: Any = None,
    source: Mapping[str, Any] | None = None,
    single: bool = False,
) -> Path:
    """Write ``(params, action or None, metrics or None, extra or None)`` sets of ``system`` (a
    :class:`StoredSystem`): the layout of the module docstring plus
    ``system`` and ``env``, and per set its ``action`` where there is one and its ``extra`` object (any
    further JSON values: a trial number, a label) where given (``single``: one set at the top level,
    else a ``sets`` list). Floats at repr precision."""
    forms = system.forms
    header: dict[str, Any] = {"format": FORMAT, "system": system.name, "env": forms.env_id}
    if conditions is not None:
        header["conditions"] = forms.conditions_to_dict(conditions)
    if options is not None:
        header["options"] = forms.options_to_dict(options)
    if source:
        header["source"] = dict(source)
    entries = []
    for params, action, metrics, extra in sets:
        entry: dict[str, Any] = {"params": forms.params_to_dict(params)}
        if action is not None:
            entry["action"] = [float(a) for a in action]
        if metrics is not None:
            entry["metrics"] = dict(metrics)
        if extra:
            entry["extra"] = dict(extra)
        entries.append(entry)
    if single and len(entries) != 1:
        raise ValueError(f"a single-set file holds one set, got {len(entries)}")
    return _write(path, {**header, **entries[0]} if single else {**header, "sets": entries})


def _finite_list(values: Any) -> list[float]:
    if not isinstance(values, list) or not all(
        isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in values
    ):
        raise ValueError(f"must be a list of finite numbers, got {values!r}")
    return [float(v) for v in values]


def load_param_file(path: str | Path, *, fill_from_base: bool = False) -> ParamSetFile:
    """Read a parameter-set file of any system: those :func:`save_param_file` writes and every older
    one (a file without ``system`` is the FLLWR's, as sweeps wrote them before; a bare ``{field: value}``
    dict of parameters). ``fill_from_base``: a partial set takes its missing fields from the system's
    base set (``BASELINE_PARAMS``, Case A), refused otherwise. ``ParamFileError`` (a ``ValueError``)
    naming the path and the offending key where it is empty, damaged or holds a bad value."""
    document = _read(path)
    name = document.get("system", DEFAULT_SYSTEM)
    if not isinstance(name, str):
        raise ParamFileError(f"{path}: 'system' must be a system's name (a string), got {name!r}")
    try:
        system = get_system(name)
    except ValueError as error:
        raise ParamFileError(f"{path}: 'system': {error}") from None
    forms = system.forms

    def read(key: str, parse: Callable[[Any], Any], value: Any) -> Any:
        try:
            return parse(value)
        except (TypeError, ValueError, KeyError, AttributeError) as error:
            raise ParamFileError(f"{path}: '{key}': {error}") from None

    entries = _entries(document, path)
    sets = document["sets"] if "sets" in document else [document]
    params = [
        read(what, lambda v: forms.params_from_dict(v, fill_from_base), values) for what, values in entries
    ]
    prefix = (lambda i: f"sets[{i}].") if "sets" in document else (lambda i: "")
    actions = [
        read(f"{prefix(i)}action", _finite_list, e["action"]) if "action" in e else None
        for i, e in enumerate(sets)
    ]
    return ParamSetFile(
        system=system.name,
        conditions=read("conditions", forms.conditions_from_dict, document["conditions"])
        if "conditions" in document
        else None,
        options=read("options", forms.options_from_dict, document["options"])
        if "options" in document
        else None,
        params=params,
        actions=actions,
        metrics=[e.get("metrics") for e in sets],
        extras=[_extras(e) for e in sets],
    )
