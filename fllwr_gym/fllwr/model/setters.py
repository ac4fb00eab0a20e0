"""Descent conditions applied to a compiled model in place, without a rebuild: payload, ground, gravity,
terrain, and the faults that change the robot's mechanics (the payload's centre of mass, locked IDUs)."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from fllwr_gym.fllwr.model.index import ModelIndex
from fllwr_gym.fllwr.model.mjcf import CONTACT_IMPEDANCE, PAYLOAD_HALF_SIZE, box_inertia, contact_solimp
from fllwr_gym.fllwr.model.terrain import HIDDEN_Z, STEP_HALF_SIZE, Terrain
from fllwr_gym.fllwr.params import GROUND_DAMPING_IMPLICIT_ABOVE, GroundParams

__all__ = [
    "LOCK_SOLIMP",
    "current_ground",
    "ground_contact_parameters",
    "ground_normal_inverse_inertia",
    "lock_idus",
    "set_gravity",
    "set_ground",
    "set_payload",
    "set_payload_com",
    "set_terrain",
]

LOCK_SOLIMP = (0.99, 0.999, 0.001, 0.5, 2.0)
"""MuJoCo ``solimp`` of a locked IDU's limit (assumed: the constraint's impedance near 1, so it gives
way little; with ``solref`` = (2 × timestep, 1), the stiffest MuJoCo allows)."""


def ground_normal_inverse_inertia(model: mujoco.MjModel) -> np.ndarray:
    """Â of each foot-ground pair: the translational ``body_invweight0`` of the foot plus the floor's (0)."""
    index = ModelIndex(model)
    return model.body_invweight0[index.foot_bodies, 0] + model.body_invweight0[0, 0]


def set_payload(model: mujoco.MjModel, mass: float) -> None:
    """Set the payload mass [kg] (a box centred on the body origin) and recompute the derived constants
    and the ground pairs' solref, in place. Raises ``ValueError`` for a negative or non-finite mass."""
    if not (math.isfinite(mass) and mass >= 0.0):
        raise ValueError(f"payload mass must be a finite number >= 0 kg, got {mass!r}")
    index = ModelIndex(model)
    ground = current_ground(model)
    body = index.payload_body
    model.body_mass[body] = mass
    model.body_inertia[body] = box_inertia(mass, PAYLOAD_HALF_SIZE)
    data = mujoco.MjData(model)
    mujoco.mj_setConst(model, data)
    set_ground(model, ground)


def set_payload_com(model: mujoco.MjModel, offset: tuple[float, float, float]) -> None:
    """Move the payload's centre of mass to ``offset`` [m] in the body frame (its box's inertia about its
    own centre unchanged), in place. MuJoCo's ``*_invweight0`` constants (its scale of constraint softness,
    from which the ground pairs' solref realise K_g and B_g) are left those of the centred payload, so every
    foot keeps the same ground law; the dynamics use the moved centre of mass."""
    body = ModelIndex(model).payload_body
    model.body_ipos[body] = offset
    model.body_sameframe[body] = mujoco.mjtSameFrame.mjSAMEFRAME_NONE  # else MuJoCo skips ipos


def lock_idus(model: mujoco.MjModel, locked: np.ndarray, angles: np.ndarray) -> None:
    """Hold the output of each IDU where ``locked`` (4 × 3, [side, thigh, rocker]) at its paper angle
    ``angles[leg, idu]`` [rad] ([θs, θt, θr]), in place: a limit of zero width on the side or thigh joint,
    or on the rocker tendon (θr = thigh + knee), as stiff as MuJoCo allows (``solref`` = (2 × timestep, 1),
    :data:`LOCK_SOLIMP`). Set the timestep first."""
    index = ModelIndex(model)
    solref = (2.0 * model.opt.timestep, 1.0)
    for leg, idu in zip(*np.nonzero(np.asarray(locked, dtype=bool)), strict=True):
        angle = float(angles[leg, idu])
        if idu < 2:
            joint = index.leg_joints[leg, idu]
            model.jnt_limited[joint] = 1
            model.jnt_range[joint] = (angle, angle)
            model.jnt_margin[joint] = 0.0
            model.jnt_solref[joint] = solref
            model.jnt_solimp[joint] = LOCK_SOLIMP
        else:
            tendon = index.rocker_tendons[leg]
            model.tendon_limited[tendon] = 1
            model.tendon_range[tendon] = (angle, angle)
            model.tendon_margin[tendon] = 0.0
            model.tendon_solref_lim[tendon] = solref
            model.tendon_solimp_lim[tendon] = LOCK_SOLIMP


_MOST_IMPLICIT = mujoco.mjMAXIMP / (1.0 - mujoco.mjMAXIMP)
"""The largest h Â B_g an implicit ground can have: MuJoCo clips the impedance d = x / (1 + x) at
``mjMAXIMP`` (0.9999): 3.2e7 N·s/m at 2 kHz for the 180 kg lander (Â = 0.615 1/kg), far past the
documented 1e6 N·s/m."""


def ground_contact_parameters(
    stiffness: float, damping: float, inverse_inertia: float, timestep: float
) -> tuple[tuple[float, float], tuple[float, float, float, float, float]]:
    """MuJoCo's ``(solref, solimp)`` for a foot-ground contact of Kelvin-Voigt stiffness [N/m] and damping
    [N·s/m], for a foot of approximate inverse inertia Â [1/kg] (:func:`ground_normal_inverse_inertia`)
    stepped at ``timestep`` h [s].

    Where h Â B_g is at most :data:`~fllwr_gym.fllwr.params.GROUND_DAMPING_IMPLICIT_ABOVE` (the paper's
    ground at every admitted rate): the explicit law of :mod:`fllwr_gym.fllwr.model.mjcf`, ``solref =
    (−K_g Â, −B_g Â)`` with the flat impedance :data:`CONTACT_IMPEDANCE`: the normal force is
    ``K_g p + B_g ṗ`` at the step's start. That step is stable only while h A B_g < 2 (A: the foot's
    inverse inertia; 0.615 1/kg, a 1.6 kg effective foot, so B_g < 13 000 N·s/m at 4 kHz), and accurate to
    ~1 N·m of peak torque up to h Â B_g ≈ 0.75: the ground stops a foot in m/B_g, 1.6 µs at the
    documented 1e6 N·s/m, far under a step.

    Above it, the damping is integrated implicitly (backward Euler): impedance ``d = x / (1 + x)`` with
    x = h Â B_g, ``solref = (−d K_g / (h B_g), −d / h)``. MuJoCo's soft constraint then gives the normal
    row ``R = 1 / (h B_g)`` and ``a_ref = −(B_g ṗ + K_g p) / (h B_g)``, so the step solves
    ``(ṗ' − ṗ) / h = a₀ − A (K_g p + B_g ṗ')`` exactly, with the solver's own inverse inertia A: the force
    is ``K_g p + B_g ṗ'`` at the step's end velocity, stable at any B_g (a foot striking an infinitely
    damped ground stops within one step, with the impulse its momentum asks), and a loaded foot still
    sinks at ``(F − K_g p) / B_g``. The two laws agree to first order in h; against the same landing
    at 100 kHz the implicit one was within 0.6 N·m of peak torque and 0.6 mm of lowest height at 4 kHz
    for B_g from 3000 to 1e6 N·s/m (000 Sec. 5's vertical case; at 1e6 N·s/m 162.83 against 162.66 N·m)."""
    x = timestep * inverse_inertia * damping
    if x <= GROUND_DAMPING_IMPLICIT_ABOVE:
        return (-stiffness * inverse_inertia, -damping * inverse_inertia), contact_solimp()
    if x > _MOST_IMPLICIT:
        raise ValueError(
            f"ground damping {damping!r} N·s/m at timestep {timestep!r} s (h Â B_g = {x:.4g}) is beyond "
            f"MuJoCo's impedance (at most {mujoco.mjMAXIMP}: h Â B_g <= {_MOST_IMPLICIT:.4g})"
        )
    d = x / (1.0 + x)
    return (-d * stiffness / (timestep * damping), -d / timestep), (d, d, *contact_solimp()[2:])


def current_ground(model: mujoco.MjModel) -> GroundParams:
    """The Kelvin-Voigt ground the model's pairs currently realise (:func:`ground_contact_parameters`
    inverted; an implicit ground is read at the timestep it was set for, which its solref holds)."""
    index = ModelIndex(model)
    pair = index.ground_pairs[0]
    inv = ground_normal_inverse_inertia(model)[0]
    d = float(model.pair_solimp[pair, 0])
    if d == CONTACT_IMPEDANCE:
        stiffness, damping = -model.pair_solref[pair] / inv
    else:
        timestep = -d / float(model.pair_solref[pair, 1])
        damping = d / ((1.0 - d) * timestep * inv)
        stiffness = -float(model.pair_solref[pair, 0]) * timestep * damping / d
    return GroundParams(
        stiffness=float(stiffness), damping=float(damping), friction=float(model.pair_friction[pair, 0])
    )


def set_ground(model: mujoco.MjModel, ground: GroundParams) -> None:
    """Set the ground's stiffness, damping and friction on the four foot pairs, in place, for the model's
    timestep (:func:`ground_contact_parameters`: set the timestep first)."""
    index = ModelIndex(model)
    inv = ground_normal_inverse_inertia(model)
    if not np.allclose(inv, inv[0], rtol=1e-9):
        raise RuntimeError(f"legs are not identical: foot inverse inertias {inv}")
    solref, solimp = ground_contact_parameters(
        ground.stiffness, ground.damping, float(inv[0]), float(model.opt.timestep)
    )
    for pairs in (index.ground_pairs, index.step_pairs):
        for pair in pairs:
            model.pair_solref[pair] = solref
            model.pair_solimp[pair] = solimp
            model.pair_friction[pair, :2] = ground.friction
    # Rock contacts mix the two geoms' solref and take the larger friction: both carry the pairs' values.
    for geoms in (index.foot_geoms, index.rock_geoms):
        model.geom_solref[geoms] = solref
        model.geom_solimp[geoms] = solimp
        model.geom_friction[geoms, 0] = ground.friction
    model.geom_friction[index.body_geom, 0] = ground.friction


def set_terrain(model: mujoco.MjModel, terrain: Terrain) -> None:
    """Write ``terrain`` (slope, steps, rocks: a :class:`~fllwr_gym.fllwr.model.terrain.Terrain`) into
    ``model``, in place: the floor and the step geoms tilted with the ground plane, the steps placed (a
    step of height 0 hidden below the ground), the rocks checked against those the model was built with."""
    index = ModelIndex(model)
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(terrain.rotation).ravel())
    floor = index.floor_geom
    model.geom_quat[floor] = quat
    # A world geom with an identity frame is flagged "same frame as its body" at compile time and keeps
    # the world's frame whatever geom_quat says: clear the flag so the tilt reaches the contacts.
    model.geom_sameframe[floor] = 0
    for geom, top, centre in zip(index.step_geoms, terrain.step_tops, terrain.step_centres(), strict=True):
        model.geom_sameframe[geom] = 0
        model.geom_quat[geom] = quat
        if top > 0.0:
            model.geom_pos[geom] = centre - STEP_HALF_SIZE[2] * terrain.normal
        else:
            model.geom_pos[geom] = (0.0, 0.0, HIDDEN_Z)
    placed = model.geom_pos[index.rock_geoms]
    if placed.shape[0] != len(terrain.rocks) or not np.array_equal(placed, terrain.rocks[:, :3]):
        raise ValueError(
            f"the model holds {placed.shape[0]} rocks, the terrain {len(terrain.rocks)}: build the model "
            "with fllwr_gym.fllwr.model.load_model(rocks=terrain.rocks)"
        )


def set_gravity(model: mujoco.MjModel, gravity: float) -> None:
    """Set the magnitude of gravity [m/s²], pointing down −z."""
    if not (math.isfinite(gravity) and gravity >= 0.0):
        raise ValueError(f"gravity must be a finite number >= 0 m/s², got {gravity!r}")
    model.opt.gravity[:] = (0.0, 0.0, -gravity)
