"""The compiled body of :func:`fllwr_gym.simulate.simulate_landing`'s loop: one numba call per tick.

Call ``k`` first looks at the physics step ``k − 1`` just taken (divergence, the records, first contact,
stop and failure checks, all from MuJoCo's ground truth), then runs control tick ``k`` (the compiled
controller, :mod:`fllwr_gym.controller._tick`) and writes the IDU torques into ``ctrl``. Python only calls
it and ``mj_step`` in turn, so a tick costs little more than the physics. With ``run_controller=False`` it
only looks and records: the reference (Python) controller then fills the command into the state itself.

The record is one float row per tick; :data:`RECORD_LAYOUT` names its columns.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from fllwr_gym.controller._compiled import roll_pitch
from fllwr_gym.controller._tick import controller_tick
from fllwr_gym.controller.phases import BodyPhase
from fllwr_gym.model import FOOT_CONTACTS_SENSED

__all__ = [
    "DIVERGENCE_CHECKS",
    "LOOP_CONFIG_DTYPE",
    "LOOP_STATE_DTYPE",
    "RECORD_LAYOUT",
    "STOP_REASONS",
    "loop_tick",
    "record_width",
]

_jit = numba.njit(cache=True, fastmath=False, nogil=True)

_FULL = int(BodyPhase.FULL_SUPPORT)

STOP_REASONS = (
    "",
    "done",
    "diverged",
    "nonfinite_command",
    "body_hit_ground",
    "tipped_over",
    "unreachable_reference",
)
"""Why a loop stops, by the code :func:`loop_tick` returns (shifted left by one; bit 0 = first contact)."""
_DONE, _DIVERGED, _NONFINITE, _BODY_HIT, _TIPPED, _UNREACHABLE = range(1, 7)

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
of the loop config; ``energy`` is checked by :func:`fllwr_gym.simulate.simulate_landing`'s loop every
``ENERGY_CHECK_TICKS`` ticks and on the final state."""
_RESET, _NONFINITE_STATE, _SPEED, _FORCE, _PENETRATION = range(1, 6)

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
        ("max_body_speed_squared", np.float64),  # divergence bounds (fllwr_gym.simulate): [m²/s²]
        ("max_foot_force", np.float64),  # [N]
        ("max_body_penetration", np.float64),  # [m] of the body origin below the ground plane
        ("max_foot_penetration", np.float64),  # [m] of a tiptoe below the ground plane
        ("ground_normal", np.float64, (3,)),  # the ground plane's unit normal (the plane holds the origin)
    ],
    align=True,
)
LOOP_STATE_DTYPE = np.dtype(
    [("first_contact", np.float64), ("settled_ticks", np.int64), ("divergence", np.int64)], align=True
)


@_jit
def _all_finite(values: np.ndarray) -> bool:
    for v in values:
        if not math.isfinite(v):
            return False
    return True


@_jit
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
    run_controller: bool,
) -> int:
    """Returns ``(stop reason << 1) | first_contact`` (see :data:`STOP_REASONS`)."""
    c, s, lc, ls = config[0], state[0], loop_config[0], loop_state[0]
    first = 0
    if k > 0:
        for w in lc.reset_warnings:
            if warnings[w] > 0:
                ls.divergence = _RESET
                return _DIVERGED << 1
        if not (_all_finite(qpos) and _all_finite(qvel)):
            ls.divergence = _NONFINITE_STATE
            return _DIVERGED << 1
        if qvel[0] ** 2 + qvel[1] ** 2 + qvel[2] ** 2 > lc.max_body_speed_squared:
            ls.divergence = _SPEED
            return _DIVERGED << 1
        n = lc.ground_normal
        if n[0] * qpos[0] + n[1] * qpos[1] + n[2] * qpos[2] < -lc.max_body_penetration:
            ls.divergence = _PENETRATION
            return _DIVERGED << 1
        for leg in range(4):
            site = lc.tiptoe_sites[leg]
            depth = n[0] * site_xpos[site, 0] + n[1] * site_xpos[site, 1] + n[2] * site_xpos[site, 2]
            if depth < -lc.max_foot_penetration:
                ls.divergence = _PENETRATION
                return _DIVERGED << 1
        row = records[k - 1]
        row[_T] = time
        for i in range(3):
            row[_BODY_POS + i] = qpos[i]
            row[_BODY_VEL + i] = qvel[i]
        roll, pitch = roll_pitch(qpos, 3)  # the free joint's orientation
        row[_RPY], row[_RPY + 1], row[_RPY + 2] = roll, pitch, 0.0
        touching = False
        for leg in range(4):
            force = 0.0
            for n in range(FOOT_CONTACTS_SENSED):
                force += sensordata[lc.foot_contact_sensor + 3 * (FOOT_CONTACTS_SENSED * leg + n)]
            row[_FOOT_FORCE + leg] = force
            if force > lc.max_foot_force:
                ls.divergence = _FORCE
                return _DIVERGED << 1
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
            first = 1
        if sensordata[lc.body_contact_sensor] > 0.0:
            return (_BODY_HIT << 1) | first
        if max(abs(roll), abs(pitch)) > lc.tip_over_angle:
            return (_TIPPED << 1) | first
        if not math.isnan(ls.first_contact):
            if time - ls.first_contact > lc.duration_after_touchdown:
                return (_DONE << 1) | first
            if lc.early_stop and s.body_phase == _FULL:
                speed = math.sqrt(qvel[0] ** 2 + qvel[1] ** 2 + qvel[2] ** 2)
                rate = max(abs(qvel[3]), abs(qvel[4]), abs(qvel[5]))
                calm = (
                    speed < lc.calm_speed
                    and max(abs(roll), abs(pitch)) < lc.calm_angle
                    and rate < lc.calm_rate
                )
                ls.settled_ticks = ls.settled_ticks + 1 if calm else 0
                if ls.settled_ticks >= lc.settle_ticks and time - ls.first_contact > lc.min_settle_time:
                    return (_DONE << 1) | first
    if k == lc.last_step:
        return (_DONE << 1) | first
    if run_controller:
        controller_tick(c, s, time, sensordata)
        if s.unreachable:
            return (_UNREACHABLE << 1) | first
        for leg in range(4):
            for j in range(3):
                if not math.isfinite(s.command[leg, j]):
                    return (_NONFINITE << 1) | first
                ctrl[lc.actuators[leg, j]] = s.delivered[leg, j]
    return first
