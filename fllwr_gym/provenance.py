"""Documented parameters: every physical value carries its unit and its source.

A parameter dataclass declares each field with :func:`param`; :func:`validate` checks the values when
the dataclass is created and names the offending field in a ``ValueError``; :func:`describe` prints the
provenance table that the README and ``assets/README.md`` quote.

Sources are written as "000 Sec. 5" (a section, table or equation of the seed paper
``000_226d4d20c6a43ca9.txt``), "assumed (why)" or "calibrated (how)".
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator
from typing import Any

__all__ = ["ParamInfo", "describe", "param", "param_info", "validate"]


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


def validate(obj: Any) -> None:
    """Raise ``ValueError`` naming the first field that is not finite or lies outside its range."""
    cls = type(obj).__name__
    for field in dataclasses.fields(obj):
        info: ParamInfo | None = field.metadata.get("info")
        value = getattr(obj, field.name)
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
