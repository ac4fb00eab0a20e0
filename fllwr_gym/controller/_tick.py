"""The whole landing controller's tick, compiled: :class:`~fllwr_gym.controller.landing.LandingController`
(with :class:`~fllwr_gym.sensors.SensorReadout` in front and :func:`~fllwr_gym.actuation.idu_torque`
behind it) as one numba function over numpy records, so a 4 kHz tick costs about a microsecond instead of
the ~120 µs of the composed Python objects.

The Python classes stay the reference: they are the readable, part-by-part statement of 000 Sec. 4, and
``tests/test_compiled.py`` drives both with the same sensor stream of a whole landing and checks that the
commands agree to round-off. The same steps, in the same order, are numbered here as in ``landing.py``.
Configuration and state are numpy structured scalars (:data:`CONFIG_DTYPE`, :data:`STATE_DTYPE`) whose
fields carry the names of the Python attributes they mirror; :func:`make_config` fills a configuration
from the same objects the Python controller takes.
"""

from __future__ import annotations

import dataclasses
import math

import numba
import numpy as np

from fllwr_gym import kinematics as K
from fllwr_gym.controller import _compiled as C
from fllwr_gym.controller.force_distribution import SOLVERS
from fllwr_gym.controller.landing import VELOCITY_BLEND_TIME, NominalBody
from fllwr_gym.controller.phases import TOUCHDOWN_DETECTORS, BodyPhase, LegPhase, detector_index
from fllwr_gym.params import TABLE1_TIPTOES, ComplianceParams, RobotParams

__all__ = [
    "CONFIG_DTYPE",
    "SOLVER_IDS",
    "STATE_DTYPE",
    "controller_tick",
    "make_config",
    "make_state",
    "run_tick",
]

_jit = numba.njit(cache=True, fastmath=False, nogil=True)

SOLVER_IDS = {name: i for i, name in enumerate(SOLVERS)}
_VTLSA, _PINV, _NONNEGATIVE = SOLVER_IDS["vtlsa"], SOLVER_IDS["pinv"], SOLVER_IDS["nonnegative"]
_AERIAL, _GROUNDED = int(LegPhase.AERIAL), int(LegPhase.GROUNDED)
_PREPARATION = int(BodyPhase.LANDING_PREPARATION)
_SYNERGY, _FULL = int(BodyPhase.SYNERGY_ADJUSTMENT), int(BodyPhase.FULL_SUPPORT)
_IMPACT = TOUCHDOWN_DETECTORS.index("impact")

# A coefficient switch is a row [active, t0, duration, start, end, start_rate]; inactive rows hold `start`.
_ACTIVE, _T0, _DURATION, _START, _END, _RATE = range(6)
_STIFFNESS, _DAMPING = 0, 1

_PARAM_FIELDS = tuple(field.name for field in dataclasses.fields(ComplianceParams))
"""Every ComplianceParams field is a float the controller reads; each becomes a configuration field."""

CONFIG_DTYPE = np.dtype(
    [(name, np.float64) for name in _PARAM_FIELDS]
    + [
        ("dt", np.float64),
        ("imu_period", np.int64),
        ("solver", np.int64),
        ("detector", np.int64),  # TOUCHDOWN_DETECTORS index
        ("geometry", np.float64, (6,)),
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
    ],
    align=True,
)
"""What the compiled controller is configured with (the Python controller's constructor arguments)."""

STATE_DTYPE = np.dtype(
    [
        ("tick", np.int64),
        ("leg_phase", np.int64, (4,)),
        ("body_phase", np.int64),
        ("touchdown_time", np.float64, (4,)),
        ("full_support_time", np.float64),
        ("switch", np.float64, (2, 4, 6)),  # [stiffness|damping, leg, row]
        ("transition3_started", np.bool_),
        ("profile_t0", np.float64),
        ("profile_duration", np.float64),
        ("profile", np.float64, (8,)),
        ("world_tiptoes", np.float64, (4, 3)),
        ("height_integral", np.float64),
        ("attitude_integral", np.float64, (2,)),
        ("q_ref", np.float64, (4, 3)),
        ("dq_ref", np.float64, (4, 3)),
        ("tau_ref", np.float64, (4, 3)),
        ("height_estimate", np.float64),
        ("velocity_estimate", np.float64),
        ("virtual_force", np.float64, (4, 3)),
        ("tiptoe_velocity", np.float64, (4, 3)),  # J q̇ of the previous joint sample, leg frames
        ("tiptoe_velocity_now", np.float64, (4, 3)),
        ("tiptoe_jump", np.float64, (4,)),  # norm of each tiptoe velocity's change since the last sample
        ("joint_angle", np.float64, (4, 3)),  # the latest readout
        ("joint_speed", np.float64, (4, 3)),
        ("roll", np.float64),  # the latest IMU sample, held between samples
        ("pitch", np.float64),
        ("roll_rate", np.float64),
        ("pitch_rate", np.float64),
        ("vertical_accel", np.float64),
        ("stiffness", np.float64, (4,)),  # commanded thigh/rocker stiffness and damping of each leg
        ("damping", np.float64, (4,)),
        ("height_reference", np.float64),  # the compression plan's z (NaN before full support)
        ("command", np.float64, (4, 3)),  # before the IDU envelope
        ("delivered", np.float64, (4, 3)),  # after it
        ("unreachable", np.bool_),  # a planned reference left a tiptoe's workspace (the tick is void)
        # work arrays of one tick, kept here so that a tick allocates nothing
        ("rotation", np.float64, (3, 3)),
        ("p_body", np.float64, (4, 3)),
        ("body_velocity", np.float64, (3,)),
        ("tau_virtual", np.float64, (4, 3)),
        ("tiptoes_xy", np.float64, (4, 2)),
        ("demand", np.float64, (3,)),
        ("forces", np.float64, (4,)),
    ],
    align=True,
)
"""The compiled controller's state (the Python controller's attributes)."""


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
    """A configuration record from the Python controller's arguments and the sensordata addresses
    (keys ``angle``, ``speed``, ``quat``, ``gyro``, ``accel``: first index of each block)."""
    if solver not in SOLVER_IDS:
        raise ValueError(f"unknown force distribution solver {solver!r}; choose one of {sorted(SOLVER_IDS)}")
    config = np.zeros((), CONFIG_DTYPE)
    for name in _PARAM_FIELDS:
        config[name] = getattr(params, name)
    leg = robot.leg
    config["dt"] = control_period
    config["imu_period"] = imu_period
    config["solver"] = SOLVER_IDS[solver]
    config["detector"] = detector_index(detector)
    config["geometry"] = C.geometry_array(leg)
    config["hip_pos"] = robot.hip_positions
    config["hip_rot"] = robot.hip_rotations
    config["q_table1"] = K.inverse_kinematics(
        K.body_to_leg(TABLE1_TIPTOES, robot.hip_positions, robot.hip_rotations), leg
    )
    config["mass"] = body.mass
    config["inertia_xy"] = body.inertia_xy
    config["com_xy"] = body.com_offset
    config["gravity"] = body.gravity
    config["initial_vertical_velocity"] = body.initial_vertical_velocity
    config["torque_limit"] = robot.torque_limit
    config["speed_limit"] = robot.speed_limit
    for key in ("angle", "speed", "quat", "gyro", "accel"):
        config[f"{key}_sensor"] = sensor_addresses[key]
    return config.reshape(1)


def make_state(config: np.ndarray) -> np.ndarray:
    """The state at the start of a landing (``LandingController.reset``)."""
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
    s["height_estimate"] = np.nan
    s["height_reference"] = np.nan
    s["stiffness"] = c["k0"]
    s["damping"] = c["b0"]
    s["velocity_estimate"] = c["initial_vertical_velocity"]
    return state


# --- coefficient switches (compliance.CoefficientSwitch) ----------------------------------------------


@_jit
def _switch_value(row: np.ndarray, t: float) -> float:
    if row[_ACTIVE] == 0.0:
        return row[_START]
    s = (t - row[_T0]) / row[_DURATION]
    if s <= 0.0:
        return row[_START]
    if s >= 1.0:
        return row[_END]
    c0, c3 = row[_START], row[_END]
    c1 = row[_START] + row[_DURATION] * row[_RATE] / 3.0
    c2 = row[_END]
    r = 1.0 - s
    return c0 * r**3 + 3.0 * c1 * r * r * s + 3.0 * c2 * r * s * s + c3 * s**3


@_jit
def _switch_rate(row: np.ndarray, t: float) -> float:
    if row[_ACTIVE] == 0.0:
        return 0.0
    s = (t - row[_T0]) / row[_DURATION]
    if s < 0.0 or s > 1.0:
        return 0.0
    c0, c3 = row[_START], row[_END]
    c1 = row[_START] + row[_DURATION] * row[_RATE] / 3.0
    c2 = row[_END]
    r = 1.0 - s
    return (3.0 * (c1 - c0) * r * r + 6.0 * (c2 - c1) * r * s + 3.0 * (c3 - c2) * s * s) / row[_DURATION]


@_jit
def _switch_to(row: np.ndarray, t: float, target: float, duration: float) -> None:
    start = _switch_value(row, t)
    rate = C.bounded_start_rate(start, target, duration, _switch_rate(row, t))
    row[_ACTIVE], row[_T0], row[_DURATION] = 1.0, t, duration
    row[_START], row[_END], row[_RATE] = start, target, rate


# --- the parts -----------------------------------------------------------------------------------------


@_jit
def _read_sensors(c, s, sensordata: np.ndarray) -> None:
    """SensorReadout.read: joints every tick, the IMU every ``imu_period`` ticks."""
    for leg in range(4):
        for j in range(3):
            s.joint_angle[leg, j] = sensordata[c.angle_sensor + 3 * leg + j]
            s.joint_speed[leg, j] = sensordata[c.speed_sensor + 3 * leg + j]
    if s.tick % c.imu_period == 0:
        roll, pitch = C.roll_pitch(sensordata, c.quat_sensor)
        wx, wy, wz = sensordata[c.gyro_sensor], sensordata[c.gyro_sensor + 1], sensordata[c.gyro_sensor + 2]
        s.roll, s.pitch = roll, pitch
        s.roll_rate = wx + (wy * math.sin(roll) + wz * math.cos(roll)) * math.tan(pitch)
        s.pitch_rate = wy * math.cos(roll) - wz * math.sin(roll)
        ax, ay, az = (
            sensordata[c.accel_sensor],
            sensordata[c.accel_sensor + 1],
            sensordata[c.accel_sensor + 2],
        )
        s.vertical_accel = (
            -math.sin(pitch) * ax
            + math.cos(pitch) * math.sin(roll) * ay
            + math.cos(pitch) * math.cos(roll) * az
        )
    s.tick += 1


@_jit
def _body_state(c, s) -> None:
    """C.body_state into ``s.p_body`` / ``s.body_velocity``, with ``s.rotation`` from the IMU."""
    C.rotation_into(s.roll, s.pitch, s.rotation)
    omega = (s.roll_rate, s.pitch_rate, 0.0)
    C.body_state_into(
        s.joint_angle,
        s.joint_speed,
        c.hip_pos,
        c.hip_rot,
        c.geometry,
        s.rotation,
        omega,
        s.p_body,
        s.body_velocity,
    )


@_jit
def _start_full_support(c, s, t: float) -> None:
    s.full_support_time = t
    _body_state(c, s)
    for leg in range(4):  # the level world frame at the body origin (Sec. 4.3)
        for r in range(3):
            s.world_tiptoes[leg, r] = (
                s.rotation[r, 0] * s.p_body[leg, 0]
                + s.rotation[r, 1] * s.p_body[leg, 1]
                + s.rotation[r, 2] * s.p_body[leg, 2]
            )
    v0 = s.velocity_estimate
    a0 = v0 * v0 / (2.0 * abs(c.compression)) if c.compression < 0.0 else 0.0
    # SepticProfile.plan from (0, v0, a0, 0) to (d, 0, 0, 0) over T.
    duration = c.compression_duration
    head = (0.0, v0, a0 / 2.0, 0.0)
    rows = np.zeros((4, 4))  # the k-th derivative of Σ c_n τ^n at τ = T, on the unknown c4..c7
    target = np.zeros(4)
    target[0] = c.compression
    for k in range(4):
        for n in range(k, 8):
            falling = 1.0  # n! / (n − k)!
            for f in range(n - k + 1, n + 1):
                falling *= f
            term = falling * duration ** (n - k)
            if n < 4:
                target[k] -= term * head[n]
            else:
                rows[k, n - 4] = term
    tail = np.linalg.solve(rows, target)
    for n in range(4):
        s.profile[n] = head[n]
        s.profile[4 + n] = tail[n]
    s.profile_t0, s.profile_duration = t, duration
    s.height_integral = 0.0
    s.attitude_integral[:] = 0.0
    for leg in range(4):  # transition 2
        _switch_to(s.switch[_STIFFNESS, leg], t, c.k2, c.transition2_duration)
        _switch_to(s.switch[_DAMPING, leg], t, c.b2, c.transition2_duration)


@_jit
def _tiptoe_jumps(c, s) -> None:
    """The norm of each tiptoe velocity's change since the last joint sample, into ``s.tiptoe_jump``."""
    C.tiptoe_velocity_into(s.joint_angle, s.joint_speed, c.geometry, s.tiptoe_velocity_now)
    for leg in range(4):
        s.tiptoe_jump[leg] = (
            math.sqrt(
                (s.tiptoe_velocity_now[leg, 0] - s.tiptoe_velocity[leg, 0]) ** 2
                + (s.tiptoe_velocity_now[leg, 1] - s.tiptoe_velocity[leg, 1]) ** 2
                + (s.tiptoe_velocity_now[leg, 2] - s.tiptoe_velocity[leg, 2]) ** 2
            )
            if s.tick > 1
            else 0.0
        )
        s.tiptoe_velocity[leg, :] = s.tiptoe_velocity_now[leg, :]


@_jit
def _detect_touchdown(c, s, t: float) -> None:
    impact_detector = c.detector == _IMPACT
    if impact_detector:
        _tiptoe_jumps(c, s)
    else:
        tau_virtual = c.virtual_stiffness * (s.q_ref - s.joint_angle) + c.virtual_damping * (
            s.dq_ref - s.joint_speed
        )
        s.virtual_force[:] = C.tiptoe_force(s.joint_angle, tau_virtual, c.geometry)  # Eq. 20
    grounded = 0
    for leg in range(4):
        if impact_detector:
            others = 0.0
            for other in range(4):
                if other != leg:
                    others = max(others, s.tiptoe_jump[other])
            touching = C.impact(
                s.tiptoe_jump[leg],
                others,
                s.velocity_estimate,
                c.touchdown_jump_ratio,
                c.touchdown_jump_floor,
                c.touchdown_jump_share,
            )
        else:
            touching = -s.virtual_force[leg, 1] > c.touchdown_threshold
        if s.leg_phase[leg] == _AERIAL and touching:
            s.leg_phase[leg] = _GROUNDED
            s.touchdown_time[leg] = t
            _switch_to(s.switch[_STIFFNESS, leg], t, 0.0, c.transition1_duration)  # transition 1
            _switch_to(s.switch[_DAMPING, leg], t, 0.0, c.transition1_duration)
        grounded += s.leg_phase[leg] == _GROUNDED
    # next_body_phase: the phases only move forward, so the proposal is always an allowed transition.
    phase = _FULL if grounded == 4 else (_SYNERGY if grounded > 0 else _PREPARATION)
    if phase == _FULL and s.body_phase != _FULL:
        _start_full_support(c, s, t)
    s.body_phase = phase


@_jit
def _nonnegative(a: np.ndarray, demand: np.ndarray) -> np.ndarray:
    """force_distribution.nonnegative (the null vector from 3 × 3 minors instead of an SVD: the result is
    independent of its sign)."""
    particular = a.T @ np.array(C._solve3(a @ a.T, demand))
    null = np.empty(4)
    for i in range(4):
        m = np.empty((3, 3))
        col = 0
        for j in range(4):
            if j != i:
                m[:, col] = a[:, j]
                col += 1
        null[i] = (-1.0) ** i * np.linalg.det(m)
    null /= math.sqrt(np.sum(null * null))
    low, high = -np.inf, np.inf
    for i in range(4):
        if null[i] > 0.0:
            low = max(low, -particular[i] / null[i])
        elif null[i] < 0.0:
            high = min(high, -particular[i] / null[i])
    if low <= high:
        return particular + min(max(0.0, low), high) * null
    best, best_min = 0.0, np.min(particular)
    for i in range(4):
        for j in range(i + 1, 4):
            if null[i] != null[j]:
                s = (particular[j] - particular[i]) / (null[i] - null[j])
                value = np.min(particular + s * null)
                if value > best_min:
                    best, best_min = s, value
    return particular + best * null


@_jit
def _distribute(c, s) -> None:
    """Eq. 29's vertical forces for ``s.demand`` at ``s.tiptoes_xy``, into ``s.forces``."""
    if c.solver == _VTLSA:
        C.vtlsa_into(s.tiptoes_xy, s.demand, s.forces)
        return
    a = np.empty((3, 4))
    for leg in range(4):
        a[0, leg], a[1, leg], a[2, leg] = 1.0, s.tiptoes_xy[leg, 1], -s.tiptoes_xy[leg, 0]
    if c.solver == _PINV:
        s.forces[:] = a.T @ np.array(C._solve3(a @ a.T, s.demand))
    else:
        s.forces[:] = _nonnegative(a, s.demand)


@_jit
def _profile(s, t: float):
    tau = min(max(t - s.profile_t0, 0.0), s.profile_duration)
    position = velocity = acceleration = 0.0
    for n in range(7, -1, -1):
        position = position * tau + s.profile[n]
    for n in range(7, 0, -1):
        velocity = velocity * tau + n * s.profile[n]
    for n in range(7, 1, -1):
        acceleration = acceleration * tau + n * (n - 1) * s.profile[n]
    return position, velocity, acceleration


@_jit
def _plan_full_support(c, s, t: float) -> None:
    if not s.transition3_started and t >= s.full_support_time + c.transition3_start:
        s.transition3_started = True
        for leg in range(4):
            _switch_to(s.switch[_DAMPING, leg], t, c.b3, c.transition3_duration)
    z_ref, vz_ref, az_ref = _profile(s, t)
    s.height_reference = z_ref
    if not C.references_into(
        s.world_tiptoes, z_ref, vz_ref, c.hip_pos, c.hip_rot, c.geometry, s.q_ref, s.dq_ref
    ):
        s.unreachable = True
        return
    _body_state(c, s)
    height = 0.0
    for leg in range(4):
        world_z = (
            s.rotation[2, 0] * s.p_body[leg, 0]
            + s.rotation[2, 1] * s.p_body[leg, 1]
            + s.rotation[2, 2] * s.p_body[leg, 2]
        )
        height += s.world_tiptoes[leg, 2] - world_z
    height /= 4.0
    s.height_estimate = height
    s.velocity_estimate += (s.body_velocity[2] - s.velocity_estimate) * c.dt / VELOCITY_BLEND_TIME
    error = z_ref - height
    s.height_integral += error * c.dt
    z_accel = az_ref + (
        c.kp_height * error + c.ki_height * s.height_integral + c.kd_height * (vz_ref - s.velocity_estimate)
    )
    s.demand[0] = c.mass * (z_accel + c.gravity)
    errors = (-s.roll, -s.pitch)
    rates = (-s.roll_rate, -s.pitch_rate)
    for axis in range(2):
        s.attitude_integral[axis] += errors[axis] * c.dt
        accel = (
            c.kp_attitude * errors[axis]
            + c.ki_attitude * s.attitude_integral[axis]
            + c.kd_attitude * rates[axis]
        )
        s.demand[1 + axis] = c.inertia_xy[axis] * accel
    for leg in range(4):
        s.tiptoes_xy[leg, 0] = s.p_body[leg, 0] - c.com_xy[0]
        s.tiptoes_xy[leg, 1] = s.p_body[leg, 1] - c.com_xy[1]
    _distribute(c, s)
    C.vertical_force_torques_into(s.joint_angle, s.forces, c.hip_rot, c.geometry, s.tau_ref)  # Eq. 14


@_jit
def controller_tick(c, s, t: float, sensordata: np.ndarray) -> None:
    """One control tick at time ``t``: sensors → controller → IDU envelope; ``s.command`` and
    ``s.delivered`` hold the result, ``s.unreachable`` flags a void tick."""
    _read_sensors(c, s, sensordata)
    s.velocity_estimate += (s.vertical_accel - c.gravity) * c.dt
    if s.body_phase != _FULL:
        _detect_touchdown(c, s, t)
    if s.body_phase == _FULL:
        _plan_full_support(c, s, t)
        if s.unreachable:
            return
    for leg in range(4):
        stiffness = _switch_value(s.switch[_STIFFNESS, leg], t)
        damping = _switch_value(s.switch[_DAMPING, leg], t)
        s.stiffness[leg], s.damping[leg] = stiffness, damping
        for j in range(3):
            k, b = (c.k2, c.b3) if j == 0 else (stiffness, damping)  # side joints (Sec. 4.4)
            command = (
                s.tau_ref[leg, j]
                + k * (s.q_ref[leg, j] - s.joint_angle[leg, j])
                + b * (s.dq_ref[leg, j] - s.joint_speed[leg, j])
            )
            s.command[leg, j] = command
            # actuation.idu_torque: clip, and no motoring past the rated speed.
            tau = min(max(command, -c.torque_limit), c.torque_limit)
            speed = s.joint_speed[leg, j]
            s.delivered[leg, j] = 0.0 if abs(speed) >= c.speed_limit and tau * speed > 0.0 else tau


@_jit
def run_tick(config: np.ndarray, state: np.ndarray, t: float, sensordata: np.ndarray) -> None:
    """:func:`controller_tick` on the records of one-element ``config`` and ``state`` arrays, callable
    from Python (tests drive the compiled controller beside the reference with it)."""
    controller_tick(config[0], state[0], t, sensordata)
