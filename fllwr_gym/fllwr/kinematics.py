"""Leg and body kinematics of the FLLWR (seed 000, Sec. 3, Eq. 1-15), as pure numpy functions.

Conventions (000 Sec. 3.1-3.2):

* Leg frame Σ_l: origin at the hip (side-joint centre), ``x_l`` points from the hip towards the body
  centre (horizontal), ``y_l`` is parallel to the body's ``z_b`` (up), ``z_l = x_l × y_l``.
* Joint vector ``q = [θs, θt, θr]``: side angle (rotation about ``x_l``), thigh angle and rocker angle,
  both measured in the leg's sagittal plane from ``x_l`` towards ``y_l``. Because the five-bar is a
  parallelogram, the rocker arm is parallel to the shank, so θr is the absolute angle of the shank.
* The knee angle between thigh and shank is ``B = θt − θr`` (Eq. 4-5). This robot's legs work on the
  branch ``0 < B < π`` (``knee=+1``: knee up and outward); ``knee=-1`` selects the mirror branch.
* ``F_tip`` is the force the tiptoe exerts on its surroundings (for a foot on the ground, the negative
  of the ground reaction), in the leg frame; ``τ = J_vᵀ F_tip + H`` (Eq. 14) is then the IDU torque that
  holds the leg in static equilibrium, with ``H = ∂E_ps/∂q`` the passive spring's correction (Eq. 12-13).

Each formula is a numba kernel on one leg's scalars (``leg_*``), which the control tick inlines; the
row kernels (``*_rows``, ``*_into``) apply them to the legs of a ``(n, 3)`` array, and the public
functions (:func:`forward_kinematics`, :func:`jacobian`, ...) are thin wrappers over those that check
their arguments and broadcast over leading axes, so one call handles the four legs at once: ``q`` of
shape ``(4, 3)`` gives tiptoes of shape ``(4, 3)`` and Jacobians of shape ``(4, 3, 3)``. The kernels
take the geometry as a float array ``[L_t, L_s, L_l, L_r, K_ps, L_ps0]`` (:func:`geometry_array`).
Unreachable IK targets are reported by a returned flag instead of an exception (numba's ``nopython``
mode) and the caller decides. Nothing here imports MuJoCo; ``tests/test_kinematics.py`` checks every
function against finite differences and against MuJoCo's own quantities.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fllwr_gym.fllwr.params.constants import TABLE1_TIPTOES
from fllwr_gym.fllwr.params.robot import LegGeometry, RobotParams
from fllwr_gym.kernels import jit, jit_inline, kernels_as_python

__all__ = [
    "LegGeometry",
    "body_to_leg",
    "forward_kinematics",
    "geometry_array",
    "inverse_kinematics",
    "jacobian",
    "joint_torque",
    "leg_to_body",
    "mujoco_to_paper_angles",
    "paper_to_mujoco_angles",
    "paper_to_mujoco_torque",
    "spring_correction",
    "spring_energy",
    "spring_length",
    "table1_joint_angles",
    "tiptoe_force",
    "tiptoe_world",
]

Array = NDArray[np.float64]


@functools.lru_cache(maxsize=16)
def _geometry(leg: LegGeometry) -> Array:
    """:func:`geometry_array` of ``leg``, made once (the kernels only read it)."""
    return geometry_array(leg)


def geometry_array(leg: LegGeometry) -> Array:
    """The kernels' geometry ``[L_t, L_s, L_l, L_r, K_ps, L_ps0]`` of ``leg``."""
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


# --- one leg, on scalars (g: the geometry array) ----------------------------------------------------------


@jit_inline
def leg_trig(q0: float, q1: float, q2: float) -> tuple[float, float, float, float, float, float]:
    """(cos θs, sin θs, cos θt, sin θt, cos θr, sin θr): what :func:`trig_tiptoe` and
    :func:`trig_jacobian` take, so that a tick computes them once for both."""
    return math.cos(q0), math.sin(q0), math.cos(q1), math.sin(q1), math.cos(q2), math.sin(q2)


@jit_inline
def trig_tiptoe(trig, g: np.ndarray) -> tuple[float, float, float]:
    """:func:`leg_tiptoe` of the joint angles whose :func:`leg_trig` is ``trig``."""
    cs, ss, ct, st, cr, sr = trig
    up = g[0] * st - g[1] * sr
    return g[0] * ct - g[1] * cr, cs * up, ss * up


@jit_inline
def trig_jacobian(trig, g: np.ndarray):
    """:func:`leg_jacobian` of the joint angles whose :func:`leg_trig` is ``trig``."""
    cs, ss, ct, st, cr, sr = trig
    up = g[0] * st - g[1] * sr
    return (
        (0.0, -g[0] * st, g[1] * sr),
        (-ss * up, g[0] * cs * ct, -g[1] * cs * cr),
        (cs * up, g[0] * ss * ct, -g[1] * ss * cr),
    )


@jit
def leg_tiptoe(q0: float, q1: float, q2: float, g: np.ndarray) -> tuple[float, float, float]:
    """Tiptoe position in the leg frame, Eq. (1)."""
    return trig_tiptoe(leg_trig(q0, q1, q2), g)


@jit
def leg_jacobian(q0: float, q1: float, q2: float, g: np.ndarray):
    """Rows of the velocity Jacobian ∂P_tip/∂q of Eq. (1), Eq. (6)-(7), each a 3-tuple."""
    return trig_jacobian(leg_trig(q0, q1, q2), g)


@jit
def leg_spring_length(q1: float, q2: float, g: np.ndarray) -> float:
    """Length of the passive thigh-shank spring, Eq. (8)."""
    return math.sqrt(g[3] * g[3] + g[2] * g[2] - 2.0 * g[2] * g[3] * math.cos(math.pi - q1 + q2))


@jit
def leg_spring_h(q1: float, q2: float, g: np.ndarray) -> float:
    """h of the spring's correction H = ∂E_ps/∂q = (0, h, −h), Eq. (12)-(13): from Eq. (8)-(9),
    ``∂L_ps/∂θt = −L_l L_r sin(θt − θr) / L_ps``, so
    ``h = −K_ps (L_ps − L_ps0) L_l L_r sin(θt − θr) / L_ps``."""
    length = leg_spring_length(q1, q2, g)
    return -g[4] * (length - g[5]) * g[2] * g[3] * math.sin(q1 - q2) / length


_TWO_PI = 2.0 * math.pi


@jit_inline
def wrap_angle(angle: float) -> float:
    """``(angle + π) % 2π − π``, the same bits, with the ``%`` (a call of the C library's ``fmod``
    compiled) skipped where ``angle + π`` lies strictly between −2π and 2π (but for 0): there ``fmod``
    returns its operand unchanged (it is exact), and the sign rule of Python's ``%`` (which numba follows)
    adds 2π to a negative one."""
    shifted = angle + math.pi
    if -_TWO_PI < shifted < 0.0:
        shifted += _TWO_PI
    elif not 0.0 < shifted < _TWO_PI:
        shifted %= _TWO_PI
    return shifted - math.pi


@jit
def leg_ik(x: float, y: float, z: float, g: np.ndarray, knee: int) -> tuple[bool, float, float, float]:
    """Eq. (2)-(5): (reachable, θs, θt, θr) of the tiptoe target (x, y, z); NaNs where unreachable.

    The side angle is taken in (−π/2, π/2) as in Eq. (2), so the sagittal coordinate carries the sign;
    (x, sagittal up) = R(θt) · (L_t − L_s cos B, L_s sin B) is solved for θt with atan2 (Eq. 3 without the
    quadrant ambiguity of arcsin/arctan)."""
    lt, ls = g[0], g[1]
    side = math.atan2(z, y)
    if side > math.pi / 2:
        side -= math.pi
    elif side < -math.pi / 2:
        side += math.pi
    up = y * math.cos(side) + z * math.sin(side)
    cos_knee = (lt * lt + ls * ls - x * x - up * up) / (2.0 * lt * ls)  # Eq. (5)
    if not abs(cos_knee) < 1.0 or (y == 0.0 and z == 0.0):
        return False, math.nan, math.nan, math.nan
    knee_angle = knee * math.acos(cos_knee)  # B = θt − θr, Eq. (4)
    thigh = math.atan2(up, x) - math.atan2(ls * math.sin(knee_angle), lt - ls * math.cos(knee_angle))
    thigh = wrap_angle(thigh)
    return True, side, thigh, thigh - knee_angle


@jit
def solve_augmented(r0, r1, r2) -> tuple[float, float, float]:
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


@jit
def jacobian_transpose_times(j, f0: float, f1: float, f2: float) -> tuple[float, float, float]:
    return (
        j[0][0] * f0 + j[1][0] * f1 + j[2][0] * f2,
        j[0][1] * f0 + j[1][1] * f1 + j[2][1] * f2,
        j[0][2] * f0 + j[1][2] * f1 + j[2][2] * f2,
    )


@jit_inline
def trig_tiptoe_velocity(trig, dq0: float, dq1: float, dq2: float, g: np.ndarray):
    """:func:`leg_tiptoe_velocity` of the joint angles whose :func:`leg_trig` is ``trig``."""
    j = trig_jacobian(trig, g)
    return (
        j[0][0] * dq0 + j[0][1] * dq1 + j[0][2] * dq2,
        j[1][0] * dq0 + j[1][1] * dq1 + j[1][2] * dq2,
        j[2][0] * dq0 + j[2][1] * dq1 + j[2][2] * dq2,
    )


@jit
def leg_tiptoe_velocity(q0: float, q1: float, q2: float, dq0: float, dq1: float, dq2: float, g: np.ndarray):
    """J(q) q̇: the tiptoe's velocity relative to its hip, leg frame (y_l: the body's up)."""
    return trig_tiptoe_velocity(leg_trig(q0, q1, q2), dq0, dq1, dq2, g)


@jit
def rotate(r: np.ndarray, x: float, y: float, z: float) -> tuple[float, float, float]:
    """r (x, y, z) for a 3 × 3 matrix r."""
    return (
        r[0, 0] * x + r[0, 1] * y + r[0, 2] * z,
        r[1, 0] * x + r[1, 1] * y + r[1, 2] * z,
        r[2, 0] * x + r[2, 1] * y + r[2, 2] * z,
    )


@jit
def rotate_back(r: np.ndarray, x: float, y: float, z: float) -> tuple[float, float, float]:
    """rᵀ (x, y, z) for a 3 × 3 matrix r."""
    return (
        r[0, 0] * x + r[1, 0] * y + r[2, 0] * z,
        r[0, 1] * x + r[1, 1] * y + r[2, 1] * z,
        r[0, 2] * x + r[1, 2] * y + r[2, 2] * z,
    )


@jit
def leg_to_body_point(hip_pos: np.ndarray, hip_rot: np.ndarray, x: float, y: float, z: float):
    """``ᵇP = ᵇP_l + ᵇR_l ˡP`` (the bracket of Eq. 15) for the hip at ``hip_pos`` (3,) turned by
    ``hip_rot`` (3, 3)."""
    a, b, c = rotate(hip_rot, x, y, z)
    return hip_pos[0] + a, hip_pos[1] + b, hip_pos[2] + c


@jit
def body_to_leg_point(hip_pos: np.ndarray, hip_rot: np.ndarray, x: float, y: float, z: float):
    """Inverse of :func:`leg_to_body_point`: ``ˡP = ᵇR_lᵀ (ᵇP − ᵇP_l)``."""
    return rotate_back(hip_rot, x - hip_pos[0], y - hip_pos[1], z - hip_pos[2])


@jit_inline
def trig_joint_torque(trig, q1: float, q2: float, f0: float, f1: float, f2: float, g: np.ndarray):
    """:func:`leg_joint_torque` of the joint angles ``(θs, q1, q2)`` whose :func:`leg_trig` is ``trig``."""
    j = trig_jacobian(trig, g)
    h = leg_spring_h(q1, q2, g)
    t0, t1, t2 = jacobian_transpose_times(j, f0, f1, f2)
    return t0, t1 + h, t2 - h


@jit
def leg_joint_torque(q0: float, q1: float, q2: float, f0: float, f1: float, f2: float, g: np.ndarray):
    """IDU torques that balance a tiptoe force, ``τ = J_vᵀ F_tip + H``, Eq. (14)."""
    return trig_joint_torque(leg_trig(q0, q1, q2), q1, q2, f0, f1, f2, g)


@jit
def leg_tiptoe_force(q0: float, q1: float, q2: float, t0: float, t1: float, t2: float, g: np.ndarray):
    """Tiptoe force from IDU torques, ``F_tip = (J_vᵀ)⁻¹ (τ − H)``, Eq. (20)."""
    j = leg_jacobian(q0, q1, q2, g)
    h = leg_spring_h(q1, q2, g)
    return solve_augmented(
        (j[0][0], j[1][0], j[2][0], t0),
        (j[0][1], j[1][1], j[2][1], t1 - h),
        (j[0][2], j[1][2], j[2][2], t2 + h),
    )


# --- the legs of a (n, 3) array ---------------------------------------------------------------------------


@jit
def forward_kinematics_rows(q: np.ndarray, g: np.ndarray) -> np.ndarray:
    out = np.empty((q.shape[0], 3))
    for i in range(q.shape[0]):
        out[i, 0], out[i, 1], out[i, 2] = leg_tiptoe(q[i, 0], q[i, 1], q[i, 2], g)
    return out


@jit
def jacobian_rows(q: np.ndarray, g: np.ndarray) -> np.ndarray:
    out = np.empty((q.shape[0], 3, 3))
    for i in range(q.shape[0]):
        j = leg_jacobian(q[i, 0], q[i, 1], q[i, 2], g)
        for r in range(3):
            out[i, r, 0], out[i, r, 1], out[i, r, 2] = j[r]
    return out


@jit
def spring_length_rows(q: np.ndarray, g: np.ndarray) -> np.ndarray:
    out = np.empty(q.shape[0])
    for i in range(q.shape[0]):
        out[i] = leg_spring_length(q[i, 1], q[i, 2], g)
    return out


@jit
def spring_correction_rows(q: np.ndarray, g: np.ndarray) -> np.ndarray:
    out = np.zeros((q.shape[0], 3))
    for i in range(q.shape[0]):
        h = leg_spring_h(q[i, 1], q[i, 2], g)
        out[i, 1] = h
        out[i, 2] = -h
    return out


@jit
def joint_torque_rows(q: np.ndarray, f: np.ndarray, g: np.ndarray) -> np.ndarray:
    out = np.empty((q.shape[0], 3))
    for i in range(q.shape[0]):
        out[i, 0], out[i, 1], out[i, 2] = leg_joint_torque(
            q[i, 0], q[i, 1], q[i, 2], f[i, 0], f[i, 1], f[i, 2], g
        )
    return out


@jit
def tiptoe_force_into(q: np.ndarray, tau: np.ndarray, g: np.ndarray, out: np.ndarray) -> None:
    for i in range(q.shape[0]):
        out[i, 0], out[i, 1], out[i, 2] = leg_tiptoe_force(
            q[i, 0], q[i, 1], q[i, 2], tau[i, 0], tau[i, 1], tau[i, 2], g
        )


@jit
def tiptoe_force_rows(q: np.ndarray, tau: np.ndarray, g: np.ndarray) -> np.ndarray:
    out = np.empty((q.shape[0], 3))
    tiptoe_force_into(q, tau, g, out)
    return out


@jit
def tiptoe_velocity_into(q: np.ndarray, dq: np.ndarray, g: np.ndarray, out: np.ndarray) -> None:
    """J(q) q̇ per leg: each tiptoe's velocity relative to its hip, leg frame (y_l: the body's up), into
    ``out``."""
    for i in range(q.shape[0]):
        out[i, 0], out[i, 1], out[i, 2] = leg_tiptoe_velocity(
            q[i, 0], q[i, 1], q[i, 2], dq[i, 0], dq[i, 1], dq[i, 2], g
        )


@jit
def rotate_rows(r: np.ndarray, p: np.ndarray) -> np.ndarray:
    out = np.empty((p.shape[0], 3))
    for i in range(p.shape[0]):
        out[i, 0], out[i, 1], out[i, 2] = rotate(r, p[i, 0], p[i, 1], p[i, 2])
    return out


@jit
def inverse_kinematics_rows(p: np.ndarray, g: np.ndarray, knee: int) -> tuple[np.ndarray, bool]:
    """Inverse kinematics of every row of p; the flag is False if any target is unreachable."""
    out = np.empty((p.shape[0], 3))
    ok = True
    for i in range(p.shape[0]):
        reachable, out[i, 0], out[i, 1], out[i, 2] = leg_ik(p[i, 0], p[i, 1], p[i, 2], g, knee)
        ok = ok and reachable
    return out, ok


# --- the body (four legs) ---------------------------------------------------------------------------------


@jit
def world_z_row(roll: float, pitch: float) -> tuple[float, float, float]:
    """The third row of R_b (:func:`rotation_into`): what a body-frame vector adds to world z."""
    return -math.sin(pitch), math.cos(pitch) * math.sin(roll), math.cos(pitch) * math.cos(roll)


@jit
def rotation_into(roll: float, pitch: float, out: np.ndarray) -> None:
    """R_b from roll and pitch (yaw 0), Z-Y-X convention."""
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    out[0, 0], out[0, 1], out[0, 2] = cp, sp * sr, sp * cr
    out[1, 0], out[1, 1], out[1, 2] = 0.0, cr, -sr
    out[2, 0], out[2, 1], out[2, 2] = world_z_row(roll, pitch)


@jit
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
    trig: np.ndarray,
) -> None:
    """Tiptoes in the body frame (4, 3) and the body's velocity in the level world frame (3,), from the
    joints and the IMU, assuming the feet do not slip: v_b = −R_b (ω × ᵇP + ᵇṖ), averaged over the legs;
    ``trig`` (4, 6) gets each leg's :func:`leg_trig` (for :func:`vertical_force_torques_into`)."""
    velocity[:] = 0.0
    for i in range(4):
        t = leg_trig(q[i, 0], q[i, 1], q[i, 2])
        for n in range(6):
            trig[i, n] = t[n]
        p_leg = trig_tiptoe(t, g)
        v_leg = trig_tiptoe_velocity(t, dq[i, 0], dq[i, 1], dq[i, 2], g)
        px, py, pz = leg_to_body_point(hip_pos[i], hip_rot[i], p_leg[0], p_leg[1], p_leg[2])
        p_body[i, 0], p_body[i, 1], p_body[i, 2] = px, py, pz
        w0 = omega[1] * pz - omega[2] * py
        w1 = omega[2] * px - omega[0] * pz
        w2 = omega[0] * py - omega[1] * px
        v0, v1, v2 = rotate(hip_rot[i], v_leg[0], v_leg[1], v_leg[2])
        u = rotate(rot_b, w0 + v0, w1 + v1, w2 + v2)
        for r in range(3):
            velocity[r] -= u[r]
    for r in range(3):
        velocity[r] /= 4.0


@jit
def vertical_force_torques_into(
    q: np.ndarray, trig: np.ndarray, forces: np.ndarray, hip_rot: np.ndarray, g: np.ndarray, out: np.ndarray
) -> None:
    """Eq. 14 for tiptoes pushing straight down (body frame) with the ground's vertical forces ``forces``:
    F_leg = R_iᵀ (0, 0, −F_i); ``trig`` (4, 6) holds each leg's :func:`leg_trig` of ``q``
    (:func:`body_state_into`'s)."""
    for i in range(4):
        t = (trig[i, 0], trig[i, 1], trig[i, 2], trig[i, 3], trig[i, 4], trig[i, 5])
        out[i, 0], out[i, 1], out[i, 2] = trig_joint_torque(
            t,
            q[i, 1],
            q[i, 2],
            -hip_rot[i, 2, 0] * forces[i],
            -hip_rot[i, 2, 1] * forces[i],
            -hip_rot[i, 2, 2] * forces[i],
            g,
        )


# --- the numpy-facing functions ---------------------------------------------------------------------------


def _split(q: ArrayLike) -> tuple[Array, Array, Array]:
    q = np.asarray(q, dtype=float)
    if q.shape[-1:] != (3,):
        raise ValueError(f"joint vector must end in a length-3 axis [θs, θt, θr], got shape {q.shape}")
    return q[..., 0], q[..., 1], q[..., 2]


def _rows(values: ArrayLike, what: str) -> tuple[Array, tuple[int, ...]]:
    """``values`` as a C-contiguous (n, 3) float array, and the leading shape to restore."""
    array = np.asarray(values, dtype=float)
    if array.shape[-1:] != (3,):
        raise ValueError(f"{what} must end in a length-3 axis, got shape {array.shape}")
    return np.ascontiguousarray(array.reshape(-1, 3)), array.shape[:-1]


def _joints(q: ArrayLike) -> tuple[Array, tuple[int, ...]]:
    return _rows(q, "joint vector [θs, θt, θr]")


def forward_kinematics(q: ArrayLike, leg: LegGeometry) -> Array:
    """Tiptoe position in the leg frame, Eq. (1)."""
    rows, lead = _joints(q)
    return forward_kinematics_rows(rows, _geometry(leg)).reshape(*lead, 3)


def inverse_kinematics(p_tip: ArrayLike, leg: LegGeometry, knee: int = 1) -> Array:
    """Joint angles ``[θs, θt, θr]`` that put the tiptoe at ``p_tip`` (leg frame), Eq. (2)-(5).

    ``knee=+1`` returns the branch ``0 < θt − θr < π`` used by this robot, ``knee=-1`` the other one.
    The side angle is taken in (−π/2, π/2) as in Eq. (2). Raises ``ValueError`` for a target outside the
    annulus ``|L_s − L_t| < |p| < L_s + L_t`` of the sagittal plane, on the side joint's axis (y = z = 0),
    or containing NaN/inf; the message names the offending target.
    """
    if knee not in (1, -1):
        raise ValueError(f"knee must be +1 or -1, got {knee!r}")
    p = np.asarray(p_tip, dtype=float)
    rows, lead = _rows(p, "tiptoe position [x, y, z]")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"tiptoe position must be finite, got {p.tolist()}")
    if np.any(np.hypot(rows[:, 1], rows[:, 2]) < 1e-12):
        raise ValueError(f"tiptoe target {p.tolist()} lies on the side joint's axis (y = z = 0)")
    q, reachable = inverse_kinematics_rows(rows, _geometry(leg), knee)
    if not reachable:
        bad = np.isnan(q[:, 0])
        near, far = leg.reach
        raise ValueError(
            f"tiptoe target {rows[bad].tolist() if p.ndim > 1 else p.tolist()} is unreachable: its distance "
            f"from the thigh joint must lie strictly between {near:.4f} m and {far:.4f} m, got "
            f"{np.linalg.norm(rows[bad], axis=-1)}"
        )
    return q.reshape(*lead, 3)


def jacobian(q: ArrayLike, leg: LegGeometry) -> Array:
    """Velocity Jacobian ``∂P_tip/∂q`` of Eq. (1), Eq. (6)-(7); shape ``(..., 3, 3)``."""
    rows, lead = _joints(q)
    return jacobian_rows(rows, _geometry(leg)).reshape(*lead, 3, 3)


def spring_length(q: ArrayLike, leg: LegGeometry) -> Array:
    """Length of the passive thigh-shank spring, Eq. (8)."""
    rows, lead = _joints(q)
    return spring_length_rows(rows, _geometry(leg)).reshape(lead)


def spring_energy(q: ArrayLike, leg: LegGeometry) -> Array:
    """Elastic energy of the passive spring, Eq. (9) [J]."""
    return 0.5 * leg.spring_stiffness * (spring_length(q, leg) - leg.spring_rest_length) ** 2


def spring_correction(q: ArrayLike, leg: LegGeometry) -> Array:
    """Correction vector ``H = ∂E_ps/∂q = [0, h, −h]`` of Eq. (12)-(13) [N·m] (:func:`leg_spring_h`)."""
    rows, lead = _joints(q)
    return spring_correction_rows(rows, _geometry(leg)).reshape(*lead, 3)


def _pair(q: ArrayLike, other: ArrayLike, what: str) -> tuple[Array, Array, tuple[int, ...]]:
    q_b, other_b = np.broadcast_arrays(np.asarray(q, dtype=float), np.asarray(other, dtype=float))
    rows, lead = _joints(q_b)
    return rows, _rows(other_b, what)[0], lead


def joint_torque(q: ArrayLike, f_tip: ArrayLike, leg: LegGeometry) -> Array:
    """IDU torques that balance a tiptoe force, ``τ = J_vᵀ F_tip + H``, Eq. (14) [N·m]."""
    rows, forces, lead = _pair(q, f_tip, "tiptoe force")
    return joint_torque_rows(rows, forces, _geometry(leg)).reshape(*lead, 3)


def tiptoe_force(q: ArrayLike, tau: ArrayLike, leg: LegGeometry) -> Array:
    """Tiptoe force from IDU torques, ``F_tip = (J_vᵀ)⁻¹ (τ − H)``, Eq. (20) [N].

    Solves the 3×3 system per leg (no explicit inverse); raises ``ValueError`` at a singular posture.
    """
    rows, torques, lead = _pair(q, tau, "joint torque")
    jac = jacobian_rows(rows, _geometry(leg))
    scale = np.prod(np.linalg.norm(jac, axis=-1), axis=-1)
    if np.any(np.abs(np.linalg.det(jac)) <= 1e-12 * scale):
        raise ValueError(f"leg Jacobian is singular at q = {np.asarray(q).tolist()}")
    return tiptoe_force_rows(rows, torques, _geometry(leg)).reshape(*lead, 3)


def _frames(points: ArrayLike, hip_position: ArrayLike, hip_rotation: ArrayLike):
    """Points, hip positions and hip rotations broadcast over their leading axes and flattened to
    (n, 3), (n, 3), (n, 3, 3) (writable copies: the kernels' one type), and the leading shape."""
    p, pos, rot = (np.asarray(v, dtype=float) for v in (points, hip_position, hip_rotation))
    lead = np.broadcast_shapes(p.shape[:-1], pos.shape[:-1], rot.shape[:-2])
    flat = [
        np.array(np.broadcast_to(v, (*lead, *tail)).reshape(-1, *tail))
        for v, tail in ((p, (3,)), (pos, (3,)), (rot, (3, 3)))
    ]
    return (*flat, lead)


def leg_to_body(p_leg: ArrayLike, hip_position: ArrayLike, hip_rotation: ArrayLike) -> Array:
    """``ᵇP = ᵇP_l + ᵇR_l ˡP`` (the bracket of Eq. 15, :func:`leg_to_body_point`)."""
    p, pos, rot, lead = _frames(p_leg, hip_position, hip_rotation)
    rows = [leg_to_body_point(pos[i], rot[i], p[i, 0], p[i, 1], p[i, 2]) for i in range(p.shape[0])]
    return np.array(rows, dtype=float).reshape(*lead, 3)


def body_to_leg(p_body: ArrayLike, hip_position: ArrayLike, hip_rotation: ArrayLike) -> Array:
    """Inverse of :func:`leg_to_body`: ``ˡP = ᵇR_lᵀ (ᵇP − ᵇP_l)`` (:func:`body_to_leg_point`)."""
    p, pos, rot, lead = _frames(p_body, hip_position, hip_rotation)
    rows = [body_to_leg_point(pos[i], rot[i], p[i, 0], p[i, 1], p[i, 2]) for i in range(p.shape[0])]
    return np.array(rows, dtype=float).reshape(*lead, 3)


def table1_joint_angles(robot: RobotParams) -> Array:
    """Paper joint angles ``[θs, θt, θr]`` (4, 3) that put the tiptoes at 000 Table 1. The kernels run as
    plain Python here (the same bits): a first landing need not compile them for four points."""
    with kernels_as_python():
        p_leg = body_to_leg(TABLE1_TIPTOES, robot.hip_positions, robot.hip_rotations)
        return inverse_kinematics(p_leg, robot.leg)


def tiptoe_world(
    body_position: ArrayLike,
    body_rotation: ArrayLike,
    hip_position: ArrayLike,
    hip_rotation: ArrayLike,
    p_leg: ArrayLike,
) -> Array:
    """Tiptoe in the world frame, Eq. (15): ``ʷP = ʷP_b + ʷR_b (ᵇP_l + ᵇR_l ˡP)``."""
    p_body = leg_to_body(p_leg, hip_position, hip_rotation)
    rows, lead = _rows(p_body, "tiptoe position [x, y, z]")
    rotated = rotate_rows(np.ascontiguousarray(body_rotation, dtype=float), rows).reshape(*lead, 3)
    return np.asarray(body_position, dtype=float) + rotated


def paper_to_mujoco_angles(q: ArrayLike) -> Array:
    """``[θs, θt, θr]`` → MuJoCo joint coordinates ``[side, thigh, knee = θr − θt]``.

    The model realises the parallelogram exactly as a serial chain side → thigh → knee plus a fixed
    tendon ``thigh + knee`` whose length is θr (``assets/README.md``).
    """
    side, thigh, rocker = _split(q)
    return np.stack([side, thigh, rocker - thigh], axis=-1)


def mujoco_to_paper_angles(q_mj: ArrayLike) -> Array:
    """Inverse of :func:`paper_to_mujoco_angles`."""
    side, thigh, knee = _split(q_mj)
    return np.stack([side, thigh, thigh + knee], axis=-1)


def paper_to_mujoco_torque(tau: ArrayLike) -> Array:
    """IDU torques ``[τs, τt, τr]`` → generalized forces on ``[side, thigh, knee]``.

    The rocker IDU acts on ``θr = thigh + knee``, so by virtual work it loads both joints:
    ``Q_thigh = τt + τr`` and ``Q_knee = τr``.
    """
    ts, tt, tr = _split(tau)
    return np.stack([ts, tt + tr, tr], axis=-1)
