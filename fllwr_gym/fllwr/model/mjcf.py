"""The MJCF of the FLLWR, written from :class:`RobotParams`: ``fllwr.xml`` (the robot) and ``scene.xml``.

``assets/fllwr.xml`` and ``assets/scene.xml`` are the output of :func:`robot_xml` and :func:`scene_xml` for
the default parameters (regenerate with ``python -m fllwr_gym.fllwr.model``; a test checks they agree). A
custom :class:`RobotParams` builds its MJCF in memory (:func:`fllwr_gym.fllwr.model.load_model`).

Ground model. Each foot meets the floor through an explicit contact pair whose normal force is the
Kelvin-Voigt law ``F = K_g p + B_g ṗ`` (p: penetration, 000 Sec. 5), clipped at zero (the ground never
pulls). It is obtained from MuJoCo's soft-constraint model by a negative ``solref = (−K_g Â, −B_g Â)``,
where ``Â`` is the pair's approximate inverse inertia (``body_invweight0``), with a flat ``solimp`` of
impedance ``d = 1e-4``: the constraint force is then ``K_g p + B_g ṗ`` up to a relative error of order d.
``tests/test_physics.py`` checks the law against ``mj_contactForce``.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from fllwr_gym.fllwr.kinematics import paper_to_mujoco_angles, table1_joint_angles
from fllwr_gym.fllwr.model.terrain import HIDDEN_Z, STEP_HALF_SIZE
from fllwr_gym.fllwr.params import (
    CONTROL_RATE,
    LEG_NAMES,
    LUNAR_GRAVITY,
    PAPER_PAYLOAD,
    PAPER_RELEASE_HEIGHT,
    GroundParams,
    RobotParams,
)

__all__ = [
    "CONTACT_IMPEDANCE",
    "DEFAULT_PAYLOAD",
    "DEFAULT_TIMESTEP",
    "FOOT_CONTACTS_SENSED",
    "RELEASE_HEIGHT",
    "ROCK_COLLISION_BIT",
    "robot_xml",
    "scene_xml",
    "table1_joint_angles",
    "write_assets",
]

DEFAULT_TIMESTEP = 1.0 / CONTROL_RATE
"""Physics step [s]: one step per tick of the 4 kHz joint loop (000 Sec. 2.4), 0.25 ms."""
DEFAULT_PAYLOAD = PAPER_PAYLOAD
RELEASE_HEIGHT = PAPER_RELEASE_HEIGHT
CONTACT_IMPEDANCE = 1.0e-4
"""Flat solimp impedance d of the foot-ground pairs [-]; assumed: small enough that MuJoCo's soft
constraint reduces to the Kelvin-Voigt law (relative error ~ d), large enough to stay well conditioned."""
PAYLOAD_HALF_SIZE = (0.20, 0.20, 0.05)
"""Half extents of the payload box, centred on the body origin [m] (assumed; sets its inertia)."""
LINK_RADIUS = 0.025
"""Radius of the thigh/shank capsules [m] (assumed). They collide with rocks (bit
:data:`ROCK_COLLISION_BIT`, the feet's contact law), not with the floor or the steps, which touch the
feet alone through explicit pairs: a leg that meets the flat ground has already failed the landing.
The shank's capsule ends LINK_RADIUS + foot radius short of the foot's centre, its cap on the top of
the foot sphere, so that whatever lies under the foot meets the foot first (the capsule is wider than
the foot)."""
HIP_LINK_RADIUS = 0.08
"""Radius of the sphere that stands for the hip link's inertia and look [m] (assumed)."""

FOOT_CONTACTS_SENSED = 3
"""Contacts per foot its ground-truth sensor reports (a sphere between the floor, a step edge and a rock)."""
ROCK_COLLISION_BIT = 2
"""contype/conaffinity bit by which feet, thigh and shank links and the body collide with rocks
(MuJoCo's broadphase finds those contacts; floor and steps use explicit pairs with the feet and the
body). Only rocks have it as conaffinity, so the robot's geoms never collide with each other."""

SCENE_FILE = "scene.xml"
ROBOT_FILE = "fllwr.xml"


def _f(*values: float) -> str:
    """Shortest round-trip text of floats, so the MJCF carries the parameters bit for bit."""
    return " ".join(repr(float(v)) for v in values)


def box_inertia(mass: float, half: tuple[float, float, float]) -> tuple[float, float, float]:
    hx, hy, hz = half
    return (mass * (hy**2 + hz**2) / 3.0, mass * (hx**2 + hz**2) / 3.0, mass * (hx**2 + hy**2) / 3.0)


def _rod_inertia(mass: float, length: float) -> tuple[float, float, float]:
    """A rod along x: (axial, transverse, transverse)."""
    return (0.5 * mass * LINK_RADIUS**2, mass * length**2 / 12.0, mass * length**2 / 12.0)


def _quat(rotation: np.ndarray) -> np.ndarray:
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rotation).ravel())
    return quat


def robot_xml(
    robot: RobotParams | None = None, payload: float = DEFAULT_PAYLOAD, ground: GroundParams | None = None
) -> str:
    """MJCF of the robot (``fllwr.xml``): body, payload, four legs, spring and rocker tendons, IDUs, sensors.

    The feet, the thigh and shank links and the body box collide with rocks through MuJoCo's broadphase
    (bit :data:`ROCK_COLLISION_BIT`), the feet and links with the same Kelvin-Voigt law as the floor
    pairs (``ground``)."""
    robot = robot or RobotParams()
    ground = ground or GroundParams()
    return _robot_xml(robot, payload, ground.friction, _ground_solref(robot, ground, payload))


def _robot_xml(robot: RobotParams, payload: float, mu: float, foot_solref: tuple[float, float]) -> str:
    lt, ls = robot.thigh_length, robot.shank_length
    half_body_height = 0.5 * (robot.body_top + robot.body_bottom)
    body_centre_z = 0.5 * (robot.body_top - robot.body_bottom)
    body_half = (robot.body_half_width, robot.body_half_width, half_body_height)
    knee_low, knee_high = -robot.knee_range[1], -robot.knee_range[0]
    hip_inertia = 0.4 * robot.hip_link_mass * HIP_LINK_RADIUS**2
    shank_end = LINK_RADIUS + robot.foot_radius  # the capsule's cap rests on the foot sphere's top
    foot_inertia = 0.4 * robot.foot_mass * robot.foot_radius**2
    limit = robot.torque_limit

    legs = []
    for name, hip_pos, hip_rot in zip(LEG_NAMES, robot.hip_positions, robot.hip_rotations, strict=True):
        legs.append(f"""
      <body name="{name}_hip" pos="{_f(*hip_pos)}" quat="{_f(*_quat(hip_rot))}">
        <inertial pos="0 0 0" mass="{_f(robot.hip_link_mass)}" diaginertia="{_f(*[hip_inertia] * 3)}"/>
        <joint name="{name}_side" class="side"/>
        <geom name="{name}_hip" class="hip"/>
        <body name="{name}_thigh">
          <inertial pos="{_f(lt / 2, 0, 0)}" mass="{_f(robot.thigh_mass)}" diaginertia="{_f(*_rod_inertia(robot.thigh_mass, lt))}"/>
          <joint name="{name}_thigh" class="thigh"/>
          <geom name="{name}_thigh" class="link" fromto="0 0 0 {_f(lt)} 0 0"/>
          <site name="{name}_spring_thigh" pos="{_f(lt - robot.spring_thigh_anchor, 0, 0)}"/>
          <body name="{name}_shank" pos="{_f(lt, 0, 0)}">
            <inertial pos="{_f(-ls / 2, 0, 0)}" mass="{_f(robot.shank_mass)}" diaginertia="{_f(*_rod_inertia(robot.shank_mass, ls))}"/>
            <joint name="{name}_knee" class="knee"/>
            <geom name="{name}_shank" class="link" fromto="{_f(robot.spring_shank_anchor)} 0 0 {_f(-ls + shank_end)} 0 0"/>
            <site name="{name}_spring_shank" pos="{_f(robot.spring_shank_anchor, 0, 0)}"/>
            <body name="{name}_foot" pos="{_f(-ls, 0, 0)}">
              <inertial pos="0 0 0" mass="{_f(robot.foot_mass)}" diaginertia="{_f(*[foot_inertia] * 3)}"/>
              <geom name="{name}_foot" class="foot"/>
              <site name="{name}_tiptoe"/>
            </body>
          </body>
        </body>
      </body>""")

    tendons = []
    actuators = []
    angle_sensors, speed_sensors, torque_sensors = [], [], []
    for name in LEG_NAMES:
        tendons.append(f"""
    <fixed name="{name}_rocker" armature="{_f(robot.armature)}">
      <joint joint="{name}_thigh" coef="1"/>
      <joint joint="{name}_knee" coef="1"/>
    </fixed>
    <spatial name="{name}_spring" class="spring">
      <site site="{name}_spring_thigh"/>
      <site site="{name}_spring_shank"/>
    </spatial>""")
        actuators.append(f"""
    <motor name="{name}_side_idu" class="fllwr" joint="{name}_side"/>
    <motor name="{name}_thigh_idu" class="fllwr" joint="{name}_thigh"/>
    <motor name="{name}_rocker_idu" class="fllwr" tendon="{name}_rocker"/>""")
        angle_sensors.append(f"""
    <jointpos name="{name}_side_angle" joint="{name}_side"/>
    <jointpos name="{name}_thigh_angle" joint="{name}_thigh"/>
    <tendonpos name="{name}_rocker_angle" tendon="{name}_rocker"/>""")
        speed_sensors.append(f"""
    <jointvel name="{name}_side_speed" joint="{name}_side"/>
    <jointvel name="{name}_thigh_speed" joint="{name}_thigh"/>
    <tendonvel name="{name}_rocker_speed" tendon="{name}_rocker"/>""")
        torque_sensors.append(f"""
    <actuatorfrc name="{name}_side_torque" actuator="{name}_side_idu"/>
    <actuatorfrc name="{name}_thigh_torque" actuator="{name}_thigh_idu"/>
    <actuatorfrc name="{name}_rocker_torque" actuator="{name}_rocker_idu"/>""")

    # Ground truth for metrics, never read by the controller: each foot's two strongest contacts in their
    # contact frames (normal force first), and whether the body box touches anything.
    contact_sensors = [
        f"""
    <contact name="{name}_foot_contact" geom1="{name}_foot" data="force" reduce="maxforce" num="{FOOT_CONTACTS_SENSED}"/>"""
        for name in LEG_NAMES
    ]
    payload_inertia = box_inertia(max(payload, 0.0), PAYLOAD_HALF_SIZE)
    return f"""<!-- FLLWR: four-legged landing and walking robot (Yin et al. 2022, seed 000).
     Written by fllwr_gym.fllwr.model.robot_xml from RobotParams; provenance of every value: assets/README.md.
     Joint coordinates: side = θs, thigh = θt, knee = θr − θt; tendon leg*_rocker = θr (the parallelogram). -->
<mujoco model="fllwr">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="fllwr">
      <joint type="hinge" armature="{_f(robot.armature)}"/>
      <geom contype="0" conaffinity="0" density="0" group="2"/>
      <site group="4" size="0.01"/>
      <motor forcerange="{_f(-limit, limit)}"/>
      <default class="side">
        <joint axis="1 0 0" range="{_f(*robot.side_range)}"/>
      </default>
      <default class="thigh">
        <joint axis="0 0 1" range="{_f(*robot.thigh_range)}"/>
      </default>
      <default class="knee">
        <joint axis="0 0 1" range="{_f(knee_low, knee_high)}" armature="0"/>
      </default>
      <default class="hip">
        <geom type="sphere" size="{_f(HIP_LINK_RADIUS)}" rgba="0.35 0.35 0.38 1"/>
      </default>
      <default class="link">
        <geom type="capsule" size="{_f(LINK_RADIUS)}" rgba="0.75 0.75 0.78 1" contype="{ROCK_COLLISION_BIT}" condim="3" friction="{_f(mu, 0.005, 0.0001)}" solref="{_f(*foot_solref)}" solimp="{_f(*contact_solimp())}"/>
      </default>
      <default class="foot">
        <geom type="sphere" size="{_f(robot.foot_radius)}" rgba="0.15 0.15 0.15 1" group="3" contype="{ROCK_COLLISION_BIT}" condim="3" friction="{_f(mu, 0.005, 0.0001)}" solref="{_f(*foot_solref)}" solimp="{_f(*contact_solimp())}"/>
      </default>
      <default class="spring">
        <tendon stiffness="{_f(robot.spring_stiffness)}" springlength="{_f(robot.spring_rest_length)}" width="0.008" rgba="0.9 0.6 0.1 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="base" pos="0 0 {_f(RELEASE_HEIGHT)}" childclass="fllwr">
      <freejoint name="root"/>
      <inertial pos="{_f(0, 0, body_centre_z)}" mass="{_f(robot.body_mass)}" diaginertia="{_f(*box_inertia(robot.body_mass, body_half))}"/>
      <geom name="body" type="box" pos="{_f(0, 0, body_centre_z)}" size="{_f(*body_half)}" rgba="0.8 0.68 0.3 1" group="3" contype="{ROCK_COLLISION_BIT}" condim="3" friction="{_f(mu, 0.005, 0.0001)}"/>
      <site name="imu" pos="0 0 0"/>
      <body name="payload">
        <inertial pos="0 0 0" mass="{_f(max(payload, 0.0))}" diaginertia="{_f(*payload_inertia)}"/>
        <geom name="payload" type="box" size="{_f(*PAYLOAD_HALF_SIZE)}" rgba="0.3 0.45 0.7 1"/>
      </body>{"".join(legs)}
    </body>
  </worldbody>

  <tendon>{"".join(tendons)}
  </tendon>

  <actuator>{"".join(actuators)}
  </actuator>

  <sensor>{"".join(angle_sensors)}{"".join(speed_sensors)}{"".join(torque_sensors)}
    <framequat name="imu_quat" objtype="site" objname="imu"/>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_accel" site="imu"/>{"".join(contact_sensors)}
    <contact name="body_contact" geom1="body" data="found"/>
  </sensor>
</mujoco>
"""


def scene_xml(
    robot: RobotParams | None = None,
    ground: GroundParams | None = None,
    gravity: float = LUNAR_GRAVITY,
    timestep: float = DEFAULT_TIMESTEP,
    payload: float = DEFAULT_PAYLOAD,
) -> str:
    """MJCF of the scene (``scene.xml``): includes ``fllwr.xml``, adds the floor, light, cameras, the
    foot-ground contact pairs and the ``release`` keyframe (000 Sec. 5: body 2.25 m high, Table 1 tiptoes).
    """
    robot = robot or RobotParams()
    ground = ground or GroundParams()
    solref = _ground_solref(robot, ground, payload)
    mu = ground.friction
    pairs = "".join(
        f"""
    <pair name="{name}_{surface}" geom1="{name}_foot" geom2="{surface_geom}" condim="3" friction="{_f(mu, mu, 0.005, 0.0001, 0.0001)}" solref="{_f(*solref)}" solimp="{_f(*contact_solimp())}"/>"""
        for surface in ("ground", "step")
        for name in LEG_NAMES
        for surface_geom in ["floor" if surface == "ground" else f"{name}_step"]
    )
    steps = "".join(
        f"""
    <geom name="{name}_step" type="box" size="{_f(*STEP_HALF_SIZE)}" pos="{_f(0, 0, HIDDEN_Z)}" material="regolith" contype="0" conaffinity="0"/>"""
        for name in LEG_NAMES
    )

    angles = paper_to_mujoco_angles(table1_joint_angles(robot))
    release_qpos = _f(0.0, 0.0, RELEASE_HEIGHT, 1.0, 0.0, 0.0, 0.0, *angles.ravel())
    return f"""<!-- FLLWR on a Kelvin-Voigt lunar ground. Written by fllwr_gym.fllwr.model.scene_xml; see assets/README.md.
     Contact pairs use solref = (-K_g Â, -B_g Â) with the foot's inverse inertia Â for the default payload;
     fllwr_gym.fllwr.model.set_ground / set_payload recompute them when the payload or ground changes. -->
<mujoco model="fllwr scene">
  <include file="{ROBOT_FILE}"/>

  <option timestep="{_f(timestep)}" gravity="{_f(0, 0, -gravity)}" cone="elliptic"/>

  <statistic center="0 0 0.8" extent="2.5"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="120" elevation="-15" offwidth="1280" offheight="720"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.05 0.05 0.08" rgb2="0 0 0" width="512" height="3072"/>
    <texture type="2d" name="regolith" builtin="checker" mark="edge" rgb1="0.42 0.41 0.40" rgb2="0.36 0.35 0.34" markrgb="0.5 0.5 0.5" width="300" height="300"/>
    <material name="regolith" texture="regolith" texuniform="true" texrepeat="4 4" reflectance="0"/>
  </asset>

  <worldbody>
    <!-- the shadow comes from a spotlight that follows the robot: the overhead directional light's shadow
         map, spread over the whole scene, leaves acne on the body's faces -->
    <light name="overhead" pos="0 0 6" dir="0 0 -1" directional="true" castshadow="false" diffuse="0.5 0.5 0.5"/>
    <light name="key" pos="0 0 5" dir="0 0 -1" mode="trackcom" cutoff="35" diffuse="0.4 0.4 0.4"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="regolith" contype="0" conaffinity="0"/>{steps}
    <camera name="side" pos="0 -5.5 1.2" xyaxes="1 0 0 0 0.2 1" mode="trackcom"/>
    <camera name="front" pos="5.5 0 1.2" xyaxes="0 1 0 -0.2 0 1" mode="trackcom"/>
  </worldbody>

  <contact>{pairs}
    <pair name="body_ground" geom1="body" geom2="floor" condim="3" friction="{_f(mu, mu, 0.005, 0.0001, 0.0001)}"/>
  </contact>

  <keyframe>
    <key name="release" qpos="{release_qpos}"/>
  </keyframe>
</mujoco>
"""


def contact_solimp() -> tuple[float, float, float, float, float]:
    return (CONTACT_IMPEDANCE, CONTACT_IMPEDANCE, 0.001, 0.5, 2.0)


def _robot_only_inverse_inertia(robot: RobotParams, payload: float) -> np.ndarray:
    model = mujoco.MjModel.from_xml_string(_robot_xml(robot, payload, 1.0, (0.02, 1.0)))
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"{name}_foot") for name in LEG_NAMES]
    return model.body_invweight0[ids, 0]


def _ground_solref(robot: RobotParams, ground: GroundParams, payload: float) -> tuple[float, float]:
    """The pair solref written into scene.xml; all four legs are identical, so one value serves them."""
    inv = _robot_only_inverse_inertia(robot, payload)
    if not np.allclose(inv, inv[0], rtol=1e-9):
        raise RuntimeError(f"legs are not identical: foot inverse inertias {inv}")
    return (-ground.stiffness * inv[0], -ground.damping * inv[0])


def write_assets(folder: Path) -> list[Path]:
    """Write ``fllwr.xml`` and ``scene.xml`` for the default parameters into ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for name, text in ((ROBOT_FILE, robot_xml()), (SCENE_FILE, scene_xml())):
        path = folder / name
        path.write_text(text)
        written.append(path)
    return written
