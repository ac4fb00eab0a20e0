"""The landing's record: one float row per tick (:data:`RECORD_LAYOUT` names its columns), written by
:func:`record_tick` in the compiled loop and read back into series by
:func:`fllwr_gym.fllwr.simulation.result.result_from_records`."""

from __future__ import annotations

import numpy as np

from fllwr_gym.fllwr.model import FOOT_CONTACTS_SENSED
from fllwr_gym.kernels import jit_inline

__all__ = ["QPOS_COLUMN", "RECORD_LAYOUT", "decided_inputs", "record_tick", "record_width"]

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


QPOS_COLUMN = _QPOS
"""The first column of ``qpos`` in a row (it fills the rest)."""


def record_width(nq: int) -> int:
    """The columns of a row of a model with ``nq`` position coordinates."""
    return _QPOS + nq


@jit_inline
def decided_inputs(row):
    """The recorded series of a row the outcome-decided stop and the foot-force bound read: the IDUs'
    sensed torques (12), the feet's contact forces (4) and the tiptoes' positions (12)."""
    return (
        row[_JOINT_TORQUE : _JOINT_TORQUE + 12],
        row[_FOOT_FORCE : _FOOT_FORCE + 4],
        row[_FOOT_POS : _FOOT_POS + 12],
    )


@jit_inline
def record_tick(row, time, qpos, qvel, roll, pitch, s, lc, sensordata, site_xpos) -> bool:
    """The tick's row of the record: MuJoCo's ground truth after the physics step (time, body state,
    roll and pitch, the feet's contact forces and positions, the IDUs' sensed torques, ``qpos``) and the
    controller's state (``s``: commands, joint speeds, phases, gains, height reference); returns whether
    a foot touches the ground."""
    row[_T] = time
    for i in range(3):
        row[_BODY_POS + i] = qpos[i]
        row[_BODY_VEL + i] = qvel[i]
    row[_RPY], row[_RPY + 1], row[_RPY + 2] = roll, pitch, 0.0
    touching = False
    for leg in range(4):
        force = 0.0
        for n in range(FOOT_CONTACTS_SENSED):
            force += sensordata[lc.foot_contact_sensor + 3 * (FOOT_CONTACTS_SENSED * leg + n)]
        row[_FOOT_FORCE + leg] = force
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
    return touching
