"""The MuJoCo model of the FLLWR: MJCF written from :class:`~fllwr_gym.fllwr.params.RobotParams`, loaded, and
set per episode.

* :mod:`~fllwr_gym.fllwr.model.mjcf`: the MJCF template (:func:`robot_xml`, :func:`scene_xml`; the shipped
  ``assets/`` are their output for the default parameters, ``python -m fllwr_gym.fllwr.model`` rewrites them);
* :mod:`~fllwr_gym.fllwr.model.index`: :class:`ModelIndex`, addresses into a compiled model by meaning;
* :mod:`~fllwr_gym.fllwr.model.setters`: payload, gravity, ground and terrain set on the compiled model
  (:func:`set_payload`, :func:`set_gravity`, :func:`set_ground`, :func:`set_terrain`) without a rebuild,
  and the mechanical faults (:func:`set_payload_com`, :func:`lock_idus`);
* :mod:`~fllwr_gym.fllwr.model.load`: :func:`load_model`, the compiled scene with the conditions applied.
"""

from fllwr_gym.fllwr.model.index import ModelIndex
from fllwr_gym.fllwr.model.load import assets_dir, load_model
from fllwr_gym.fllwr.model.mjcf import (
    CONTACT_IMPEDANCE,
    DEFAULT_PAYLOAD,
    DEFAULT_TIMESTEP,
    FOOT_CONTACTS_SENSED,
    RELEASE_HEIGHT,
    ROCK_COLLISION_BIT,
    robot_xml,
    scene_xml,
    table1_joint_angles,
    write_assets,
)
from fllwr_gym.fllwr.model.setters import (
    current_ground,
    ground_contact_parameters,
    ground_normal_inverse_inertia,
    lock_idus,
    set_gravity,
    set_ground,
    set_payload,
    set_payload_com,
    set_terrain,
)

__all__ = [
    "CONTACT_IMPEDANCE",
    "DEFAULT_PAYLOAD",
    "DEFAULT_TIMESTEP",
    "FOOT_CONTACTS_SENSED",
    "RELEASE_HEIGHT",
    "ROCK_COLLISION_BIT",
    "ModelIndex",
    "assets_dir",
    "current_ground",
    "ground_contact_parameters",
    "ground_normal_inverse_inertia",
    "load_model",
    "lock_idus",
    "robot_xml",
    "scene_xml",
    "set_gravity",
    "set_ground",
    "set_payload",
    "set_payload_com",
    "set_terrain",
    "table1_joint_angles",
    "write_assets",
]
