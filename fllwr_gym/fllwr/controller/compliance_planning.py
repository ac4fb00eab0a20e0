"""Compliance planning (000 Sec. 4.4): smooth switches of stiffness and damping (Eq. 23-24).

A switch from ``coe0`` to ``coe1`` over ``T`` with given start and end rates is the cubic Bézier curve
with control points c0 = coe0, c1 = coe0 + T·rate0/3, c2 = coe1 − T·rate1/3, c3 = coe1 (Eq. 24). The text of
Eq. 23 prints the *derivative* of that curve with respect to t_r (it is the Bernstein form of B'(t_r)),
which meets neither end value; the curve itself does, and so does its rate, as the tests check.

A switch is a row ``[active, t0, duration, start, end, start_rate, end_rate]`` (:data:`SWITCH_FIELDS`);
an inactive row holds ``start``. The kernels :func:`switch_value`, :func:`switch_rate` and
:func:`switch_to` work on such rows (the controller state keeps one per leg and coefficient);
:class:`CoefficientSwitch` is the same switch as a checked Python value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fllwr_gym.kernels import jit

__all__ = [
    "SWITCH_FIELDS",
    "CoefficientSwitch",
    "bounded_start_rate",
    "switch_rate",
    "switch_to",
    "switch_value",
]

SWITCH_FIELDS = ("active", "t0", "duration", "start", "end", "start_rate", "end_rate")
"""The columns of a switch row."""
_ACTIVE, _T0, _DURATION, _START, _END, _START_RATE, _END_RATE = range(len(SWITCH_FIELDS))


@jit
def bounded_start_rate(start: float, end: float, duration: float, rate: float) -> float:
    """The start rate a coefficient switch ``start`` → ``end`` over ``duration`` may inherit (Eq. 24).

    The switch is a cubic Bézier with control points start, start + duration·rate/3, end, end, so it stays
    within [start, end] (convex hull) exactly when the second point does: the inherited rate is kept where
    it heads for ``end`` no faster than that, and clipped otherwise (a rate heading away becomes 0). Without
    the clip, a leg grounded a few ms before full support passes transition 1's steep rate to transition 2,
    whose curve then dips below zero stiffness."""
    reach = 3.0 * (end - start) / duration
    if reach >= 0.0:
        return min(max(rate, 0.0), reach)
    return max(min(rate, 0.0), reach)


@jit
def _control_points(row: np.ndarray) -> tuple[float, float, float, float]:
    c1 = row[_START] + row[_DURATION] * row[_START_RATE] / 3.0
    # (a switch of the controller ends at rate 0: its c2 is its end, without the division)
    c2 = row[_END] if row[_END_RATE] == 0.0 else row[_END] - row[_DURATION] * row[_END_RATE] / 3.0
    return row[_START], c1, c2, row[_END]


@jit
def switch_value(row: np.ndarray, t: float) -> float:
    """The coefficient at time t: ``start`` before t0 (and while inactive), ``end`` after t0 + duration."""
    if row[_ACTIVE] == 0.0:
        return row[_START]
    s = (t - row[_T0]) / row[_DURATION]
    if s <= 0.0:
        return row[_START]
    if s >= 1.0:
        return row[_END]
    c0, c1, c2, c3 = _control_points(row)
    r = 1.0 - s
    return c0 * (r * r * r) + 3.0 * c1 * r * r * s + 3.0 * c2 * r * s * s + c3 * (s * s * s)


@jit
def switch_rate(row: np.ndarray, t: float) -> float:
    """d(value)/dt inside the switch (the end rates at its ends), 0 outside and while inactive."""
    if row[_ACTIVE] == 0.0:
        return 0.0
    s = (t - row[_T0]) / row[_DURATION]
    if s < 0.0 or s > 1.0:
        return 0.0
    c0, c1, c2, c3 = _control_points(row)
    r = 1.0 - s
    return (3.0 * (c1 - c0) * r * r + 6.0 * (c2 - c1) * r * s + 3.0 * (c3 - c2) * s * s) / row[_DURATION]


@jit
def switch_to(row: np.ndarray, t: float, target: float, duration: float) -> None:
    """Start a switch at ``t`` from the current value and rate to ``target`` over ``duration`` (ending at
    rate 0), the inherited rate bounded so that the switch stays between its ends."""
    start = switch_value(row, t)
    rate = bounded_start_rate(start, target, duration, switch_rate(row, t))
    row[_ACTIVE], row[_T0], row[_DURATION] = 1.0, t, duration
    row[_START], row[_END], row[_START_RATE], row[_END_RATE] = start, target, rate, 0.0


@dataclass(frozen=True)
class CoefficientSwitch:
    """One coefficient's switch ``start`` → ``end`` over [t0, t0 + duration] with end rates given."""

    t0: float
    duration: float
    start: float
    end: float
    start_rate: float = 0.0
    end_rate: float = 0.0
    row: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in SWITCH_FIELDS[1:]:
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f"CoefficientSwitch.{name} must be finite, got {value!r}")
        if self.duration <= 0.0:
            raise ValueError(f"CoefficientSwitch.duration must be > 0 s, got {self.duration!r}")
        row = np.array([1.0] + [float(getattr(self, name)) for name in SWITCH_FIELDS[1:]])
        object.__setattr__(self, "row", row)

    def value(self, t: float) -> float:
        """The coefficient at time t: ``start`` before t0, ``end`` after t0 + duration."""
        return switch_value(self.row, float(t))

    def rate(self, t: float) -> float:
        """d(value)/dt inside the switch (the end rates at its ends), 0 outside."""
        return switch_rate(self.row, float(t))
