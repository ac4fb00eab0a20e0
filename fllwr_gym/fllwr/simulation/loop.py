"""The loop of :func:`fllwr_gym.simulate_landing`: the compiled tick and ``mj_step`` in turn.

Call ``k`` of :func:`loop_tick` first looks at the physics step ``k − 1`` just taken (divergence, the
records, first contact, stop and failure checks, all from MuJoCo's ground truth), then runs control tick
``k`` (:func:`fllwr_gym.fllwr.controller.landing_controller.controller_tick`) and writes the IDU torques into
``ctrl``. :func:`run_loop` calls it and ``mj_step`` in turn (and checks the energy bound now and then), so a
tick costs little more than the physics.

The whole landing runs in compiled code (:func:`landing_loop`): numba calls MuJoCo's C ``mj_step``
directly, on the model's and data's own pointers, between the ticks, so a tick pays no Python. It runs
inside MuJoCo's ``mjb_apply`` (a batch of one, on the caller's thread), which catches a MuJoCo error
(``mju_error``, e.g. an arena overflow) and hands back its message: :func:`run_loop` raises it as
``mujoco.FatalError``, as the Python bindings' ``mj_step`` does. MuJoCo's warnings go to the process's
warning handler as from the bindings (:class:`captured_mujoco_warnings`). Under ``NUMBA_DISABLE_JIT=1``,
or with an ``energy`` or ``energy_exceeded`` other than the landing's, :func:`run_loop` alternates
:func:`loop_tick` and ``mujoco.mj_step`` in Python instead: the same calls on the same data.

The record is one float row per tick; :data:`RECORD_LAYOUT` names its columns.
"""

from __future__ import annotations

import ctypes
import functools
import math
import sys
import threading
from collections.abc import Callable
from pathlib import Path

import mujoco
import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import sigutils
from numba.core.ccallback import CFunc
from numba.extending import intrinsic, overload
from numba.np.arrayobj import populate_array

from fllwr_gym.c_entries import array_at, call_c, entry_address, is_cached, record_address, record_at
from fllwr_gym.fllwr.controller.landing_controller import (
    CONFIG_DTYPE,
    CONFIG_TYPE,
    STATE_DTYPE,
    STATE_TYPE,
    controller_tick,
    prepare_fault_entries,
)
from fllwr_gym.fllwr.controller.phases import BodyPhase
from fllwr_gym.fllwr.hardware.sensors import roll_pitch
from fllwr_gym.fllwr.model import FOOT_CONTACTS_SENSED
from fllwr_gym.fllwr.simulation import compile_helper
from fllwr_gym.fllwr.simulation.stopping import (
    DECIDED_CONFIG_FIELDS,
    DECIDED_STATE_FIELDS,
    DECIDED_STOPS,
    EnergyBound,
    decided_stop,
    energy_past_bound,
)
from fllwr_gym.kernels import jit, jit_inline

__all__ = [
    "ACCELEROMETER",
    "COMPILED_LOOP",
    "DIVERGENCE_CHECKS",
    "FIRST_CONTACT",
    "GO_ON",
    "LOOP_CONFIG_DTYPE",
    "LOOP_STATE_DTYPE",
    "RECORD_LAYOUT",
    "STOP_REASONS",
    "accelerometer_into",
    "call_mujoco",
    "captured_mujoco_warnings",
    "landing_loop",
    "lazy_accelerometer",
    "loop_tick",
    "make_accelerometer_eager",
    "make_accelerometer_lazy",
    "mechanical_energy",
    "mujoco_function",
    "profiler_timer_off",
    "record_width",
    "run_loop",
    "warning_metrics",
]

_FULL = int(BodyPhase.FULL_SUPPORT)

STOP_REASONS = (
    "",
    "done",
    "diverged",
    "nonfinite_command",
    "body_hit_ground",
    "tipped_over",
    "unreachable_reference",
    *DECIDED_STOPS,
)
"""Why a loop stops, by the code :func:`loop_tick` returns (:data:`GO_ON`: it does not); the last ones
only with ``stop_when_decided`` / ``stop_when_failed``
(:func:`fllwr_gym.fllwr.simulation.stopping.decided_stop`)."""
GO_ON = STOP_REASONS.index("")
""":func:`loop_tick`'s code for a tick after which the loop goes on."""
FIRST_CONTACT = -1
""":func:`loop_tick`'s code for a tick after which the loop goes on and whose physics step brought the
first contact (a tick that also stops returns its stop reason; ``LOOP_STATE_DTYPE["first_contact"]``
holds the time either way)."""
_DECIDED_BASE = STOP_REASONS.index(DECIDED_STOPS[0]) - 1  # + decided_stop's code (1, 2, ...)
_DONE, _DIVERGED, _NONFINITE, _BODY_HIT, _TIPPED, _UNREACHABLE = range(1, _DECIDED_BASE + 1)

DIVERGENCE_CHECKS = (
    "",
    "mujoco_reset",
    "nonfinite_state",
    "body_speed",
    "foot_force",
    "penetration",
    "energy",
)
"""Which bound a ``diverged`` landing broke, by ``LOOP_STATE_DTYPE["divergence"]``: MuJoCo reset its
state (a bad qpos/qvel/qacc), a non-finite state, the body speed, a foot force or the penetration bound
of the loop config; ``energy`` is checked by :func:`run_loop` every ``energy_check_ticks`` ticks and by
:func:`fllwr_gym.simulate_landing` on the final state."""
_RESET, _NONFINITE_STATE, _SPEED, _FORCE, _PENETRATION, _ENERGY = range(1, 7)

# Column layout of a record row: (name, first column, shape) of each series; qpos fills the rest.
_SHAPES = (
    ("t", ()),
    ("body_pos", (3,)),
    ("body_vel", (3,)),
    ("rpy", (3,)),
    ("joint_torque", (4, 3)),
    ("command_torque", (4, 3)),
    ("joint_speed", (4, 3)),
    ("foot_force", (4,)),
    ("foot_pos", (4, 3)),
    ("leg_phase", (4,)),
    ("body_phase", ()),
    ("stiffness", (4,)),
    ("damping", (4,)),
    ("height_reference", ()),
)
_starts = np.cumsum([0] + [int(np.prod(shape)) for _, shape in _SHAPES])
RECORD_LAYOUT = {name: (int(start), shape) for (name, shape), start in zip(_SHAPES, _starts, strict=False)}
"""Series name → (first column, shape) in a record row; ``qpos`` starts at column :data:`_QPOS`."""
_T, _BODY_POS, _BODY_VEL, _RPY, _JOINT_TORQUE, _COMMAND, _JOINT_SPEED, _FOOT_FORCE, _FOOT_POS = (
    int(s) for s in _starts[:9]
)
_LEG_PHASE, _BODY_PHASE, _STIFFNESS, _DAMPING, _HEIGHT_REFERENCE, _QPOS = (int(s) for s in _starts[9:15])


def record_width(nq: int) -> int:
    return _QPOS + nq


LOOP_CONFIG_DTYPE = np.dtype(
    [
        ("last_step", np.int64),  # calls go 0..last_step; the last only records
        ("duration_after_touchdown", np.float64),
        ("early_stop", np.bool_),
        ("settle_ticks", np.int64),
        ("min_settle_time", np.float64),
        ("tip_over_angle", np.float64),
        ("calm_speed", np.float64),
        ("calm_angle", np.float64),
        ("calm_rate", np.float64),
        ("torque_sensor", np.int64),
        ("foot_contact_sensor", np.int64),
        ("body_contact_sensor", np.int64),
        ("tiptoe_sites", np.int64, (4,)),
        ("actuators", np.int64, (4, 3)),
        ("reset_warnings", np.int64, (3,)),  # MuJoCo's BADQPOS, BADQVEL, BADQACC: it reset the state
        (
            "max_body_speed_squared",
            np.float64,
        ),  # divergence bounds (fllwr_gym.fllwr.simulation.simulate): [m²/s²]
        ("max_foot_force", np.float64),  # [N]
        ("max_body_penetration", np.float64),  # [m] of the body origin below the ground plane
        ("max_foot_penetration", np.float64),  # [m] of a tiptoe below the ground plane
        ("ground_normal", np.float64, (3,)),  # the ground plane's unit normal (the plane holds the origin)
        *DECIDED_CONFIG_FIELDS,
        ("decided_entry", np.int64),  # the address of _decided_entry compiled (run_loop sets it)
    ],
    align=True,
)
LOOP_STATE_DTYPE = np.dtype(
    [
        ("first_contact", np.float64),
        ("settled_ticks", np.int64),
        ("divergence", np.int64),
        *DECIDED_STATE_FIELDS,
    ],
    align=True,
)


@jit
def _all_finite(values: np.ndarray) -> bool:
    for v in values:
        if not math.isfinite(v):
            return False
    return True


def _decided(lc, ls, s, time, qpos, qvel, roll, pitch, row) -> int:
    """:func:`fllwr_gym.fllwr.simulation.stopping.decided_stop` of the tick recorded in ``row`` (compiled:
    through its C function, :func:`_decided_entry`, compiled on the first landing that stops when decided or
    failed,
    so that a landing without these stops does not compile them)."""
    return decided_stop(
        lc, ls, s, time, qpos, qvel, roll, pitch, s.command, row[_JOINT_TORQUE : _JOINT_TORQUE + 12],
        row[_FOOT_FORCE : _FOOT_FORCE + 4], row[_FOOT_POS : _FOOT_POS + 12],
    )  # fmt: skip


@overload(_decided)
def _decided_compiled(lc, ls, s, time, qpos, qvel, roll, pitch, row):
    def decided(lc, ls, s, time, qpos, qvel, roll, pitch, row):
        if lc.decided_entry == 0:  # a loop configuration run_loop has not seen: no stop to call
            return 0
        arguments = (
            record_address(lc), record_address(ls), record_address(s), time, qpos.ctypes.data,
            qpos.shape[0], qvel.ctypes.data, qvel.shape[0], roll, pitch, row.ctypes.data,
        )  # fmt: skip
        return call_c(lc.decided_entry, _I8, arguments)

    return decided


def _decided_entry(lc, ls, s, time, qpos, nq, qvel, nv, roll, pitch, row) -> int:
    """:func:`_decided` as a C function of the records' and arrays' addresses."""
    state = record_at(s, STATE_TYPE)
    recorded = array_at(row, _QPOS + nq)
    return decided_stop(
        record_at(lc, _LOOP_CONFIG_TYPE), record_at(ls, _LOOP_STATE_TYPE), state, time, array_at(qpos, nq),
        array_at(qvel, nv), roll, pitch, state.command, recorded[_JOINT_TORQUE : _JOINT_TORQUE + 12],
        recorded[_FOOT_FORCE : _FOOT_FORCE + 4], recorded[_FOOT_POS : _FOOT_POS + 12],
    )  # fmt: skip


_I8 = numba.int64
_DECIDED_SIGNATURE = types.int64(
    types.int64, types.int64, types.int64, types.float64, types.int64, types.int64, types.int64, types.int64,
    types.float64, types.float64, types.int64,
)  # fmt: skip


def _prepare_entries(arrays: tuple[np.ndarray, ...]) -> None:
    """Put the addresses of the C functions this landing's loop calls (the outcome-decided stops, the
    faults) into its configurations (compiled on their first use, :func:`fllwr_gym.c_entries.entry_address`;
    0 under ``NUMBA_DISABLE_JIT=1``); arrays of other dtypes are left to :func:`run_loop`'s checks."""
    config, loop_config = arrays[0], arrays[2]
    if config.dtype == CONFIG_DTYPE and config.shape == (1,):
        prepare_fault_entries(config)
    if loop_config.dtype == LOOP_CONFIG_DTYPE and loop_config.shape == (1,):
        lc = loop_config[0]
        if (lc["stop_when_decided"] or lc["stop_when_failed"]) and not lc["decided_entry"]:
            address = entry_address(_decided_entry, "the outcome-decided stops", 3, _DECIDED_SIGNATURE)
            lc["decided_entry"] = address


@jit_inline
def loop_tick(
    k: int,
    time: float,
    config: np.ndarray,
    state: np.ndarray,
    loop_config: np.ndarray,
    loop_state: np.ndarray,
    qpos: np.ndarray,
    qvel: np.ndarray,
    sensordata: np.ndarray,
    site_xpos: np.ndarray,
    ctrl: np.ndarray,
    warnings: np.ndarray,
    records: np.ndarray,
) -> int:
    """Returns :data:`GO_ON`, :data:`FIRST_CONTACT` or the index of a stop reason in
    :data:`STOP_REASONS`."""
    c, s, lc, ls = config[0], state[0], loop_config[0], loop_state[0]
    go_on = GO_ON
    if k > 0:
        for w in lc.reset_warnings:
            if warnings[w] > 0:
                ls.divergence = _RESET
                return _DIVERGED
        if not (_all_finite(qpos) and _all_finite(qvel)):
            ls.divergence = _NONFINITE_STATE
            return _DIVERGED
        if qvel[0] * qvel[0] + qvel[1] * qvel[1] + qvel[2] * qvel[2] > lc.max_body_speed_squared:
            ls.divergence = _SPEED
            return _DIVERGED
        n = lc.ground_normal
        if n[0] * qpos[0] + n[1] * qpos[1] + n[2] * qpos[2] < -lc.max_body_penetration:
            ls.divergence = _PENETRATION
            return _DIVERGED
        for leg in range(4):
            site = lc.tiptoe_sites[leg]
            depth = n[0] * site_xpos[site, 0] + n[1] * site_xpos[site, 1] + n[2] * site_xpos[site, 2]
            if depth < -lc.max_foot_penetration:
                ls.divergence = _PENETRATION
                return _DIVERGED
        row = records[k - 1]
        row[_T] = time
        for i in range(3):
            row[_BODY_POS + i] = qpos[i]
            row[_BODY_VEL + i] = qvel[i]
        roll, pitch = roll_pitch(qpos, np.int64(3))  # the free joint's orientation
        row[_RPY], row[_RPY + 1], row[_RPY + 2] = roll, pitch, 0.0
        touching = False
        for leg in range(4):
            force = 0.0
            for n in range(FOOT_CONTACTS_SENSED):
                force += sensordata[lc.foot_contact_sensor + 3 * (FOOT_CONTACTS_SENSED * leg + n)]
            row[_FOOT_FORCE + leg] = force
            if force > lc.max_foot_force:
                ls.divergence = _FORCE
                return _DIVERGED
            touching = touching or force != 0.0
            row[_LEG_PHASE + leg] = s.leg_phase[leg]
            row[_STIFFNESS + leg] = s.stiffness[leg]
            row[_DAMPING + leg] = s.damping[leg]
            for j in range(3):
                row[_JOINT_TORQUE + 3 * leg + j] = sensordata[lc.torque_sensor + 3 * leg + j]
                row[_COMMAND + 3 * leg + j] = s.command[leg, j]
                row[_JOINT_SPEED + 3 * leg + j] = s.joint_speed[leg, j]
                row[_FOOT_POS + 3 * leg + j] = site_xpos[lc.tiptoe_sites[leg], j]
        row[_BODY_PHASE] = s.body_phase
        row[_HEIGHT_REFERENCE] = s.height_reference
        for i in range(qpos.shape[0]):
            row[_QPOS + i] = qpos[i]
        if math.isnan(ls.first_contact) and touching:
            ls.first_contact = time
            go_on = FIRST_CONTACT
        if sensordata[lc.body_contact_sensor] > 0.0:
            return _BODY_HIT
        if max(abs(roll), abs(pitch)) > lc.tip_over_angle:
            return _TIPPED
        if lc.stop_when_decided or lc.stop_when_failed:
            decided = _decided(lc, ls, s, time, qpos, qvel, roll, pitch, row)
            if decided:
                return _DECIDED_BASE + decided
        if not math.isnan(ls.first_contact):
            if time - ls.first_contact > lc.duration_after_touchdown:
                return _DONE
            if lc.early_stop and s.body_phase == _FULL:
                speed = math.sqrt(qvel[0] * qvel[0] + qvel[1] * qvel[1] + qvel[2] * qvel[2])
                rate = max(abs(qvel[3]), abs(qvel[4]), abs(qvel[5]))
                calm = (
                    speed < lc.calm_speed
                    and max(abs(roll), abs(pitch)) < lc.calm_angle
                    and rate < lc.calm_rate
                )
                ls.settled_ticks = ls.settled_ticks + 1 if calm else 0
                if ls.settled_ticks >= lc.settle_ticks and time - ls.first_contact > lc.min_settle_time:
                    return _DONE
    if k == lc.last_step:
        return _DONE
    controller_tick(c, s, time, sensordata)
    if s.unreachable:
        return _UNREACHABLE
    for leg in range(4):
        for j in range(3):
            if not math.isfinite(s.command[leg, j]):
                return _NONFINITE  # MuJoCo would zero a NaN control silently
            ctrl[lc.actuators[leg, j]] = s.delivered[leg, j]
    return go_on


def mechanical_energy(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """Kinetic + gravitational potential + spring energy of the whole model [J]."""
    mujoco.mj_energyPos(model, data)
    mujoco.mj_energyVel(model, data)
    return float(data.energy[0] + data.energy[1])


ACCELEROMETER = "imu_accel"
"""The name of the IMU's accelerometer in the robot's MJCF (``fllwr_gym/fllwr/model/mjcf.py``)."""


def make_accelerometer_lazy(model: mujoco.MjModel) -> bool:
    """Make ``model``'s IMU accelerometer one the landing loop fills itself, on the steps before an IMU
    sample only; returns whether it did. MuJoCo computes an accelerometer in every step's sensor stage,
    and it alone there needs ``mj_rnePostConstraint`` (~6 % of this model's step), while the controller
    reads it every ``imu_period``-th tick. The sensor becomes a position-stage user sensor, so that
    ``mj_step`` skips that call. Before an IMU sample, :func:`landing_loop` steps through ``mj_step``'s
    own sequence (the checks, ``mj_forward``, ``mj_Euler``) with ``mj_rnePostConstraint`` and
    ``mj_objectAcceleration`` of the sensor's site in between: the sensor's own computation on the same
    data, so the same bits (``tests/test_loop.py``). A model this does not fit
    (another integrator, ``mjENBL_FWDINV``, a cutoff, no such sensor) is left as it is."""
    sensor = _accelerometer_sensor(model)
    if (
        sensor < 0
        or model.sensor_type[sensor] != mujoco.mjtSensor.mjSENS_ACCELEROMETER
        or model.sensor_objtype[sensor] != mujoco.mjtObj.mjOBJ_SITE
        or model.sensor_cutoff[sensor] != 0.0
        or not _fits_lazy_accelerometer(model)
    ):
        return False
    model.sensor_type[sensor] = mujoco.mjtSensor.mjSENS_USER
    model.sensor_needstage[sensor] = mujoco.mjtStage.mjSTAGE_POS
    return True


def make_accelerometer_eager(model: mujoco.MjModel) -> None:
    """Undo :func:`make_accelerometer_lazy` on ``model``: its accelerometer MuJoCo's own sensor again,
    computed in every step's sensor stage (as the MJCF defines it). Nothing for a model without a lazy
    accelerometer."""
    sensor = _accelerometer_sensor(model)
    if sensor >= 0 and model.sensor_type[sensor] == mujoco.mjtSensor.mjSENS_USER:
        model.sensor_type[sensor] = mujoco.mjtSensor.mjSENS_ACCELEROMETER
        model.sensor_needstage[sensor] = mujoco.mjtStage.mjSTAGE_ACC


def _accelerometer_sensor(model: mujoco.MjModel) -> int:
    """The id of ``model``'s sensor named :data:`ACCELEROMETER` (-1: none)."""
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, ACCELEROMETER)


def _fits_lazy_accelerometer(model: mujoco.MjModel) -> bool:
    """Whether ``mj_step`` on ``model`` is the sequence :func:`landing_loop` runs for a lazy
    accelerometer (the checks, ``mj_forward``, ``mj_Euler``)."""
    euler = model.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    return euler and not model.opt.enableflags & mujoco.mjtEnableBit.mjENBL_FWDINV


def lazy_accelerometer(model: mujoco.MjModel) -> tuple[int, int] | None:
    """(site id, first sensordata index) of ``model``'s accelerometer made lazy by
    :func:`make_accelerometer_lazy`, or None."""
    sensor = _accelerometer_sensor(model)
    if sensor < 0 or model.sensor_type[sensor] != mujoco.mjtSensor.mjSENS_USER:
        return None
    return int(model.sensor_objid[sensor]), int(model.sensor_adr[sensor])


def accelerometer_into(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """The lazy accelerometer's reading of ``data``'s forward state into its ``sensordata`` (after
    ``mj_forward``; nothing for a model without a lazy accelerometer)."""
    lazy = lazy_accelerometer(model)
    if lazy is not None:
        _accelerometer_at(model, data, *lazy, np.empty(6))


def _accelerometer_at(model, data, site: int, address: int, acceleration: np.ndarray) -> None:
    mujoco.mj_rnePostConstraint(model, data)
    mujoco.mj_objectAcceleration(model, data, mujoco.mjtObj.mjOBJ_SITE, site, acceleration, 1)
    data.sensordata[address : address + 3] = acceleration[3:]


def _step_sampling(model, data, site: int, address: int, acceleration: np.ndarray) -> None:
    """``mj_step`` (Euler) of a model with a lazy accelerometer at ``site`` and ``address``, the
    accelerometer read in it: what :func:`landing_loop` runs before an IMU sample, from Python
    (``mj_step`` itself on the other steps: the same sequence)."""
    mujoco.mj_checkPos(model, data)
    mujoco.mj_checkVel(model, data)
    mujoco.mj_forward(model, data)
    mujoco.mj_checkAcc(model, data)
    _accelerometer_at(model, data, site, address, acceleration)
    mujoco.mj_Euler(model, data)


COMPILED_LOOP = [True]
"""Whether :func:`run_loop` may run the compiled loop (``[False]``: always the Python loop, e.g. for the
benchmark's comparison; both give the same landing, bit for bit)."""


def run_loop(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    max_steps: int,
    arrays: tuple[np.ndarray, ...],
    energy: Callable[[mujoco.MjModel, mujoco.MjData], float],
    energy_exceeded: Callable[[float, float], bool],
    energy_check_ticks: int,
) -> tuple[int, int, float]:
    """Alternate :func:`loop_tick` and ``mj_step`` until a stop; returns the last call's index, the stop
    reason's index in :data:`STOP_REASONS` and the mechanical energy (``energy(model, data)``, e.g.
    :func:`mechanical_energy`) at the first contact: of the state the step that brought it started from
    (``mj_step`` leaves ``data``'s kinematics and mass matrix at that state, so the call sees it whole,
    with its ``qpos`` and ``qvel`` put back for it: MuJoCo's own energy of that state, as
    ``mjENBL_ENERGY`` reports it after the step), so that the contact's first step counts in the energy
    dissipated. ``arrays`` are the controller's config and state,
    the loop's config and state, and the records; every ``energy_check_ticks`` ticks
    ``energy_exceeded(energy, time)`` is asked (a landing past it stops as diverged). With
    :func:`mechanical_energy` and an :class:`~fllwr_gym.fllwr.simulation.stopping.EnergyBound`'s ``exceeded``
    the whole loop runs compiled (:func:`landing_loop`); a MuJoCo error raises ``mujoco.FatalError`` either
    way.
    ``data`` is in the state of its last ``mj_forward``: a lazy accelerometer's first sample is read
    from it (:func:`make_accelerometer_lazy`)."""
    _prepare_entries(arrays)
    lazy = lazy_accelerometer(model)
    if lazy is not None:
        if not _fits_lazy_accelerometer(model):
            raise ValueError(
                f"this model's IMU accelerometer is filled by the loop (make_accelerometer_lazy), which "
                f"steps with the Euler integrator and without mjENBL_FWDINV; got opt.integrator = "
                f"{int(model.opt.integrator)}, opt.enableflags = {int(model.opt.enableflags)}"
            )
        _accelerometer_at(model, data, *lazy, np.empty(6))  # the first tick's IMU sample
    bound = getattr(energy_exceeded, "__self__", None)
    if (
        COMPILED_LOOP[0]
        and not numba.config.DISABLE_JIT
        and energy is mechanical_energy
        and isinstance(bound, EnergyBound)
        and getattr(energy_exceeded, "__func__", None) is EnergyBound.exceeded
    ):
        return _run_compiled(model, data, max_steps, arrays, bound, energy_check_ticks, lazy)
    return _run_python(model, data, max_steps, arrays, energy, energy_exceeded, energy_check_ticks, lazy)


def _run_python(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    max_steps: int,
    arrays: tuple[np.ndarray, ...],
    energy: Callable[[mujoco.MjModel, mujoco.MjData], float],
    energy_exceeded: Callable[[float, float], bool],
    energy_check_ticks: int,
    lazy: tuple[int, int] | None,
) -> tuple[int, int, float]:
    """:func:`run_loop` in Python: one :func:`loop_tick` and one ``mujoco.mj_step`` call per tick
    (``lazy``: the model's :func:`lazy_accelerometer`)."""
    config, state, loop_config, loop_state, records = arrays
    qpos, qvel, sensordata, site_xpos, ctrl = data.qpos, data.qvel, data.sensordata, data.site_xpos, data.ctrl
    warnings = data.warning.number
    tick = getattr(loop_tick, "from_python", loop_tick)  # no Kernel.__call__ a tick
    imu_period = int(config[0]["imu_period"]) if config.dtype == CONFIG_DTYPE else 1
    acceleration = np.empty(6)
    energy_at_touchdown = math.nan
    touched = False
    before_q, before_v = qpos.copy(), qvel.copy()  # the state the step just taken started from
    for k in range(max_steps + 1):
        code = tick(
            k, data.time, config, state, loop_config, loop_state, qpos, qvel, sensordata, site_xpos, ctrl,
            warnings, records,
        )  # fmt: skip
        if code != GO_ON:
            if not touched and not math.isnan(loop_state[0]["first_contact"]):
                touched = True
                now_q, now_v = qpos.copy(), qvel.copy()
                qpos[:], qvel[:] = before_q, before_v  # the first contact's step: energy before it
                energy_at_touchdown = energy(model, data)
                qpos[:], qvel[:] = now_q, now_v
            if code != FIRST_CONTACT:
                return k, code, energy_at_touchdown
        if k % energy_check_ticks == 0 and energy_exceeded(energy(model, data), data.time):
            loop_state[0]["divergence"] = DIVERGENCE_CHECKS.index("energy")
            return k, _DIVERGED, energy_at_touchdown
        if not touched:
            before_q[:], before_v[:] = qpos, qvel
        if lazy is not None and int(state[0]["tick"]) % imu_period == 0:
            _step_sampling(model, data, *lazy, acceleration)
        else:
            mujoco.mj_step(model, data)
    raise AssertionError("loop_tick ends every loop at its last call")  # pragma: no cover


# ---- The compiled loop: MuJoCo's C functions called from numba --------------------------------------


_STEP_FUNCTIONS = (
    "mj_step",
    "mj_energyPos",
    "mj_energyVel",
    "mj_checkPos",
    "mj_checkVel",
    "mj_forward",
    "mj_checkAcc",
    "mj_Euler",
    "mj_rnePostConstraint",
    "mj_objectAcceleration",
)
"""MuJoCo's C functions :func:`landing_loop` calls (by address, fields of :data:`LOOP_CALL_DTYPE`)."""
_C_FUNCTIONS = (*_STEP_FUNCTIONS, "mjb_makeBatch", "mjb_deleteBatch", "mjb_apply")


def _mujoco_library() -> ctypes.CDLL | None:
    """The MuJoCo shared library the bindings run on (the same file, so the same process-wide copy), or
    None where it is not found or lacks a function the compiled loop calls (then the loop runs in
    Python)."""
    directory = Path(mujoco.__file__).parent
    for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll"):
        paths = sorted(directory.glob(pattern))
        if paths:
            try:
                library = ctypes.CDLL(str(paths[-1]))
            except OSError:
                return None
            return library if all(hasattr(library, name) for name in _C_FUNCTIONS) else None
    return None


_MJ = _mujoco_library()
if _MJ is not None:
    _MJ.mjb_makeBatch.restype = ctypes.c_void_p
    _MJ.mjb_makeBatch.argtypes = [
        ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int,
    ]  # fmt: skip
    _MJ.mjb_deleteBatch.argtypes = [ctypes.c_void_p]
    _MJ.mjb_apply.restype = ctypes.c_int
    _MJ.mjb_apply.argtypes = [
        ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int,
    ]  # fmt: skip
    _MJ.mjb_error.restype = ctypes.c_char_p
    _MJ.mjb_error.argtypes = [ctypes.c_void_p, ctypes.c_int]


class _BatchConfig(ctypes.Structure):
    _fields_ = [("nthread", ctypes.c_int), ("persistent", ctypes.c_ubyte)]  # mjBatchConfig


def mujoco_function(name: str) -> int:
    """The address of MuJoCo's C function ``name`` (for :func:`call_mujoco`)."""
    return int(ctypes.cast(getattr(_MJ, name), ctypes.c_void_p).value)


LOOP_CALL_DTYPE = np.dtype(
    [
        *((name, np.int64) for name in _STEP_FUNCTIONS),  # addresses of MuJoCo's C functions
        ("model", np.int64),  # mjModel*, mjData*
        ("data", np.int64),
        ("time", np.int64),  # &d->time, d->energy, d->qpos ... d->warning (mjWarningStat pairs of int)
        ("energy", np.int64),
        ("qpos", np.int64),
        ("qvel", np.int64),
        ("sensordata", np.int64),
        ("site_xpos", np.int64),
        ("ctrl", np.int64),
        ("warning", np.int64),
        ("nq", np.int64),
        ("nv", np.int64),
        ("nsensordata", np.int64),
        ("nsite", np.int64),
        ("nu", np.int64),
        ("nwarning", np.int64),
        ("config", np.int64),  # the records' addresses: controller config and state, loop config, state
        ("state", np.int64),
        ("loop_config", np.int64),
        ("loop_state", np.int64),
        ("records", np.int64),
        ("record_rows", np.int64),
        ("record_width", np.int64),
        ("max_steps", np.int64),
        ("energy_check_ticks", np.int64),
        ("accelerometer_site", np.int64),  # the lazy accelerometer's site (-1: none; make_accelerometer_lazy)
        ("accelerometer_address", np.int64),  # its first sensordata index
        ("acceleration", np.int64),  # 6 float64 for mj_objectAcceleration's result
        ("before", np.int64),  # 2 (nq + nv) float64: the state before the latest step (until the contact)
        ("energy_start", np.float64),  # the EnergyBound
        ("idu_power", np.float64),
        ("energy_slack", np.float64),
        ("last_call", np.int64),  # out: run_loop's result
        ("stop", np.int64),
        ("energy_at_touchdown", np.float64),
    ],
    align=True,
)
"""What :func:`landing_loop` is handed (through ``mjb_apply``'s ``void* arg``): addresses and sizes."""


@intrinsic
def call_mujoco(typingctx, function, model, data):
    """``function(model, data)`` for a C function ``void f(const mjModel*, mjData*)`` at an address."""
    sig = types.void(types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        pointer = ir.IntType(8).as_pointer()
        kind = ir.FunctionType(ir.VoidType(), [pointer, pointer])
        callee = builder.inttoptr(args[0], kind.as_pointer())
        builder.call(callee, [builder.inttoptr(args[1], pointer), builder.inttoptr(args[2], pointer)])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def object_acceleration(typingctx, function, model, data, site, result):
    """MuJoCo's ``mj_objectAcceleration(model, data, mjOBJ_SITE, site, result, 1)`` at address
    ``function``: the site's angular and linear acceleration in its own frame into the 6 float64 at
    ``result``."""
    sig = types.void(types.int64, types.int64, types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):
        pointer, i32 = ir.IntType(8).as_pointer(), ir.IntType(32)
        double = ir.DoubleType().as_pointer()
        kind = ir.FunctionType(ir.VoidType(), [pointer, pointer, i32, i32, double, i32])
        callee = builder.inttoptr(args[0], kind.as_pointer())
        builder.call(
            callee,
            [
                builder.inttoptr(args[1], pointer),
                builder.inttoptr(args[2], pointer),
                ir.Constant(i32, int(mujoco.mjtObj.mjOBJ_SITE)),
                builder.trunc(args[3], i32),
                builder.inttoptr(args[4], double),
                ir.Constant(i32, 1),
            ],
        )
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def _address_of(typingctx, pointer):
    """A ``void*`` as an integer."""
    sig = types.int64(types.voidptr)

    def codegen(context, builder, signature, args):
        return builder.ptrtoint(args[0], ir.IntType(64))

    return sig, codegen


def _view_intrinsic(ndim: int, strided: bool):
    @intrinsic
    def view(typingctx, address, shape, stride, dtype):
        """A C-ordered array (``strided``: 1-D, ``stride`` bytes apart) of ``dtype`` at ``address``."""
        element = dtype.instance_type
        array = types.Array(element, ndim, "A" if strided else "C")
        sig = array(types.int64, types.UniTuple(types.int64, ndim), types.int64, dtype)

        def codegen(context, builder, signature, args):
            result = context.make_array(array)(context, builder)
            data_type = context.get_data_type(element)
            size = context.get_abi_sizeof(data_type)
            intp = context.get_value_type(types.intp)
            shape = [builder.extract_value(args[1], i) for i in range(ndim)]
            if strided:
                strides = [args[2]]
            else:
                strides, step = [], ir.Constant(intp, size)  # C order
                for extent in reversed(shape):
                    strides.insert(0, step)
                    step = builder.mul(step, extent)
            pointer = builder.inttoptr(args[0], data_type.as_pointer())
            size = ir.Constant(intp, size)
            populate_array(result, data=pointer, shape=shape, strides=strides, itemsize=size, meminfo=None)
            return result._getvalue()

        return sig, codegen

    return view


_view1, _view2, _strided = _view_intrinsic(1, False), _view_intrinsic(2, False), _view_intrinsic(1, True)
_F8, _I4 = numba.float64, numba.int32
_LOOP_CONFIG_TYPE = numba.from_dtype(LOOP_CONFIG_DTYPE)
_LOOP_STATE_TYPE = numba.from_dtype(LOOP_STATE_DTYPE)
_CALL_TYPE = numba.from_dtype(LOOP_CALL_DTYPE)


@jit_inline
def _keep_state(before: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> None:
    """``qpos`` and ``qvel`` into the first nq + nv floats of ``before``."""
    nq = qpos.shape[0]
    for i in range(nq):
        before[i] = qpos[i]
    for i in range(qvel.shape[0]):
        before[nq + i] = qvel[i]


@jit_inline
def _swap_state(before: np.ndarray, qpos: np.ndarray, qvel: np.ndarray) -> None:
    """Exchange ``qpos`` and ``qvel`` with the state kept in ``before``."""
    nq = qpos.shape[0]
    for i in range(nq):
        before[i], qpos[i] = qpos[i], before[i]
    for i in range(qvel.shape[0]):
        before[nq + i], qvel[i] = qvel[i], before[nq + i]


def landing_loop(model, data, sim, argument) -> None:
    """:func:`_run_python` compiled, as ``mjb_apply``'s function (``void f(const mjModel*, mjData*, int,
    void*)``; the batch's own model and data are not used): the arrays of the :data:`LOOP_CALL_DTYPE`
    record at ``argument``, then :func:`loop_tick` and MuJoCo's ``mj_step`` in turn, the energy bound
    checked every ``call.energy_check_ticks`` ticks; the result goes to the record's last fields. One
    function (no compiled callee of its own but the tick's) so that the first run compiles less; the
    tick (:func:`loop_tick`, and in it :func:`~fllwr_gym.fllwr.controller.landing_controller.controller_tick`)
    is inlined into it, so that numba does not also optimise, generate and cache the whole controller's
    machine code for each of them (~0.5 s of a first run)."""
    call = _view1(_address_of(argument), (1,), 0, _CALL_TYPE)[0]
    config = _view1(call.config, (1,), 0, CONFIG_TYPE)
    state = _view1(call.state, (1,), 0, STATE_TYPE)
    loop_config = _view1(call.loop_config, (1,), 0, _LOOP_CONFIG_TYPE)
    loop_state = _view1(call.loop_state, (1,), 0, _LOOP_STATE_TYPE)
    qpos = _view1(call.qpos, (call.nq,), 0, _F8)
    qvel = _view1(call.qvel, (call.nv,), 0, _F8)
    sensordata = _view1(call.sensordata, (call.nsensordata,), 0, _F8)
    site_xpos = _view2(call.site_xpos, (call.nsite, 3), 0, _F8)
    ctrl = _view1(call.ctrl, (call.nu,), 0, _F8)
    warnings = _strided(call.warning, (call.nwarning,), 8, _I4)
    records = _view2(call.records, (call.record_rows, call.record_width), 0, _F8)
    time = _view1(call.time, (1,), 0, _F8)
    energy = _view1(call.energy, (2,), 0, _F8)
    acceleration = _view1(call.acceleration, (6,), 0, _F8)
    before = _view1(call.before, (2 * (call.nq + call.nv),), 0, _F8)  # the step's start, and a spare
    energy_at_touchdown = math.nan
    touched = False
    _keep_state(before, qpos, qvel)
    for k in range(call.max_steps + 1):
        code = loop_tick(
            k, time[0], config, state, loop_config, loop_state, qpos, qvel, sensordata, site_xpos, ctrl,
            warnings, records,
        )  # fmt: skip
        if code != GO_ON:
            if not touched and not math.isnan(loop_state[0].first_contact):
                touched = True
                _swap_state(before, qpos, qvel)  # the first contact's step: energy before it
                call_mujoco(call.mj_energyPos, call.model, call.data)  # mechanical_energy
                call_mujoco(call.mj_energyVel, call.model, call.data)
                energy_at_touchdown = energy[0] + energy[1]
                _swap_state(before, qpos, qvel)
            if code != FIRST_CONTACT:
                call.last_call, call.stop, call.energy_at_touchdown = k, code, energy_at_touchdown
                return
        if k % call.energy_check_ticks == 0:
            call_mujoco(call.mj_energyPos, call.model, call.data)
            call_mujoco(call.mj_energyVel, call.model, call.data)
            now = energy[0] + energy[1]
            if energy_past_bound(now, time[0], call.energy_start, call.idu_power, call.energy_slack):
                loop_state[0].divergence = _ENERGY
                call.last_call, call.stop, call.energy_at_touchdown = k, _DIVERGED, energy_at_touchdown
                return
        if not touched:
            _keep_state(before, qpos, qvel)
        if call.accelerometer_site < 0 or state[0].tick % config[0].imu_period != 0:
            call_mujoco(call.mj_step, call.model, call.data)
        else:  # before an IMU sample: mj_step's own sequence (Euler), with the accelerometer in it
            call_mujoco(call.mj_checkPos, call.model, call.data)
            call_mujoco(call.mj_checkVel, call.model, call.data)
            call_mujoco(call.mj_forward, call.model, call.data)
            call_mujoco(call.mj_checkAcc, call.model, call.data)
            call_mujoco(call.mj_rnePostConstraint, call.model, call.data)
            object_acceleration(
                call.mj_objectAcceleration, call.model, call.data, call.accelerometer_site, call.acceleration
            )
            for i in range(3):
                sensordata[call.accelerometer_address + i] = acceleration[3 + i]
            call_mujoco(call.mj_Euler, call.model, call.data)
    call.last_call, call.stop = -1, GO_ON  # unreachable: loop_tick ends every loop at its last call


_ENTRY_SIGNATURE = types.void(types.voidptr, types.voidptr, types.int32, types.voidptr)
_entry_lock = threading.Lock()


def _compiled_entry() -> int:
    """The address of :func:`landing_loop` compiled as a C function (from numba's on-disk cache when
    it is there; otherwise compiled now, announced on stderr, and cached); once per process."""
    if _entries:
        return _entries[0].address
    with _entry_lock:
        if _entries:  # another thread compiled it meanwhile
            return _entries[0].address
        signature = sigutils.normalize_signature(_ENTRY_SIGNATURE)
        function = CFunc(landing_loop, signature, locals={}, options={"nogil": True})
        function.enable_caching()
        helper = None
        if not is_cached(function):
            print(
                "fllwr_gym: compiling the control loop (first run in this environment, ~10 s)...",
                file=sys.stderr,
                flush=True,
            )
            helper = compile_helper.start()  # a second core compiles the tick's late kernels meanwhile
        try:
            function.compile()
        finally:
            compile_helper.stop(helper)
        _entries.append(function)  # keeps its code alive
        return function.address


_entries: list[CFunc] = []


class _Batch:
    """An ``mjBatch`` of one simulation of an empty model, run on the calling thread (one per thread,
    :class:`_Batches`): what ``mjb_apply`` needs to run :func:`landing_loop` with MuJoCo's error
    recovery."""

    def __init__(self) -> None:
        self.model = mujoco.MjModel.from_xml_string("<mujoco/>")
        self.delete = _MJ.mjb_deleteBatch  # kept: at exit the module's globals may be gone first
        config = _BatchConfig(nthread=1, persistent=0)
        error = ctypes.create_string_buffer(1000)
        self.pointer = _MJ.mjb_makeBatch(self.model._address, 1, ctypes.byref(config), error, len(error))
        if not self.pointer:
            raise mujoco.FatalError(error.value.decode(errors="replace"))

    def __del__(self) -> None:
        if getattr(self, "pointer", None):
            self.delete(self.pointer)


def _run_compiled(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    max_steps: int,
    arrays: tuple[np.ndarray, ...],
    bound: EnergyBound,
    energy_check_ticks: int,
    lazy: tuple[int, int] | None,
) -> tuple[int, int, float]:
    """:func:`run_loop` as one compiled call (:func:`landing_loop` run by ``mjb_apply``)."""
    config, state, loop_config, loop_state, records = arrays
    for array, dtype in (
        (config, CONFIG_DTYPE),
        (state, STATE_DTYPE),
        (loop_config, LOOP_CONFIG_DTYPE),
        (loop_state, LOOP_STATE_DTYPE),
    ):
        if array.dtype != dtype or array.shape != (1,) or not array.flags.c_contiguous:
            raise ValueError(f"run_loop takes (1,) arrays of their dtypes, got {array.dtype} {array.shape}")
    if records.dtype != np.float64 or records.ndim != 2 or not records.flags.c_contiguous:
        raise ValueError("run_loop's records must be a C-contiguous 2-D float64 array")
    if records.shape[0] < max_steps or records.shape[1] != record_width(model.nq):
        width = record_width(model.nq)
        raise ValueError(f"run_loop's records are {records.shape}, not {max_steps} rows of {width}")
    entry = _compiled_entry()
    warning = data.warning
    call = np.zeros(1, LOOP_CALL_DTYPE)
    c = call[0]
    for name, address in zip(_STEP_FUNCTIONS, _FUNCTIONS, strict=True):
        c[name] = address
    c["accelerometer_site"], c["accelerometer_address"] = lazy if lazy is not None else (-1, -1)
    acceleration = np.empty(6)
    c["acceleration"] = acceleration.ctypes.data
    before = np.empty(2 * (model.nq + model.nv))
    c["before"] = before.ctypes.data
    c["model"], c["data"] = model._address, data._address
    c["time"] = data.energy.ctypes.data - 8  # mjData: mjtNum time; mjtNum energy[2];
    c["energy"] = data.energy.ctypes.data
    for name in ("qpos", "qvel", "sensordata", "site_xpos", "ctrl"):
        c[name] = getattr(data, name).ctypes.data
    c["warning"] = warning.number.ctypes.data
    c["nq"], c["nv"], c["nsensordata"] = model.nq, model.nv, model.nsensordata
    c["nsite"], c["nu"], c["nwarning"] = model.nsite, model.nu, len(warning.number)
    for name, array in zip(("config", "state", "loop_config", "loop_state", "records"), arrays, strict=True):
        c[name] = array.ctypes.data
    c["record_rows"], c["record_width"] = records.shape
    c["max_steps"], c["energy_check_ticks"] = max_steps, energy_check_ticks
    c["energy_start"], c["idu_power"], c["energy_slack"] = bound.start, bound.idu_power, bound.slack
    batch = _batches.batch
    failed = _MJ.mjb_apply(batch.pointer, None, 0, entry, call.ctypes.data, 0)
    if failed:
        raise mujoco.FatalError(_MJ.mjb_error(batch.pointer, 0).decode(errors="replace"))
    return int(c["last_call"]), int(c["stop"]), float(c["energy_at_touchdown"])


class _Batches(threading.local):
    """This thread's :class:`_Batch`, made at its first compiled landing."""

    @functools.cached_property
    def batch(self) -> _Batch:
        return _Batch()


_batches = _Batches()


def _layout_holds() -> bool:
    """Whether the C layout :func:`_run_compiled` relies on holds: ``time`` just before ``energy`` in
    mjData, the warning counts 8 bytes apart (else the loop runs in Python)."""
    model = mujoco.MjModel.from_xml_string("<mujoco/>")
    data = mujoco.MjData(model)
    data.time = 1.25
    time_first = ctypes.c_double.from_address(data.energy.ctypes.data - 8).value == 1.25
    return time_first and data.warning.number.strides == (8,)


if _MJ is not None and _layout_holds():
    _FUNCTIONS = tuple(mujoco_function(name) for name in _STEP_FUNCTIONS)
else:  # pragma: no cover - MuJoCo builds without the batch API, or another mjData layout
    COMPILED_LOOP[0] = False


_WARNING_NAMES = tuple(
    name.removeprefix("mjWARN_")
    for name, value in sorted(mujoco.mjtWarning.__members__.items(), key=lambda item: int(item[1]))
    if name != "mjNWARNING"
)
_capture = threading.local()
_handler_lock = threading.Lock()
_previous_handler: list = []


def _dispatch_warning(message: str) -> None:
    """MuJoCo's warning handler once a landing has run: inside a landing (on this thread) the warning is
    dropped, since ``data.warning`` counts it and the metrics report it; elsewhere it goes where it went
    before (the previous handler, or stdout as MuJoCo prints it)."""
    if getattr(_capture, "depth", 0):
        return
    previous = _previous_handler[0]
    if previous is not None:
        previous(message)
    else:
        print(f"WARNING: {message}\n", flush=True)


class captured_mujoco_warnings:
    """Keep MuJoCo's warnings (``mju_user_warning``, process-wide) off stdout while this thread runs a
    landing; installs :func:`_dispatch_warning` once, chaining whatever handler was there before."""

    def __enter__(self) -> None:
        with _handler_lock:
            if mujoco.get_mju_user_warning() is not _dispatch_warning:
                _previous_handler[:] = [mujoco.get_mju_user_warning()]
                mujoco.set_mju_user_warning(_dispatch_warning)
        _capture.depth = getattr(_capture, "depth", 0) + 1

    def __exit__(self, *exc: object) -> None:
        _capture.depth -= 1


class profiler_timer_off:
    """MuJoCo's profiler timer off while this thread runs a landing, and back on when the process's last
    landing ends. The Python bindings set MuJoCo's ``mjcb_time`` callback (a C global) to a clock, which
    ``mj_step`` reads twice in each of the 16 sections it times (``data.timer``): 32 clock reads, 0.7-0.8
    µs of this model's 12.3-12.4 µs step (``python -m evaluate.benchmark``). Nothing in the physics
    reads the timer, so a landing is the same bit for bit; only the landing's own ``data.timer``
    durations stay 0. While a landing runs, another thread's ``mj_step`` is not timed either. A timer
    someone set meanwhile (``mjcb_time`` no longer the null this put there) is left as it is."""

    _lock = threading.Lock()
    _depth = 0
    _saved: int | None = None

    def __enter__(self) -> None:
        if _TIMER is None:
            return
        cls = type(self)
        with cls._lock:
            if cls._depth == 0:
                cls._saved, _TIMER.value = _TIMER.value, None
            cls._depth += 1

    def __exit__(self, *exc: object) -> None:
        if _TIMER is None:
            return
        cls = type(self)
        with cls._lock:
            cls._depth -= 1
            if cls._depth == 0:
                if _TIMER.value is None:
                    _TIMER.value = cls._saved
                cls._saved = None


_TIMER = ctypes.c_void_p.in_dll(_MJ, "mjcb_time") if _MJ is not None else None
"""MuJoCo's ``mjcb_time`` (the C global) in the library the bindings run on."""


def warning_metrics(data: mujoco.MjData) -> dict[str, float | str]:
    """MuJoCo's warnings of the landing (``data.warning``): how many were raised and which kinds."""
    counts = data.warning.number
    return {
        "mujoco_warnings": float(counts.sum()),
        "mujoco_warning_names": ",".join(name for name, n in zip(_WARNING_NAMES, counts, strict=True) if n),
    }
