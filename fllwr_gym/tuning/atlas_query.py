"""A parameter set read off an atlas document (:func:`fllwr_gym.tuning.atlas.atlas_document`) for a descent
condition: the set of the nearest safe cell (:func:`atlas_lookup`), or the tuned fields interpolated
between the safe cells around the condition (:func:`atlas_interpolated`)."""

from __future__ import annotations

import bisect
import dataclasses
import itertools
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from fllwr_gym.param_sets import ParamFileError, read_json, refuse_unknown_keys
from fllwr_gym.registry import get_system

__all__ = ["ATLAS_FORMAT", "ATLAS_KEYS", "atlas_interpolated", "atlas_lookup", "load_atlas"]

ATLAS_FORMAT = "fllwr_gym.atlas/1"
"""Value of the ``format`` key of an ``atlas.json``."""
ATLAS_KEYS = ("format", "system", "prefix", "storage", "grid", "axes", "objective", "tuned", "options")
ATLAS_KEYS += ("cells", "run", "ranges")
"""The top-level keys of an ``atlas.json``: those of :func:`~fllwr_gym.tuning.atlas.atlas_document`, the
``run`` that wrote it and, once its ranges are landed, ``ranges``."""
_ATLAS_REQUIRED = ("system", "axes", "cells")


def load_atlas(atlas: Mapping[str, Any] | str | Path) -> Mapping[str, Any]:
    """The atlas document itself, or read from its ``atlas.json``: ``ParamFileError`` (a ``ValueError``)
    naming the path for a damaged file (:func:`fllwr_gym.param_sets.read_json`), another format, a key outside
    :data:`ATLAS_KEYS` or a missing ``system``, ``axes`` or ``cells``."""
    if isinstance(atlas, Mapping):
        return atlas
    document = read_json(atlas, ParamFileError)
    if not isinstance(document, dict):
        raise ParamFileError(f"{atlas}: expected an atlas (a JSON object), got {type(document).__name__}")
    if "format" in document and document["format"] != ATLAS_FORMAT:
        raise ParamFileError(f"{atlas}: 'format' is {document['format']!r}, not {ATLAS_FORMAT!r}")
    refuse_unknown_keys(document, ATLAS_KEYS, f"{atlas} (an atlas)", ParamFileError)
    missing = [key for key in _ATLAS_REQUIRED if key not in document]
    if missing:
        raise ParamFileError(f"{atlas}: not an atlas, no {missing}")
    if not isinstance(document["cells"], list) or not isinstance(document["axes"], dict):
        raise ParamFileError(f"{atlas}: 'cells' must be a list and 'axes' an object")
    _check_cells(atlas, document)
    return document


def _finite(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _check_cells(path: str | Path, document: Mapping[str, Any]) -> None:
    """Every axis a list of finite numbers, every cell an object with a finite value on each axis and a
    ``params`` that is null or a set of the atlas's system: else ``ParamFileError`` naming the file."""
    try:
        system = get_system(document["system"])
    except (KeyError, TypeError, ValueError) as error:
        raise ParamFileError(f"{path}: 'system' {document['system']!r} is no system ({error})") from None
    axes = document["axes"]
    for key, values in axes.items():
        if not isinstance(values, list) or not values or not all(_finite(v) for v in values):
            raise ParamFileError(f"{path}: axis {key!r} must be a non-empty list of finite numbers")
    for i, cell in enumerate(document["cells"]):
        if not isinstance(cell, dict):
            raise ParamFileError(f"{path}: cell {i} is not an object")
        bad = [key for key in axes if not _finite(cell.get(key))]
        if bad:
            raise ParamFileError(f"{path}: cell {i} has no finite value of {bad}")
        if "params" not in cell:
            raise ParamFileError(f"{path}: cell {i} has no 'params' (null where no set is safe)")
        params = cell["params"]
        if params is None:
            continue
        if not isinstance(params, dict):
            raise ParamFileError(f"{path}: cell {i}'s 'params' is not an object")
        try:
            system.forms.params_from_dict(params)
        except (KeyError, TypeError, ValueError) as error:
            raise ParamFileError(f"{path}: cell {i}'s 'params': {error}") from None


def atlas_lookup(atlas: Mapping[str, Any] | str | Path, conditions: Any) -> Any | None:
    """The best set of the safe cell nearest to ``conditions`` (distance in units of each axis's span);
    None if none."""
    atlas = load_atlas(atlas)
    system = get_system(atlas["system"])
    scales = {key: max(np.ptp(values), 1e-9) for key, values in atlas["axes"].items()}
    wanted = system.tuning.axis_values(conditions)
    best, distance = None, math.inf
    for cell in atlas["cells"]:
        if cell["params"] is None:
            continue
        d = math.fsum(((cell[k] - wanted[k]) / s) ** 2 for k, s in scales.items())
        if d < distance:
            best, distance = cell, d
    return None if best is None else system.forms.params_from_dict(best["params"])


def atlas_interpolated(atlas: Mapping[str, Any] | str | Path, conditions: Any) -> Any | None:
    """The tuned fields interpolated between the safe corners of the grid box holding ``conditions``:
    multilinear weights over the atlas's axes (trilinear over v_z, v_x, payload for the FLLWR),
    renormalised over the safe corners, geometric for log-scaled fields; along an axis outside the grid
    the nearest grid value is used. With no safe corner, the :func:`atlas_lookup` set; None if no cell
    at all is safe."""
    atlas = load_atlas(atlas)
    nearest = atlas_lookup(atlas, conditions)
    if nearest is None:
        return None
    system = get_system(atlas["system"])
    wanted = system.tuning.axis_values(conditions)
    corners: list[list[tuple[float, float]]] = []  # per axis: (grid value, weight)
    for key, axis in atlas["axes"].items():
        values = sorted(float(v) for v in axis)
        x = float(wanted[key])
        if len(values) == 1 or x <= values[0] or x >= values[-1]:
            corners.append([(min(values, key=lambda v: abs(v - x)), 1.0)])
            continue
        j = bisect.bisect_right(values, x)
        low, high = values[j - 1], values[j]
        t = (x - low) / (high - low)
        corners.append([(low, 1.0 - t), (high, t)])
    keys = list(atlas["axes"])
    cells = {tuple(float(c[k]) for k in keys): c for c in atlas["cells"] if c["params"] is not None}
    picked: list[tuple[Any, float]] = []
    for corner in itertools.product(*corners):
        cell = cells.get(tuple(v for v, _ in corner))
        weight = math.prod(w for _, w in corner)
        if cell is not None and weight > 0.0:
            picked.append((system.forms.params_from_dict(cell["params"]), weight))
    if not picked:
        return nearest
    if len(picked) == 1:  # on a grid point (or a single safe corner): that set, bit for bit
        return picked[0][0]
    total = math.fsum(w for _, w in picked)
    space = system.space(tuple(atlas["tuned"]), system.default_base())
    values = {}
    for name in space.names:
        _, _, log = space.bounds(name)
        xs = [float(getattr(p, name)) for p, _ in picked]
        if log and all(x > 0 for x in xs):
            values[name] = math.exp(
                math.fsum(w * math.log(x) for x, (_, w) in zip(xs, picked, strict=True)) / total
            )
        else:
            values[name] = math.fsum(w * x for x, (_, w) in zip(xs, picked, strict=True)) / total
    return dataclasses.replace(nearest, **values)
