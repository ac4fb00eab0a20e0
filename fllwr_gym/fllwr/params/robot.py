"""The robot: :class:`RobotParams` (geometry, masses, actuation) and the body's lowest safe height."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fllwr_gym.fllwr.params.constants import IDU_GEAR_RATIO, IDU_SPEED_LIMIT, IDU_TORQUE_LIMIT, LEG_SIGNS
from fllwr_gym.provenance import param, validate

__all__ = ["NOZZLE_CLEARANCE", "RobotParams"]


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


@dataclass(frozen=True)
class RobotParams:
    """Geometry, masses and actuation of the FLLWR. SI units; each field documents unit and source.

    The paper gives the robot's mass (40 kg), size (1.35 m × 1.35 m × 0.70 m), the IDU's ratings and
    the initial tiptoe positions (Table 1); ``assets/README.md`` derives the rest so that the legs reach
    Table 1 with the knee up and outward and let the body compress from 0.75 m to below 0.30 m.
    """

    robot_mass: float = param(
        40.0, unit="kg", source="000 Sec. 2", doc="robot mass without payload", positive=True
    )
    hip_offset: float = param(
        0.45,
        unit="m",
        source="assumed (fllwr leg-geometry: with the thigh and shank below, the thigh IDU carries the "
        "larger quasi-static torque in buffering and the spring lowers the peak, 000 Sec. 3.2)",
        doc="magnitude of x and y of each hip (side-joint centre) in the body frame",
        positive=True,
    )
    hip_height: float = param(
        0.0,
        unit="m",
        source="assumed (hips level with the body origin)",
        doc="z of each hip in the body frame",
    )
    thigh_length: float = param(
        0.525,
        unit="m",
        source="assumed (fllwr leg-geometry: the thigh IDU's quasi-static peak exceeds the rocker's)",
        doc="L_t, thigh joint to knee",
        positive=True,
    )
    shank_length: float = param(
        0.95,
        unit="m",
        source="assumed (fllwr leg-geometry: reaches Table 1 with the knee at B ≈ 67°)",
        doc="L_s, knee to tiptoe",
        positive=True,
    )
    spring_thigh_anchor: float = param(
        0.12,
        unit="m",
        source="assumed",
        doc="L_l, knee to the spring's fixed point on the thigh",
        positive=True,
    )
    spring_shank_anchor: float = param(
        0.12,
        unit="m",
        source="assumed",
        doc="L_r, knee to the spring's fixed point on the shank's upper extension",
        positive=True,
    )
    spring_stiffness: float = param(
        8000.0,
        unit="N/m",
        source="assumed (|h| ≈ 14 N·m of correction at a 0.40 m body height, assets/README.md)",
        doc="K_ps, passive spring stiffness",
        low=0.0,
    )
    spring_rest_length: float = param(
        0.1999,
        unit="m",
        source="assumed (the spring's length at the Table 1 posture, so it is near neutral in flight)",
        doc="L_ps0, passive spring free length",
        positive=True,
    )
    body_half_width: float = param(
        0.45, unit="m", source="assumed (= hip_offset)", doc="half side of the square body box", positive=True
    )
    body_bottom: float = param(
        0.0575,
        unit="m",
        source="000 Sec. 6 (bottom of the body to the body origin)",
        doc="depth of the body's bottom (engine nozzle plane) below the body origin",
        positive=True,
    )
    body_top: float = param(
        0.30,
        unit="m",
        source="assumed (pyramid shell height, 000 Sec. 2; only the collision box and inertia use it)",
        doc="height of the body's top above the body origin",
        positive=True,
    )
    hip_link_mass: float = param(
        2.5,
        unit="kg",
        source="assumed (thigh and rocker IDUs 2 × 1.1 kg, 000 Sec. 2.3, plus 0.3 kg bracket)",
        doc="mass of the link turned by the side joint",
        positive=True,
    )
    thigh_mass: float = param(
        0.9, unit="kg", source="assumed (thigh plus connecting link)", doc="thigh link mass", positive=True
    )
    shank_mass: float = param(
        1.1, unit="kg", source="assumed (shank plus rocker arm)", doc="shank link mass", positive=True
    )
    foot_mass: float = param(
        0.1,
        unit="kg",
        source="assumed (a foot mass keeps the contact from chattering, ../shared/DESIGN.md)",
        doc="foot mass",
        positive=True,
    )
    foot_radius: float = param(
        0.02,
        unit="m",
        source="assumed",
        doc="radius of the spherical foot centred on the tiptoe",
        positive=True,
    )
    rotor_inertia: float = param(
        1.0e-5,
        unit="kg·m²",
        source="assumed (external-rotor motor of 2 N·m peak, 000 Sec. 2.3)",
        doc="motor rotor inertia; the joint sees rotor_inertia × ratio² as armature",
        low=0.0,
    )
    torque_limit: float = param(
        IDU_TORQUE_LIMIT, unit="N·m", source="000 Sec. 2.3", doc="per-IDU joint torque limit", positive=True
    )
    speed_limit: float = param(
        IDU_SPEED_LIMIT,
        unit="rad/s",
        source="000 Sec. 2.3 (5000 r/min / 100)",
        doc="per-IDU joint speed above which the IDU cannot drive further",
        positive=True,
    )
    side_range: tuple[float, float] = param(
        (-0.6, 0.6), unit="rad", source="assumed (mechanical stop)", doc="side joint θs range"
    )
    thigh_range: tuple[float, float] = param(
        (0.3, 3.4), unit="rad", source="assumed (mechanical stop)", doc="thigh joint θt range"
    )
    knee_range: tuple[float, float] = param(
        (0.08, 3.0),
        unit="rad",
        source="assumed (keeps the knee branch 0 < θt − θr < π away from its singularities)",
        doc="knee angle B = θt − θr range",
    )

    def __post_init__(self) -> None:
        validate(self)
        for name in ("side_range", "thigh_range", "knee_range"):
            low, high = getattr(self, name)
            if not low < high:
                raise ValueError(f"RobotParams.{name} must be (low, high) with low < high, got {(low, high)}")
        if self.legs_mass >= self.robot_mass:
            raise ValueError(
                f"RobotParams.robot_mass = {self.robot_mass} kg must exceed the legs' mass "
                f"{self.legs_mass} kg"
            )
        if self.spring_shank_anchor >= self.shank_length or self.spring_thigh_anchor >= self.thigh_length:
            raise ValueError("RobotParams: spring anchors must lie within the thigh and shank lengths")

    @property
    def leg_mass(self) -> float:
        """Mass of one leg below the body [kg]."""
        return self.hip_link_mass + self.thigh_mass + self.shank_mass + self.foot_mass

    @property
    def legs_mass(self) -> float:
        return 4.0 * self.leg_mass

    @property
    def body_mass(self) -> float:
        """Mass of the body (frame, side IDUs, electronics, battery) so that the robot totals robot_mass."""
        return self.robot_mass - self.legs_mass

    @property
    def armature(self) -> float:
        """Reflected rotor inertia at the joint, rotor_inertia × ratio² [kg·m²]."""
        return self.rotor_inertia * IDU_GEAR_RATIO**2

    @property
    def leg(self) -> LegGeometry:
        """The subset the pure kinematics functions need."""
        return LegGeometry(
            thigh_length=self.thigh_length,
            shank_length=self.shank_length,
            spring_thigh_anchor=self.spring_thigh_anchor,
            spring_shank_anchor=self.spring_shank_anchor,
            spring_stiffness=self.spring_stiffness,
            spring_rest_length=self.spring_rest_length,
        )

    @property
    def hip_positions(self) -> np.ndarray:
        """ᵇP_l of the four legs, shape (4, 3) [m]."""
        xy = LEG_SIGNS * self.hip_offset
        return np.column_stack([xy, np.full(4, self.hip_height)])

    @property
    def hip_rotations(self) -> np.ndarray:
        """ᵇR_l of the four legs, shape (4, 3, 3): columns x_l (towards the body centre), y_l = z_b, z_l."""
        rotations = np.empty((4, 3, 3))
        for i, (sx, sy) in enumerate(LEG_SIGNS):
            x_axis = -np.array([sx, sy, 0.0]) / math.sqrt(2.0)
            y_axis = np.array([0.0, 0.0, 1.0])
            rotations[i] = np.column_stack([x_axis, y_axis, np.cross(x_axis, y_axis)])
        return rotations


NOZZLE_CLEARANCE = 0.2000 + RobotParams().body_bottom
"""Lowest safe body-origin height [m]: 0.2000 m ground to body bottom + the body's bottom to its origin,
``RobotParams.body_bottom`` (000 Sec. 6: 0.0575 m); the height margin is (h_min − 0.2575 m) / 0.2575 m."""
