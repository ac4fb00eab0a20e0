"""Closed-form dynamics and kinematics of the single-leg lander (001 Sec. 2-3, Eq. 1-6, 10-12, Appendix).

Generalised coordinates q = [y_b, q1, q2] (main-mass height, hip angle, knee angle). The Appendix's
matrices came through the text extraction garbled; these are derived afresh from the Lagrangian of a
sliding point mass m_b and two uniform segments with CoMs at l_i/2, and ``tests/test_impedance_leg.py``
checks every term against MuJoCo's ``mj_fullM``, ``qfrc_bias`` and ``mj_jac``. The derivation differs from
the printed Appendix in M33 (= I2 + l_c2² m2; the printed extra l1 l_c2 m2 cos q2 is wrong: it would make M
depend on the configuration where the kinetic energy does not).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from fllwr_gym.impedance_leg.params import LegParams

__all__ = [
    "bias_forces",
    "foot_jacobian",
    "foot_relative",
    "mass_matrix",
    "relative_kinematics",
    "schur_terms",
]

Array = NDArray[np.float64]


def mass_matrix(q: Array, leg: LegParams) -> Array:
    """M(q) of Eq. 1, 3×3 [kg, kg·m, kg·m²]."""
    _, q1, q2 = q
    m1, m2, mb = leg.thigh_mass, leg.shank_mass, leg.body_mass
    l1, lc1, lc2 = leg.thigh_length, 0.5 * leg.thigh_length, 0.5 * leg.shank_length
    s1, s12, c2 = math.sin(q1), math.sin(q1 + q2), math.cos(q2)
    m12 = (lc1 * m1 + l1 * m2) * s1 + lc2 * m2 * s12
    m13 = lc2 * m2 * s12
    m22 = (
        leg.thigh_inertia + leg.shank_inertia + lc1**2 * m1 + (l1**2 + lc2**2) * m2 + 2.0 * l1 * lc2 * m2 * c2
    )
    m23 = leg.shank_inertia + lc2**2 * m2 + l1 * lc2 * m2 * c2
    m33 = leg.shank_inertia + lc2**2 * m2
    return np.array([[m1 + m2 + mb, m12, m13], [m12, m22, m23], [m13, m23, m33]])


def bias_forces(q: Array, qd: Array, leg: LegParams, gravity: float) -> Array:
    """C(q, q̇) of Eq. 1: gravity, centrifugal and Coriolis terms [N, N·m, N·m] (MuJoCo's ``qfrc_bias``)."""
    _, q1, q2 = q
    _, w1, w2 = qd
    m1, m2, mb = leg.thigh_mass, leg.shank_mass, leg.body_mass
    l1, lc1, lc2 = leg.thigh_length, 0.5 * leg.thigh_length, 0.5 * leg.shank_length
    s1, c1, s2 = math.sin(q1), math.cos(q1), math.sin(q2)
    s12, c12 = math.sin(q1 + q2), math.cos(q1 + q2)
    w12 = w1 + w2
    c_y = gravity * (m1 + m2 + mb) + (lc1 * m1 + l1 * m2) * c1 * w1**2 + lc2 * m2 * c12 * w12**2
    c_1 = gravity * ((lc1 * m1 + l1 * m2) * s1 + lc2 * m2 * s12) - l1 * lc2 * m2 * s2 * w2 * (2.0 * w1 + w2)
    c_2 = lc2 * m2 * (gravity * s12 + l1 * s2 * w1**2)
    return np.array([c_y, c_1, c_2])


def foot_jacobian(q: Array, leg: LegParams) -> Array:
    """Jᵀ of Eq. 1 (3×2): maps the ground force on the foot [f_imp (vertical), f_f (horizontal)] to
    generalised forces. Column 0 is ∂y_f/∂q, column 1 is ∂x_f/∂q (Eq. 11)."""
    _, q1, q2 = q
    l1, l2 = leg.thigh_length, leg.shank_length
    s1, c1, s12, c12 = math.sin(q1), math.cos(q1), math.sin(q1 + q2), math.cos(q1 + q2)
    return np.array([[1.0, 0.0], [l1 * s1 + l2 * s12, -(l1 * c1 + l2 * c12)], [l2 * s12, -l2 * c12]])


def foot_relative(q1: float, q2: float, leg: LegParams) -> tuple[float, float]:
    """(x_f − x_b, y_f − y_b) of Eq. 11 [m]."""
    l1, l2 = leg.thigh_length, leg.shank_length
    return (-l1 * math.sin(q1) - l2 * math.sin(q1 + q2), -l1 * math.cos(q1) - l2 * math.cos(q1 + q2))


def relative_kinematics(
    q1: float, q2: float, w1: float, w2: float, leg: LegParams
) -> tuple[Array, Array, Array]:
    """The terms of Eq. 12 for the foot relative to the main mass.

    Returns ``(rel, a, n)``: rel = (x_f − x_b, y_f − y_b) [m], the 2×2 matrix a = ∂rel/∂(q1, q2) [m] and
    n = ȧ q̇ [m/s²], so that the relative acceleration is a q̈ + n and its velocity a q̇.
    """
    l1, l2 = leg.thigh_length, leg.shank_length
    s1, c1, s12, c12 = math.sin(q1), math.cos(q1), math.sin(q1 + q2), math.cos(q1 + q2)
    w12 = w1 + w2
    rel = np.array([-l1 * s1 - l2 * s12, -l1 * c1 - l2 * c12])
    a = np.array([[-l1 * c1 - l2 * c12, -l2 * c12], [l1 * s1 + l2 * s12, l2 * s12]])
    n = np.array([l1 * s1 * w1**2 + l2 * s12 * w12**2, l1 * c1 * w1**2 + l2 * c12 * w12**2])
    return rel, a, n


def schur_terms(
    mass: Array, bias: Array, generalized_force: Array, n_free: int
) -> tuple[Array, Array, Array]:
    """Eq. 5-6 generalised to any split: eliminate the first ``n_free`` (unactuated) accelerations.

    Returns ``(M_g, C_g, Q_g)`` with M_g = M22 − M21 M11⁻¹ M12, C_g = C2 − M21 M11⁻¹ C1 and
    Q_g = Q2 − M21 M11⁻¹ Q1, where Q = Jᵀ f_ex is the generalised ground force (so Q_g = J_gᵀ f_ex), such
    that M_g q̈_ac + C_g = τ + Q_g holds for the actuated coordinates whatever the free ones do.
    """
    k = n_free
    # One free coordinate (the main mass's slide) needs a division, not a factorisation.
    gain = (mass[:1, 1:] / mass[0, 0]).T if k == 1 else np.linalg.solve(mass[:k, :k], mass[:k, k:]).T
    m_g = mass[k:, k:] - gain @ mass[:k, k:]
    c_g = bias[k:] - gain @ bias[:k]
    q_g = generalized_force[k:] - gain @ generalized_force[:k]
    return m_g, c_g, q_g
