"""One landing: descent conditions + compliance parameters → simulated landing → metrics.

:func:`simulate_landing` is the single pipeline every front (the environment, sweeps, policies, the
paper reproduction, the benchmark) calls. It is deterministic: same inputs, same result, bit for bit.
The loop (:mod:`fllwr_gym.fllwr.simulation.loop`) is the robot's hardware layer: sensors
(:mod:`fllwr_gym.fllwr.hardware.sensors`) → the controller tick
(:mod:`fllwr_gym.fllwr.controller.landing_controller`) → IDU envelope
(:mod:`fllwr_gym.fllwr.hardware.actuation`) → ``mj_step``. Ground truth (contacts, body pose) is used for
metrics and the stop criteria (:mod:`fllwr_gym.fllwr.simulation.stopping`) only. The options live in
:mod:`fllwr_gym.fllwr.simulation.options`, the result in :mod:`fllwr_gym.fllwr.simulation.result` (both
types importable from here, as the signature of :func:`simulate_landing` names them).

The conditions' faults (:class:`fllwr_gym.fllwr.params.faults.Faults`) go where they act: locked IDUs and the
payload's centre of mass into the model (:func:`fllwr_gym.fllwr.model.lock_idus`,
:func:`fllwr_gym.fllwr.model.set_payload_com`), the sensors' and IDUs' into the controller's configuration
(:func:`fllwr_gym.fllwr.controller.landing_controller.set_faults`), the navigation's velocity error into the
controller's design data; that design data (mass, inertia, centre
of mass) stays the perfect robot's.
"""

from __future__ import annotations

import collections
import copy
import dataclasses
import functools
import math
import threading
from typing import Protocol

import mujoco
import numpy as np

from fllwr_gym.fllwr.controller.landing_controller import NominalBody, make_config, make_state, set_faults
from fllwr_gym.fllwr.kinematics import paper_to_mujoco_angles
from fllwr_gym.fllwr.model import (
    ModelIndex,
    load_model,
    lock_idus,
    set_gravity,
    set_ground,
    set_payload,
    set_payload_com,
    set_terrain,
    table1_joint_angles,
)
from fllwr_gym.fllwr.model.terrain import Terrain
from fllwr_gym.fllwr.params import (
    BASELINE_PARAMS,
    NOZZLE_CLEARANCE,
    ComplianceParams,
    DescentConditions,
    RobotParams,
)
from fllwr_gym.fllwr.params.faults import PERFECT
from fllwr_gym.fllwr.simulation.accelerometer import make_accelerometer_lazy
from fllwr_gym.fllwr.simulation.loop import LOOP_CONFIG_DTYPE, LOOP_STATE_DTYPE, LoopRun, mechanical_energy
from fllwr_gym.fllwr.simulation.metrics import BOUNCE_LIMIT, SETTLE_HOLD, SETTLE_SPEED, landing_metrics
from fllwr_gym.fllwr.simulation.options import (
    FALL_MARGIN,
    MAX_FALL_TIME,
    START_GAP,
    SimulationOptions,
)
from fllwr_gym.fllwr.simulation.record import record_width
from fllwr_gym.fllwr.simulation.result import LandingResult, result_from_records
from fllwr_gym.fllwr.simulation.stopping import (
    CALM_ANGLE,
    CALM_RATE,
    CALM_SPEED,
    DIVERGENCE_CHECKS,
    DIVERGENCE_FORCE_FACTOR,
    DONE,
    ENERGY_CHECK_TICKS,
    MAX_BODY_PENETRATION,
    MAX_BODY_SPEED,
    MIN_SETTLE_TIME,
    SETTLE_TIME,
    STOP_REASONS,
    TIP_OVER_ANGLE,
    EnergyBound,
    fill_decided_config,
    foot_penetration_bound,
    start_decided_state,
)
from fllwr_gym.kernels import record_array
from fllwr_gym.mujoco_runtime import (
    MAX_SIMULATED_STEPS,
    captured_mujoco_warnings,
    profiler_timer_off,
    warning_metrics,
)

__all__ = [
    "LandingResult",
    "PreparedLanding",
    "Scenario",
    "SimulationOptions",
    "controller_config",
    "initial_state",
    "landing_model",
    "nominal_body",
    "prepare_landing",
    "simulate_landing",
]


_DEFAULT_ROBOT = RobotParams()
_DEFAULT_OPTIONS = SimulationOptions()
_INDEX_CACHE_SIZE = 64  # as many models as _shared_model keeps
_INDICES: collections.OrderedDict[int, tuple[mujoco.MjModel, ModelIndex]] = collections.OrderedDict()
_INDICES_LOCK = threading.Lock()


def _index(model: mujoco.MjModel) -> ModelIndex:
    """``model``'s :class:`ModelIndex`, made once per model (its addresses never change; looking them up
    cost ~0.1 ms a landing) and kept for the latest :data:`_INDEX_CACHE_SIZE` models. The cache holds
    each model beside its index (so an ``id`` in it is never a new model's) and forgets the oldest:
    the index refers to its model, so a weak-keyed cache would keep every model alive (~5 MB a
    landing of a new condition)."""
    key = id(model)
    with _INDICES_LOCK:
        entry = _INDICES.get(key)
        if entry is None:
            entry = _INDICES[key] = (model, ModelIndex(model))
            if len(_INDICES) > _INDEX_CACHE_SIZE:
                _INDICES.popitem(last=False)
        else:
            _INDICES.move_to_end(key)
    return entry[1]


@functools.lru_cache(maxsize=64)
def _table1_qpos(robot: RobotParams) -> np.ndarray:
    """The legs' MuJoCo joint coordinates of 000 Table 1 for ``robot`` (read-only; made once per robot)."""
    qpos = paper_to_mujoco_angles(table1_joint_angles(robot))
    qpos.setflags(write=False)
    return qpos


class _ThreadData(threading.local):
    """The MjData of this thread's latest landing and its model: the next landing on the same model
    reuses it (:func:`initial_state` resets it with ``mj_resetData``, to the state a new one starts in);
    making one costs ~0.5 ms."""

    model: mujoco.MjModel | None = None
    data: mujoco.MjData | None = None


_thread_data = _ThreadData()


def _landing_data(model: mujoco.MjModel) -> mujoco.MjData:
    if _thread_data.model is not model:
        _thread_data.model, _thread_data.data = model, mujoco.MjData(model)
    return _thread_data.data


@functools.lru_cache(maxsize=8)
def _base_model(robot: RobotParams, rocks: bytes = b"") -> mujoco.MjModel:
    """The compiled scene of ``robot`` with ``rocks`` (a (n, 4) float array's bytes) in it."""
    rock_array = np.frombuffer(rocks, dtype=float).reshape(-1, 4)
    return load_model(robot=None if robot == RobotParams() else robot, rocks=rock_array)


def landing_model(
    conditions: DescentConditions | None = None,
    robot: RobotParams | None = None,
    options: SimulationOptions | None = None,
) -> mujoco.MjModel:
    """The MuJoCo model a landing of ``conditions`` runs on (payload, gravity, ground, terrain and the
    control-rate timestep applied); a fresh copy each call, the caller's to change. Replaying
    ``LandingResult.qpos`` on it (``mj_kinematics``) shows the landing, e.g. for rendering. Its IMU
    accelerometer is the landing loop's to fill
    (:func:`fllwr_gym.fllwr.simulation.accelerometer.make_accelerometer_lazy`): ``mj_step`` leaves it alone;
    ``fllwr_gym.fllwr.simulation.accelerometer.accelerometer_into(model, data)`` after ``mj_forward`` gives
    MuJoCo's reading."""
    conditions = conditions or DescentConditions()
    robot = robot or _DEFAULT_ROBOT
    options = options or _DEFAULT_OPTIONS
    return copy.deepcopy(_shared_model(robot, _model_key(conditions), options.control_rate))


def _model_key(conditions: DescentConditions, faults: bool = True) -> tuple:
    """The fields of the conditions that shape the model (the others set the initial state); ``faults``
    False: those of the perfect robot (the controller's design data)."""
    c = conditions
    return (
        c.gravity,
        c.payload,
        c.ground,
        Terrain.fields_of(c),
        (c.faults if faults else PERFECT).model_part,
    )


@functools.lru_cache(maxsize=64)
def _shared_model(robot: RobotParams, key: tuple, control_rate: float) -> mujoco.MjModel:
    """One prepared model per (robot, model-shaping conditions, rate), shared read-only by every landing
    on it: a sweep lands one condition thousands of times, and the copy and setters cost ~5 ms a landing.
    Nothing in :func:`simulate_landing` writes to a model (each landing has its own ``MjData``)."""
    gravity, payload, ground, terrain_fields, faults = key
    terrain = Terrain.build(*terrain_fields)
    model = copy.deepcopy(_base_model(robot, terrain.rocks.tobytes()))
    model.opt.timestep = 1.0 / control_rate
    set_gravity(model, gravity)
    set_payload(model, payload)
    set_ground(model, ground)
    set_terrain(model, terrain)
    _set_model_faults(model, robot, faults)
    make_accelerometer_lazy(model)
    return model


def _set_model_faults(model: mujoco.MjModel, robot: RobotParams, model_part: tuple) -> None:
    """The faults of :attr:`Faults.model_part` written into ``model`` (nothing for the perfect robot)."""
    locked, com_offset = model_part
    if any(com_offset):
        set_payload_com(model, com_offset)
    if any(any(row) for row in locked):
        lock_idus(model, np.array(locked), table1_joint_angles(robot))


def nominal_body(model: mujoco.MjModel, data: mujoco.MjData, conditions: DescentConditions) -> NominalBody:
    """Design data the controller is given: total mass, roll/pitch inertia about the CoM, CoM offset."""
    return _nominal_body(model, data, conditions, forward=True)


def _nominal_body(
    model: mujoco.MjModel, data: mujoco.MjData, conditions: DescentConditions, forward: bool
) -> NominalBody:
    """:func:`nominal_body`; ``forward=False`` where ``data`` is already forward (:func:`initial_state`
    ended with ``mj_forward`` and nothing moved since)."""
    base = _index(model).base_body
    if forward:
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


def _design_body(design: mujoco.MjModel, data: mujoco.MjData, conditions: DescentConditions) -> NominalBody:
    """:func:`nominal_body` of the perfect robot's model ``design`` in the state of ``data`` (a landing on
    a faulty model of the same layout): the controller's design data ignore the faults."""
    design_data = mujoco.MjData(design)
    design_data.qpos[:], design_data.qvel[:] = data.qpos, data.qvel
    return nominal_body(design, design_data, conditions)


def initial_state(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    robot: RobotParams,
    conditions: DescentConditions,
    options: SimulationOptions,
) -> float:
    """Put the robot at the start of the landing; returns the time to the first contact [s].

    Touchdown start: the lowest foot :data:`START_GAP` above its ground (less for touchdowns too slow to
    fall that far), moving so that it meets the ground at ``conditions.vertical_velocity``. Release
    start: at rest vertically at ``release_height``, placed upstream of the origin by its horizontal
    velocity times the fall time, so that it touches down over the terrain as laid out (steps under the
    feet, rocks around the origin) whatever its drift."""
    index = _index(model)
    mujoco.mj_resetData(model, data)
    data.qpos[index.leg_qpos] = _table1_qpos(robot)
    quat = np.empty(4)
    mujoco.mju_euler2Quat(quat, np.array([conditions.roll, conditions.pitch, 0.0]), "XYZ")
    data.qpos[3:7] = quat
    data.qpos[2] = 0.0
    mujoco.mj_kinematics(model, data)
    feet = data.site_xpos[index.tiptoe_sites]
    gap_at_zero = float(Terrain.from_conditions(conditions).vertical_gap(feet, robot.foot_radius)[0].min())
    g = conditions.gravity
    horizontal = np.array([conditions.horizontal_velocity, conditions.lateral_velocity])
    if options.start == "release":
        fall = conditions.release_height + gap_at_zero
        if fall <= 0.0:
            raise ValueError(
                f"DescentConditions.release_height = {conditions.release_height!r} m starts a foot "
                f"{-fall:.4f} m inside the ground; it must exceed {-gap_at_zero:.4f} m on this terrain"
            )
        time_to_contact = math.sqrt(2.0 * fall / g)
        if time_to_contact > MAX_FALL_TIME:
            least = 2.0 * fall / MAX_FALL_TIME**2
            raise ValueError(
                f"DescentConditions.gravity = {g!r} m/s² and release_height = "
                f"{conditions.release_height!r} m fall {time_to_contact:.1f} s to the first contact, "
                f"longer than MAX_FALL_TIME = {MAX_FALL_TIME:g} s; raise gravity to >= {least:.3g} m/s² "
                f"or lower release_height"
            )
        data.qpos[:2] = -horizontal * time_to_contact
        data.qpos[2] = conditions.release_height
        vz = 0.0
    else:
        v = abs(conditions.vertical_velocity)
        gap = min(START_GAP, 0.25 * v * v / g)  # the fall to contact adds at most half of v²
        data.qpos[2] = gap - gap_at_zero
        vz = -math.sqrt(v * v - 2.0 * g * gap)
        time_to_contact = (v - abs(vz)) / g
    data.qvel[:3] = (horizontal[0], horizontal[1], vz)
    mujoco.mj_forward(model, data)
    return time_to_contact


class Scenario(Protocol):
    """A landing on a model other than the flight scene: the robot's bodies, joints, actuators and sensors
    first and unchanged (so the controller's indices hold), anything else after them."""

    model: mujoco.MjModel
    """The compiled model, with the conditions' payload, gravity and ground already applied."""
    nominal_body: NominalBody | None
    """The design data the controller is given (mass, inertia, CoM) for this scenario; ``None``: those of
    ``model`` itself, as for the flight scene (:func:`nominal_body`)."""

    def place(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Set the scenario's own joints after the robot's initial state is placed."""
        ...


def simulate_landing(
    conditions: DescentConditions | None = None,
    params: ComplianceParams | None = None,
    robot: RobotParams | None = None,
    options: SimulationOptions | None = None,
    *,
    scenario: Scenario | None = None,
    **option_overrides: object,
) -> LandingResult:
    """Simulate one landing. ``params=None`` is the documented baseline set; options may be given as an
    object or as keywords (``start="release"``, ``solver="pinv"`` ...). Never raises for a landing that
    goes wrong: divergence, tip-over and violations end as ``metrics["success"] = False`` with a reason.
    ``scenario`` lands on a model other than the flight scene (:class:`Scenario`, e.g. the test rig of
    :mod:`fllwr_gym.fllwr.simulation.rig`). :func:`prepare_landing`, advanced to its end, finished."""
    landing = prepare_landing(conditions, params, robot, options, scenario=scenario, **option_overrides)
    landing.advance(landing.max_steps + 1)
    return landing.finish()


def prepare_landing(
    conditions: DescentConditions | None = None,
    params: ComplianceParams | None = None,
    robot: RobotParams | None = None,
    options: SimulationOptions | None = None,
    *,
    scenario: Scenario | None = None,
    own_data: bool = False,
    **option_overrides: object,
) -> PreparedLanding:
    """The landing :func:`simulate_landing` runs (arguments as its), at its start: model, initial state,
    the controller's and the loop's configurations and states, the energy bound, the loop
    (:class:`PreparedLanding`). ``own_data``: in an ``MjData`` of its own (a landing advanced in pieces,
    between which others run on this thread), else in the thread's, which the next landing on the same
    model resets."""
    conditions = conditions or DescentConditions()
    params = params or BASELINE_PARAMS
    robot = robot or _DEFAULT_ROBOT
    for name, value, kind in (
        ("conditions", conditions, DescentConditions),
        ("params", params, ComplianceParams),
        ("robot", robot, RobotParams),
    ):
        if not isinstance(value, kind):
            raise ValueError(f"{name} must be a {kind.__name__}, got {type(value).__name__}")
    options = options or _DEFAULT_OPTIONS
    if option_overrides or not isinstance(options, SimulationOptions):
        options = dataclasses.replace(options, **option_overrides)

    faults = conditions.faults
    if scenario is None:
        model = _shared_model(robot, _model_key(conditions), options.control_rate)
        design = _shared_model(robot, _model_key(conditions, faults=False), options.control_rate)
    else:
        model = design = scenario.model
        if faults.model_part != PERFECT.model_part:
            model = copy.deepcopy(design)
            _set_model_faults(model, robot, faults.model_part)
    data = mujoco.MjData(model) if own_data else _landing_data(model)
    time_to_contact = initial_state(model, data, robot, conditions, options)
    if scenario is not None:
        scenario.place(model, data)
    index = _index(model)
    body = scenario.nominal_body if scenario is not None else None
    if body is None:
        body = (
            _nominal_body(model, data, conditions, forward=scenario is not None)
            if design is model
            else _design_body(design, data, conditions)
        )
    if faults.velocity_error != 0.0:
        velocity = body.initial_vertical_velocity + faults.velocity_error
        body = dataclasses.replace(body, initial_vertical_velocity=velocity)
    config = controller_config(model, robot, params, body, options)
    if not faults.perfect:
        set_faults(config, faults)
    state = make_state(config)
    fall = time_to_contact + FALL_MARGIN
    max_steps = math.ceil((fall + options.duration_after_touchdown) * options.control_rate)
    if max_steps > MAX_SIMULATED_STEPS:
        raise ValueError(
            f"the landing would take {max_steps:,} steps ({time_to_contact:.2f} s fall to contact from "
            f"DescentConditions.release_height / gravity + SimulationOptions.duration_after_touchdown = "
            f"{options.duration_after_touchdown:g} s, at control_rate = {options.control_rate:g} Hz), more "
            f"than MAX_SIMULATED_STEPS = {MAX_SIMULATED_STEPS:,} (the time and memory one landing may take)"
        )
    vertical = abs(float(data.qvel[2])) + conditions.gravity * time_to_contact
    contact_speed = math.hypot(vertical, float(data.qvel[0]), float(data.qvel[1]))
    loop_configuration = _loop_config(model, index, conditions, options, max_steps, contact_speed)
    fill_decided_config(
        loop_configuration[0],
        when_decided=options.stop_when_decided,
        when_failed=options.stop_when_failed,
        schedule=_schedule_end(params, options),
        control_rate=options.control_rate,
        torque_limit=robot.torque_limit,
        nozzle_clearance=NOZZLE_CLEARANCE,
        bounce_limit=BOUNCE_LIMIT,
        settle_speed=SETTLE_SPEED,
        settle_hold=SETTLE_HOLD,
        leg_dofs=index.leg_dof,
    )
    loop_state = record_array(np.zeros(1, LOOP_STATE_DTYPE))
    loop_state[0]["first_contact"] = math.nan
    start_decided_state(loop_state[0])
    records = np.empty((max_steps, record_width(model.nq)))
    energy_bound = EnergyBound(mechanical_energy(model, data), robot)
    return PreparedLanding(
        model,
        data,
        conditions,
        params,
        robot,
        options,
        config,
        state,
        loop_configuration,
        loop_state,
        records,
        energy_bound,
    )


class PreparedLanding:
    """A landing of :func:`prepare_landing`: :meth:`advance` runs its next control ticks (the compiled
    loop, :class:`~fllwr_gym.fllwr.simulation.loop.LoopRun`), pausing with every state kept, and
    :meth:`finish` makes its :class:`LandingResult`; advanced in pieces of any size it is the landing of
    :func:`simulate_landing`, bit for bit. Between pieces the controller's configuration
    (:attr:`config`) may be changed, e.g. its ``compliance_scale``."""

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        conditions: DescentConditions,
        params: ComplianceParams,
        robot: RobotParams,
        options: SimulationOptions,
        config: np.ndarray,
        state: np.ndarray,
        loop_config: np.ndarray,
        loop_state: np.ndarray,
        records: np.ndarray,
        energy_bound: EnergyBound,
    ) -> None:
        self.model, self.data = model, data
        self.conditions, self.params, self.robot, self.options = conditions, params, robot, options
        self.config, self.state, self.loop_config, self.loop_state = config, state, loop_config, loop_state
        self.records, self.energy_bound = records, energy_bound
        self.max_steps = int(loop_config[0]["last_step"])
        """The landing's window in control ticks: its calls go 0 .. ``max_steps``, the last only records."""
        self.loop = LoopRun(
            model,
            data,
            self.max_steps,
            (config, state, loop_config, loop_state, records),
            mechanical_energy,
            energy_bound.exceeded,
            ENERGY_CHECK_TICKS,
        )
        self.result: LandingResult | None = None
        """:meth:`finish`'s result, once made."""

    @property
    def ended(self) -> bool:
        """Whether the loop has stopped."""
        return self.loop.ended

    @property
    def ticks(self) -> int:
        """The control ticks run so far."""
        return self.loop.next_call

    @property
    def window_ended(self) -> bool:
        """Whether the landing stopped at the end of its window (``duration_after_touchdown`` after the
        first contact, or its last call), not settled, failed or decided sooner."""
        if self.loop.stop != DONE:
            return False
        first_contact = float(self.loop_state[0]["first_contact"])
        after = self.data.time - first_contact  # the loop's own comparison (landing_over), at its last call
        return (
            self.loop.last_call == self.max_steps or after > self.loop_config[0]["duration_after_touchdown"]
        )

    def advance(self, ticks: int) -> int:
        """Run the next ``ticks`` control ticks (fewer where the landing stops); returns
        :data:`~fllwr_gym.fllwr.simulation.stopping.GO_ON` when paused, else the index of the stop
        reason in :data:`~fllwr_gym.fllwr.simulation.stopping.STOP_REASONS`."""
        if self.loop.ended:
            return self.loop.stop
        with captured_mujoco_warnings(), profiler_timer_off():
            return self.loop.advance(ticks)

    def finish(self) -> LandingResult:
        """The landing's :class:`LandingResult` (its metrics those of the ticks run: call it once the
        loop has stopped, :attr:`ended`); made once, later calls return it."""
        if self.result is not None:
            return self.result
        if not self.loop.ended:
            raise ValueError(
                f"the landing has run {self.loop.next_call} of its {self.max_steps + 1} calls and not "
                f"stopped; advance it to its stop before finish()"
            )
        model, data, conditions, params, robot = (
            self.model,
            self.data,
            self.conditions,
            self.params,
            self.robot,
        )
        loop_state, state, records, energy_bound = (
            self.loop_state,
            self.state,
            self.records,
            self.energy_bound,
        )
        max_steps = self.max_steps
        k, stop, energy_at_touchdown = self.loop.last_call, self.loop.stop, self.loop.energy_at_touchdown
        failure = STOP_REASONS[stop] if STOP_REASONS[stop] not in ("done", "decided") else ""
        divergence = DIVERGENCE_CHECKS[int(loop_state[0]["divergence"])]
        energy_end = math.nan
        if (
            failure != "diverged"
        ):  # the final state's own energy (mj_step left the kinematics one step behind)
            mujoco.mj_forward(model, data)
            energy_end = mechanical_energy(model, data)
        if energy_bound.exceeded(energy_end, data.time):  # the final state too, between two checks
            failure, divergence, energy_end = "diverged", "energy", math.nan
        recorded = max(k - 1 if failure == "diverged" and divergence != "energy" else min(k, max_steps), 0)
        if recorded < max_steps:  # the rows an early stop left unused go back (the result's series are views)
            records.resize((recorded, records.shape[1]), refcheck=False)  # nothing else refers to them
        result = result_from_records(records, conditions, params)
        final = state[0]
        result.touchdown_detected = final["touchdown_time"].copy()
        result.metrics = landing_metrics(
            result,
            robot=robot,
            first_contact=float(loop_state[0]["first_contact"]),
            failure=failure,
            energy_dissipated=energy_at_touchdown - energy_end,
            full_support_time=float(final["full_support_time"]),
        )
        result.metrics["divergence"] = divergence
        result.metrics["stop_reason"] = "diverged" if failure == "diverged" else STOP_REASONS[stop]
        result.metrics.update(warning_metrics(data))
        self.result = result
        return result


def controller_config(
    model: mujoco.MjModel,
    robot: RobotParams,
    params: ComplianceParams,
    body: NominalBody,
    options: SimulationOptions,
) -> np.ndarray:
    """The compiled controller's configuration for a landing on ``model`` (see
    :mod:`fllwr_gym.fllwr.controller.landing_controller`)."""
    index = _index(model)
    addresses = {
        "angle": index.joint_angle_sensors.start,
        "speed": index.joint_speed_sensors.start,
        "quat": index.imu_quat_sensor.start,
        "gyro": index.imu_gyro_sensor.start,
        "accel": index.imu_accel_sensor.start,
    }
    return make_config(
        robot,
        params,
        body,
        model.opt.timestep,
        options.solver,
        addresses,
        options.imu_period,
        options.touchdown_detector,
    )


def _schedule_end(params: ComplianceParams, options: SimulationOptions) -> float:
    """Time after full support by when the controller's plan is over [s]: the compression plan ended,
    transitions 2 and 3 done (transition 3 starts at the first tick past its start: one tick more)."""
    transition3 = params.transition3_start + 1.0 / options.control_rate + params.transition3_duration
    return max(params.compression_duration, params.transition2_duration, transition3)


def _loop_config(
    model: mujoco.MjModel,
    index: ModelIndex,
    conditions: DescentConditions,
    options: SimulationOptions,
    max_steps: int,
    contact_speed: float,
) -> np.ndarray:
    config = record_array(np.zeros(1, LOOP_CONFIG_DTYPE))
    c = config[0]
    c["last_step"] = max_steps
    c["duration_after_touchdown"] = options.duration_after_touchdown
    c["early_stop"] = options.early_stop
    c["settle_ticks"] = round(SETTLE_TIME * options.control_rate)
    c["min_settle_time"] = MIN_SETTLE_TIME
    c["tip_over_angle"] = TIP_OVER_ANGLE
    c["calm_speed"], c["calm_angle"], c["calm_rate"] = CALM_SPEED, CALM_ANGLE, CALM_RATE
    c["torque_sensor"] = index.joint_torque_sensors.start
    c["foot_contact_sensor"] = index.foot_contact_sensors.start
    c["body_contact_sensor"] = index.body_contact_sensor
    c["tiptoe_sites"] = index.tiptoe_sites
    c["actuators"] = index.actuators
    c["reset_warnings"] = [
        int(mujoco.mjtWarning.mjWARN_BADQPOS),
        int(mujoco.mjtWarning.mjWARN_BADQVEL),
        int(mujoco.mjtWarning.mjWARN_BADQACC),
    ]
    c["max_body_speed_squared"] = MAX_BODY_SPEED**2
    mass, g, stiffness = float(model.body_subtreemass[0]), conditions.gravity, conditions.ground_stiffness
    depth = foot_penetration_bound(mass, g, stiffness, contact_speed)
    ground_law = stiffness * depth + conditions.ground_damping * MAX_BODY_SPEED
    c["max_foot_force"] = DIVERGENCE_FORCE_FACTOR * (ground_law + mass * g)
    c["max_body_penetration"] = MAX_BODY_PENETRATION
    c["max_foot_penetration"] = depth
    Terrain.from_conditions(conditions).fill(c)
    return config
