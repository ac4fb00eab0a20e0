"""One landing: descent conditions + compliance parameters → simulated landing → metrics.

:func:`simulate_landing` is the single pipeline every front (the environment, sweeps, policies, the
paper reproduction, the benchmark) calls. It is deterministic: same inputs, same result, bit for bit.
The loop is the robot's hardware layer: sensors (:mod:`fllwr_gym.sensors`) → :class:`LandingController`
→ IDU envelope (:func:`fllwr_gym.actuation.idu_torque`) → ``mj_step``. Ground truth (contacts, body
pose) is used for metrics only.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
from dataclasses import dataclass, field
from typing import Literal

import mujoco
import numpy as np

from fllwr_gym.actuation import idu_torque
from fllwr_gym.controller.landing import LandingController, NominalBody
from fllwr_gym.controller.phases import BodyPhase
from fllwr_gym.kinematics import paper_to_mujoco_angles
from fllwr_gym.metrics import landing_metrics
from fllwr_gym.model import (
    ModelIndex,
    ground_height,
    load_model,
    set_gravity,
    set_ground,
    set_payload,
    set_terrain,
    table1_joint_angles,
)
from fllwr_gym.params import (
    BASELINE_PARAMS,
    CONTROL_RATE,
    IMU_RATE,
    ComplianceParams,
    DescentConditions,
    RobotParams,
)
from fllwr_gym.sensors import SensorReadout, roll_pitch_from_quat

__all__ = [
    "SERIES_NAMES",
    "START_GAP",
    "LandingResult",
    "SimulationOptions",
    "landing_model",
    "simulate_landing",
]

START_GAP = 0.002
"""Touchdown start mode: the lowest foot starts this far above its ground [m] (assumed: ~1 ms of fall)."""

StartMode = Literal["touchdown", "release"]


@dataclass(frozen=True)
class SimulationOptions:
    """How a landing is simulated (not what is landed)."""

    start: StartMode = "touchdown"
    duration_after_touchdown: float = 3.0  # s simulated after the first touchdown at most
    early_stop: bool = True  # stop once settled (or failed)
    solver: str = "vtlsa"  # force distribution: "vtlsa", "pinv" or "nonnegative"
    imu_rate: float = IMU_RATE  # Hz
    control_rate: float = CONTROL_RATE  # Hz; also the physics rate (one mj_step per tick)

    def __post_init__(self) -> None:
        if self.start not in ("touchdown", "release"):
            raise ValueError(f"start must be 'touchdown' or 'release', got {self.start!r}")
        for name in ("duration_after_touchdown", "imu_rate", "control_rate"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"SimulationOptions.{name} must be a finite number > 0, got {value!r}")
        ratio = self.control_rate / self.imu_rate
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(f"control_rate / imu_rate must be a whole number >= 1, got {ratio!r}")


@dataclass
class LandingResult:
    """Time series (one row per control tick) and a flat dict of metrics (see :mod:`fllwr_gym.metrics`)."""

    conditions: DescentConditions
    params: ComplianceParams
    metrics: dict[str, float | bool | str]
    t: np.ndarray
    body_pos: np.ndarray  # (T, 3) body origin, world [m]
    body_vel: np.ndarray  # (T, 3) [m/s]
    rpy: np.ndarray  # (T, 3) roll, pitch, yaw [rad]
    joint_torque: np.ndarray  # (T, 4, 3) delivered IDU torque [N·m]
    command_torque: np.ndarray  # (T, 4, 3) commanded by the controller, before the IDU envelope [N·m]
    joint_speed: np.ndarray  # (T, 4, 3) [rad/s]
    foot_force: np.ndarray  # (T, 4) ground normal force on each foot [N]
    foot_pos: np.ndarray  # (T, 4, 3) tiptoe positions, world [m]
    leg_phase: np.ndarray  # (T, 4) LegPhase values
    body_phase: np.ndarray  # (T,) BodyPhase values
    qpos: np.ndarray  # (T, nq) the full MuJoCo state's positions, for replay on landing_model(...)
    touchdown_detected: np.ndarray = field(default_factory=lambda: np.full(4, np.nan))  # s, per leg


@functools.lru_cache(maxsize=8)
def _base_model(robot: RobotParams) -> mujoco.MjModel:
    return load_model(robot=None if robot == RobotParams() else robot)


def landing_model(
    conditions: DescentConditions | None = None,
    robot: RobotParams | None = None,
    options: SimulationOptions | None = None,
) -> mujoco.MjModel:
    """The MuJoCo model a landing of ``conditions`` runs on (payload, gravity, ground, terrain and the
    control-rate timestep applied); a fresh copy each call. Replaying ``LandingResult.qpos`` on it
    (``mj_kinematics``) shows the landing, e.g. for rendering."""
    conditions = conditions or DescentConditions()
    robot = robot or RobotParams()
    options = options or SimulationOptions()
    model = copy.deepcopy(_base_model(robot))
    model.opt.timestep = 1.0 / options.control_rate
    set_gravity(model, conditions.gravity)
    set_payload(model, conditions.payload)
    set_ground(model, conditions.ground)
    set_terrain(model, conditions.slope, conditions.slope_direction, conditions.foot_offsets)
    return model


def _nominal_body(model: mujoco.MjModel, data: mujoco.MjData, conditions: DescentConditions) -> NominalBody:
    """Design data the controller is given: total mass, roll/pitch inertia about the CoM, CoM offset."""
    index = ModelIndex(model)
    base = index.base_body
    mujoco.mj_forward(model, data)
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)
    rotation = data.xmat[base].reshape(3, 3)
    com_body = rotation.T @ (data.subtree_com[base] - data.xpos[base])
    mass = float(model.body_subtreemass[base])
    # The free joint's rotational block is the inertia about the body origin (in the body frame); shift it
    # to the centre of mass by the parallel-axis theorem.
    inertia_origin = full[3:6, 3:6]
    shift = mass * (np.dot(com_body, com_body) * np.eye(3) - np.outer(com_body, com_body))
    inertia = inertia_origin - shift
    return NominalBody(
        mass=mass,
        inertia_xy=(float(inertia[0, 0]), float(inertia[1, 1])),
        com_offset=(float(com_body[0]), float(com_body[1])),
        gravity=conditions.gravity,
        initial_vertical_velocity=float(data.qvel[2]),
    )


def _initial_state(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    robot: RobotParams,
    conditions: DescentConditions,
    options: SimulationOptions,
) -> None:
    index = ModelIndex(model)
    mujoco.mj_resetData(model, data)
    data.qpos[index.leg_qpos] = paper_to_mujoco_angles(table1_joint_angles(robot))
    quat = np.empty(4)
    mujoco.mju_euler2Quat(quat, np.array([conditions.roll, conditions.pitch, 0.0]), "XYZ")
    data.qpos[3:7] = quat
    data.qpos[2] = 0.0
    mujoco.mj_kinematics(model, data)
    feet = data.site_xpos[index.tiptoe_sites]
    clearance = feet[:, 2] - robot.foot_radius - ground_height(model, feet[:, :2])  # with the body at z = 0
    g = conditions.gravity
    if options.start == "release":
        data.qpos[2] = conditions.release_height
        vz = 0.0
    else:
        data.qpos[2] = START_GAP - clearance.min()
        vz = -math.sqrt(conditions.vertical_velocity**2 - 2.0 * g * START_GAP)
    data.qvel[:3] = (conditions.horizontal_velocity, conditions.lateral_velocity, vz)
    mujoco.mj_forward(model, data)


def simulate_landing(
    conditions: DescentConditions | None = None,
    params: ComplianceParams | None = None,
    robot: RobotParams | None = None,
    options: SimulationOptions | None = None,
    **option_overrides: object,
) -> LandingResult:
    """Simulate one landing. ``params=None`` is the documented baseline set; options may be given as an
    object or as keywords (``start="release"``, ``solver="pinv"`` ...). Never raises for a landing that
    goes wrong: divergence, tip-over and violations end as ``metrics["success"] = False`` with a reason."""
    conditions = conditions or DescentConditions()
    params = params or BASELINE_PARAMS
    robot = robot or RobotParams()
    for name, value, kind in (
        ("conditions", conditions, DescentConditions),
        ("params", params, ComplianceParams),
        ("robot", robot, RobotParams),
    ):
        if not isinstance(value, kind):
            raise ValueError(f"{name} must be a {kind.__name__}, got {type(value).__name__}")
    options = dataclasses.replace(options or SimulationOptions(), **option_overrides)

    model = landing_model(conditions, robot, options)
    data = mujoco.MjData(model)
    _initial_state(model, data, robot, conditions, options)
    index = ModelIndex(model)
    body = _nominal_body(model, data, conditions)
    imu_period = round(options.control_rate / options.imu_rate)
    readout = SensorReadout(model, imu_period)
    controller = LandingController(robot, params, body, model.opt.timestep, options.solver)

    fall = (
        math.sqrt(2.0 * max(conditions.release_height - 1.0, 0.0) / conditions.gravity) + 1.0
        if options.start == "release"
        else 0.05
    )
    max_steps = math.ceil((fall + options.duration_after_touchdown) * options.control_rate)
    series = _Series(max_steps, model.nq)
    actuators = index.actuators.ravel()
    tiptoes = index.tiptoe_sites
    foot_geoms = index.foot_geoms
    body_geom = model.geom("body").id
    first_contact = math.nan
    failure = ""
    settled_ticks = 0
    settle_needed = round(0.2 * options.control_rate)
    recorded = (
        0  # rows of the series holding a simulated tick (a tick that fails before its record is not one)
    )
    energy_at_touchdown = math.nan
    for step in range(max_steps):
        sensors = readout.read(data)
        command = controller(data.time, sensors)
        if not np.all(np.isfinite(command)):
            failure = "nonfinite_command"  # MuJoCo would zero a NaN control silently and let the legs go limp
            break
        delivered = idu_torque(command, sensors.joint_speed, robot.torque_limit, robot.speed_limit)
        data.ctrl[actuators] = delivered.ravel()
        mujoco.mj_step(model, data)
        if (
            not (np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel)))
            or data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number
        ):
            failure = "diverged"
            break
        foot_force, body_touch = _contact_forces(data, foot_geoms, body_geom)
        series.record(step, data, actuators, tiptoes, command, foot_force, controller, sensors)
        recorded = step + 1
        if math.isnan(first_contact) and foot_force.any():
            first_contact = data.time
            energy_at_touchdown = _mechanical_energy(model, data)
        if body_touch:
            failure = "body_hit_ground"
            break
        roll, pitch = series.rpy[step, 0], series.rpy[step, 1]
        if max(abs(roll), abs(pitch)) > math.radians(45.0):
            failure = "tipped_over"
            break
        if not math.isnan(first_contact):
            if data.time - first_contact > options.duration_after_touchdown:
                break
            if options.early_stop and controller.body_phase == BodyPhase.FULL_SUPPORT:
                calm = (
                    np.linalg.norm(data.qvel[:3]) < 0.01
                    and max(abs(roll), abs(pitch)) < math.radians(0.5)
                    and np.abs(data.qvel[3:6]).max() < 0.01
                )
                settled_ticks = settled_ticks + 1 if calm else 0
                if settled_ticks >= settle_needed and data.time - first_contact > 0.5:
                    break
    energy_end = _mechanical_energy(model, data) if failure != "diverged" else math.nan
    result = series.result(recorded, conditions, params)
    result.touchdown_detected = controller.touchdown_time.copy()
    result.metrics = landing_metrics(
        result,
        robot=robot,
        first_contact=first_contact,
        failure=failure,
        energy_dissipated=energy_at_touchdown - energy_end,
        full_support_time=controller.full_support_time,
    )
    return result


def _contact_forces(data: mujoco.MjData, foot_geoms: np.ndarray, body_geom: int) -> tuple[np.ndarray, bool]:
    """Ground normal force on each foot (each contact's first constraint row); does the body touch?"""
    forces = np.zeros(4)
    body_touch = False
    if data.ncon:
        contact = data.contact
        geoms = contact.geom[: data.ncon]
        normal = data.efc_force[contact.efc_address[: data.ncon]]
        for leg in range(4):
            forces[leg] = normal[np.any(geoms == foot_geoms[leg], axis=1)].sum()
        body_touch = bool(np.any(geoms == body_geom))
    return forces, body_touch


def _mechanical_energy(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """Kinetic + gravitational potential + spring energy of the whole model [J]."""
    mujoco.mj_energyPos(model, data)
    mujoco.mj_energyVel(model, data)
    return float(data.energy[0] + data.energy[1])


SERIES_NAMES = (
    "t",
    "body_pos",
    "body_vel",
    "rpy",
    "joint_torque",
    "command_torque",
    "joint_speed",
    "foot_force",
    "foot_pos",
    "leg_phase",
    "body_phase",
    "qpos",
)
"""The per-tick time series of a :class:`LandingResult`, in the order :class:`_Series` records them."""
_SERIES_SHAPES = {
    "t": ((), np.float64),
    "body_pos": ((3,), np.float64),
    "body_vel": ((3,), np.float64),
    "rpy": ((3,), np.float64),
    "joint_torque": ((4, 3), np.float64),
    "command_torque": ((4, 3), np.float64),
    "joint_speed": ((4, 3), np.float64),
    "foot_force": ((4,), np.float64),
    "foot_pos": ((4, 3), np.float64),
    "leg_phase": ((4,), np.int8),
    "body_phase": ((), np.int8),
}


class _Series:
    """Preallocated per-tick records."""

    def __init__(self, n: int, nq: int) -> None:
        shapes = {**_SERIES_SHAPES, "qpos": ((nq,), np.float64)}
        for name in SERIES_NAMES:
            shape, dtype = shapes[name]
            setattr(self, name, np.empty((n, *shape), dtype=dtype))

    def record(self, k, data, actuators, tiptoes, command, foot_force, controller, sensors) -> None:
        self.t[k] = data.time
        self.body_pos[k] = data.qpos[:3]
        self.body_vel[k] = data.qvel[:3]
        roll, pitch = roll_pitch_from_quat(data.qpos[3:7])
        self.rpy[k] = (roll, pitch, 0.0)
        self.joint_torque[k] = data.actuator_force[actuators].reshape(4, 3)
        self.command_torque[k] = command
        self.joint_speed[k] = sensors.joint_speed
        self.foot_force[k] = foot_force
        self.foot_pos[k] = data.site_xpos[tiptoes]
        self.leg_phase[k] = controller.leg_phase
        self.body_phase[k] = controller.body_phase
        self.qpos[k] = data.qpos

    def result(self, n: int, conditions: DescentConditions, params: ComplianceParams) -> LandingResult:
        arrays = {name: getattr(self, name)[:n].copy() for name in SERIES_NAMES}
        return LandingResult(conditions=conditions, params=params, metrics={}, **arrays)
