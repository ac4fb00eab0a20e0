"""Documented parameters: every physical value carries its unit and its source.

A parameter dataclass declares each field with :func:`param`; :func:`validate` checks the values when
the dataclass is created and names the offending field and value: a ``TypeError`` where the value is
not of the field's declared type (a ``float`` field takes a real number: ``int``, ``float`` or a numpy
real scalar, stored as ``float``; never ``bool``, ``str``, ``None``, ``complex`` or a list; a
``tuple[float, ...]`` field a tuple of them, of the declared length), a ``ValueError`` where it is not
finite or lies outside its range; :func:`describe` prints the provenance table that ``assets/README.md``
quotes (shown on docs/model.md).

Sources are written as "000 Sec. 5" (a section, table or equation of the seed paper
``000_226d4d20c6a43ca9.txt``), "assumed (why)" or "calibrated (how)".
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
import types
import typing
from collections.abc import Iterator
from typing import Any, Literal

import numpy as np

__all__ = ["ParamInfo", "check_type", "describe", "param", "param_info", "validate"]


@dataclasses.dataclass(frozen=True)
class ParamInfo:
    """Unit, source, admissible range and meaning of one parameter."""

    unit: str
    source: str
    doc: str
    low: float | None = None
    high: float | None = None
    low_inclusive: bool = True


def param(
    default: Any,
    *,
    unit: str,
    source: str,
    doc: str,
    low: float | None = None,
    high: float | None = None,
    positive: bool = False,
) -> Any:
    """A dataclass field with provenance; ``positive=True`` means the value must be > 0."""
    if positive:
        low, low_inclusive = 0.0, False
    else:
        low_inclusive = True
    info = ParamInfo(unit=unit, source=source, doc=doc, low=low, high=high, low_inclusive=low_inclusive)
    if isinstance(default, list | dict | tuple):
        value = default
        return dataclasses.field(default_factory=lambda: value, metadata={"info": info})
    return dataclasses.field(default=default, metadata={"info": info})


def param_info(cls_or_obj: Any, name: str) -> ParamInfo:
    """The :class:`ParamInfo` of field ``name``."""
    for field in dataclasses.fields(cls_or_obj):
        if field.name == name:
            return field.metadata["info"]
    raise KeyError(name)


def _numbers(value: Any) -> Iterator[float]:
    if isinstance(value, bool):
        return
    if isinstance(value, int | float):
        yield float(value)
    elif isinstance(value, tuple | list):
        for item in value:
            yield from _numbers(item)


def _is_real(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_)


def check_type(where: str, hint: Any, value: Any) -> Any:
    """``value`` as the type ``hint`` declares (a real number as ``float``, a tuple of them as a tuple of
    floats); ``TypeError`` naming ``where`` and the value where it is not of that type. Handles
    ``float``, ``int``, ``bool``, ``str``, ``Literal[...]``, ``tuple[X, ...]``, ``tuple[X, Y]``,
    ``X | None`` and dataclasses; any other hint passes the value through unchecked."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        if len(inner) == 1:
            return check_type(where, inner[0], value)
        return value
    if hint is float:
        if not _is_real(value):
            raise TypeError(f"{where} must be a real number, got {value!r} ({type(value).__name__})")
        try:
            return float(value)
        except OverflowError:  # an integer beyond a float's range
            raise ValueError(
                f"{where} must be finite, got an integer of {len(str(abs(value)))} digits"
            ) from None
    if hint is int:
        if not (isinstance(value, numbers.Integral) and not isinstance(value, bool | np.bool_)):
            raise TypeError(f"{where} must be an integer, got {value!r} ({type(value).__name__})")
        return int(value)
    if hint is bool:
        if not isinstance(value, bool | np.bool_):
            raise TypeError(f"{where} must be True or False, got {value!r} ({type(value).__name__})")
        return bool(value)
    if hint is str:
        if not isinstance(value, str):
            raise TypeError(f"{where} must be a string, got {value!r} ({type(value).__name__})")
        return value
    if origin is Literal:
        if not any(type(value) is type(choice) and value == choice for choice in args):
            raise ValueError(f"{where} must be one of {list(args)}, got {value!r}")
        return value
    if origin is tuple:
        if not isinstance(value, tuple):
            raise TypeError(f"{where} must be a tuple, got {value!r} ({type(value).__name__})")
        if len(args) == 2 and args[1] is Ellipsis:
            kinds = [args[0]] * len(value)
        else:
            if len(value) != len(args):
                raise ValueError(f"{where} must hold {len(args)} values, got {len(value)}: {value!r}")
            kinds = list(args)
        pairs = enumerate(zip(kinds, value, strict=True))
        return tuple(check_type(f"{where}[{i}]", kind, item) for i, (kind, item) in pairs)
    if isinstance(hint, type) and dataclasses.is_dataclass(hint) and not isinstance(value, hint):
        raise TypeError(f"{where} must be a {hint.__name__}, got {value!r} ({type(value).__name__})")
    return value


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    try:
        return typing.get_type_hints(cls)
    except (NameError, TypeError):  # an annotation that does not resolve: no type checks
        return {}


def validate(obj: Any) -> None:
    """Check every field of the dataclass ``obj``: ``TypeError`` naming the first field whose value is
    not of its declared type (:func:`check_type`; a real number is stored as ``float``), ``ValueError``
    naming the first that is not finite or lies outside its range."""
    cls = type(obj).__name__
    hints = _hints(type(obj))
    for field in dataclasses.fields(obj):
        info: ParamInfo | None = field.metadata.get("info")
        value = getattr(obj, field.name)
        if field.name in hints:
            checked = check_type(f"{cls}.{field.name}", hints[field.name], value)
            if checked is not value:
                object.__setattr__(obj, field.name, checked)
                value = checked
        for number in _numbers(value):
            if not math.isfinite(number):
                raise ValueError(f"{cls}.{field.name} must be finite, got {value!r}")
            if info is None:
                continue
            if info.low is not None:
                too_low = number < info.low if info.low_inclusive else number <= info.low
                if too_low:
                    bound = ">=" if info.low_inclusive else ">"
                    raise ValueError(
                        f"{cls}.{field.name} must be {bound} {info.low} {info.unit}, got {value!r}"
                    )
            if info.high is not None and number > info.high:
                raise ValueError(f"{cls}.{field.name} must be <= {info.high} {info.unit}, got {value!r}")


def describe(obj: Any) -> str:
    """A Markdown table of the fields of a parameter dataclass instance: value, unit, source, meaning."""
    rows = ["| field | value | unit | source | meaning |", "| --- | --- | --- | --- | --- |"]
    for field in dataclasses.fields(obj):
        info: ParamInfo | None = field.metadata.get("info")
        if info is None:
            continue
        rows.append(
            f"| `{field.name}` | {getattr(obj, field.name)!r} | {info.unit} | {info.source} | {info.doc} |"
        )
    return "\n".join(rows)
