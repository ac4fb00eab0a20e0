"""Compiled (numba) twins of the kinematics and force-distribution functions the 4 kHz loop calls.

Each function computes what its numpy reference in :mod:`fllwr_gym.kinematics` or
:mod:`fllwr_gym.controller.force_distribution` computes, for the four legs at once, without the
per-call overhead of small numpy operations; ``tests/test_compiled.py`` checks every pair agrees to
round-off. Geometry is passed as a float array ``[L_t, L_s, L_l, L_r, K_ps, L_ps0]`` (see
:func:`geometry_array`). Unreachable IK targets are reported through the returned flag instead of an
exception (numba's ``nopython`` mode), and the caller decides.

The work is done per leg on scalars and tuples (``_leg_*``), which numba keeps off the heap; the
``*_into`` forms write into arrays the caller owns, so the compiled control tick allocates next to
nothing (each small heap array costs ~0.1 µs, and a tick needs dozens). The array-returning forms wrap
them for the reference controller and the tests.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from fllwr_gym.kinematics import LegGeometry

__all__ = [
    "body_state",
    "body_state_into",
    "bounded_start_rate",
    "fk",
    "geometry_array",
    "ik",
    "impact",
    "jacobian",
    "joint_torque",
    "references",
    "references_into",
    "roll_pitch",
    "rotation",
    "rotation_into",
    "spring_h",
    "tiptoe_force",
    "tiptoe_force_into",
    "tiptoe_velocity",
    "tiptoe_velocity_into",
    "vertical_force_torques",
    "vertical_force_torques_into",
    "vtlsa",
    "vtlsa_into",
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


# --- one leg, on scalars ---------------------------------------------------------------------------------


@_jit
def _leg_fk(q0: float, q1: float, q2: float, g: np.ndarray) -> tuple[float, float, float]:
    up = g[0] * math.sin(q1) - g[1] * math.sin(q2)
    return g[0] * math.cos(q1) - g[1] * math.cos(q2), math.cos(q0) * up, math.sin(q0) * up


@_jit
def _leg_jacobian(q0: float, q1: float, q2: float, g: np.ndarray):
    """Rows of the 3 × 3 Jacobian, each a 3-tuple."""
    cs, ss = math.cos(q0), math.sin(q0)
    ct, st = math.cos(q1), math.sin(q1)
    cr, sr = math.cos(q2), math.sin(q2)
    up = g[0] * st - g[1] * sr
    return (
        (0.0, -g[0] * st, g[1] * sr),
        (-ss * up, g[0] * cs * ct, -g[1] * cs * cr),
        (cs * up, g[0] * ss * ct, -g[1] * ss * cr),
    )


@_jit
def _leg_spring_h(q1: float, q2: float, g: np.ndarray) -> float:
    """H = (0, h, −h): the spring's torque correction on the thigh and rocker IDUs."""
    length = math.sqrt(g[3] ** 2 + g[2] ** 2 - 2.0 * g[2] * g[3] * math.cos(math.pi - q1 + q2))
    return -g[4] * (length - g[5]) * g[2] * g[3] * math.sin(q1 - q2) / length


@_jit
def _leg_ik(x: float, y: float, z: float, g: np.ndarray, knee: int) -> tuple[bool, float, float, float]:
    lt, ls = g[0], g[1]
    side = math.atan2(z, y)
    if side > math.pi / 2:
        side -= math.pi
    elif side < -math.pi / 2:
        side += math.pi
    up = y * math.cos(side) + z * math.sin(side)
    cos_knee = (lt * lt + ls * ls - x * x - up * up) / (2.0 * lt * ls)
    if not abs(cos_knee) < 1.0 or (y == 0.0 and z == 0.0):
        return False, math.nan, math.nan, math.nan
    knee_angle = knee * math.acos(cos_knee)
    thigh = math.atan2(up, x) - math.atan2(ls * math.sin(knee_angle), lt - ls * math.cos(knee_angle))
    thigh = (thigh + math.pi) % (2.0 * math.pi) - math.pi
    return True, side, thigh, thigh - knee_angle


@_jit
def _solve_augmented(r0, r1, r2) -> tuple[float, float, float]:
    """x of the 3 × 3 system whose augmented rows [a_i0, a_i1, a_i2, b_i] are r0..r2, by Gaussian
    elimination with partial pivoting (the first row of largest magnitude is the pivot)."""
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
def _solve3(a: np.ndarray, b: np.ndarray, transpose: bool = False) -> tuple[float, float, float]:
    """x with a x = b (aᵀ x = b if ``transpose``) for a 3 × 3 array ``a``."""
    if transpose:
        return _solve_augmented(
            (a[0, 0], a[1, 0], a[2, 0], b[0]),
            (a[0, 1], a[1, 1], a[2, 1], b[1]),
            (a[0, 2], a[1, 2], a[2, 2], b[2]),
        )
    return _solve_augmented(
        (a[0, 0], a[0, 1], a[0, 2], b[0]),
        (a[1, 0], a[1, 1], a[1, 2], b[1]),
        (a[2, 0], a[2, 1], a[2, 2], b[2]),
    )


@_jit
def _jacobian_transpose_times(j, f0: float, f1: float, f2: float) -> tuple[float, float, float]:
    return (
        j[0][0] * f0 + j[1][0] * f1 + j[2][0] * f2,
        j[0][1] * f0 + j[1][1] * f1 + j[2][1] * f2,
        j[0][2] * f0 + j[1][2] * f1 + j[2][2] * f2,
    )


# --- four legs, arrays -----------------------------------------------------------------------------------


@_jit
def fk(q: np.ndarray, g: np.ndarray) -> np.ndarray:
    out = np.empty((q.shape[0], 3))
    for i in range(q.shape[0]):
        out[i, 0], out[i, 1], out[i, 2] = _leg_fk(q[i, 0], q[i, 1], q[i, 2], g)
    return out


@_jit
def jacobian(q: np.ndarray, g: np.ndarray) -> np.ndarray:
    out = np.empty((q.shape[0], 3, 3))
    for i in range(q.shape[0]):
        j = _leg_jacobian(q[i, 0], q[i, 1], q[i, 2], g)
        for r in range(3):
            out[i, r, 0], out[i, r, 1], out[i, r, 2] = j[r]
    return out


@_jit
def spring_h(q: np.ndarray, g: np.ndarray) -> np.ndarray:
    out = np.zeros((q.shape[0], 3))
    for i in range(q.shape[0]):
        h = _leg_spring_h(q[i, 1], q[i, 2], g)
        out[i, 1] = h
        out[i, 2] = -h
    return out


@_jit
def joint_torque(q: np.ndarray, f: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Eq. 14: τ = Jᵀ F + H, per leg."""
    out = np.empty((q.shape[0], 3))
    for i in range(q.shape[0]):
        j = _leg_jacobian(q[i, 0], q[i, 1], q[i, 2], g)
        h = _leg_spring_h(q[i, 1], q[i, 2], g)
        t0, t1, t2 = _jacobian_transpose_times(j, f[i, 0], f[i, 1], f[i, 2])
        out[i, 0], out[i, 1], out[i, 2] = t0, t1 + h, t2 - h
    return out


@_jit
def tiptoe_velocity_into(q: np.ndarray, dq: np.ndarray, g: np.ndarray, out: np.ndarray) -> None:
    """J(q) q̇ per leg: each tiptoe's velocity relative to its hip, leg frame (y_l: the body's up), into
    ``out``."""
    for i in range(q.shape[0]):
        j = _leg_jacobian(q[i, 0], q[i, 1], q[i, 2], g)
        for r in range(3):
            out[i, r] = j[r][0] * dq[i, 0] + j[r][1] * dq[i, 1] + j[r][2] * dq[i, 2]


@_jit
def tiptoe_velocity(q: np.ndarray, dq: np.ndarray, g: np.ndarray) -> np.ndarray:
    out = np.empty((q.shape[0], 3))
    tiptoe_velocity_into(q, dq, g, out)
    return out


@_jit
def impact(
    jump: float, others: float, descent_speed: float, ratio: float, floor: float, share: float
) -> bool:
    """Whether a tiptoe's velocity relative to the body changed by ``jump`` [m/s] (the norm of the change)
    within one joint sample as only its own impact can: by more than ``ratio`` × the descent speed, at
    least ``floor``, and more than ``share`` × the largest jump of the other tiptoes in the same sample
    (``others``).

    Why: the ground stops a foot within a few samples (Kelvin-Voigt damping on a 0.1 kg foot), so its
    velocity relative to the body jumps by a sizeable part of the descent speed at once, in whatever
    direction the ground pushes (a rock's flank pushes it sideways). An aerial foot also jumps relative to
    the body when another leg's impact jolts the body, in the same sample and by a fraction of that leg's
    own jump, which the share criterion rejects; the body's slower motions move it smoothly (measured:
    evaluate/touchdown_grid.py, tests/test_touchdown.py)."""
    return jump > max(ratio * abs(descent_speed), floor, share * others)


@_jit
def tiptoe_force_into(q: np.ndarray, tau: np.ndarray, g: np.ndarray, out: np.ndarray) -> None:
    """Eq. 20: F = (Jᵀ)⁻¹ (τ − H), per leg, into ``out``."""
    for i in range(q.shape[0]):
        j = _leg_jacobian(q[i, 0], q[i, 1], q[i, 2], g)
        h = _leg_spring_h(q[i, 1], q[i, 2], g)
        out[i, 0], out[i, 1], out[i, 2] = _solve_augmented(
            (j[0][0], j[1][0], j[2][0], tau[i, 0]),
            (j[0][1], j[1][1], j[2][1], tau[i, 1] - h),
            (j[0][2], j[1][2], j[2][2], tau[i, 2] + h),
        )


@_jit
def tiptoe_force(q: np.ndarray, tau: np.ndarray, g: np.ndarray) -> np.ndarray:
    out = np.empty((q.shape[0], 3))
    tiptoe_force_into(q, tau, g, out)
    return out


@_jit
def ik(p: np.ndarray, g: np.ndarray, knee: int) -> tuple[np.ndarray, bool]:
    """Inverse kinematics of every row of p; the flag is False if any target is unreachable."""
    out = np.empty((p.shape[0], 3))
    ok = True
    for i in range(p.shape[0]):
        reachable, out[i, 0], out[i, 1], out[i, 2] = _leg_ik(p[i, 0], p[i, 1], p[i, 2], g, knee)
        ok = ok and reachable
    return out, ok


_GROUPS = ((0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3))


@_jit
def vtlsa_into(xy: np.ndarray, demand: np.ndarray, forces: np.ndarray) -> None:
    """Eq. 30-31 for tiptoes at xy (4, 2) relative to the centre of mass, into ``forces`` (4,)."""
    forces[:] = 0.0
    q0, q1, q2 = demand[0] / 4.0, demand[1] / 4.0, demand[2] / 4.0
    for group in _GROUPS:
        a, b, c = group
        share = _solve_augmented(
            (1.0, 1.0, 1.0, q0),
            (xy[a, 1], xy[b, 1], xy[c, 1], q1),
            (-xy[a, 0], -xy[b, 0], -xy[c, 0], q2),
        )
        forces[a] += share[0]
        forces[b] += share[1]
        forces[c] += share[2]


@_jit
def vtlsa(xy: np.ndarray, demand: np.ndarray) -> np.ndarray:
    forces = np.empty(4)
    vtlsa_into(xy, demand, forces)
    return forces


@_jit
def roll_pitch(quat: np.ndarray, first: int) -> tuple[float, float]:
    """:func:`fllwr_gym.sensors.roll_pitch_from_quat` of the unit quaternion (w, x, y, z) stored at
    ``quat[first:first + 4]``."""
    w, x, y, z = quat[first], quat[first + 1], quat[first + 2], quat[first + 3]
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    return roll, pitch


@_jit
def rotation_into(roll: float, pitch: float, out: np.ndarray) -> None:
    """R_b from roll and pitch (yaw 0), Z-Y-X convention."""
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    out[0, 0], out[0, 1], out[0, 2] = cp, sp * sr, sp * cr
    out[1, 0], out[1, 1], out[1, 2] = 0.0, cr, -sr
    out[2, 0], out[2, 1], out[2, 2] = -sp, cp * sr, cp * cr


@_jit
def rotation(roll: float, pitch: float) -> np.ndarray:
    out = np.empty((3, 3))
    rotation_into(roll, pitch, out)
    return out


@_jit
def body_state_into(
    q: np.ndarray,
    dq: np.ndarray,
    hip_pos: np.ndarray,
    hip_rot: np.ndarray,
    g: np.ndarray,
    rot_b: np.ndarray,
    omega,
    p_body: np.ndarray,
    velocity: np.ndarray,
) -> None:
    """Tiptoes in the body frame (4, 3) and the body's velocity in the level world frame (3,), from the
    joints and the IMU, assuming the feet do not slip: v_b = −R_b (ω × ᵇP + ᵇṖ), averaged over the legs."""
    velocity[:] = 0.0
    for i in range(4):
        p_leg = _leg_fk(q[i, 0], q[i, 1], q[i, 2], g)
        j = _leg_jacobian(q[i, 0], q[i, 1], q[i, 2], g)
        v_leg0 = j[0][0] * dq[i, 0] + j[0][1] * dq[i, 1] + j[0][2] * dq[i, 2]
        v_leg1 = j[1][0] * dq[i, 0] + j[1][1] * dq[i, 1] + j[1][2] * dq[i, 2]
        v_leg2 = j[2][0] * dq[i, 0] + j[2][1] * dq[i, 1] + j[2][2] * dq[i, 2]
        for r in range(3):
            p_body[i, r] = hip_pos[i, r] + (
                hip_rot[i, r, 0] * p_leg[0] + hip_rot[i, r, 1] * p_leg[1] + hip_rot[i, r, 2] * p_leg[2]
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


@_jit
def body_state(
    q: np.ndarray,
    dq: np.ndarray,
    hip_pos: np.ndarray,
    hip_rot: np.ndarray,
    g: np.ndarray,
    rot_b: np.ndarray,
    omega,
) -> tuple[np.ndarray, np.ndarray]:
    p_body = np.empty((4, 3))
    velocity = np.empty(3)
    body_state_into(q, dq, hip_pos, hip_rot, g, rot_b, omega, p_body, velocity)
    return p_body, velocity


@_jit
def references_into(
    world_tiptoes: np.ndarray,
    z_ref: float,
    vz_ref: float,
    hip_pos: np.ndarray,
    hip_rot: np.ndarray,
    g: np.ndarray,
    q_ref: np.ndarray,
    dq_ref: np.ndarray,
) -> bool:
    """Joint references (and rates) that put the recorded tiptoes under a level body at height z_ref;
    False (and the outputs untouched from the first unreachable leg on) if a tiptoe is out of reach."""
    for i in range(4):
        d0 = world_tiptoes[i, 0] - hip_pos[i, 0]
        d1 = world_tiptoes[i, 1] - hip_pos[i, 1]
        d2 = world_tiptoes[i, 2] - z_ref - hip_pos[i, 2]
        # R_iᵀ (P − hip) and R_iᵀ (0, 0, −v_z)
        x = hip_rot[i, 0, 0] * d0 + hip_rot[i, 1, 0] * d1 + hip_rot[i, 2, 0] * d2
        y = hip_rot[i, 0, 1] * d0 + hip_rot[i, 1, 1] * d1 + hip_rot[i, 2, 1] * d2
        z = hip_rot[i, 0, 2] * d0 + hip_rot[i, 1, 2] * d1 + hip_rot[i, 2, 2] * d2
        reachable, s, t, r = _leg_ik(x, y, z, g, 1)
        if not reachable:
            return False
        j = _leg_jacobian(s, t, r, g)
        q_ref[i, 0], q_ref[i, 1], q_ref[i, 2] = s, t, r
        dq_ref[i, 0], dq_ref[i, 1], dq_ref[i, 2] = _solve_augmented(
            (j[0][0], j[0][1], j[0][2], -hip_rot[i, 2, 0] * vz_ref),
            (j[1][0], j[1][1], j[1][2], -hip_rot[i, 2, 1] * vz_ref),
            (j[2][0], j[2][1], j[2][2], -hip_rot[i, 2, 2] * vz_ref),
        )
    return True


@_jit
def references(
    world_tiptoes: np.ndarray,
    z_ref: float,
    vz_ref: float,
    hip_pos: np.ndarray,
    hip_rot: np.ndarray,
    g: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, bool]:
    q_ref = np.full((4, 3), np.nan)
    dq_ref = np.zeros((4, 3))
    ok = references_into(world_tiptoes, z_ref, vz_ref, hip_pos, hip_rot, g, q_ref, dq_ref)
    return q_ref, dq_ref, ok


@_jit
def vertical_force_torques_into(
    q: np.ndarray, forces: np.ndarray, hip_rot: np.ndarray, g: np.ndarray, out: np.ndarray
) -> None:
    """Eq. 14 for tiptoes pushing straight down (body frame) with the ground's vertical forces ``forces``:
    F_leg = R_iᵀ (0, 0, −F_i)."""
    for i in range(4):
        j = _leg_jacobian(q[i, 0], q[i, 1], q[i, 2], g)
        h = _leg_spring_h(q[i, 1], q[i, 2], g)
        f0, f1, f2 = (
            -hip_rot[i, 2, 0] * forces[i],
            -hip_rot[i, 2, 1] * forces[i],
            -hip_rot[i, 2, 2] * forces[i],
        )
        t0, t1, t2 = _jacobian_transpose_times(j, f0, f1, f2)
        out[i, 0], out[i, 1], out[i, 2] = t0, t1 + h, t2 - h


@_jit
def vertical_force_torques(
    q: np.ndarray, forces: np.ndarray, hip_rot: np.ndarray, g: np.ndarray
) -> np.ndarray:
    out = np.empty((4, 3))
    vertical_force_torques_into(q, forces, hip_rot, g, out)
    return out
