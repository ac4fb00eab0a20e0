"""The rig experiment of 000 Sec. 6 as a landing scenario: the 5-DoF lunar gravity testing platform.

000 Sec. 6.1 (Fig. 15-16, Eq. 32) lands the real 40 kg robot on a platform with the DoFs x, z, R_x, R_y,
R_z: two pillars, a horizontal guide rail, a cantilever, a wire rope over two fixed pulleys, two
counterweights, sandy soil; a laser tracker measures position and velocity, an IMU the angles. Earth
gravity acts on everything; the counterweights make the lander fall as a 180 kg lander on the Moon.

**Eq. 32 and what each counterweight is.** Eq. 32 reads ``(m_b + m_c2) g_e − m_c1 g_e = (m_b + m_c1 +
m_c2) g_m`` and ``m_b + m_c1 + m_c2 = m_t``: m_b and m_c2 pull down on one side, m_c1 on the other, and
all three move (so all three are the inertia). Counterweight 2 is therefore on the lander's side of the
rope: it is carried with the lander (hung at the cantilever's end with the robot under it), moving in z
and, on the rail's carriage, in x; counterweight 1 hangs on the far side of the two fixed pulleys and
moves in z only, opposite to the lander. The text's m_t = 140 kg does not solve Eq. 32 with the printed
m_c1 = 75 kg, m_c2 = 65 kg: those solve it with m_t = 180 kg, the lander *and* its 140 kg payload (the
"180 kg" of Sec. 6.2 and Table 3; :func:`eq32_counterweights`: m_c1 = 5 m_t / 12, m_c2 = 7 m_t / 12 − m_b,
so m_t = 140 kg would give 58.3 / 41.7 kg). The 140 kg payload is not on the robot: it is the two
counterweights, which give the 180 kg of inertia in z with a net weight of 30 kg × g_e = 180 kg × g_e/6.
We read "m_t = 140 kg" as a slip for "a 140 kg payload, m_t = 180 kg" and use the printed masses.

**The model** (:func:`rig_model`): the robot's scene (its free joint, ids and qpos layout unchanged, no
payload) plus, appended after it,

* ``rig_carriage``: the rail's carriage, a slide joint along x (the guide rail), mass
  :attr:`RigParams.rail_carriage_mass`, Coulomb friction :attr:`RigParams.rail_friction`;
* ``rig_cantilever``: child of the carriage, a slide joint along z, carrying counterweight 2; its site
  ``rig_anchor`` is tied to the robot's ``imu`` site (the body origin) by a ``connect`` equality: the
  robot's origin follows the cantilever's end in x, y, z, and the robot turns freely about it (R_x, R_y,
  R_z). There is no y joint, so y is locked; yaw is free as the paper's R_z is;
* ``rig_counterweight1``: a slide joint along z, mass m_c1, Coulomb friction
  :attr:`RigParams.counterweight_friction` (pulleys and guide);
* ``rig_rope``: a fixed tendon, length ``q_cantilever + q_counterweight1``, with a dead-band spring (MuJoCo
  ``springlength`` pair ``(0, ∞)``): a steel rope of stiffness :attr:`RigParams.rope_stiffness` that pulls
  both ends up when stretched and goes slack, carrying nothing, when the counterweight flies (the lander
  decelerating faster than g_e). An explicit spring rather than an equality: the rope can slacken, and its
  stiffness is a stated, assumed number.

Earth gravity acts on every body. The model's gravity stays ``conditions.gravity`` (g_m) and every body
carries ``gravcomp = 1 − g_e/g_m`` (MuJoCo's gravity compensation, negative): each body weighs m g_e. The
IMU's accelerometer then reads the specific force relative to g_m, as on the Moon: the rig's navigation
must remove the Earth gravity the robot's velocity estimate would otherwise integrate (8.2 m/s² of bias),
and this models that correction; attitude, gyro and the laser tracker's position/velocity are measured as
the flight model measures them (no noise: 000 gives no figures). The controller is the flight
controller, with the flight's design data (180 kg, g_m, the payload's inertia): the experiments ran the
landing method of the simulations. Sandy soil: the Kelvin-Voigt foot contact of the flight model with
soil values from the literature (:class:`RigParams`).

Every rig value is a :func:`fllwr_gym.provenance.param` with unit and source; the experiment's measured
numbers are not here (they live in ``evaluate/reproduce_rig.py``, and nothing here was fitted to them).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import mujoco

from fllwr_gym.fllwr.controller.landing_controller import NominalBody
from fllwr_gym.fllwr.model import assets_dir, robot_xml, scene_xml, set_ground, set_payload
from fllwr_gym.fllwr.params import (
    BASELINE_PARAMS,
    CONTROL_RATE,
    LUNAR_GRAVITY,
    PAPER_CASES,
    ComplianceParams,
    DescentConditions,
    GroundParams,
    RobotParams,
)
from fllwr_gym.fllwr.params.faults import PERFECT
from fllwr_gym.fllwr.simulation.simulate import (
    LandingResult,
    SimulationOptions,
    initial_state,
    landing_model,
    nominal_body,
    simulate_landing,
)
from fllwr_gym.provenance import param, validate

__all__ = [
    "EARTH_GRAVITY",
    "RIG_CASES",
    "RigParams",
    "eq32_counterweights",
    "rig_conditions",
    "rig_model",
    "simulate_rig_landing",
]

EARTH_GRAVITY = 9.80665
"""g_e [m/s²]: standard gravity (assumed: 000 gives no value; Eq. 32 takes g_m = g_e/6, so the rig's
lunar gravity is 1.6344 m/s², 0.09 % above 000 Sec. 5's g_m = 1.633 m/s²; local g at a lab in China,
9.79-9.80 m/s², changes it by 0.1 %)."""

SOIL_YOUNGS_MODULUS = 20.0e6
"""Young's modulus of loose sand [Pa]: Das, *Principles of Foundation Engineering* (table of elastic
parameters of soils: loose sand 10.35-27.6 MPa, medium dense 17.25-27.6 MPa, dense 34.5-69 MPa); the
rig's "sandy soils" are poured, i.e. loose (assumed)."""
SOIL_POISSON = 0.3
"""Poisson's ratio of sand [-] (Das, same table: loose sand 0.20-0.40)."""
SOIL_DENSITY = 1600.0
"""Bulk density of dry loose sand [kg/m³] (Das: dry unit weight of loose sand 14-16 kN/m³; assumed)."""
FOOTPAD_RADIUS = RobotParams().foot_radius
"""Radius of the foot's contact disc with the soil [m]: the model's foot sphere (0.02 m, assumed)."""


def lysmer_stiffness(youngs: float, poisson: float, radius: float) -> float:
    """Vertical stiffness of a rigid circular footing on an elastic half-space [N/m], Lysmer's analog
    (Lysmer & Richart 1966, J. Soil Mech. Found. Div. ASCE 92(SM1); Gazetas 1991): ``4 G a / (1 − ν)``,
    G = E / (2 (1 + ν)) (the Boussinesq rigid-punch stiffness ``2 a E / (1 − ν²)``)."""
    shear = youngs / (2.0 * (1.0 + poisson))
    return 4.0 * shear * radius / (1.0 - poisson)


def lysmer_damping(youngs: float, poisson: float, radius: float, density: float) -> float:
    """Radiation damping of the same footing [N·s/m], Lysmer's analog: ``3.4 a² √(G ρ) / (1 − ν)``."""
    shear = youngs / (2.0 * (1.0 + poisson))
    return 3.4 * radius**2 * math.sqrt(shear * density) / (1.0 - poisson)


SOIL_STIFFNESS = lysmer_stiffness(SOIL_YOUNGS_MODULUS, SOIL_POISSON, FOOTPAD_RADIUS)
SOIL_DAMPING = lysmer_damping(SOIL_YOUNGS_MODULUS, SOIL_POISSON, FOOTPAD_RADIUS, SOIL_DENSITY)


def eq32_counterweights(
    body_mass: float, system_mass: float, gravity_ratio: float = 6.0
) -> tuple[float, float]:
    """(m_c1, m_c2) solving 000 Eq. 32 for the robot mass m_b and the system mass m_t, with g_m = g_e /
    gravity_ratio: ``m_b + m_c2 − m_c1 = m_t / ratio`` and ``m_b + m_c1 + m_c2 = m_t``."""
    lunar_weight = system_mass / gravity_ratio  # kg of Earth weight the lander side has in excess
    m_c1 = 0.5 * (system_mass - lunar_weight)
    m_c2 = system_mass - body_mass - m_c1
    return m_c1, m_c2


ABLATED_MASS = 0.01
"""Counterweight 1's mass with ``counterweight_inertia=False`` [kg]."""


@dataclass(frozen=True)
class RigParams:
    """The 5-DoF lunar gravity testing platform (000 Sec. 6.1) and its sandy soil. Ranges in the sources
    are the ones :mod:`evaluate.reproduce_rig`'s tornado sweeps."""

    earth_gravity: float = param(
        EARTH_GRAVITY,
        unit="m/s²",
        source="assumed (standard gravity; 000 Eq. 32: g_m = g_e/6)",
        doc="g_e",
        positive=True,
    )
    body_mass: float = param(
        40.0, unit="kg", source="000 Eq. 32 (m_b = 40 kg)", doc="robot on the rig, no payload", positive=True
    )
    counterweight1_mass: float = param(
        75.0,
        unit="kg",
        source="000 Sec. 6.1 (m_c1 = 75 kg; Eq. 32 with m_t = 180 kg)",
        doc="counterweight 1, far side of the pulleys: moves in z only, opposite to the lander",
        positive=True,
    )
    counterweight2_mass: float = param(
        65.0,
        unit="kg",
        source="000 Sec. 6.1 (m_c2 = 65 kg; Eq. 32 with m_t = 180 kg)",
        doc="counterweight 2, lander side: moves with the lander in x and z, does not turn with it",
        positive=True,
    )
    rail_carriage_mass: float = param(
        5.0,
        unit="kg",
        source="assumed (000 names a cantilever on a horizontal guide rail, no mass; range 1-20 kg)",
        doc="mass moving with the lander in x only (carriage on the rail)",
        positive=True,
    )
    rope_stiffness: float = param(
        1.5e5,
        unit="N/m",
        source="assumed (steel wire rope, EA/L ≈ 1.2 MN / 8 m for a 6 mm rope over two pulleys; range "
        "2e4-1e6 N/m)",
        doc="axial stiffness of the rope between the cantilever and counterweight 1 (slack: no force)",
        positive=True,
    )
    counterweight_friction: float = param(
        10.0,
        unit="N",
        source="assumed (two pulleys' bearing and rope-bending losses and counterweight 1's guide, about 1 % "
        "of the 860 N rope tension; range 0-40 N)",
        doc="Coulomb friction on counterweight 1's motion",
        low=0.0,
    )
    rail_friction: float = param(
        5.0,
        unit="N",
        source="assumed (linear guide, μ ≈ 0.005 under ~1 kN; range 0-20 N)",
        doc="Coulomb friction on the carriage's motion along the rail",
        low=0.0,
    )
    soil_stiffness: float = param(
        SOIL_STIFFNESS,
        unit="N/m",
        source="literature: Lysmer's analog 4 G a/(1-ν) (Lysmer & Richart 1966) for loose sand E = 20 MPa, "
        "ν = 0.3 (Das, Principles of Foundation Engineering), a = 0.02 m foot (assumed) = 8.8e5 N/m; range "
        "4.4e5 N/m (E = 10 MPa, loosest sand) to 3.0e6 N/m (dense sand, E = 69 MPa); elastic: the sand's "
        "plastic sinkage is not in it (000 Sec. 5's soft K_g = 1.2e4 N/m stands for that in the ablations)",
        doc="Kelvin-Voigt stiffness of the sandy soil under one foot",
        positive=True,
    )
    soil_damping: float = param(
        SOIL_DAMPING,
        unit="N·s/m",
        source="literature: Lysmer's radiation damping 3.4 a² √(Gρ)/(1-ν) (Lysmer & Richart 1966), same "
        "sand, ρ = 1600 kg/m³ (Das) = 215 N·s/m; range 0-2000 N·s/m (the same formula over Das' loose-dense "
        "sand gives 140-430 N·s/m; 2000 N·s/m is 000 Sec. 5's B_g)",
        doc="Kelvin-Voigt damping of the sandy soil under one foot",
        low=0.0,
    )
    soil_friction: float = param(
        0.6,
        unit="-",
        source="assumed (tan φ of loose dry sand, φ ≈ 28-35° (Das): 0.53-0.70; the flight model's 0.8 is "
        "the upper end of the range 0.5-0.8)",
        doc="Coulomb friction coefficient foot-sand",
        positive=True,
    )
    counterweight_inertia: bool = param(
        True,
        unit="-",
        source="000 Sec. 6.1 (the counterweights move); False: an ablation (measurement knob), not the rig",
        doc="False replaces counterweight 1 by its weight alone (a 10 g body weighing m_c1 g_e): the rope "
        "force stays, its inertia goes",
    )

    def __post_init__(self) -> None:
        validate(self)

    @property
    def system_mass(self) -> float:
        """m_t of Eq. 32: everything that moves in z with (or against) the lander [kg]."""
        return self.body_mass + self.counterweight1_mass + self.counterweight2_mass

    @property
    def lunar_gravity(self) -> float:
        """The free fall the rig realises (Eq. 32's left side over its mass) [m/s²]."""
        excess = self.body_mass + self.counterweight2_mass - self.counterweight1_mass
        return excess * self.earth_gravity / self.system_mass

    @property
    def inertial_counterweight1(self) -> float:
        """Counterweight 1's mass as the model moves it [kg] (:data:`ABLATED_MASS` without its inertia)."""
        return self.counterweight1_mass if self.counterweight_inertia else ABLATED_MASS

    @property
    def x_mass(self) -> float:
        """Mass moving with the lander along the rail [kg]: robot, counterweight 2, carriage."""
        return self.body_mass + self.counterweight2_mass + self.rail_carriage_mass

    @property
    def fall_acceleration(self) -> float:
        """The lander's free fall on the model of the rig [m/s²]: Eq. 32's, less counterweight 1's friction
        (and with the ablated inertia where ``counterweight_inertia`` is False)."""
        lander = self.body_mass + self.counterweight2_mass
        pull = (lander - self.counterweight1_mass) * self.earth_gravity - self.counterweight_friction
        return pull / (lander + self.inertial_counterweight1)

    @property
    def free_fall_tension(self) -> float:
        """Rope tension while the lander falls freely [N]: m_c1 g_e + m_c1 a + friction."""
        return (
            self.counterweight1_mass * self.earth_gravity
            + self.inertial_counterweight1 * self.fall_acceleration
            + self.counterweight_friction
        )


RIG_CASES: dict[str, DescentConditions] = {name: PAPER_CASES[name] for name in ("vertical", "parabolic")}
"""The two experiments of 000 Sec. 6.2 (Fig. 18-19): "the landing initial conditions are the same as
those in the simulations", i.e. 000 Table 3 (180 kg, v_z = −2.1 m/s, v_x = 0 / 0.4 m/s) from the 2.25 m
release. The ground of these conditions is replaced by the rig's soil (:func:`rig_conditions`)."""

COUNTERWEIGHT1_X = -2.0
"""Where counterweight 1 hangs, for the picture only [m] (it has no contacts)."""


def rig_conditions(case: str | DescentConditions, rig: RigParams | None = None) -> DescentConditions:
    """The conditions of a rig landing: the case's, with the rig's soil as the ground."""
    rig = rig or RigParams()
    conditions = RIG_CASES[case] if isinstance(case, str) else case
    if (
        conditions.slope
        or any(conditions.foot_offsets)
        or conditions.rock_density
        or conditions.lateral_velocity
    ):
        raise ValueError("the rig has flat sandy soil and a locked y: no slope, steps, rocks or v_y")
    if conditions.roll or conditions.pitch:
        raise ValueError("the rig's experiments start level (roll = pitch = 0)")
    return dataclasses.replace(
        conditions,
        ground_stiffness=rig.soil_stiffness,
        ground_damping=rig.soil_damping,
        friction=rig.soil_friction,
    )


@functools.lru_cache(maxsize=32)
def rig_model(
    rig: RigParams | None = None, robot: RobotParams | None = None, control_rate: float = CONTROL_RATE
) -> mujoco.MjModel:
    """The compiled rig: the robot's scene (no payload) plus carriage, cantilever, counterweight 1 and the
    rope, with Earth gravity on every body and the rig's soil. Shared read-only (cached)."""
    rig = rig or RigParams()
    robot = robot or RobotParams()
    if not math.isclose(robot.robot_mass, rig.body_mass, rel_tol=1e-12):
        raise ValueError(
            f"RigParams.body_mass {rig.body_mass} kg must be the robot's mass {robot.robot_mass} kg"
        )
    if robot == RobotParams():
        spec = mujoco.MjSpec.from_file(str(assets_dir() / "scene.xml"))
    else:
        spec = mujoco.MjSpec.from_string(scene_xml(robot), {"fllwr.xml": robot_xml(robot).encode()})
    world = spec.worldbody
    hidden = {"contype": 0, "conaffinity": 0, "group": 1}

    carriage = world.add_body(name="rig_carriage")
    carriage.add_joint(
        name="rig_x", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0], frictionloss=rig.rail_friction
    )
    carriage.add_geom(
        name="rig_carriage",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.15, 0.08, 0.05],
        pos=[0, 0, 1.2],
        mass=rig.rail_carriage_mass,
        rgba=[0.5, 0.5, 0.55, 1],
        **hidden,
    )
    cantilever = carriage.add_body(name="rig_cantilever")
    cantilever.add_joint(name="rig_z", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1])
    cantilever.add_geom(
        name="rig_counterweight2",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[0.06, 0.05, 0],
        pos=[0, 0, 0.45],
        mass=rig.counterweight2_mass,
        rgba=[0.6, 0.2, 0.2, 1],
        **hidden,
    )
    cantilever.add_site(name="rig_anchor")
    spec.add_equality(
        name="rig_connect",
        type=mujoco.mjtEq.mjEQ_CONNECT,
        objtype=mujoco.mjtObj.mjOBJ_SITE,
        name1="rig_anchor",
        name2="imu",
        solref=[2.0 / control_rate, 1.0],
        solimp=[0.99, 0.999, 0.001, 0.5, 2],
    )
    counterweight = world.add_body(name="rig_counterweight1", pos=[COUNTERWEIGHT1_X, 0, 0])
    counterweight.add_joint(
        name="rig_cw1",
        type=mujoco.mjtJoint.mjJNT_SLIDE,
        axis=[0, 0, 1],
        frictionloss=rig.counterweight_friction,
    )
    cw_mass = rig.inertial_counterweight1
    counterweight.add_geom(
        name="rig_counterweight1",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[0.12, 0.1, 0],
        mass=cw_mass,
        rgba=[0.2, 0.2, 0.6, 1],
        **hidden,
    )
    rope = spec.add_tendon(name="rig_rope", stiffness=rig.rope_stiffness, springlength=[0.0, 1.0e9])
    rope.wrap_joint("rig_z", 1.0)
    rope.wrap_joint("rig_cw1", 1.0)

    # Earth gravity on every body: m g_m from opt.gravity plus (g_e - g_m) m from a negative gravcomp (set
    # before compiling: MuJoCo counts the bodies with gravcomp at compile time and skips it when none has).
    earth = 1.0 - rig.earth_gravity / LUNAR_GRAVITY
    for body in spec.bodies:
        if body.name != "world":
            body.gravcomp = earth
    counterweight.gravcomp = 1.0 - rig.counterweight1_mass * rig.earth_gravity / (cw_mass * LUNAR_GRAVITY)
    # MuJoCo counts only positive gravcomp into ngravcomp (and skips the force when it is 0): a fixed
    # pulley bracket with gravcomp 1 switches it on; being welded to the world, its own force does nothing.
    bracket = world.add_body(name="rig_pulley_bracket", pos=[0.5 * COUNTERWEIGHT1_X, 0, 2.6], gravcomp=1.0)
    bracket.add_geom(
        name="rig_pulleys",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[1.1, 0.03, 0.03],
        mass=1.0,
        rgba=[0.4, 0.4, 0.4, 1],
        **hidden,
    )
    model = spec.compile()
    model.opt.timestep = 1.0 / control_rate
    model.opt.gravity[:] = (0.0, 0.0, -LUNAR_GRAVITY)
    set_payload(model, 0.0)
    set_ground(
        model,
        GroundParams(stiffness=rig.soil_stiffness, damping=rig.soil_damping, friction=rig.soil_friction),
    )
    return model


@dataclass(frozen=True)
class _RigSetup:
    """The rig as a :class:`fllwr_gym.fllwr.simulation.simulate.Scenario`: the prepared model, how to place
    the rig's joints on the robot's initial state, and the controller's design data."""

    model: mujoco.MjModel
    nominal_body: NominalBody
    rig: RigParams

    def place(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        place_rig(model, data, self.rig)


def _joint(model: mujoco.MjModel, name: str) -> tuple[int, int]:
    joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
    return int(model.jnt_qposadr[joint]), int(model.jnt_dofadr[joint])


def place_rig(model: mujoco.MjModel, data: mujoco.MjData, rig: RigParams) -> None:
    """Put the carriage and cantilever on the robot's origin, moving with it, and counterweight 1 at the
    rope's free-fall stretch, moving opposite to it in z (after the robot's own initial state)."""
    (qx, vx), (qz, vz), (qc, vc) = (_joint(model, n) for n in ("rig_x", "rig_z", "rig_cw1"))
    if abs(data.qpos[1]) > 0.0 or abs(data.qvel[1]) > 0.0:
        raise ValueError("the rig locks y: the robot must start at y = 0, v_y = 0")
    data.qpos[qx], data.qvel[vx] = data.qpos[0], data.qvel[0]
    data.qpos[qz], data.qvel[vz] = data.qpos[2], data.qvel[2]
    data.qpos[qc] = -data.qpos[2] - rig.free_fall_tension / rig.rope_stiffness
    data.qvel[vc] = -data.qvel[2]
    mujoco.mj_forward(model, data)


def _flight_nominal_body(
    conditions: DescentConditions, robot: RobotParams, options: SimulationOptions
) -> tuple[NominalBody, float]:
    """The controller's design data, as in flight: the 180 kg lander with its payload, at g_m (the
    perfect robot's: faults are no design data); and the flight's time from the start to the first
    contact [s]."""
    model = landing_model(dataclasses.replace(conditions, faults=PERFECT), robot, options)
    data = mujoco.MjData(model)
    time_to_contact = initial_state(model, data, robot, conditions, options)
    return nominal_body(model, data, conditions), time_to_contact


def release_velocity(conditions: DescentConditions, rig: RigParams, flight_fall_time: float) -> float:
    """The v_x to release the rig with so that the lander touches down at ``conditions``' v_x [m/s]: the
    rail's friction takes ``F / m_x`` off it during the fall (000 Sec. 6.2 states the touchdown velocity,
    v_x = 0.4 m/s; the rig's fall lasts the flight's times √(g_m / a_rig))."""
    v = conditions.horizontal_velocity
    if v == 0.0:
        return 0.0
    fall = flight_fall_time * math.sqrt(conditions.gravity / rig.fall_acceleration)
    return v + math.copysign(rig.rail_friction / rig.x_mass * fall, v)


def simulate_rig_landing(
    case: str | DescentConditions = "vertical",
    rig: RigParams | None = None,
    params: ComplianceParams | None = None,
    robot: RobotParams | None = None,
    options: SimulationOptions | None = None,
    **option_overrides: object,
) -> LandingResult:
    """One landing on the rig: ``case`` a name of :data:`RIG_CASES` or conditions (flat, level, v_y = 0).
    Options default to the experiments' timeline (release from 2.25 m at rest in z; in x at the velocity
    that the rail's friction brings down to the case's v_x at touchdown, :func:`release_velocity`). Same
    metrics as :func:`fllwr_gym.simulate_landing`, with the rig's ground truth (body origin from MuJoCo's
    state, as the laser tracker sees it). Deterministic, bit for bit."""
    rig = rig or RigParams()
    robot = robot or RobotParams()
    params = params or BASELINE_PARAMS
    options = dataclasses.replace(options or SimulationOptions(start="release"), **option_overrides)
    flight = RIG_CASES[case] if isinstance(case, str) else case
    conditions = rig_conditions(flight, rig)
    model = rig_model(rig, None if robot == RobotParams() else robot, float(options.control_rate))
    body, fall_time = _flight_nominal_body(flight, robot, options)
    if options.start == "release":
        conditions = dataclasses.replace(
            conditions, horizontal_velocity=release_velocity(conditions, rig, fall_time)
        )
    setup = _RigSetup(model=model, nominal_body=body, rig=rig)
    return simulate_landing(conditions, params, robot, options, scenario=setup)


def rig_joint_addresses(model: mujoco.MjModel) -> dict[str, tuple[int, int]]:
    """(qpos, dof) address of each rig joint: ``rig_x``, ``rig_z``, ``rig_cw1``."""
    return {name: _joint(model, name) for name in ("rig_x", "rig_z", "rig_cw1")}
