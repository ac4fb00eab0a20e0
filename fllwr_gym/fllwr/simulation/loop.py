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

import contextlib
import math
import sys
import threading
from collections.abc import Callable, Iterator

import mujoco
import numba
import numpy as np
from numba import types
from numba.core import sigutils
from numba.core.ccallback import CFunc
from numba.extending import overload

from fllwr_gym.c_entries import array_at, call_c, entry_address, is_cached, record_address, record_at
from fllwr_gym.fllwr.controller.landing_controller import (
    CONFIG_DTYPE,
    CONFIG_TYPE,
    STATE_DTYPE,
    STATE_TYPE,
    controller_tick,
    prepare_fault_entries,
)
from fllwr_gym.fllwr.hardware.sensors import roll_pitch
from fllwr_gym.fllwr.model.terrain import LOOP_FIELDS as TERRAIN_LOOP_FIELDS
from fllwr_gym.fllwr.simulation import compile_helper, mujoco_c
from fllwr_gym.fllwr.simulation.accelerometer import (
    accelerometer_at,
    fits_lazy_accelerometer,
    lazy_accelerometer,
    step_sampling,
)
from fllwr_gym.fllwr.simulation.mujoco_c import (
    F8,
    I4,
    address_of,
    call_mujoco,
    object_acceleration,
    strided_view,
    view1,
    view2,
)
from fllwr_gym.fllwr.simulation.record import QPOS_COLUMN, decided_inputs, record_tick, record_width
from fllwr_gym.fllwr.simulation.stopping import (
    DECIDED_BASE,
    DECIDED_CONFIG_FIELDS,
    DECIDED_STATE_FIELDS,
    DIVERGED,
    DONE,
    ENERGY,
    FIRST_CONTACT,
    GO_ON,
    NONFINITE_COMMAND,
    UNREACHABLE,
    EnergyBound,
    decided_stop,
    energy_past_bound,
    failed_for_good,
    foot_force_diverged,
    landing_over,
    state_diverged,
)
from fllwr_gym.kernels import jit_inline

__all__ = [
    "LOOP_CALL_DTYPE",
    "LOOP_CONFIG_DTYPE",
    "LOOP_STATE_DTYPE",
    "LoopRun",
    "landing_loop",
    "loop_tick",
    "mechanical_energy",
    "python_loop",
    "run_loop",
]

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
        *TERRAIN_LOOP_FIELDS,  # the ground (Terrain.fill): the plane holds the origin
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


def _decided(lc, ls, s, time, qpos, qvel, roll, pitch, row) -> int:
    """:func:`fllwr_gym.fllwr.simulation.stopping.decided_stop` of the tick recorded in ``row`` (compiled:
    through its C function, :func:`_decided_entry`, compiled on the first landing that stops when decided or
    failed,
    so that a landing without these stops does not compile them)."""
    torque, foot_force, foot_pos = decided_inputs(row)
    return decided_stop(lc, ls, s, time, qpos, qvel, roll, pitch, s.command, torque, foot_force, foot_pos)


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
    torque, foot_force, foot_pos = decided_inputs(array_at(row, QPOS_COLUMN + nq))
    return decided_stop(
        record_at(lc, _LOOP_CONFIG_TYPE), record_at(ls, _LOOP_STATE_TYPE), state, time, array_at(qpos, nq),
        array_at(qvel, nv), roll, pitch, state.command, torque, foot_force, foot_pos,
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
        stop = state_diverged(lc, ls, qpos, qvel, site_xpos, warnings)
        if stop != GO_ON:
            return stop
        row = records[k - 1]
        roll, pitch = roll_pitch(qpos, np.int64(3))  # the free joint's orientation
        touching = record_tick(row, time, qpos, qvel, roll, pitch, s, lc, sensordata, site_xpos)
        stop = foot_force_diverged(lc, ls, decided_inputs(row)[1])
        if stop != GO_ON:
            return stop
        if math.isnan(ls.first_contact) and touching:
            ls.first_contact = time
            go_on = FIRST_CONTACT
        stop = failed_for_good(lc, sensordata, roll, pitch)
        if stop != GO_ON:
            return stop
        if lc.stop_when_decided or lc.stop_when_failed:
            decided = _decided(lc, ls, s, time, qpos, qvel, roll, pitch, row)
            if decided:
                return DECIDED_BASE + decided
        stop = landing_over(lc, ls, s, time, qvel, roll, pitch)
        if stop != GO_ON:
            return stop
    if k == lc.last_step:
        return DONE
    controller_tick(c, s, time, sensordata)
    if s.unreachable:
        return UNREACHABLE
    for leg in range(4):
        for j in range(3):
            if not math.isfinite(s.command[leg, j]):
                return NONFINITE_COMMAND  # MuJoCo would zero a NaN control silently
            ctrl[lc.actuators[leg, j]] = s.delivered[leg, j]
    return go_on


def mechanical_energy(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """Kinetic + gravitational potential + spring energy of the whole model [J]."""
    mujoco.mj_energyPos(model, data)
    mujoco.mj_energyVel(model, data)
    return float(data.energy[0] + data.energy[1])


_python_loop = threading.local()


@contextlib.contextmanager
def python_loop() -> Iterator[None]:
    """Within it, :func:`run_loop` on this thread runs the Python loop whatever its arguments (the
    benchmark's comparison; both loops give the same landing, bit for bit)."""
    depth = getattr(_python_loop, "depth", 0)
    _python_loop.depth = depth + 1
    try:
        yield
    finally:
        _python_loop.depth = depth


class LoopRun:
    """One landing's loop that can pause: :meth:`advance` runs the next calls of :func:`loop_tick` and
    ``mj_step`` and returns, keeping what the loop carries between calls (the next call's index, whether
    the first contact has come, the energy at it, the state before the latest step), so that a landing
    advanced in pieces is the landing of one uninterrupted run, bit for bit. Arguments as
    :func:`run_loop`'s; with :func:`mechanical_energy` and an
    :class:`~fllwr_gym.fllwr.simulation.stopping.EnergyBound`'s ``exceeded`` each :meth:`advance` is one
    compiled call (:func:`landing_loop`), else the Python loop (:func:`_run_python`); which one is
    decided here, once (inside :func:`python_loop`: the Python loop). ``data`` is in the state of its last
    ``mj_forward``: a lazy accelerometer's first sample is read from it here
    (:func:`make_accelerometer_lazy`). The run refers to its arrays and ``data`` by address: keep them
    alive and unmoved while it runs."""

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        max_steps: int,
        arrays: tuple[np.ndarray, ...],
        energy: Callable[[mujoco.MjModel, mujoco.MjData], float],
        energy_exceeded: Callable[[float, float], bool],
        energy_check_ticks: int,
    ) -> None:
        _prepare_entries(arrays)
        lazy = lazy_accelerometer(model)
        if lazy is not None:
            if not fits_lazy_accelerometer(model):
                raise ValueError(
                    f"this model's IMU accelerometer is filled by the loop (make_accelerometer_lazy), which "
                    f"steps with the Euler integrator and without mjENBL_FWDINV; got opt.integrator = "
                    f"{int(model.opt.integrator)}, opt.enableflags = {int(model.opt.enableflags)}"
                )
            accelerometer_at(model, data, *lazy, np.empty(6))  # the first tick's IMU sample
        self.model, self.data, self.max_steps, self.arrays = model, data, max_steps, arrays
        self.energy, self.energy_exceeded, self.energy_check_ticks = (
            energy,
            energy_exceeded,
            energy_check_ticks,
        )
        self.lazy = lazy
        self.next_call = 0
        """The index of the next call of :func:`loop_tick` (``max_steps`` + 1: the loop has ended)."""
        self.last_call = -1
        """The index of the latest call that ran."""
        self.stop = GO_ON
        """:data:`GO_ON` while the loop goes on, then the index of its stop reason in :data:`STOP_REASONS`."""
        self.touched = False
        self.energy_at_touchdown = math.nan
        bound = getattr(energy_exceeded, "__self__", None)
        self.compiled = (
            mujoco_c.AVAILABLE
            and not getattr(_python_loop, "depth", 0)
            and not numba.config.DISABLE_JIT
            and energy is mechanical_energy
            and isinstance(bound, EnergyBound)
            and getattr(energy_exceeded, "__func__", None) is EnergyBound.exceeded
        )
        self.before = np.empty(2 * (model.nq + model.nv))  # the state before the latest step, and a spare
        if self.compiled:
            self._call = _call_record(model, data, max_steps, arrays, bound, energy_check_ticks, lazy, self)
        else:
            self._acceleration = np.empty(6)

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state.pop("_call", None)  # addresses: made again for the unpickled arrays
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        if self.compiled:
            bound = self.energy_exceeded.__self__
            self._call = _call_record(
                self.model, self.data, self.max_steps, self.arrays, bound, self.energy_check_ticks,
                self.lazy, self,
            )  # fmt: skip
            c = self._call[0]
            c["touched"], c["energy_at_touchdown"] = self.touched, self.energy_at_touchdown

    @property
    def ended(self) -> bool:
        """Whether the loop has stopped (:attr:`stop` says why)."""
        return self.stop != GO_ON

    def advance(self, ticks: int) -> int:
        """Run the next ``ticks`` calls (fewer where the loop stops or reaches its last call); returns
        :data:`GO_ON` when paused, else the stop reason's index (also once stopped, running nothing)."""
        if self.stop != GO_ON:
            return self.stop
        pause = min(self.next_call + ticks, self.max_steps + 1)
        if self.compiled:
            c = self._call[0]
            c["first_call"], c["pause_call"] = self.next_call, pause
            mujoco_c.apply(_compiled_entry(), self._call.ctypes.data)
            self.last_call, self.stop = int(c["last_call"]), int(c["stop"])
            self.touched, self.energy_at_touchdown = bool(c["touched"]), float(c["energy_at_touchdown"])
        else:
            _run_python(self, pause)
        self.next_call = self.last_call + 1 if self.stop == GO_ON else self.max_steps + 1
        return self.stop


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
    way. One :class:`LoopRun` advanced to its end.
    ``data`` is in the state of its last ``mj_forward``: a lazy accelerometer's first sample is read
    from it (:func:`make_accelerometer_lazy`)."""
    run = LoopRun(model, data, max_steps, arrays, energy, energy_exceeded, energy_check_ticks)
    run.advance(max_steps + 1)
    return run.last_call, run.stop, run.energy_at_touchdown


def _run_python(run: LoopRun, pause: int) -> None:
    """:meth:`LoopRun.advance` in Python, calls ``run.next_call`` to ``pause`` − 1: one :func:`loop_tick`
    and one ``mujoco.mj_step`` call per tick; the result goes to ``run``'s fields."""
    model, data, lazy = run.model, run.data, run.lazy
    energy, energy_exceeded, energy_check_ticks = run.energy, run.energy_exceeded, run.energy_check_ticks
    config, state, loop_config, loop_state, records = run.arrays
    qpos, qvel, sensordata, site_xpos, ctrl = data.qpos, data.qvel, data.sensordata, data.site_xpos, data.ctrl
    warnings = data.warning.number
    tick = getattr(loop_tick, "from_python", loop_tick)  # no Kernel.__call__ a tick
    imu_period = int(config[0]["imu_period"]) if config.dtype == CONFIG_DTYPE else 1
    acceleration = run._acceleration
    nq = model.nq
    before_q, before_v = run.before[:nq], run.before[nq : nq + model.nv]  # the state the step started from
    if run.next_call == 0:
        before_q[:], before_v[:] = qpos, qvel
    run.stop = GO_ON
    for k in range(run.next_call, pause):
        run.last_call = k
        code = tick(
            k, data.time, config, state, loop_config, loop_state, qpos, qvel, sensordata, site_xpos, ctrl,
            warnings, records,
        )  # fmt: skip
        if code != GO_ON:
            if not run.touched and not math.isnan(loop_state[0]["first_contact"]):
                run.touched = True
                now_q, now_v = qpos.copy(), qvel.copy()
                qpos[:], qvel[:] = before_q, before_v  # the first contact's step: energy before it
                run.energy_at_touchdown = energy(model, data)
                qpos[:], qvel[:] = now_q, now_v
            if code != FIRST_CONTACT:
                run.stop = code
                return
        if k % energy_check_ticks == 0 and energy_exceeded(energy(model, data), data.time):
            loop_state[0]["divergence"] = ENERGY
            run.stop = DIVERGED
            return
        if not run.touched:
            before_q[:], before_v[:] = qpos, qvel
        if lazy is not None and int(state[0]["tick"]) % imu_period == 0:
            step_sampling(model, data, *lazy, acceleration)
        else:
            mujoco.mj_step(model, data)


LOOP_CALL_DTYPE = np.dtype(
    [
        *((name, np.int64) for name in mujoco_c.STEP_FUNCTIONS),  # addresses of MuJoCo's C functions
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
        ("first_call", np.int64),  # in: the calls first_call .. pause_call − 1 run (LoopRun.advance)
        ("pause_call", np.int64),
        ("energy_start", np.float64),  # the EnergyBound
        ("idu_power", np.float64),
        ("energy_slack", np.float64),
        ("last_call", np.int64),  # out: the latest call's index and the stop (GO_ON: paused)
        ("stop", np.int64),
        ("touched", np.int64),  # carried from call to call: the first contact has come (1), its energy
        ("energy_at_touchdown", np.float64),
    ],
    align=True,
)
"""What :func:`landing_loop` is handed (through ``mjb_apply``'s ``void* arg``): addresses and sizes."""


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
    call = view1(address_of(argument), (1,), 0, _CALL_TYPE)[0]
    config = view1(call.config, (1,), 0, CONFIG_TYPE)
    state = view1(call.state, (1,), 0, STATE_TYPE)
    loop_config = view1(call.loop_config, (1,), 0, _LOOP_CONFIG_TYPE)
    loop_state = view1(call.loop_state, (1,), 0, _LOOP_STATE_TYPE)
    qpos = view1(call.qpos, (call.nq,), 0, F8)
    qvel = view1(call.qvel, (call.nv,), 0, F8)
    sensordata = view1(call.sensordata, (call.nsensordata,), 0, F8)
    site_xpos = view2(call.site_xpos, (call.nsite, 3), 0, F8)
    ctrl = view1(call.ctrl, (call.nu,), 0, F8)
    warnings = strided_view(call.warning, (call.nwarning,), 8, I4)
    records = view2(call.records, (call.record_rows, call.record_width), 0, F8)
    time = view1(call.time, (1,), 0, F8)
    energy = view1(call.energy, (2,), 0, F8)
    acceleration = view1(call.acceleration, (6,), 0, F8)
    before = view1(call.before, (2 * (call.nq + call.nv),), 0, F8)  # the step's start, and a spare
    energy_at_touchdown = call.energy_at_touchdown
    touched = call.touched != 0
    if call.first_call == 0:
        _keep_state(before, qpos, qvel)
    for k in range(call.first_call, call.pause_call):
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
                call.touched = touched
                return
        if k % call.energy_check_ticks == 0:
            call_mujoco(call.mj_energyPos, call.model, call.data)
            call_mujoco(call.mj_energyVel, call.model, call.data)
            now = energy[0] + energy[1]
            if energy_past_bound(now, time[0], call.energy_start, call.idu_power, call.energy_slack):
                loop_state[0].divergence = ENERGY
                call.last_call, call.stop, call.energy_at_touchdown = k, DIVERGED, energy_at_touchdown
                call.touched = touched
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
    call.last_call, call.stop, call.energy_at_touchdown = call.pause_call - 1, GO_ON, energy_at_touchdown
    call.touched = touched  # paused (loop_tick ends every loop at its last call)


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


def _call_record(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    max_steps: int,
    arrays: tuple[np.ndarray, ...],
    bound: EnergyBound,
    energy_check_ticks: int,
    lazy: tuple[int, int] | None,
    run: LoopRun,
) -> np.ndarray:
    """The :data:`LOOP_CALL_DTYPE` record :func:`landing_loop` is handed for ``run`` (its arrays checked;
    its ``before`` and a 6-float scratch of ``run``'s own)."""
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
    warning = data.warning
    call = np.zeros(1, LOOP_CALL_DTYPE)
    c = call[0]
    for name, address in zip(mujoco_c.STEP_FUNCTIONS, mujoco_c.FUNCTIONS, strict=True):
        c[name] = address
    c["accelerometer_site"], c["accelerometer_address"] = lazy if lazy is not None else (-1, -1)
    run._acceleration = np.empty(6)
    c["acceleration"] = run._acceleration.ctypes.data
    c["before"] = run.before.ctypes.data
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
    c["energy_at_touchdown"] = math.nan
    return call
