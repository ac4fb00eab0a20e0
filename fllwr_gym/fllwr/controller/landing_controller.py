"""The landing controller of 000 Sec. 4: one compiled tick composed of its parts' kernels.

Per control tick (4 kHz), after the sensors' readout (:func:`fllwr_gym.fllwr.hardware.sensors.read_sensors`):

1. **State switching** (Sec. 4.2, :mod:`.phases`): each aerial leg's touchdown is detected (by default
   from the impact's jump of its tiptoe velocity, or, on a ground too soft and undamped for a jump, from
   the tiptoe's upward speed relative to the body; optionally the paper's virtual tiptoe force of
   Eq. 19-20 against the touchdown threshold); the body phase follows.
2. **Trajectory planning** (Sec. 4.3, :mod:`.trajectory`): tiptoes hold Table 1 until full support. At
   full support a level world frame is placed at the body origin (yaw kept), the tiptoes are recorded in
   it, and the body is planned by Eq. 21 from z = 0 at the body's estimated vertical velocity with zero
   acceleration and jerk to rest at z = d with zero acceleration and jerk, over T; d and T are fitted to
   the touchdown speed so that the plan only decelerates (:func:`.trajectory.compression_plan`). Joint
   references are the inverse kinematics of the recorded tiptoes seen from the planned, level body; their
   rates map the planned body velocity through the inverse Jacobian.
3. **Compliance planning** (Sec. 4.4, :mod:`.compliance_planning`): thigh and rocker joints start at (K0, B0);
   transition 1 takes a grounded leg to the zero-tiptoe-force state (K = B = 0, no reference torque: the
   IDUs' net torque is 0 and the leg shrinks passively; the spring is left uncompensated, as the text
   describes the IDU torques going to 0 N·m); transition 2, at full support, to (K2, B2); transition 3,
   ``transition3_start`` later, to B3. A new switch starts from the current value and rate, so
   overlapping transitions stay smooth, with the rate clipped so that no switch leaves the interval
   between the values it switches from and to (:func:`.compliance_planning.bounded_start_rate`). Side joints
   hold (K2, B3) throughout.
4. **Height and attitude stabilizer** (Sec. 4.5, :mod:`.stabilizer`, :mod:`.force_distribution`): during
   full support, PIDs on the estimated height (leg kinematics from the recorded tiptoes; vertical velocity
   from the IMU's acceleration integrated from the navigation's touchdown velocity, pulled towards the
   kinematic estimate) and on IMU roll/pitch give Eq. 29's demand, with the planned body acceleration as
   the inertial term of Eq. 25; the chosen solver splits it into vertical tiptoe forces, mapped to
   reference torques by Eq. 14 (τ_r = Jᵀ F + H).
   A residual (the configuration's ``compliance_offset``, per leg, 0 unless an agent sets it between
   pieces of a landing, :mod:`fllwr_gym.envs.landing_control`) is added to the planned thigh/rocker
   stiffness and damping, each held >= 0.
5. **Joint impedance** (Eq. 18, :func:`.stabilizer.impedance_torque`): τ_c = τ_r + K (θ_r − θ) + B (θ̇_r − θ̇)
   for the 12 IDUs, plus the configuration's ``torque_offset`` (0 unless an agent sets it; with
   ``controller_off`` the offset alone, and a void plan voids no tick), then the IDU envelope
   (:func:`fllwr_gym.fllwr.hardware.actuation.deliverable_torque`;
   faulty IDUs: :func:`fllwr_gym.fllwr.hardware.actuation.faulty_idu_torque` at the joint's true speed).

Faults (:class:`fllwr_gym.fllwr.params.faults.Faults`, written into a configuration by :func:`set_faults`)
degrade the sensors' readout (:func:`fllwr_gym.fllwr.hardware.sensors.read_sensors`) and the IDUs; with none
the tick runs the code it ran before they existed, operation for operation. Compiled, the faulty readout and
IDUs are C functions compiled on the first landing that has them (:func:`prepare_fault_entries`), so the
perfect robot's landing does not compile them.

Each formula is written once, as a kernel in its part's module; :func:`controller_tick` composes them
into one numba function over numpy records, so a 4 kHz tick costs about a microsecond. Configuration
and state are numpy structured scalars (:data:`CONFIG_DTYPE`, :data:`STATE_DTYPE`); :func:`make_config`
fills a configuration from the robot, the compliance set and the nominal body. The default solver (VTLSA)
and touchdown detector (impact) are compiled into the tick; another solver or the virtual-force detector
is a C function compiled on the first landing that uses it and called through its address in the
configuration (:mod:`fllwr_gym.c_entries`), so a first run compiles only what it lands. To step through
a tick in plain Python, run it with ``NUMBA_DISABLE_JIT=1`` (every kernel is then its own Python source;
``tests/test_compiled.py`` lands that way and compares with the compiled landing).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import numba
import numpy as np
from numba.extending import overload

from fllwr_gym.c_entries import array_at, call_c, call_entry, entry_address, record_address, record_at
from fllwr_gym.fllwr.controller.compliance_planning import SWITCH_FIELDS, switch_to, switch_value
from fllwr_gym.fllwr.controller.force_distribution import (
    SOLVER_NAMES,
    distribute_into,
    distribution_matrix_into,
    nonnegative_into,
    pinv_into,
    solver_index,
    vtlsa_into,
)
from fllwr_gym.fllwr.controller.phases import (
    TOUCHDOWN_DETECTORS,
    BodyPhase,
    LegPhase,
    body_phase_after,
    detector_index,
    impact,
    pushes_down,
    stopped_foot,
)
from fllwr_gym.fllwr.controller.stabilizer import demand_into, impedance_torque, pid_step
from fllwr_gym.fllwr.controller.trajectory import (
    LAPACK_INT,
    compression_plan,
    joint_references_into,
    septic_coefficients_into,
    septic_state,
)
from fllwr_gym.fllwr.hardware.actuation import deliverable_torque, faulty_idu_torque
from fllwr_gym.fllwr.hardware.sensors import (
    READOUT_RING,
    READOUT_WIDTH,
    TORQUE_CHANNEL,
    read_degraded,
    read_sensors,
    sensor_noise,
)
from fllwr_gym.fllwr.kinematics import (
    body_state_into,
    geometry_array,
    rotate,
    rotation_into,
    table1_joint_angles,
    tiptoe_force_into,
    tiptoe_velocity_into,
    vertical_force_torques_into,
)
from fllwr_gym.fllwr.params import (
    TOUCHDOWN_JUMP_WINDOW,
    TOUCHDOWN_STOP_FLOOR,
    TOUCHDOWN_STOP_RATIO,
    ComplianceParams,
    RobotParams,
)
from fllwr_gym.fllwr.params.compliance import SHORTEST_COMPRESSION
from fllwr_gym.fllwr.params.faults import Faults
from fllwr_gym.kernels import jit, jit_inline, record_array

__all__ = [
    "CONFIG_DTYPE",
    "JUMP_RING",
    "STATE_DTYPE",
    "VELOCITY_BLEND_TIME",
    "NominalBody",
    "controller_tick",
    "jump_window_ticks",
    "make_config",
    "make_state",
    "set_faults",
]


@dataclass(frozen=True)
class NominalBody:
    """What the controller knows of the landing mass (design data, not measurements)."""

    mass: float  # m_b of Eq. 25: robot + payload [kg]
    inertia_xy: tuple[float, float]  # I_bx, I_by about the centre of mass [kg·m²]
    com_offset: tuple[float, float]  # centre of mass in the body frame, x and y [m] (−r_com of Eq. 29)
    gravity: float  # magnitude [m/s²]
    initial_vertical_velocity: float  # v_z when the controller starts, from the lander's navigation [m/s]


VELOCITY_BLEND_TIME = 0.05
"""Time constant with which the vertical-velocity estimate (IMU integration) is pulled towards the leg
kinematics' estimate during full support [s] (assumed: long against the ~2 ms impact transient, when the
feet still move, short against the ~0.35 s compression)."""

JUMP_RING = 32
"""Most ticks the impact detector's window may span: the ring of past tiptoe velocities the state keeps
(:data:`~fllwr_gym.fllwr.params.TOUCHDOWN_JUMP_WINDOW` at the highest admitted control rate, 100 kHz, is 25
ticks)."""


def jump_window_ticks(control_period: float) -> int:
    """The impact detector's window in ticks of ``control_period`` [s]: the whole number of ticks nearest
    :data:`~fllwr_gym.fllwr.params.TOUCHDOWN_JUMP_WINDOW`, at least one (1 at 2 and 4 kHz, 8 at 32 kHz, 25 at
    100 kHz); ``ValueError`` beyond :data:`JUMP_RING`."""
    ticks = max(1, round(TOUCHDOWN_JUMP_WINDOW / control_period))
    if ticks > JUMP_RING:
        raise ValueError(
            f"the touchdown detector's {TOUCHDOWN_JUMP_WINDOW * 1e3:g} ms window spans {ticks} ticks of "
            f"{control_period!r} s, more than the {JUMP_RING} it keeps (control rate above "
            f"{JUMP_RING / TOUCHDOWN_JUMP_WINDOW:g} Hz)"
        )
    return ticks


_AERIAL, _GROUNDED = int(LegPhase.AERIAL), int(LegPhase.GROUNDED)
_PREPARATION, _FULL = int(BodyPhase.LANDING_PREPARATION), int(BodyPhase.FULL_SUPPORT)
_IMPACT = TOUCHDOWN_DETECTORS.index("impact")
_STIFFNESS, _DAMPING = 0, 1  # the first index of the state's switch rows
_START = SWITCH_FIELDS.index("start")
_HEIGHT, _ROLL, _PITCH = 0, 1, 2  # the channels of the state's PID integrals

_PARAM_FIELDS = tuple(field.name for field in dataclasses.fields(ComplianceParams))
"""Every ComplianceParams field is a float the controller reads; each becomes a configuration field."""

CONFIG_DTYPE = np.dtype(
    [(name, np.float64) for name in _PARAM_FIELDS]
    + [
        ("dt", np.float64),
        ("imu_period", np.int64),
        ("jump_window_ticks", np.int64),  # the impact detector's window, in ticks (jump_window_ticks())
        ("stop_ratio", np.float64),  # the impact detector's stopped-foot criterion (TOUCHDOWN_STOP_RATIO)
        ("stop_floor", np.float64),  # [m/s] (TOUCHDOWN_STOP_FLOOR)
        ("solver", np.int64),  # force_distribution.SOLVERS index
        ("detector", np.int64),  # TOUCHDOWN_DETECTORS index
        ("geometry", np.float64, (6,)),  # kinematics.geometry_array
        ("hip_pos", np.float64, (4, 3)),
        ("hip_rot", np.float64, (4, 3, 3)),
        ("q_table1", np.float64, (4, 3)),
        ("mass", np.float64),
        ("inertia_xy", np.float64, (2,)),
        ("com_xy", np.float64, (2,)),
        ("gravity", np.float64),
        ("initial_vertical_velocity", np.float64),
        ("torque_limit", np.float64),
        ("speed_limit", np.float64),
        ("angle_sensor", np.int64),  # sensordata addresses of the 12 angles, speeds, torques
        ("speed_sensor", np.int64),
        ("quat_sensor", np.int64),
        ("gyro_sensor", np.int64),
        ("accel_sensor", np.int64),
        # the hardware's faults (fllwr_gym.fllwr.params.faults.Faults, set_faults); all off: the perfect robot
        ("sensor_faults", np.bool_),  # the readout goes through sensors.read_degraded
        ("latency_ticks", np.int64),
        ("encoder_step", np.float64),  # [rad], 0: exact angles
        ("imu_noise", np.float64, (5,)),  # roll, pitch [rad], their rates [rad/s], vertical accel [m/s²]
        ("imu_bias", np.float64, (5,)),
        ("noise_seed", np.int64),
        ("idu_faults", np.bool_),  # the IDUs go through actuation.faulty_idu_torque
        ("idu_scale", np.float64, (4, 3)),
        ("torque_sensor_error", np.float64),
        ("torque_sensor_noise", np.float64),  # [N·m]
        ("solver_entry", np.int64),  # the addresses of the optional parts' C functions (fllwr_gym.c_entries)
        ("detector_entry", np.int64),
        ("sensor_entry", np.int64),  # the faults' (prepare_fault_entries)
        ("idu_entry", np.int64),
        # added to each leg's scheduled thigh/rocker stiffness [N·m/rad] and damping [N·m·s/rad] (the
        # result held >= 0); 0: the schedule itself, bit for bit (FLLWRLandingControl-v0's residual)
        ("compliance_offset", np.float64, (4, 2)),
        # added to each IDU's commanded torque ahead of its envelope [N·m]; 0: the controller's command, bit
        # for bit (FLLWRLandingControl-v0's torque residual)
        ("torque_offset", np.float64, (4, 3)),
        # the command is torque_offset alone: the controller still reads its sensors, detects touchdowns
        # and plans, but commands nothing (FLLWRLandingControl-v0's learned torques)
        ("controller_off", np.bool_),
    ],
    align=True,
)
"""What the controller is configured with."""

STATE_DTYPE = np.dtype(
    [
        ("tick", np.int64),
        ("leg_phase", np.int64, (4,)),
        ("body_phase", np.int64),
        ("touchdown_time", np.float64, (4,)),
        ("full_support_time", np.float64),
        ("switch", np.float64, (2, 4, len(SWITCH_FIELDS))),  # [stiffness|damping, leg, compliance row]
        ("transition3_started", np.bool_),
        ("profile_t0", np.float64),
        ("profile_duration", np.float64),
        ("profile", np.float64, (8,)),  # the compression's septic coefficients
        ("world_tiptoes", np.float64, (4, 3)),
        ("pid_integral", np.float64, (3,)),  # height, roll, pitch
        ("q_ref", np.float64, (4, 3)),
        ("dq_ref", np.float64, (4, 3)),
        ("references_of", np.float64, (2,)),  # the plan's z and v_z that q_ref, dq_ref were computed for
        ("tau_ref", np.float64, (4, 3)),
        ("height_estimate", np.float64),
        ("velocity_estimate", np.float64),
        ("virtual_force", np.float64, (4, 3)),
        # J q̇ of the last jump_window_ticks joint samples (leg frames), tick k's in slot k %
        # jump_window_ticks
        ("tiptoe_history", np.float64, (JUMP_RING, 4, 3)),
        ("tiptoe_velocity_now", np.float64, (4, 3)),
        ("tiptoe_jump", np.float64, (4,)),  # norm of each tiptoe velocity's change over the window
        ("legs_sagged", np.bool_),  # a tiptoe moved down relative to the body in the air (_detect_touchdown)
        ("joint_angle", np.float64, (4, 3)),  # the latest readout
        ("joint_speed", np.float64, (4, 3)),
        ("roll", np.float64),  # the latest IMU sample, held between samples
        ("pitch", np.float64),
        ("roll_rate", np.float64),
        ("pitch_rate", np.float64),
        ("vertical_accel", np.float64),  # specific force along world z (gravity included)
        ("stiffness", np.float64, (4,)),  # commanded thigh/rocker stiffness and damping of each leg
        ("damping", np.float64, (4,)),
        ("height_reference", np.float64),  # the compression plan's z (NaN before full support)
        ("command", np.float64, (4, 3)),  # before the IDU envelope
        ("delivered", np.float64, (4, 3)),  # after it
        ("unreachable", np.bool_),  # a planned reference left a tiptoe's workspace (the tick is void)
        # work arrays of one tick, kept here so that a tick allocates nothing
        ("rotation", np.float64, (3, 3)),
        ("p_body", np.float64, (4, 3)),
        ("joint_trig", np.float64, (4, 6)),  # kinematics.leg_trig of joint_angle (body_state_into's)
        ("body_velocity", np.float64, (3,)),
        ("tau_virtual", np.float64, (4, 3)),
        ("tiptoes_xy", np.float64, (4, 2)),
        ("distribution", np.float64, (3, 4)),
        ("demand", np.float64, (3,)),
        ("forces", np.float64, (4,)),
        ("readout_ring", np.float64, (READOUT_RING, READOUT_WIDTH)),  # the degraded sensors' past readouts
        ("septic_work", np.float64, (5, 4)),  # septic_coefficients_into's system and its pivots
        ("septic_pivots", LAPACK_INT, (4,)),
    ],
    align=True,
)
"""The controller's state."""


def make_config(
    robot: RobotParams,
    params: ComplianceParams,
    body: NominalBody,
    control_period: float,
    solver: str,
    sensor_addresses: dict[str, int],
    imu_period: int,
    detector: str = "impact",
) -> np.ndarray:
    """A one-element configuration array from the controller's arguments and the sensordata addresses
    (keys ``angle``, ``speed``, ``quat``, ``gyro``, ``accel``: first index of each block)."""
    if imu_period < 1:
        raise ValueError(f"imu_period must be >= 1 tick, got {imu_period!r}")
    config = _robot_config(robot).copy()
    for name in _PARAM_FIELDS:
        config[name] = getattr(params, name)
    config["dt"] = control_period
    config["imu_period"] = imu_period
    config["jump_window_ticks"] = jump_window_ticks(control_period)
    config["stop_ratio"] = TOUCHDOWN_STOP_RATIO
    config["stop_floor"] = TOUCHDOWN_STOP_FLOOR
    config["solver"] = solver_index(solver)
    config["detector"] = detector_index(detector)
    config["mass"] = body.mass
    config["inertia_xy"] = body.inertia_xy
    config["com_xy"] = body.com_offset
    config["gravity"] = body.gravity
    config["initial_vertical_velocity"] = body.initial_vertical_velocity
    for key in ("angle", "speed", "quat", "gyro", "accel"):
        config[f"{key}_sensor"] = sensor_addresses[key]
    if solver != "vtlsa":
        config["solver_entry"] = entry_address(*_SOLVER_ENTRIES[solver])
    if detector != "impact":
        config["detector_entry"] = entry_address(*_DETECTOR_ENTRIES[detector])
    config["idu_scale"] = 1.0
    return record_array(config.reshape(1))


def set_faults(config: np.ndarray, faults: Faults) -> None:
    """Write ``faults`` into a configuration of :func:`make_config` (in place): the sensors' and the
    IDUs' (the model's own faults, locked IDUs and the payload's centre of mass, are the physics')."""
    c = config[0]
    c["sensor_faults"] = faults.sensors_faulty
    c["latency_ticks"] = faults.latency_ticks(1.0 / float(c["dt"]))
    c["encoder_step"] = 2.0 * math.pi / faults.encoder_counts if faults.encoder_counts else 0.0
    c["imu_noise"] = (faults.imu_noise, faults.imu_noise, faults.imu_rate_noise, faults.imu_rate_noise,
                      faults.imu_accel_noise)  # fmt: skip
    c["imu_bias"] = (*faults.imu_bias, *faults.imu_rate_bias, faults.imu_accel_bias)
    c["noise_seed"] = faults.noise_seed
    c["idu_faults"] = faults.idus_faulty
    c["idu_scale"] = faults.idu_scale
    c["torque_sensor_error"] = faults.torque_sensor_error
    c["torque_sensor_noise"] = faults.torque_sensor_noise
    prepare_fault_entries(config)


def prepare_fault_entries(config: np.ndarray) -> None:
    """Put the addresses of the faults' C functions into a configuration whose sensors or IDUs are
    faulty (compiled on the first such landing, announced; 0 under ``NUMBA_DISABLE_JIT=1``): the perfect
    robot's landings never compile them."""
    c = config[0]
    if c["sensor_faults"] and not c["sensor_entry"]:
        c["sensor_entry"] = entry_address(_degraded_entry, "the faulty sensors", 2, _DEGRADED_SIGNATURE)
    if c["idu_faults"] and not c["idu_entry"]:
        c["idu_entry"] = entry_address(_faulty_idu_entry, "the faulty IDUs", 1, _FAULTY_IDU_SIGNATURE)


@functools.lru_cache(maxsize=64)
def _robot_config(robot: RobotParams) -> np.ndarray:
    """A configuration holding ``robot``'s fields alone (made once per robot: its kinematics cost more
    than the rest of a configuration)."""
    config = np.zeros((), CONFIG_DTYPE)
    leg = robot.leg
    hip_positions, hip_rotations = robot.hip_positions, robot.hip_rotations
    config["geometry"] = geometry_array(leg)
    config["hip_pos"] = hip_positions
    config["hip_rot"] = hip_rotations
    config["q_table1"] = table1_joint_angles(robot)
    config["torque_limit"] = robot.torque_limit
    config["speed_limit"] = robot.speed_limit
    config.setflags(write=False)
    return config


def make_state(config: np.ndarray) -> np.ndarray:
    """The one-element state array at the start of a landing."""
    c = config[0]
    state = np.zeros(1, STATE_DTYPE)
    s = state[0]
    s["leg_phase"] = _AERIAL
    s["body_phase"] = _PREPARATION
    s["touchdown_time"] = np.nan
    s["full_support_time"] = np.nan
    s["switch"][_STIFFNESS, :, _START] = c["k0"]
    s["switch"][_DAMPING, :, _START] = c["b0"]
    s["q_ref"] = c["q_table1"]
    s["references_of"] = np.nan
    s["height_estimate"] = np.nan
    s["height_reference"] = np.nan
    s["stiffness"] = c["k0"]
    s["damping"] = c["b0"]
    s["velocity_estimate"] = c["initial_vertical_velocity"]
    return record_array(state)


# --- the optional parts: C functions compiled for the landings that use them (fllwr_gym.c_entries) --------

_VTLSA = SOLVER_NAMES.index("vtlsa")
CONFIG_TYPE = numba.from_dtype(CONFIG_DTYPE)
STATE_TYPE = numba.from_dtype(STATE_DTYPE)


@jit_inline
def _virtual_force_kernel(c, s) -> None:
    """The virtual tiptoe forces of Eq. 19-20 into ``s.virtual_force``."""
    tau_virtual = c.virtual_stiffness * (s.q_ref - s.joint_angle) + c.virtual_damping * (
        s.dq_ref - s.joint_speed
    )
    tiptoe_force_into(s.joint_angle, tau_virtual, c.geometry, s.virtual_force)


def _pinv_entry(config: int, state: int) -> None:
    s = record_at(state, STATE_TYPE)
    pinv_into(s.distribution, s.demand, s.forces)


def _nonnegative_entry(config: int, state: int) -> None:
    s = record_at(state, STATE_TYPE)
    nonnegative_into(s.distribution, s.demand, s.forces)


def _virtual_force_entry(config: int, state: int) -> None:
    _virtual_force_kernel(record_at(config, CONFIG_TYPE), record_at(state, STATE_TYPE))


_SOLVER_ENTRIES = {  # (C function, what it is, about how long it compiles [s])
    "pinv": (_pinv_entry, "the pinv force distribution", 4),
    "nonnegative": (_nonnegative_entry, "the nonnegative force distribution", 4),
}
_DETECTOR_ENTRIES = {"virtual_force": (_virtual_force_entry, "the virtual-force touchdown detector", 1)}


def distribute_forces(c, s) -> None:
    """Eq. 29's vertical tiptoe forces ``s.forces`` for ``s.demand`` by the configured solver (compiled:
    VTLSA inline, another solver through its C function)."""
    distribute_into(c.solver, s.distribution, s.demand, s.forces)


def _virtual_forces(c, s) -> None:
    """The virtual tiptoe forces of Eq. 19-20 into ``s.virtual_force`` (compiled: through the
    detector's C function)."""
    _virtual_force_kernel(c, s)


@overload(distribute_forces)
def _distribute_compiled(c, s):
    def distribute(c, s):
        if c.solver == _VTLSA:
            vtlsa_into(s.distribution, s.demand, s.forces)
        elif c.solver_entry != 0:
            call_entry(c.solver_entry, record_address(c), record_address(s))
        else:  # a configuration not from make_config: no solver to call
            for leg in range(4):
                s.forces[leg] = math.nan

    return distribute


@overload(_virtual_forces)
def _virtual_forces_compiled(c, s):
    def virtual_forces(c, s):
        if c.detector_entry != 0:
            call_entry(c.detector_entry, record_address(c), record_address(s))
        else:  # a configuration not from make_config: no detector to call
            for leg in range(4):
                for j in range(3):
                    s.virtual_force[leg, j] = math.nan

    return virtual_forces


# --- the steps of a tick ---------------------------------------------------------------------------------


@jit_inline
def body_state(c, s) -> None:
    """Tiptoes in the body frame and the body's velocity in the level world frame (feet not slipping),
    into ``s.p_body`` / ``s.body_velocity``, with ``s.rotation`` from the IMU."""
    rotation_into(s.roll, s.pitch, s.rotation)
    omega = (s.roll_rate, s.pitch_rate, 0.0)
    body_state_into(
        s.joint_angle,
        s.joint_speed,
        c.hip_pos,
        c.hip_rot,
        c.geometry,
        s.rotation[0:3],  # an Array, as rotate's other callers pass: compiled once
        omega,
        s.p_body,
        s.body_velocity,
        s.joint_trig,
    )


@jit_inline
def _start_full_support(c, s, t: float) -> None:
    s.full_support_time = t
    body_state(c, s)
    for leg in range(4):  # the level world frame at the body origin (Sec. 4.3)
        s.world_tiptoes[leg, 0], s.world_tiptoes[leg, 1], s.world_tiptoes[leg, 2] = rotate(
            s.rotation[0:3], s.p_body[leg, 0], s.p_body[leg, 1], s.p_body[leg, 2]
        )
    # The compression joins the body's motion (Sec. 4.3's flexible impact): it starts at the body's
    # vertical velocity with zero acceleration and jerk, ends at rest with zero acceleration and jerk, and
    # its depth and duration are fitted to the touchdown speed so that it only decelerates.
    v0 = min(s.velocity_estimate, 0.0)
    depth, duration = compression_plan(c.compression, c.compression_duration, -v0, SHORTEST_COMPRESSION)
    septic_coefficients_into(
        0.0, v0, 0.0, 0.0, depth, 0.0, 0.0, 0.0, duration, s.profile, s.septic_work, s.septic_pivots
    )
    s.profile_t0, s.profile_duration = t, duration
    s.references_of[:] = math.nan  # the references of no plan yet
    s.pid_integral[:] = 0.0
    for leg in range(4):  # transition 2
        switch_to(s.switch[_STIFFNESS, leg], t, c.k2, c.transition2_duration)
        switch_to(s.switch[_DAMPING, leg], t, c.b2, c.transition2_duration)


@jit_inline
def _tiptoe_jumps(c, s) -> None:
    """The norm of each tiptoe velocity's change over the detection window, since the joint sample
    ``c.jump_window_ticks`` ticks back (0 until there is one), into ``s.tiptoe_jump``; at the paper's
    4 kHz the window is one tick: the change since the last sample. The velocities themselves go into
    ``s.tiptoe_velocity_now``."""
    tiptoe_velocity_into(s.joint_angle, s.joint_speed, c.geometry, s.tiptoe_velocity_now)
    window = c.jump_window_ticks
    slot = s.tick % window  # holds tick (s.tick − window)'s sample, and takes this one's
    for leg in range(4):
        d0 = s.tiptoe_velocity_now[leg, 0] - s.tiptoe_history[slot, leg, 0]
        d1 = s.tiptoe_velocity_now[leg, 1] - s.tiptoe_history[slot, leg, 1]
        d2 = s.tiptoe_velocity_now[leg, 2] - s.tiptoe_history[slot, leg, 2]
        s.tiptoe_jump[leg] = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) if s.tick > window else 0.0
        for j in range(3):
            s.tiptoe_history[slot, leg, j] = s.tiptoe_velocity_now[leg, j]


@jit_inline
def _impact_touching(c, s, leg: int, falling: bool) -> bool:
    """The impact detector's verdict on ``leg`` (:mod:`.phases`): its tiptoe velocity's jump within the
    window (:func:`.phases.impact`); or, while every leg is in the air (``falling``) and no tiptoe has
    moved down relative to the body (``s.legs_sagged``), its upward speed relative to the body, the
    change since the fall began (the same floor and share, no ratio); or, once a leg has landed, an upward
    speed of a foot the ground has stopped (:func:`.phases.stopped_foot`). Upward: y_l, the body's z."""
    floor, share = c.touchdown_jump_floor, c.touchdown_jump_share
    others = 0.0
    others_up = 0.0
    for other in range(4):
        if other != leg:
            others = max(others, s.tiptoe_jump[other])
            others_up = max(others_up, s.tiptoe_velocity_now[other, 1])
    up = s.tiptoe_velocity_now[leg, 1]
    if impact(s.tiptoe_jump[leg], others, s.velocity_estimate, c.touchdown_jump_ratio, floor, share):
        return True
    if falling:
        return not s.legs_sagged and impact(up, others_up, 0.0, 0.0, floor, share)
    return stopped_foot(up, s.velocity_estimate, c.stop_ratio, c.stop_floor)


@jit_inline
def _detect_touchdown(c, s, t: float) -> None:
    """Step 1: touchdowns (and transition 1), then the body phase."""
    impact_detector = c.detector == _IMPACT
    if impact_detector:
        _tiptoe_jumps(c, s)
    else:
        _virtual_forces(c, s)
    grounded = np.int64(0)  # not a literal: body_phase_after is compiled once
    falling = s.body_phase == _PREPARATION  # no leg grounded before this tick
    if falling and impact_detector:
        # the ground only pushes a foot up: a tiptoe that moves down relative to the body in the air says
        # the legs are loaded (a robot released from a support), not in free fall, for the whole landing
        for leg in range(4):
            if s.tiptoe_velocity_now[leg, 1] < -c.touchdown_jump_floor:
                s.legs_sagged = True
    for leg in range(4):
        if impact_detector:
            touching = _impact_touching(c, s, leg, falling)
        else:
            touching = pushes_down(s.virtual_force[leg, 1], c.touchdown_threshold)
        if s.leg_phase[leg] == _AERIAL and touching:
            s.leg_phase[leg] = _GROUNDED
            s.touchdown_time[leg] = t
            switch_to(s.switch[_STIFFNESS, leg], t, 0.0, c.transition1_duration)  # transition 1
            switch_to(s.switch[_DAMPING, leg], t, 0.0, c.transition1_duration)
        grounded += s.leg_phase[leg] == _GROUNDED
    phase = body_phase_after(s.body_phase, grounded)
    if phase == _FULL and s.body_phase != _FULL:
        _start_full_support(c, s, t)
    s.body_phase = phase


@jit_inline
def _same_bits(a: float, b: float) -> bool:
    """Whether ``a`` and ``b`` are the same float, bit for bit (signed zeros told apart; NaN never)."""
    return a == b and math.copysign(1.0, a) == math.copysign(1.0, b)


@jit_inline
def plan_full_support(c, s, t: float) -> None:
    """Steps 2-4 during full support: transition 3, the joint references of the compression plan, and
    the stabilizer's reference torques."""
    if not s.transition3_started and t >= s.full_support_time + c.transition3_start:
        s.transition3_started = True
        for leg in range(4):
            switch_to(s.switch[_DAMPING, leg], t, c.b3, c.transition3_duration)
    z_ref, vz_ref, az_ref = septic_state(s.profile, s.profile_t0, s.profile_duration, t)
    s.height_reference = z_ref
    # the references are a function of the plan's z and v_z alone (the recorded tiptoes and the robot held):
    # computed again only when either changed (once the plan is over, they hold)
    if not (_same_bits(z_ref, s.references_of[0]) and _same_bits(vz_ref, s.references_of[1])):
        if not joint_references_into(
            s.world_tiptoes, z_ref, vz_ref, c.hip_pos, c.hip_rot, c.geometry, s.q_ref, s.dq_ref
        ):
            s.unreachable = True
            return
        s.references_of[0], s.references_of[1] = z_ref, vz_ref
    body_state(c, s)
    height = 0.0
    for leg in range(4):
        world_z = rotate(s.rotation[0:3], s.p_body[leg, 0], s.p_body[leg, 1], s.p_body[leg, 2])[2]
        height += s.world_tiptoes[leg, 2] - world_z
    height /= 4.0
    s.height_estimate = height
    s.velocity_estimate += (s.body_velocity[2] - s.velocity_estimate) * c.dt / VELOCITY_BLEND_TIME
    # Eq. 27 plus the planned acceleration: Eq. 25 balances the leg forces against gravity *and* the
    # inertial force of the planned motion, so the compression's deceleration is commanded, not lagged.
    # (The channels as int64, not literals: pid_step is compiled once, not once per channel.)
    z_accel = az_ref + pid_step(
        c.kp_height,
        c.ki_height,
        c.kd_height,
        z_ref - height,
        vz_ref - s.velocity_estimate,
        c.dt,
        s.pid_integral,
        np.int64(_HEIGHT),
    )
    roll_accel = pid_step(
        c.kp_attitude,
        c.ki_attitude,
        c.kd_attitude,
        -s.roll,
        -s.roll_rate,
        c.dt,
        s.pid_integral,
        np.int64(_ROLL),
    )
    pitch_accel = pid_step(
        c.kp_attitude,
        c.ki_attitude,
        c.kd_attitude,
        -s.pitch,
        -s.pitch_rate,
        c.dt,
        s.pid_integral,
        np.int64(_PITCH),
    )
    demand_into(c.mass, c.inertia_xy, z_accel, roll_accel, pitch_accel, c.gravity, s.demand)
    for leg in range(4):
        s.tiptoes_xy[leg, 0] = s.p_body[leg, 0] - c.com_xy[0]
        s.tiptoes_xy[leg, 1] = s.p_body[leg, 1] - c.com_xy[1]
    distribution_matrix_into(s.tiptoes_xy, s.distribution)
    distribute_forces(c, s)
    # Eq. 14, with the joint angles' sines and cosines body_state computed
    vertical_force_torques_into(s.joint_angle, s.joint_trig, s.forces, c.hip_rot, c.geometry, s.tau_ref)


@jit_inline
def controller_tick(c, s, t: float, sensordata: np.ndarray) -> None:
    """One control tick at time ``t``: sensors → controller → IDU envelope; ``s.command`` and
    ``s.delivered`` hold the result, ``s.unreachable`` flags a void tick."""
    read_sensors(c, s, sensordata)
    # vertical velocity: the IMU's acceleration integrated from the navigation's initial value
    s.velocity_estimate += (s.vertical_accel - c.gravity) * c.dt
    if s.body_phase != _FULL:
        _detect_touchdown(c, s, t)
    if s.body_phase == _FULL:
        plan_full_support(c, s, t)
        if s.unreachable:
            if not c.controller_off:
                return
            s.unreachable = False  # the learned torques do not use the plan
    for leg in range(4):
        stiffness = switch_value(s.switch[_STIFFNESS, leg], t)
        damping = switch_value(s.switch[_DAMPING, leg], t)
        if c.compliance_offset[leg, 0] != 0.0:  # a residual on the schedule (none: its own bits)
            stiffness = max(stiffness + c.compliance_offset[leg, 0], 0.0)
        if c.compliance_offset[leg, 1] != 0.0:
            damping = max(damping + c.compliance_offset[leg, 1], 0.0)
        s.stiffness[leg], s.damping[leg] = stiffness, damping
        for j in range(3):
            k, b = (c.k2, c.b3) if j == 0 else (stiffness, damping)  # side joints (Sec. 4.4)
            if c.controller_off:
                command = c.torque_offset[leg, j]
            else:
                command = impedance_torque(
                    s.tau_ref[leg, j], k, b, s.q_ref[leg, j], s.joint_angle[leg, j], s.dq_ref[leg, j],
                    s.joint_speed[leg, j],
                )  # fmt: skip
                if c.torque_offset[leg, j] != 0.0:  # a residual on the command (none: its own bits)
                    command += c.torque_offset[leg, j]
            s.command[leg, j] = command
            if c.idu_faults:
                s.delivered[leg, j] = _faulty_delivery(c, s, sensordata, leg, j, command)
            else:
                s.delivered[leg, j] = deliverable_torque(
                    command, s.joint_speed[leg, j], c.torque_limit, c.speed_limit
                )


@jit
def _faulty_idu(c, s, sensordata: np.ndarray, leg: int, j: int, command: float) -> float:
    """What faulty IDU ``(leg, j)`` delivers for ``command``: the hardware, at its joint's true speed
    (not the controller's readout) and its torque sensor's noise of this tick."""
    noise = 0.0
    if c.torque_sensor_noise > 0.0:
        tick = s.tick - 1  # read_sensors has counted this tick
        noise = c.torque_sensor_noise * sensor_noise(c.noise_seed, tick, TORQUE_CHANNEL + 3 * leg + j)
    speed = sensordata[c.speed_sensor + 3 * leg + j]
    return faulty_idu_torque(
        command, speed, c.torque_limit, c.speed_limit, c.idu_scale[leg, j], c.torque_sensor_error, noise
    )


def _faulty_delivery(c, s, sensordata: np.ndarray, leg: int, j: int, command: float) -> float:
    """:func:`_faulty_idu` (compiled: through its C function, whose address is ``c.idu_entry``)."""
    return _faulty_idu(c, s, sensordata, leg, j, command)


@overload(_faulty_delivery)
def _faulty_delivery_compiled(c, s, sensordata, leg, j, command):
    def faulty_delivery(c, s, sensordata, leg, j, command):
        if c.idu_entry == 0:  # a configuration not prepared for faults: no IDU to call
            return math.nan
        sensors = sensordata.ctypes.data
        arguments = (record_address(c), record_address(s), sensors, sensordata.shape[0], leg, j, command)
        return call_c(c.idu_entry, _F8, arguments)

    return faulty_delivery


_F8, _I8 = numba.float64, numba.int64


def _degraded_entry(config: int, state: int, sensordata: int, size: int) -> int:
    read_degraded(record_at(config, CONFIG_TYPE), record_at(state, STATE_TYPE), array_at(sensordata, size))
    return 0


def _faulty_idu_entry(config: int, state: int, sensordata: int, size: int, leg: int, j: int, command: float):
    c, s = record_at(config, CONFIG_TYPE), record_at(state, STATE_TYPE)
    return _faulty_idu(c, s, array_at(sensordata, size), leg, j, command)


_DEGRADED_SIGNATURE = numba.int64(numba.int64, numba.int64, numba.int64, numba.int64)
_FAULTY_IDU_SIGNATURE = numba.float64(
    numba.int64, numba.int64, numba.int64, numba.int64, numba.int64, numba.int64, numba.float64
)
