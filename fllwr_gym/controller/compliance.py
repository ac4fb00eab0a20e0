"""Compliance planning (000 Sec. 4.4): smooth switches of stiffness and damping (Eq. 23-24).

A switch from ``coe0`` to ``coe1`` over ``T`` with given start and end rates is the cubic Bézier curve
with control points c0 = coe0, c1 = coe0 + T·rate0/3, c2 = coe1 − T·rate1/3, c3 = coe1 (Eq. 24). The text of
Eq. 23 prints the *derivative* of that curve with respect to t_r (it is the Bernstein form of B'(t_r)),
which meets neither end value; the curve itself does, and so does its rate, as the tests check.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["CoefficientSwitch"]


@dataclass(frozen=True)
class CoefficientSwitch:
    """One coefficient's switch ``start`` → ``end`` over [t0, t0 + duration] with end rates given."""

    t0: float
    duration: float
    start: float
    end: float
    start_rate: float = 0.0
    end_rate: float = 0.0

    def __post_init__(self) -> None:
        for name in ("t0", "duration", "start", "end", "start_rate", "end_rate"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f"CoefficientSwitch.{name} must be finite, got {value!r}")
        if self.duration <= 0.0:
            raise ValueError(f"CoefficientSwitch.duration must be > 0 s, got {self.duration!r}")

    def value(self, t: float) -> float:
        """The coefficient at time t: ``start`` before t0, ``end`` after t0 + duration."""
        s = (t - self.t0) / self.duration
        if s <= 0.0:
            return self.start
        if s >= 1.0:
            return self.end
        c0, c3 = self.start, self.end
        c1 = self.start + self.duration * self.start_rate / 3.0
        c2 = self.end - self.duration * self.end_rate / 3.0
        r = 1.0 - s
        return c0 * r**3 + 3.0 * c1 * r * r * s + 3.0 * c2 * r * s * s + c3 * s**3

    def rate(self, t: float) -> float:
        """d(value)/dt inside the switch (the end rates at its ends), 0 outside."""
        s = (t - self.t0) / self.duration
        if s < 0.0 or s > 1.0:
            return 0.0
        c0, c3 = self.start, self.end
        c1 = self.start + self.duration * self.start_rate / 3.0
        c2 = self.end - self.duration * self.end_rate / 3.0
        r = 1.0 - s
        derivative = 3.0 * (c1 - c0) * r * r + 6.0 * (c2 - c1) * r * s + 3.0 * (c3 - c2) * s * s
        return derivative / self.duration
