"""Trajectory planning (000 Sec. 4.3): the active body compression z_body0 → z_body1 over T (Eq. 21-22),
and the joint references that follow it.

Eq. 21 is a 7th-order polynomial in (t − t0) whose first four coefficients are fixed by the start state
(position, velocity, acceleration, jerk). The printed closed form of the other four (Eq. 22) does not meet
its own end conditions (checked: a test would fail on it), so they are obtained here by solving the 4 × 4
linear system of the end conditions once, when the compression is planned (at the start of full support,
not in the 4 kHz loop): :func:`septic_coefficients`. :func:`compression_plan` fits the tuned depth and
duration to the touchdown speed so that the plan only decelerates the body. :func:`septic_state`
evaluates the plan; :class:`SepticProfile` is the same plan as a checked Python value.
:func:`joint_references_into` turns the planned body height into joint references for the recorded
tiptoes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import types
from numba.extending import overload

from fllwr_gym.fllwr.kinematics import body_to_leg_point, leg_ik, leg_jacobian, solve_augmented
from fllwr_gym.kernels import jit, jit_inline, power

__all__ = [
    "LAPACK_INT",
    "SMOOTH_STOP_RATIO",
    "BoundaryState",
    "SepticProfile",
    "compression_plan",
    "joint_references_into",
    "septic_coefficients",
    "septic_coefficients_into",
    "septic_jerk",
    "septic_state",
]


def _lapack_int() -> np.dtype:
    try:
        from numba.np.linalg import F_INT_nptype
    except Exception:  # pragma: no cover - numba's internals moved: np.linalg.solve, the pivots unused
        return np.dtype(np.int32)
    return np.dtype(F_INT_nptype)


def _lapack_gesv():
    """numba's binding of LAPACK's ``dgesv``, looked up when a kernel solving a system compiles, not when
    ``fllwr_gym`` is imported: it imports ``scipy.linalg`` (~0.12 s; numba imports it again anyway when it
    first compiles or loads a kernel)."""
    try:
        from numba.np.linalg import _LAPACK

        return _LAPACK().numba_xgesv(types.float64)
    except Exception:  # pragma: no cover - numba's internals moved: compile np.linalg.solve instead
        return None


LAPACK_INT = _lapack_int()
"""The integer type of LAPACK's pivot indices (:func:`septic_coefficients_into`'s ``pivots``)."""


SMOOTH_STOP_RATIO = (6.0 / 7.0, 8.0 / 7.0)
"""The range of ρ = 2|d| / (w T), the plan's depth against the distance covered at constant speed w over T
halved, within which Eq. 21 from (v0 = −w, a0 = j0 = 0) to rest at d with zero acceleration and jerk has a
planned acceleration ≥ 0 throughout (a pure deceleration: the legs never have to pull the body down). ρ = 1
is the symmetric smooth stop. Property of Eq. 21, verified by ``tests/test_controller_parts.py`` on the solved
plans: the acceleration stays ≥ 0 at both ends of the range and turns negative just outside it."""


@jit
def compression_plan(depth: float, duration: float, speed: float, shortest: float) -> tuple[float, float]:
    """The compression actually planned for a body descending at ``speed`` = w ≥ 0 [m/s] at full support:
    ``(depth, duration)`` from the tuned d ≤ 0 [m] and T [s], moved into :data:`SMOOTH_STOP_RATIO` so that
    the plan is a pure deceleration. A slow touchdown (ρ above the range: d is deeper than the body would
    go) plans a shallower stroke over T; a fast one (ρ below: the body would pass d) stops sooner, within
    d, in no less than ``shortest`` [s]. A body not descending (w = 0) plans no compression."""
    if speed <= 0.0:
        return 0.0, duration
    ratio = 2.0 * abs(depth) / (speed * duration)
    if ratio > SMOOTH_STOP_RATIO[1]:
        return -SMOOTH_STOP_RATIO[1] * speed * duration / 2.0, duration
    if ratio < SMOOTH_STOP_RATIO[0]:
        return depth, max(2.0 * abs(depth) / (SMOOTH_STOP_RATIO[0] * speed), shortest)
    return depth, duration


@jit
def septic_coefficients(
    p0: float,
    v0: float,
    a0: float,
    j0: float,
    p1: float,
    v1: float,
    a1: float,
    j1: float,
    duration: float,
    out: np.ndarray,
) -> None:
    """The 8 coefficients c_n of z(τ) = Σ c_n τ^n from (position, velocity, acceleration, jerk) ``p0, v0,
    a0, j0`` at τ = 0 to ``p1, v1, a1, j1`` at τ = ``duration``, into ``out``."""
    septic_coefficients_into(
        p0, v0, a0, j0, p1, v1, a1, j1, duration, out, np.empty((5, 4)), np.empty(4, LAPACK_INT)
    )


@jit_inline
def septic_coefficients_into(
    p0: float,
    v0: float,
    a0: float,
    j0: float,
    p1: float,
    v1: float,
    a1: float,
    j1: float,
    duration: float,
    out: np.ndarray,
    work: np.ndarray,
    pivots: np.ndarray,
) -> None:
    """:func:`septic_coefficients` with its scratch arrays given (the control tick allocates nothing):
    ``work`` (5, 4) floats, ``pivots`` (4,) of :data:`LAPACK_INT`."""
    head = (p0, v0, a0 / 2.0, j0 / 6.0)
    # columns[n - 4, k]: the k-th derivative of Σ c_n τ^n at τ = T, on the unknown c4..c7 (the system's
    # matrix, column by column: its Fortran order, as LAPACK takes it); target: the right-hand side
    columns, target = work[:4], work[4]
    for k in range(4):
        for n in range(4):
            columns[n, k] = 0.0
    target[0], target[1], target[2], target[3] = p1, v1, a1, j1
    for k in range(4):
        for n in range(k, 8):
            falling = 1.0  # n! / (n − k)!
            for f in range(n - k + 1, n + 1):
                falling *= f
            term = falling * power(duration, n - k)
            if n < 4:
                target[k] -= term * head[n]
            else:
                columns[n - 4, k] = term
    solve_columns_into(columns, target, pivots)
    for n in range(4):
        out[n] = head[n]
        out[4 + n] = target[n]


def solve_columns_into(columns: np.ndarray, b: np.ndarray, pivots: np.ndarray) -> None:
    """Solve ``A x = b`` for a square ``A`` given column by column (``columns[j]`` is column j, so
    ``columns`` is ``A.T``), into ``b``; ``columns`` and ``pivots`` (n,) of :data:`LAPACK_INT` are
    overwritten. ``np.linalg.solve``; compiled, LAPACK's
    ``dgesv`` called directly (the routine numba's ``np.linalg.solve`` calls, on the same values: the same
    bits), without its finiteness and shape checks and copies, whose error messages alone took ~2 s of
    the first run's compilation. A singular (or non-finite) system gives NaN (compiled) or raises
    ``LinAlgError`` (plain Python)."""
    b[:] = np.linalg.solve(columns.T, b)


@overload(solve_columns_into)
def _solve_columns_into(columns, b, pivots):
    gesv = _lapack_gesv()
    if gesv is None:  # pragma: no cover
        return lambda columns, b, pivots: _solve_with_numpy(columns, b)
    kind = ord("d")

    def solve(columns, b, pivots):
        n = b.shape[0]
        if gesv(kind, n, 1, columns.ctypes, n, pivots.ctypes, b.ctypes, n) != 0:
            for i in range(n):
                b[i] = np.nan

    return solve


@jit
def _solve_with_numpy(columns: np.ndarray, b: np.ndarray) -> None:  # pragma: no cover
    x = np.linalg.solve(columns.T.copy(), b)
    for i in range(b.shape[0]):
        b[i] = x[i]


@jit
def septic_state(coefficients: np.ndarray, t0: float, duration: float, t: float):
    """Position, velocity and acceleration at time ``t`` (clamped to [t0, t0 + duration])."""
    tau = min(max(t - t0, 0.0), duration)
    position = velocity = acceleration = 0.0
    for n in range(7, -1, -1):
        position = position * tau + coefficients[n]
    for n in range(7, 0, -1):
        velocity = velocity * tau + n * coefficients[n]
    for n in range(7, 1, -1):
        acceleration = acceleration * tau + n * (n - 1) * coefficients[n]
    return position, velocity, acceleration


@jit
def septic_jerk(coefficients: np.ndarray, t0: float, duration: float, t: float) -> float:
    tau = min(max(t - t0, 0.0), duration)
    value = 0.0
    for n in range(7, 2, -1):
        value = value * tau + n * (n - 1) * (n - 2) * coefficients[n]
    return value


@jit
def joint_references_into(
    world_tiptoes: np.ndarray,
    z_ref: float,
    vz_ref: float,
    hip_pos: np.ndarray,
    hip_rot: np.ndarray,
    g: np.ndarray,
    q_ref: np.ndarray,
    dq_ref: np.ndarray,
) -> bool:
    """Joint references (and rates) that put the recorded tiptoes under a level body at height z_ref
    moving at vz_ref: the inverse kinematics of the tiptoes seen from the planned body, and the body
    velocity through the inverse Jacobian. False (and the outputs untouched from the first unreachable leg
    on) if a tiptoe is out of reach."""
    for i in range(4):
        x, y, z = body_to_leg_point(
            hip_pos[i], hip_rot[i], world_tiptoes[i, 0], world_tiptoes[i, 1], world_tiptoes[i, 2] - z_ref
        )
        # an Array and a non-literal knee, as inverse_kinematics_rows passes: leg_ik is compiled once
        reachable, s, t, r = leg_ik(x, y, z, g[:], np.int64(1))
        if not reachable:
            return False
        j = leg_jacobian(s, t, r, g)
        q_ref[i, 0], q_ref[i, 1], q_ref[i, 2] = s, t, r
        dq_ref[i, 0], dq_ref[i, 1], dq_ref[i, 2] = solve_augmented(
            (j[0][0], j[0][1], j[0][2], -hip_rot[i, 2, 0] * vz_ref),
            (j[1][0], j[1][1], j[1][2], -hip_rot[i, 2, 1] * vz_ref),
            (j[2][0], j[2][1], j[2][2], -hip_rot[i, 2, 2] * vz_ref),
        )
    return True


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
        out = np.empty(8)
        septic_coefficients(
            *(float(getattr(start, name)) for name in ("position", "velocity", "acceleration", "jerk")),
            *(float(getattr(end, name)) for name in ("position", "velocity", "acceleration", "jerk")),
            float(duration),
            out,
        )
        return cls(t0=float(t0), duration=float(duration), coefficients=tuple(out.tolist()))

    def __call__(self, t: float) -> tuple[float, float, float]:
        """Position, velocity and acceleration at time ``t`` (clamped to the profile's interval)."""
        return septic_state(np.array(self.coefficients), self.t0, self.duration, float(t))

    def jerk(self, t: float) -> float:
        return septic_jerk(np.array(self.coefficients), self.t0, self.duration, float(t))
