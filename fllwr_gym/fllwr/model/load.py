"""The compiled scene: the shipped MJCF (or a custom robot's, written in memory), rocks added, and the
conditions applied."""

from __future__ import annotations

import math
from importlib import resources
from pathlib import Path

import mujoco
import numpy as np

from fllwr_gym.fllwr.model.mjcf import (
    DEFAULT_PAYLOAD,
    DEFAULT_TIMESTEP,
    ROBOT_FILE,
    ROCK_COLLISION_BIT,
    SCENE_FILE,
    contact_solimp,
    robot_xml,
    scene_xml,
)
from fllwr_gym.fllwr.model.setters import set_gravity, set_ground, set_payload
from fllwr_gym.fllwr.params import LUNAR_GRAVITY, GroundParams, RobotParams

__all__ = ["assets_dir", "load_model"]


def assets_dir() -> Path:
    """The folder holding ``fllwr.xml`` and ``scene.xml`` (package data ``fllwr_gym.assets``)."""
    return Path(str(resources.files("fllwr_gym.assets")))


def load_model(
    robot: RobotParams | None = None,
    ground: GroundParams | None = None,
    gravity: float = LUNAR_GRAVITY,
    payload: float = DEFAULT_PAYLOAD,
    timestep: float = DEFAULT_TIMESTEP,
    rocks: np.ndarray | None = None,
) -> mujoco.MjModel:
    """The compiled scene. With the default ``robot`` the shipped ``assets/scene.xml`` is loaded; a custom
    one is written in memory. ``rocks`` (n, 4: centre x, y, z and radius [m], from
    :class:`fllwr_gym.fllwr.model.terrain.Terrain`) adds them as world geoms ``rock0`` ... before compiling:
    MuJoCo builds its broadphase tree of the world's geoms at compile time, so rocks cannot be moved in later.
    Ground, gravity, payload and timestep are then applied to the model."""
    if robot is None or robot == RobotParams():
        spec = mujoco.MjSpec.from_file(str(assets_dir() / SCENE_FILE))
    else:
        spec = mujoco.MjSpec.from_string(scene_xml(robot), {ROBOT_FILE: robot_xml(robot).encode()})
    for i, (x, y, z, radius) in enumerate(np.zeros((0, 4)) if rocks is None else rocks):
        spec.worldbody.add_geom(
            name=f"rock{i}",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[radius, 0.0, 0.0],
            pos=[x, y, z],
            contype=0,
            conaffinity=ROCK_COLLISION_BIT,
            condim=3,
            solimp=list(contact_solimp()),
            rgba=[0.5, 0.48, 0.45, 1.0],
        )
    model = spec.compile()
    if not (math.isfinite(timestep) and timestep > 0.0):
        raise ValueError(f"timestep must be a finite number > 0 s, got {timestep!r}")
    model.opt.timestep = timestep
    set_gravity(model, gravity)
    set_payload(model, payload)
    set_ground(model, ground or GroundParams())
    return model
