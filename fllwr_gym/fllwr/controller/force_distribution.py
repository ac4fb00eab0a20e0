"""Vertical foot forces that realise the stabilizer's demand (000 Sec. 4.5, Eq. 29-31).

Eq. 29 asks for four vertical tiptoe forces F_iz (from the ground, up) whose sum is m_b (z̈_b − g) and
whose moments about the centre of mass are I_bx ω̇_bx and I_by ω̇_by. The moment of a vertical force at
(x, y) is (y F, −x F, 0), so the rows are [1 …], [y_i …], [−x_i …] with (x_i, y_i) the tiptoe relative to
the centre of mass (r_com + r_i in the paper). The printed third row carries +x_i: with it the pitch
loop would push the wrong way, so the sign here follows the cross product (a test checks the moments).

Three solvers, selectable by name, all returning forces that satisfy Eq. 29 exactly when it is solvable:
``"vtlsa"`` (the paper's virtual three-leg supporting algorithm, Eq. 30-31), ``"pinv"`` (Moore-Penrose
minimum-norm solution) and ``"nonnegative"`` (minimum-norm solution with every F_iz ≥ 0: feet can only
push; the 4 × 3 system leaves a one-dimensional family, so the constrained optimum is a clamp on it).
Each is a kernel on the 3 × 4 matrix (:func:`distribution_matrix_into`), :func:`distribute_into` picks
one by its index in :data:`SOLVERS`; the numpy-facing functions call the same kernels.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fllwr_gym.fllwr.kinematics import solve_augmented
from fllwr_gym.kernels import jit

__all__ = [
    "SOLVERS",
    "SOLVER_NAMES",
    "VTLSA_GROUPS",
    "distribute",
    "distribute_into",
    "distribution_matrix",
    "distribution_matrix_into",
    "nonnegative",
    "pinv",
    "solver_index",
    "vtlsa",
]

Array = NDArray[np.float64]

SOLVER_NAMES = ("vtlsa", "pinv", "nonnegative")
"""The solvers; :func:`distribute_into` takes a solver by its index here."""
_VTLSA, _PINV = SOLVER_NAMES.index("vtlsa"), SOLVER_NAMES.index("pinv")

VTLSA_GROUPS = ((0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3))
"""Leg triples of the virtual three-leg supports (legs 1-2-3, 1-2-4, 1-3-4, 2-3-4; Eq. 31)."""


@jit
def distribution_matrix_into(tiptoes_xy: np.ndarray, a: np.ndarray) -> None:
    """The 3 × 4 matrix of Eq. 29 for tiptoes at (x_i, y_i) relative to the centre of mass, into ``a``."""
    for leg in range(4):
        a[0, leg], a[1, leg], a[2, leg] = 1.0, tiptoes_xy[leg, 1], -tiptoes_xy[leg, 0]


@jit
def vtlsa_into(a: np.ndarray, demand: np.ndarray, forces: np.ndarray) -> None:
    """Eq. 30-31: each leg triple carries a quarter of the demand; a leg sums its triples' shares."""
    forces[:] = 0.0
    q0, q1, q2 = demand[0] / 4.0, demand[1] / 4.0, demand[2] / 4.0
    for group in VTLSA_GROUPS:
        i, j, k = group
        share = solve_augmented(
            (a[0, i], a[0, j], a[0, k], q0),
            (a[1, i], a[1, j], a[1, k], q1),
            (a[2, i], a[2, j], a[2, k], q2),
        )
        forces[i] += share[0]
        forces[j] += share[1]
        forces[k] += share[2]


@jit
def _solve3(a: np.ndarray, b: np.ndarray) -> tuple[float, float, float]:
    """x with a x = b for a 3 × 3 array ``a``."""
    return solve_augmented(
        (a[0, 0], a[0, 1], a[0, 2], b[0]),
        (a[1, 0], a[1, 1], a[1, 2], b[1]),
        (a[2, 0], a[2, 1], a[2, 2], b[2]),
    )


@jit
def _minimum_norm(a: np.ndarray, demand: np.ndarray) -> np.ndarray:
    """F = Aᵀ (A Aᵀ)⁻¹ b (the Moore-Penrose inverse of a full-row-rank A)."""
    return a.T @ np.array(_solve3(a @ a.T, demand))


@jit
def pinv_into(a: np.ndarray, demand: np.ndarray, forces: np.ndarray) -> None:
    """Minimum-norm solution."""
    forces[:] = _minimum_norm(a, demand)


@jit
def nonnegative_into(a: np.ndarray, demand: np.ndarray, forces: np.ndarray) -> None:
    """Minimum-norm F ≥ 0 with A F = b; where no such F exists, the member of the solution line closest
    to F ≥ 0 (largest smallest component), so Eq. 29 still holds exactly. The line is F(s) = particular +
    s·null, with the null vector of A from its 3 × 3 minors (the result is independent of its sign) and the
    minimum norm at s = 0 (particular ⟂ null)."""
    particular = _minimum_norm(a, demand)
    null = np.empty(4)
    for i in range(4):
        m = np.empty((3, 3))
        col = 0
        for j in range(4):
            if j != i:
                m[:, col] = a[:, j]
                col += 1
        null[i] = (-1.0) ** i * np.linalg.det(m)
    null /= math.sqrt(np.sum(null * null))
    low, high = -np.inf, np.inf
    for i in range(4):
        if null[i] > 0.0:
            low = max(low, -particular[i] / null[i])
        elif null[i] < 0.0:
            high = min(high, -particular[i] / null[i])
    if low <= high:
        forces[:] = particular + min(max(0.0, low), high) * null
        return
    # Infeasible: maximise the smallest force along the line (a 1-D max-min, attained where two lines cross).
    best, best_min = 0.0, np.min(particular)
    for i in range(4):
        for j in range(i + 1, 4):
            if null[i] != null[j]:
                s = (particular[j] - particular[i]) / (null[i] - null[j])
                value = np.min(particular + s * null)
                if value > best_min:
                    best, best_min = s, value
    forces[:] = particular + best * null


@jit
def distribute_into(solver: int, a: np.ndarray, demand: np.ndarray, forces: np.ndarray) -> None:
    """Eq. 29's vertical forces for ``demand`` with the matrix ``a``, by solver ``SOLVER_NAMES[solver]``."""
    if solver == _VTLSA:
        vtlsa_into(a, demand, forces)
    elif solver == _PINV:
        pinv_into(a, demand, forces)
    else:
        nonnegative_into(a, demand, forces)


def distribution_matrix(tiptoes_xy: ArrayLike) -> Array:
    """The 3 × 4 matrix of Eq. 29 for tiptoes at (x_i, y_i) relative to the centre of mass [m]."""
    xy = np.ascontiguousarray(tiptoes_xy, dtype=float)
    if xy.shape != (4, 2):
        raise ValueError(f"tiptoes_xy must have shape (4, 2), got {xy.shape}")
    a = np.empty((3, 4))
    distribution_matrix_into(xy, a)
    return a


def _numpy_solver(kernel) -> Callable[[Array, Array], Array]:
    def solve(matrix: Array, demand: Array) -> Array:
        forces = np.empty(4)
        kernel(np.ascontiguousarray(matrix, dtype=float), np.ascontiguousarray(demand, dtype=float), forces)
        return forces

    solve.__doc__ = kernel.__doc__
    return solve


vtlsa = _numpy_solver(vtlsa_into)
pinv = _numpy_solver(pinv_into)
nonnegative = _numpy_solver(nonnegative_into)

SOLVERS: dict[str, Callable[[Array, Array], Array]] = dict(
    zip(SOLVER_NAMES, (vtlsa, pinv, nonnegative), strict=True)
)
"""The solvers by name, as numpy functions of the matrix and the demand."""


def solver_index(name: str) -> int:
    """The index of solver ``name`` in :data:`SOLVER_NAMES` (``ValueError`` naming the choices otherwise)."""
    if name not in SOLVER_NAMES:
        raise ValueError(f"unknown force distribution solver {name!r}; choose one of {sorted(SOLVER_NAMES)}")
    return SOLVER_NAMES.index(name)


def distribute(tiptoes_xy: ArrayLike, demand: ArrayLike, solver: str = "vtlsa") -> Array:
    """Vertical foot forces [N] for ``demand`` = (m_b (z̈ − g) [N], I_bx ω̇_bx [N·m], I_by ω̇_by [N·m])."""
    return SOLVERS[SOLVER_NAMES[solver_index(solver)]](distribution_matrix(tiptoes_xy), demand)
