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

All functions broadcast over leading axes, so one call handles the four legs at once: ``q`` of shape
``(4, 3)`` gives tiptoes of shape ``(4, 3)`` and Jacobians of shape ``(4, 3, 3)``. Nothing here imports
MuJoCo; ``tests/test_kinematics.py`` checks every function against finite differences and against
MuJoCo's own quantities.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "LegGeometry",
    "body_to_leg",
    "forward_kinematics",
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
    "tiptoe_force",
    "tiptoe_world",
]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class LegGeometry:
    """The numbers the leg equations need (all in SI units; see :class:`fllwr_gym.RobotParams`)."""

    thigh_length: float  # L_t [m]
    shank_length: float  # L_s [m]
    spring_thigh_anchor: float  # L_l [m], knee to the spring's fixed point on the thigh
    spring_shank_anchor: float  # L_r [m], knee to the spring's fixed point on the shank
    spring_stiffness: float  # K_ps [N/m]
    spring_rest_length: float  # L_ps0 [m]

    @property
    def reach(self) -> tuple[float, float]:
        """Hip-to-tiptoe distances at the knee's singular postures (folded, stretched) [m]."""
        return abs(self.shank_length - self.thigh_length), self.shank_length + self.thigh_length


def _split(q: ArrayLike) -> tuple[Array, Array, Array]:
    q = np.asarray(q, dtype=float)
    if q.shape[-1:] != (3,):
        raise ValueError(f"joint vector must end in a length-3 axis [θs, θt, θr], got shape {q.shape}")
    return q[..., 0], q[..., 1], q[..., 2]


def forward_kinematics(q: ArrayLike, leg: LegGeometry) -> Array:
    """Tiptoe position in the leg frame, Eq. (1)."""
    side, thigh, rocker = _split(q)
    sagittal_up = leg.thigh_length * np.sin(thigh) - leg.shank_length * np.sin(rocker)
    return np.stack(
        [
            leg.thigh_length * np.cos(thigh) - leg.shank_length * np.cos(rocker),
            np.cos(side) * sagittal_up,
            np.sin(side) * sagittal_up,
        ],
        axis=-1,
    )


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
    if p.shape[-1:] != (3,):
        raise ValueError(f"tiptoe position must end in a length-3 axis [x, y, z], got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"tiptoe position must be finite, got {p.tolist()}")
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    if np.any(np.hypot(y, z) < 1e-12):
        raise ValueError(f"tiptoe target {p.tolist()} lies on the side joint's axis (y = z = 0)")
    side = np.arctan2(z, y)
    # Eq. (2) takes θs = arctan(z/y), i.e. in (−π/2, π/2); the sagittal coordinate then carries the sign.
    side = np.where(side > np.pi / 2, side - np.pi, np.where(side < -np.pi / 2, side + np.pi, side))
    sagittal_up = y * np.cos(side) + z * np.sin(side)
    reach_sq = x**2 + sagittal_up**2
    lt, ls = leg.thigh_length, leg.shank_length
    cos_knee = (lt**2 + ls**2 - reach_sq) / (2.0 * lt * ls)  # Eq. (5)
    bad = ~(np.abs(cos_knee) < 1.0)
    if np.any(bad):
        near, far = leg.reach
        raise ValueError(
            f"tiptoe target {p[bad].tolist() if p.ndim > 1 else p.tolist()} is unreachable: its distance "
            f"from the thigh joint must lie strictly between {near:.4f} m and {far:.4f} m, got "
            f"{np.sqrt(reach_sq[bad] if np.ndim(reach_sq) else reach_sq)}"
        )
    knee_angle = knee * np.arccos(cos_knee)  # B = θt − θr, Eq. (4)
    # (x, sagittal_up) = R(θt) · (L_t − L_s cos B, L_s sin B): solve for θt with atan2 (Eq. 3 without
    # the quadrant ambiguity of arcsin/arctan).
    thigh = np.arctan2(sagittal_up, x) - np.arctan2(ls * np.sin(knee_angle), lt - ls * np.cos(knee_angle))
    thigh = (thigh + np.pi) % (2.0 * np.pi) - np.pi
    rocker = thigh - knee_angle
    return np.stack([side, thigh, rocker], axis=-1)


def jacobian(q: ArrayLike, leg: LegGeometry) -> Array:
    """Velocity Jacobian ``∂P_tip/∂q`` of Eq. (1), Eq. (6)-(7); shape ``(..., 3, 3)``."""
    side, thigh, rocker = _split(q)
    lt, ls = leg.thigh_length, leg.shank_length
    sagittal_up = lt * np.sin(thigh) - ls * np.sin(rocker)
    zero = np.zeros_like(side)
    rows = [
        [zero, -lt * np.sin(thigh), ls * np.sin(rocker)],
        [-np.sin(side) * sagittal_up, lt * np.cos(side) * np.cos(thigh), -ls * np.cos(side) * np.cos(rocker)],
        [np.cos(side) * sagittal_up, lt * np.sin(side) * np.cos(thigh), -ls * np.sin(side) * np.cos(rocker)],
    ]
    return np.stack([np.stack(row, axis=-1) for row in rows], axis=-2)


def spring_length(q: ArrayLike, leg: LegGeometry) -> Array:
    """Length of the passive thigh-shank spring, Eq. (8)."""
    _, thigh, rocker = _split(q)
    ll, lr = leg.spring_thigh_anchor, leg.spring_shank_anchor
    return np.sqrt(lr**2 + ll**2 - 2.0 * ll * lr * np.cos(np.pi - thigh + rocker))


def spring_energy(q: ArrayLike, leg: LegGeometry) -> Array:
    """Elastic energy of the passive spring, Eq. (9) [J]."""
    return 0.5 * leg.spring_stiffness * (spring_length(q, leg) - leg.spring_rest_length) ** 2


def spring_correction(q: ArrayLike, leg: LegGeometry) -> Array:
    """Correction vector ``H = ∂E_ps/∂q = [0, h, −h]`` of Eq. (12)-(13) [N·m].

    Derived from Eq. (8)-(9): ``∂L_ps/∂θt = −L_l L_r sin(θt − θr) / L_ps``, so
    ``h = −K_ps (L_ps − L_ps0) L_l L_r sin(θt − θr) / L_ps``.
    """
    _, thigh, rocker = _split(q)
    length = spring_length(q, leg)
    h = (
        -leg.spring_stiffness
        * (length - leg.spring_rest_length)
        * leg.spring_thigh_anchor
        * leg.spring_shank_anchor
        * np.sin(thigh - rocker)
        / length
    )
    return np.stack([np.zeros_like(h), h, -h], axis=-1)


def joint_torque(q: ArrayLike, f_tip: ArrayLike, leg: LegGeometry) -> Array:
    """IDU torques that balance a tiptoe force, ``τ = J_vᵀ F_tip + H``, Eq. (14) [N·m]."""
    jac = jacobian(q, leg)
    f = np.asarray(f_tip, dtype=float)
    return np.einsum("...ji,...j->...i", jac, f) + spring_correction(q, leg)


def tiptoe_force(q: ArrayLike, tau: ArrayLike, leg: LegGeometry) -> Array:
    """Tiptoe force from IDU torques, ``F_tip = (J_vᵀ)⁻¹ (τ − H)``, Eq. (20) [N].

    Solves the 3×3 system per leg (no explicit inverse); raises ``ValueError`` at a singular posture.
    """
    jac = jacobian(q, leg)
    rhs = np.asarray(tau, dtype=float) - spring_correction(q, leg)
    try:
        return np.linalg.solve(np.swapaxes(jac, -1, -2), rhs[..., None])[..., 0]
    except np.linalg.LinAlgError as exc:
        raise ValueError(f"leg Jacobian is singular at q = {np.asarray(q).tolist()}") from exc


def leg_to_body(p_leg: ArrayLike, hip_position: ArrayLike, hip_rotation: ArrayLike) -> Array:
    """``ᵇP = ᵇP_l + ᵇR_l ˡP`` (the bracket of Eq. 15)."""
    rot = np.asarray(hip_rotation, dtype=float)
    return np.asarray(hip_position, dtype=float) + np.einsum("...ij,...j->...i", rot, p_leg)


def body_to_leg(p_body: ArrayLike, hip_position: ArrayLike, hip_rotation: ArrayLike) -> Array:
    """Inverse of :func:`leg_to_body`: ``ˡP = ᵇR_lᵀ (ᵇP − ᵇP_l)``."""
    rot = np.asarray(hip_rotation, dtype=float)
    rel = np.asarray(p_body, dtype=float) - np.asarray(hip_position, dtype=float)
    return np.einsum("...ji,...j->...i", rot, rel)


def tiptoe_world(
    body_position: ArrayLike,
    body_rotation: ArrayLike,
    hip_position: ArrayLike,
    hip_rotation: ArrayLike,
    p_leg: ArrayLike,
) -> Array:
    """Tiptoe in the world frame, Eq. (15): ``ʷP = ʷP_b + ʷR_b (ᵇP_l + ᵇR_l ˡP)``."""
    p_body = leg_to_body(p_leg, hip_position, hip_rotation)
    rot_b = np.asarray(body_rotation, dtype=float)
    return np.asarray(body_position, dtype=float) + np.einsum("ij,...j->...i", rot_b, p_body)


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
