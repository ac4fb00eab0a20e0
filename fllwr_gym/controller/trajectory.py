"""Trajectory planning (000 Sec. 4.3): the active body compression z_body0 → z_body1 over T (Eq. 21-22).

Eq. 21 is a 7th-order polynomial in (t − t0) whose first four coefficients are fixed by the start state
(position, velocity, acceleration, jerk). The printed closed form of the other four (Eq. 22) does not meet
its own end conditions (checked: a test would fail on it), so they are obtained here by solving the 4 × 4
linear system of the end conditions once, when the compression is planned (at the start of full support,
not in the 4 kHz loop).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["BoundaryState", "SepticProfile"]


@dataclass(frozen=True)
class BoundaryState:
    """Position [m], velocity [m/s], acceleration [m/s²] and jerk [m/s³] at one end of the profile."""

    position: float
    velocity: float = 0.0
    acceleration: float = 0.0
    jerk: float = 0.0

    def __post_init__(self) -> None:
        for name in ("position", "velocity", "acceleration", "jerk"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f"BoundaryState.{name} must be finite, got {value!r}")


@dataclass(frozen=True)
class SepticProfile:
    """z(t) of Eq. 21 from ``start`` at ``t0`` to ``end`` at ``t0 + duration``; holds ``end`` afterwards."""

    t0: float
    duration: float
    coefficients: tuple[float, ...]

    @classmethod
    def plan(
        cls, start: BoundaryState, end: BoundaryState, duration: float, t0: float = 0.0
    ) -> SepticProfile:
        if not (math.isfinite(duration) and duration > 0.0):
            raise ValueError(f"compression duration must be a finite number > 0 s, got {duration!r}")
        head = np.array([start.position, start.velocity, start.acceleration / 2.0, start.jerk / 6.0])
        powers = np.arange(8)
        # Rows: the k-th derivative (k = 0..3) of Σ c_n τ^n at τ = T, split into known head and unknown tail.
        rows = np.array(
            [[math.perm(n, k) * duration ** (n - k) if n >= k else 0.0 for n in powers] for k in range(4)]
        )
        target = np.array([end.position, end.velocity, end.acceleration, end.jerk])
        tail = np.linalg.solve(rows[:, 4:], target - rows[:, :4] @ head)
        return cls(t0=float(t0), duration=float(duration), coefficients=tuple(np.concatenate([head, tail])))

    def __call__(self, t: float) -> tuple[float, float, float]:
        """Position, velocity and acceleration at time ``t`` (clamped to the profile's interval)."""
        tau = min(max(t - self.t0, 0.0), self.duration)
        c = self.coefficients
        position = velocity = acceleration = 0.0
        for n in range(7, -1, -1):
            position = position * tau + c[n]
        for n in range(7, 0, -1):
            velocity = velocity * tau + n * c[n]
        for n in range(7, 1, -1):
            acceleration = acceleration * tau + n * (n - 1) * c[n]
        return position, velocity, acceleration

    def jerk(self, t: float) -> float:
        tau = min(max(t - self.t0, 0.0), self.duration)
        c = self.coefficients
        value = 0.0
        for n in range(7, 2, -1):
            value = value * tau + n * (n - 1) * (n - 2) * c[n]
        return value
