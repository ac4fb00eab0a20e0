"""Compiled (numba) twins of the kinematics and force-distribution functions the 4 kHz loop calls.

Each function computes exactly what its numpy reference in :mod:`fllwr_gym.kinematics` or
:mod:`fllwr_gym.controller.force_distribution` computes, for the four legs at once, without the
per-call overhead of small numpy operations (≈ 1 µs instead of ≈ 20-60 µs per call);
``tests/test_compiled.py`` checks every pair agrees to round-off. Geometry is passed as a float array
``[L_t, L_s, L_l, L_r, K_ps, L_ps0]`` (see :func:`geometry_array`). Unreachable IK targets are reported
through the returned flag instead of an exception (numba's ``nopython`` mode), and the caller raises.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from fllwr_gym.kinematics import LegGeometry

__all__ = [
    "fk",
    "geometry_array",
    "ik",
    "jacobian",
    "joint_torque",
    "solve_rows",
    "spring_h",
    "tiptoe_force",
    "vtlsa",
]

_jit = numba.njit(cache=True, fastmath=False, nogil=True)


def geometry_array(leg: LegGeometry) -> np.ndarray:
    return np.array(
        [
            leg.thigh_length,
            leg.shank_length,
            leg.spring_thigh_anchor,
            leg.spring_shank_anchor,
            leg.spring_stiffness,
            leg.spring_rest_length,
        ]
    )


@_jit
def fk(q: np.ndarray, g: np.ndarray) -> np.ndarray:
    out = np.empty((q.shape[0], 3))
    for i in range(q.shape[0]):
        up = g[0] * math.sin(q[i, 1]) - g[1] * math.sin(q[i, 2])
        out[i, 0] = g[0] * math.cos(q[i, 1]) - g[1] * math.cos(q[i, 2])
        out[i, 1] = math.cos(q[i, 0]) * up
        out[i, 2] = math.sin(q[i, 0]) * up
    return out


@_jit
def jacobian(q: np.ndarray, g: np.ndarray) -> np.ndarray:
    out = np.zeros((q.shape[0], 3, 3))
    for i in range(q.shape[0]):
        cs, ss = math.cos(q[i, 0]), math.sin(q[i, 0])
        ct, st = math.cos(q[i, 1]), math.sin(q[i, 1])
        cr, sr = math.cos(q[i, 2]), math.sin(q[i, 2])
        up = g[0] * st - g[1] * sr
        out[i, 0, 1] = -g[0] * st
        out[i, 0, 2] = g[1] * sr
        out[i, 1, 0] = -ss * up
        out[i, 1, 1] = g[0] * cs * ct
        out[i, 1, 2] = -g[1] * cs * cr
        out[i, 2, 0] = cs * up
        out[i, 2, 1] = g[0] * ss * ct
        out[i, 2, 2] = -g[1] * ss * cr
    return out


@_jit
def spring_h(q: np.ndarray, g: np.ndarray) -> np.ndarray:
    out = np.zeros((q.shape[0], 3))
    for i in range(q.shape[0]):
        length = math.sqrt(g[3] ** 2 + g[2] ** 2 - 2.0 * g[2] * g[3] * math.cos(math.pi - q[i, 1] + q[i, 2]))
        h = -g[4] * (length - g[5]) * g[2] * g[3] * math.sin(q[i, 1] - q[i, 2]) / length
        out[i, 1] = h
        out[i, 2] = -h
    return out


@_jit
def _solve3(a: np.ndarray, b: np.ndarray, transpose: bool = False) -> tuple[float, float, float]:
    """x with a x = b (aᵀ x = b if ``transpose``) for a 3 × 3 ``a``, by Gaussian elimination with partial
    pivoting; on scalars, so that the 4 kHz loop allocates nothing here."""
    if transpose:
        r0 = (a[0, 0], a[1, 0], a[2, 0], b[0])
        r1 = (a[0, 1], a[1, 1], a[2, 1], b[1])
        r2 = (a[0, 2], a[1, 2], a[2, 2], b[2])
    else:
        r0 = (a[0, 0], a[0, 1], a[0, 2], b[0])
        r1 = (a[1, 0], a[1, 1], a[1, 2], b[1])
        r2 = (a[2, 0], a[2, 1], a[2, 2], b[2])
    # column 0: the first row of largest magnitude is the pivot
    if abs(r1[0]) > abs(r0[0]):
        if abs(r2[0]) > abs(r1[0]):
            r0, r2 = r2, r0
        else:
            r0, r1 = r1, r0
    elif abs(r2[0]) > abs(r0[0]):
        r0, r2 = r2, r0
    f1, f2 = r1[0] / r0[0], r2[0] / r0[0]
    r1 = (0.0, r1[1] - f1 * r0[1], r1[2] - f1 * r0[2], r1[3] - f1 * r0[3])
    r2 = (0.0, r2[1] - f2 * r0[1], r2[2] - f2 * r0[2], r2[3] - f2 * r0[3])
    if abs(r2[1]) > abs(r1[1]):
        r1, r2 = r2, r1
    f2 = r2[1] / r1[1]
    r2 = (0.0, 0.0, r2[2] - f2 * r1[2], r2[3] - f2 * r1[3])
    x2 = r2[3] / r2[2]
    x1 = (r1[3] - r1[2] * x2) / r1[1]
    x0 = (r0[3] - r0[1] * x1 - r0[2] * x2) / r0[0]
    return x0, x1, x2


@_jit
def solve_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x[i] = a[i]⁻¹ b[i] for stacks of 3 × 3 systems."""
    out = np.empty((a.shape[0], 3))
    for i in range(a.shape[0]):
        out[i, 0], out[i, 1], out[i, 2] = _solve3(a[i], b[i])
    return out


@_jit
def joint_torque(q: np.ndarray, f: np.ndarray, g: np.ndarray) -> np.ndarray:
    jac = jacobian(q, g)
    out = spring_h(q, g)
    for i in range(q.shape[0]):
        for j in range(3):
            for k in range(3):
                out[i, j] += jac[i, k, j] * f[i, k]
    return out


@_jit
def tiptoe_force(q: np.ndarray, tau: np.ndarray, g: np.ndarray) -> np.ndarray:
    jac = jacobian(q, g)
    rhs = tau - spring_h(q, g)
    out = np.empty((q.shape[0], 3))
    for i in range(q.shape[0]):
        out[i, 0], out[i, 1], out[i, 2] = _solve3(jac[i], rhs[i], True)
    return out


@_jit
def ik(p: np.ndarray, g: np.ndarray, knee: int) -> tuple[np.ndarray, bool]:
    """Inverse kinematics of every row of p; the flag is False if any target is unreachable."""
    out = np.empty((p.shape[0], 3))
    lt, ls = g[0], g[1]
    ok = True
    for i in range(p.shape[0]):
        x, y, z = p[i, 0], p[i, 1], p[i, 2]
        side = math.atan2(z, y)
        if side > math.pi / 2:
            side -= math.pi
        elif side < -math.pi / 2:
            side += math.pi
        up = y * math.cos(side) + z * math.sin(side)
        cos_knee = (lt * lt + ls * ls - x * x - up * up) / (2.0 * lt * ls)
        if not abs(cos_knee) < 1.0 or (y == 0.0 and z == 0.0):
            ok = False
            out[i, :] = np.nan
            continue
        knee_angle = knee * math.acos(cos_knee)
        thigh = math.atan2(up, x) - math.atan2(ls * math.sin(knee_angle), lt - ls * math.cos(knee_angle))
        thigh = (thigh + math.pi) % (2.0 * math.pi) - math.pi
        out[i, 0] = side
        out[i, 1] = thigh
        out[i, 2] = thigh - knee_angle
    return out, ok


_GROUPS = np.array([[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]])


@_jit
def vtlsa(xy: np.ndarray, demand: np.ndarray) -> np.ndarray:
    """Eq. 30-31 for tiptoes at xy (4, 2) relative to the centre of mass."""
    forces = np.zeros(4)
    quarter = demand / 4.0
    a = np.empty((3, 3))
    for group in range(4):
        for col in range(3):
            leg = _GROUPS[group, col]
            a[0, col] = 1.0
            a[1, col] = xy[leg, 1]
            a[2, col] = -xy[leg, 0]
        share = _solve3(a, quarter)
        for col in range(3):
            forces[_GROUPS[group, col]] += share[col]
    return forces


@_jit
def rotation(roll: float, pitch: float) -> np.ndarray:
    """R_b from roll and pitch (yaw 0), Z-Y-X convention."""
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    out = np.empty((3, 3))
    out[0, 0], out[0, 1], out[0, 2] = cp, sp * sr, sp * cr
    out[1, 0], out[1, 1], out[1, 2] = 0.0, cr, -sr
    out[2, 0], out[2, 1], out[2, 2] = -sp, cp * sr, cp * cr
    return out


@_jit
def body_state(
    q: np.ndarray,
    dq: np.ndarray,
    hip_pos: np.ndarray,
    hip_rot: np.ndarray,
    g: np.ndarray,
    rot_b: np.ndarray,
    omega: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Tiptoes in the body frame (4, 3) and the body's velocity in the level world frame (3,), from the
    joints and the IMU, assuming the feet do not slip: v_b = −R_b (ω × ᵇP + ᵇṖ), averaged over the legs.
    (Products written out: numba's ``@`` on 3-vectors costs more than the arithmetic.)"""
    p_leg = fk(q, g)
    jac = jacobian(q, g)
    p_body = np.empty((4, 3))
    velocity = np.zeros(3)
    for i in range(4):
        v_leg0 = jac[i, 0, 0] * dq[i, 0] + jac[i, 0, 1] * dq[i, 1] + jac[i, 0, 2] * dq[i, 2]
        v_leg1 = jac[i, 1, 0] * dq[i, 0] + jac[i, 1, 1] * dq[i, 1] + jac[i, 1, 2] * dq[i, 2]
        v_leg2 = jac[i, 2, 0] * dq[i, 0] + jac[i, 2, 1] * dq[i, 1] + jac[i, 2, 2] * dq[i, 2]
        for r in range(3):
            p_body[i, r] = hip_pos[i, r] + (
                hip_rot[i, r, 0] * p_leg[i, 0]
                + hip_rot[i, r, 1] * p_leg[i, 1]
                + hip_rot[i, r, 2] * p_leg[i, 2]
            )
        px, py, pz = p_body[i, 0], p_body[i, 1], p_body[i, 2]
        w0 = omega[1] * pz - omega[2] * py
        w1 = omega[2] * px - omega[0] * pz
        w2 = omega[0] * py - omega[1] * px
        u0 = w0 + (hip_rot[i, 0, 0] * v_leg0 + hip_rot[i, 0, 1] * v_leg1 + hip_rot[i, 0, 2] * v_leg2)
        u1 = w1 + (hip_rot[i, 1, 0] * v_leg0 + hip_rot[i, 1, 1] * v_leg1 + hip_rot[i, 1, 2] * v_leg2)
        u2 = w2 + (hip_rot[i, 2, 0] * v_leg0 + hip_rot[i, 2, 1] * v_leg1 + hip_rot[i, 2, 2] * v_leg2)
        for r in range(3):
            velocity[r] -= rot_b[r, 0] * u0 + rot_b[r, 1] * u1 + rot_b[r, 2] * u2
    for r in range(3):
        velocity[r] /= 4.0
    return p_body, velocity


@_jit
def references(
    world_tiptoes: np.ndarray,
    z_ref: float,
    vz_ref: float,
    hip_pos: np.ndarray,
    hip_rot: np.ndarray,
    g: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, bool]:
    """Joint references (and rates) that put the recorded tiptoes under a level body at height z_ref."""
    p_leg = np.empty((4, 3))
    v_leg = np.empty((4, 3))
    for i in range(4):
        d0 = world_tiptoes[i, 0] - hip_pos[i, 0]
        d1 = world_tiptoes[i, 1] - hip_pos[i, 1]
        d2 = world_tiptoes[i, 2] - z_ref - hip_pos[i, 2]
        for r in range(3):  # R_iᵀ (P − hip) and R_iᵀ (0, 0, −v_z)
            p_leg[i, r] = hip_rot[i, 0, r] * d0 + hip_rot[i, 1, r] * d1 + hip_rot[i, 2, r] * d2
            v_leg[i, r] = -hip_rot[i, 2, r] * vz_ref
    q_ref, ok = ik(p_leg, g, 1)
    if not ok:
        return q_ref, np.zeros((4, 3)), False
    return q_ref, solve_rows(jacobian(q_ref, g), v_leg), True


@_jit
def vertical_force_torques(
    q: np.ndarray, forces: np.ndarray, hip_rot: np.ndarray, g: np.ndarray
) -> np.ndarray:
    """Eq. 14 for tiptoes pushing straight down (body frame) with the ground's vertical forces ``forces``."""
    f_leg = np.empty((4, 3))
    for i in range(4):
        for r in range(3):  # R_iᵀ (0, 0, −F_i)
            f_leg[i, r] = -hip_rot[i, 2, r] * forces[i]
    return joint_torque(q, f_leg, g)
