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
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["SOLVERS", "distribute", "distribution_matrix", "nonnegative", "pinv", "vtlsa"]

Array = NDArray[np.float64]

VTLSA_GROUPS = ((0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3))
"""Leg triples of the virtual three-leg supports (legs 1-2-3, 1-2-4, 1-3-4, 2-3-4; Eq. 31)."""


def distribution_matrix(tiptoes_xy: ArrayLike) -> Array:
    """The 3 × 4 matrix of Eq. 29 for tiptoes at (x_i, y_i) relative to the centre of mass [m]."""
    xy = np.asarray(tiptoes_xy, dtype=float)
    if xy.shape != (4, 2):
        raise ValueError(f"tiptoes_xy must have shape (4, 2), got {xy.shape}")
    return np.vstack([np.ones(4), xy[:, 1], -xy[:, 0]])


def vtlsa(matrix: Array, demand: Array) -> Array:
    """Eq. 30-31: each leg triple carries a quarter of the demand; a leg sums its triples' shares."""
    forces = np.zeros(4)
    quarter = np.asarray(demand, dtype=float) / 4.0
    for group in VTLSA_GROUPS:
        forces[list(group)] += np.linalg.solve(matrix[:, group], quarter)
    return forces


def pinv(matrix: Array, demand: Array) -> Array:
    """Minimum-norm solution F = Aᵀ (A Aᵀ)⁻¹ b (the Moore-Penrose inverse of a full-row-rank A)."""
    return matrix.T @ np.linalg.solve(matrix @ matrix.T, np.asarray(demand, dtype=float))


def nonnegative(matrix: Array, demand: Array) -> Array:
    """Minimum-norm F ≥ 0 with A F = b; where no such F exists, the member of the solution line closest
    to F ≥ 0 (largest smallest component), so Eq. 29 still holds exactly."""
    particular = pinv(matrix, demand)
    null = np.linalg.svd(matrix)[2][-1]  # A null = 0
    # F(s) = particular + s·null; the minimum norm is at s = 0 (particular ⟂ null).
    with np.errstate(divide="ignore"):
        bounds = -particular / null
    low = np.max(np.where(null > 0, bounds, -np.inf))
    high = np.min(np.where(null < 0, bounds, np.inf))
    if low <= high:
        return particular + float(np.clip(0.0, low, high)) * null
    # Infeasible: maximise the smallest force along the line (a 1-D max-min, attained where two lines cross).
    candidates = [0.0]
    for i in range(4):
        for j in range(i + 1, 4):
            if null[i] != null[j]:
                candidates.append((particular[j] - particular[i]) / (null[i] - null[j]))
    best = max(candidates, key=lambda s: np.min(particular + s * null))
    return particular + best * null


SOLVERS: dict[str, Callable[[Array, Array], Array]] = {
    "vtlsa": vtlsa,
    "pinv": pinv,
    "nonnegative": nonnegative,
}


def distribute(tiptoes_xy: ArrayLike, demand: ArrayLike, solver: str = "vtlsa") -> Array:
    """Vertical foot forces [N] for ``demand`` = (m_b (z̈ − g) [N], I_bx ω̇_bx [N·m], I_by ω̇_by [N·m])."""
    try:
        solve = SOLVERS[solver]
    except KeyError:
        raise ValueError(
            f"unknown force distribution solver {solver!r}; choose one of {sorted(SOLVERS)}"
        ) from None
    return solve(distribution_matrix(tiptoes_xy), np.asarray(demand, dtype=float))
