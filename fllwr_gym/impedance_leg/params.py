"""Every physical constant of the impedance-controlled lander (seed 001), with its unit and source.

Sources: "001 Sec. N / Table N / Eq. N" refers to the seed paper 001_065a24594a32cbfc.txt (Mitros,
Garyfallidis, Papadopoulos, "On impedance control for landing mechanisms on comets and planets");
"assumed (why)" marks a value the paper does not give; "calibrated (how)" a value fitted to a published
number. ``docs/impedance_leg.md`` argues each assumed and calibrated value.

Frames (001 Sec. 2-3, Eq. 11): the paper's x is horizontal and y vertical (up); in MuJoCo the leg moves
in the world x-z plane, so the paper's y is MuJoCo's z. The joint angles q1 (hip) and q2 (knee) are zero
with the leg hanging straight down and positive where the foot swings towards −x.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from fllwr_gym.fllwr.simulation.options import MAX_SIMULATED_STEPS
from fllwr_gym.ground import GroundParams
from fllwr_gym.provenance import param, validate

__all__ = [
    "CASE_A",
    "CASE_B",
    "COMET_GRAVITY",
    "GROUND_LAWS",
    "KNEE_SINGULARITY",
    "PAPER_CONDITIONS",
    "ConditionBounds",
    "Criteria",
    "ImpedanceBounds",
    "ImpedanceConditions",
    "ImpedanceParams",
    "LegParams",
    "SimOptions",
    "TripodParams",
]

GROUND_LAWS = ("contact", "kelvin_voigt")
"""The two readings of 001 Eq. 7 that :class:`SimOptions` offers (see ``ground_law``)."""
KNEE_SINGULARITY = 0.05
"""|sin q2| below which the leg counts as straight or folded [-]; assumed: Eq. 13 inverts a matrix of
determinant −l1 l2 sin q2, so the computed torques grow as 1/sin q2; 0.05 is 2.9° from either end."""
COMET_GRAVITY = 1.0e-3
"""Gravitational acceleration of the comet [m/s²] (001 Sec. 5, g = 1 mm/s²)."""


@dataclass(frozen=True)
class LegParams:
    """The single-leg model of 001 Sec. 2: a main mass sliding vertically and a two-segment leg."""

    body_mass: float = param(
        30.0,
        unit="kg",
        source="001 Sec. 5 (m_b, a third of the lander mass m_l, Sec. 2)",
        doc="m_b, main mass seen by one leg",
        positive=True,
    )
    thigh_length: float = param(1.0, unit="m", source="001 Sec. 5", doc="l1, hip to knee", positive=True)
    thigh_mass: float = param(
        10.0, unit="kg", source="001 Sec. 5", doc="m1, first segment mass", positive=True
    )
    thigh_inertia: float = param(
        10.0, unit="kg·m²", source="001 Sec. 5", doc="I1, first segment MoI about its CoM", positive=True
    )
    shank_length: float = param(0.5, unit="m", source="001 Sec. 5", doc="l2, knee to foot", positive=True)
    shank_mass: float = param(
        5.0, unit="kg", source="001 Sec. 5", doc="m2, second segment mass", positive=True
    )
    shank_inertia: float = param(
        10.0, unit="kg·m²", source="001 Sec. 5", doc="I2, second segment MoI about its CoM", positive=True
    )
    hip_angle: float = param(
        0.74,
        unit="rad",
        source="calibrated (with knee_angle: vertical reach 0.839 m lands the foot at 24.29 s, 001 Sec. 5; "
        "the free angle, scanned in 0.1 then 0.01 rad steps, puts Case A's peak torques near 486/875.5 N·m)",
        doc="q1_0, hip angle before touchdown",
        low=-math.pi,
        high=math.pi,
    )
    knee_angle: float = param(
        0.6284,
        unit="rad",
        source="calibrated (see hip_angle)",
        doc="q2_0, knee angle before touchdown (0 = straight leg, a singular posture)",
        low=-math.pi,
        high=math.pi,
    )
    foot_radius: float = param(
        0.005,
        unit="m",
        source="assumed (the paper's foot is a point; a 5 mm sphere gives MuJoCo a contact geometry)",
        doc="radius of the contact sphere centred on the foot point; the floor is lowered by it",
        positive=True,
    )
    body_radius: float = param(
        0.3,
        unit="m",
        source="assumed (the main mass only slides, so its inertia is irrelevant; a sphere for the look)",
        doc="radius of the main mass's sphere",
        positive=True,
    )

    def __post_init__(self) -> None:
        validate(self)
        if abs(math.sin(self.knee_angle)) < KNEE_SINGULARITY:
            raise ValueError(
                f"LegParams.knee_angle = {self.knee_angle!r} rad is near-singular: "
                f"|sin(q2)| must exceed {KNEE_SINGULARITY}"
            )

    @property
    def reach(self) -> float:
        """Vertical distance from the hip (main mass) down to the foot in the initial posture [m] (Eq. 11)."""
        q1, q2 = self.hip_angle, self.knee_angle
        return self.thigh_length * math.cos(q1) + self.shank_length * math.cos(q1 + q2)


@dataclass(frozen=True)
class TripodParams:
    """The tripod lander of 001 Sec. 6: three copies of the leg at 120° around a main mass of m_l = 3 m_b."""

    leg: LegParams = LegParams()
    hip_radius: float = param(
        0.0,
        unit="m",
        source="assumed (001 Eq. 11 puts the hip at the main mass's centre; Sec. 6 gives no offset)",
        doc="horizontal distance of each hip from the body's vertical axis",
        low=0.0,
    )

    def __post_init__(self) -> None:
        validate(self)
        if not isinstance(self.leg, LegParams):
            raise ValueError(f"TripodParams.leg must be a LegParams, got {self.leg!r}")

    @property
    def n_legs(self) -> int:
        return 3

    @property
    def body_mass(self) -> float:
        """m_l, the whole lander body [kg] (001 Sec. 2: each leg carries a third)."""
        return self.n_legs * self.leg.body_mass


@dataclass(frozen=True)
class ImpedanceConditions:
    """How the lander arrives: release height and velocity of the main mass, gravity, and the ground: the
    Kelvin-Voigt law (001 Eq. 7) and the friction cone (Eq. 8), as the FLLWR's ``DescentConditions``
    describes its ground (``ground_stiffness``, ``ground_damping``, ``friction``)."""

    velocity: float = param(
        -0.4,
        unit="m/s",
        source="001 Sec. 5 (ẏ_b0)",
        doc="vertical velocity of the main mass at release",
        high=0.0,
    )
    height: float = param(
        10.85, unit="m", source="001 Sec. 5 (y_b0)", doc="height of the main mass above the ground at release"
    )
    gravity: float = param(
        COMET_GRAVITY, unit="m/s²", source="001 Sec. 5", doc="g, pointing down", positive=True
    )
    ground_stiffness: float = param(
        10000.0, unit="N/m", source="001 Sec. 5 (k_i)", doc="ground stiffness", positive=True
    )
    ground_damping: float = param(
        1000.0, unit="N·s/m", source="001 Sec. 5 (b_i)", doc="ground damping", low=0.0
    )
    friction: float = param(
        0.5,
        unit="-",
        source="assumed (001 Eq. 8 names μ without a value; a regolith-like Coulomb coefficient)",
        doc="μ, friction coefficient foot-ground",
        positive=True,
    )

    def __post_init__(self) -> None:
        validate(self)

    @property
    def ground(self) -> GroundParams:
        """The ground as the one type both landers' models take,
        :class:`~fllwr_gym.fllwr.params.GroundParams`."""
        return GroundParams(
            stiffness=self.ground_stiffness, damping=self.ground_damping, friction=self.friction
        )


@dataclass(frozen=True)
class ImpedanceParams:
    """The impedance filter of 001 Eq. 9: m ẍ̃ + b ẋ̃ + k x̃ = 0 and m ÿ̃ + b ẏ̃ + k ỹ = f_y."""

    m_fx: float = param(
        10.0, unit="kg", source="001 Table 2 / Sec. 4", doc="horizontal apparent mass", positive=True
    )
    m_fy: float = param(
        10.0, unit="kg", source="001 Table 2 / Sec. 4", doc="vertical apparent mass", positive=True
    )
    b_fx: float = param(
        1000.0, unit="N·s/m", source="001 Table 2 (Case A)", doc="horizontal damping", low=0.0
    )
    b_fy: float = param(1000.0, unit="N·s/m", source="001 Table 2 (Case A)", doc="vertical damping", low=0.0)
    k_fx: float = param(8.0, unit="N/m", source="001 Table 2 (Case A)", doc="horizontal stiffness", low=0.0)
    k_fy: float = param(8.0, unit="N/m", source="001 Table 2 (Case A)", doc="vertical stiffness", low=0.0)

    def __post_init__(self) -> None:
        validate(self)

    def as_tuple(self) -> tuple[float, float, float, float, float, float]:
        """(m_fx, m_fy, b_fx, b_fy, k_fx, k_fy), the order of the env's action."""
        return (self.m_fx, self.m_fy, self.b_fx, self.b_fy, self.k_fx, self.k_fy)


CASE_A = ImpedanceParams()
"""001 Table 2, Case A: soft landing (Sec. 5). Table 2 prints b in "Nm"; the unit is N·s/m."""
CASE_B = ImpedanceParams(b_fx=8.0, b_fy=8.0, k_fx=1000.0, k_fy=1000.0)
"""001 Table 2, Case B: "random" parameters with which the lander bounces away (Sec. 5, Fig. 4)."""
PAPER_CONDITIONS = ImpedanceConditions()
"""001 Sec. 5: released from 10.85 m at −0.4 m/s on a 1 mm/s² comet, ground 10000 N/m and 1000 N·s/m."""


@dataclass(frozen=True)
class Criteria:
    """What counts as a soft landing and as a feasible parameter set (001 Sec. 4)."""

    torque_limit: float = param(
        100.0,
        unit="N·m",
        source="001 Sec. 4 (τ1, τ2 < 100 N·m, Fig. 2)",
        doc="per-joint peak torque limit",
        positive=True,
    )
    bounce_limit: float = param(
        0.8,
        unit="m",
        source="001 Sec. 4 (y_b < 0.8 m, read as the rise of the main mass above its touchdown height)",
        doc="largest admissible bounce of the main mass",
        positive=True,
    )

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class SimOptions:
    """Numerics of one simulated landing.

    Bounded like the FLLWR's ``SimulationOptions``: ``window / timestep`` (the steps after touchdown)
    must be at most :data:`~fllwr_gym.fllwr.simulation.options.MAX_SIMULATED_STEPS`, since every step is
    recorded in arrays allocated up front; a smaller timestep or a longer window is refused here
    (``ValueError`` naming both fields and values) rather than bounded by a step limit at run time, because
    neither depends on the landing: the cost is known before anything is simulated (``timestep = 1e-6`` ran
    past 90 s, ``window = 1e9`` asked for 14.6 TiB). The fall before touchdown depends on the conditions
    and is checked when the landing starts
    (:func:`~fllwr_gym.impedance_leg.simulate.simulate_impedance_landing`).
    """

    timestep: float = param(
        5.0e-4,
        unit="s",
        source="assumed (Case A's peak torques within 3 %, bounce within 4 % of their 0.125 ms values)",
        doc="physics and control step",
        positive=True,
        high=0.01,
    )
    window: float = param(
        6.0,
        unit="s",
        source="assumed (the bounce and torque peaks of 001 Fig. 5-7 come within ~3 s of touchdown)",
        doc="simulated time after touchdown",
        positive=True,
    )
    start_clearance: float = param(
        0.01,
        unit="m",
        source="assumed (as 001 Sec. 6's Gazebo drop from 0.01 m; the rigid leg's free fall is exact)",
        doc="foot height at which the simulation takes over from the closed-form free fall",
        positive=True,
    )
    ground_law: str = dataclasses.field(
        default="kelvin_voigt",
        metadata={
            "doc": "'contact': MuJoCo's contact, Eq. 7 clipped at f >= 0 (the ground only pushes); "
            "'kelvin_voigt': Eq. 7 as printed, the negative part (a pull while the foot still penetrates) "
            "applied as an external force"
        },
    )
    flight_cutoff: float = param(
        1.0,
        unit="s",
        source="assumed (a lander 1 s clear of the ground is in ballistic flight; its apex is predicted)",
        doc="time without foot contact after touchdown that ends the simulation early",
        positive=True,
    )
    max_body_drop: float = param(
        0.8,
        unit="m",
        source="assumed (the main mass sinking this far below its touchdown height means the leg folded)",
        doc="drop of the main mass that ends the landing as a collapse",
        positive=True,
    )

    def __post_init__(self) -> None:
        validate(self)
        if self.ground_law not in GROUND_LAWS:
            raise ValueError(f"SimOptions.ground_law must be one of {GROUND_LAWS}, got {self.ground_law!r}")
        steps = self.window / self.timestep
        if steps > MAX_SIMULATED_STEPS:
            raise ValueError(
                f"SimOptions.window = {self.window!r} s at SimOptions.timestep = {self.timestep!r} s takes "
                f"{steps:,.0f} steps, more than MAX_SIMULATED_STEPS = {MAX_SIMULATED_STEPS:,} (the time and "
                f"memory one landing may take); shorten the window or lengthen the timestep"
            )


@dataclass(frozen=True)
class ImpedanceBounds:
    """Ranges of the env's action, log-scaled: a ∈ [−1, 1] ↦ low · (high/low)^((a + 1)/2)."""

    mass: tuple[float, float] = param(
        (1.0, 100.0),
        unit="kg",
        source="assumed (a decade either side of 001 Sec. 4's 10 kg)",
        doc="range of m_fx and m_fy",
        positive=True,
    )
    damping: tuple[float, float] = param(
        (1.0, 10000.0),
        unit="N·s/m",
        source="assumed (covers 001 Table 2's 8 and 1000 with a decade beyond)",
        doc="range of b_fx and b_fy",
        positive=True,
    )
    stiffness: tuple[float, float] = param(
        (1.0, 10000.0),
        unit="N/m",
        source="assumed (covers 001 Table 2's 8 and 1000 with a decade beyond)",
        doc="range of k_fx and k_fy",
        positive=True,
    )

    def __post_init__(self) -> None:
        validate(self)
        for name in ("mass", "damping", "stiffness"):
            low, high = getattr(self, name)
            if not low < high:
                raise ValueError(
                    f"ImpedanceBounds.{name} must be (low, high) with low < high, got {(low, high)}"
                )


@dataclass(frozen=True)
class ConditionBounds:
    """Ranges of the env's descent conditions: what reset samples from and the observation normalises by.

    Velocity is linear, the others log-scaled; low == high fixes a value (its observation is then 0).
    """

    velocity: tuple[float, float] = param(
        (-2.0, -0.1),
        unit="m/s",
        source="assumed (brackets 001 Sec. 4's soft range [−1.25, −0.4] m/s)",
        doc="release velocity of the main mass",
        high=0.0,
    )
    gravity: tuple[float, float] = param(
        (2.0e-4, 5.0e-3),
        unit="m/s²",
        source="assumed (small bodies around 001 Sec. 5's 1 mm/s²)",
        doc="gravity",
        positive=True,
    )
    ground_stiffness: tuple[float, float] = param(
        (3000.0, 30000.0),
        unit="N/m",
        source="assumed (a factor ~3 either side of 001 Sec. 5's 10000 N/m)",
        doc="Kelvin-Voigt ground stiffness",
        positive=True,
    )
    ground_damping: tuple[float, float] = param(
        (300.0, 3000.0),
        unit="N·s/m",
        source="assumed (a factor ~3 either side of 001 Sec. 5's 1000 N·s/m)",
        doc="Kelvin-Voigt ground damping",
        positive=True,
    )

    def __post_init__(self) -> None:
        validate(self)
        for name in ("velocity", "gravity", "ground_stiffness", "ground_damping"):
            low, high = getattr(self, name)
            if not low <= high:
                raise ValueError(
                    f"ConditionBounds.{name} must be (low, high) with low <= high, got {(low, high)}"
                )
