"""Addresses into a compiled FLLWR model by meaning: bodies, geoms, pairs, joints, actuators, sensors."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import cached_property

import mujoco
import numpy as np

from fllwr_gym.fllwr.model.mjcf import FOOT_CONTACTS_SENSED
from fllwr_gym.fllwr.params import LEG_NAMES

__all__ = ["ModelIndex"]


@dataclass(frozen=True)
class ModelIndex:
    """Addresses into ``MjModel``/``MjData`` by meaning, leg-major (leg1 side, thigh, rocker, leg2 ...).

    Each address is looked up once per index and cached, so control loops can read them every tick.
    """

    model: mujoco.MjModel = dataclasses.field(repr=False, compare=False)

    def _ids(self, obj: mujoco.mjtObj, names: list[str]) -> np.ndarray:
        ids = np.array([mujoco.mj_name2id(self.model, obj, n) for n in names])
        if np.any(ids < 0):
            missing = [n for n, i in zip(names, ids, strict=True) if i < 0]
            raise KeyError(f"model lacks {obj.name} {missing}")
        return ids

    @cached_property
    def base_body(self) -> int:
        return int(self._ids(mujoco.mjtObj.mjOBJ_BODY, ["base"])[0])

    @cached_property
    def payload_body(self) -> int:
        return int(self._ids(mujoco.mjtObj.mjOBJ_BODY, ["payload"])[0])

    @cached_property
    def foot_bodies(self) -> np.ndarray:
        return self._ids(mujoco.mjtObj.mjOBJ_BODY, [f"{n}_foot" for n in LEG_NAMES])

    @cached_property
    def body_geom(self) -> int:
        return int(self._ids(mujoco.mjtObj.mjOBJ_GEOM, ["body"])[0])

    @cached_property
    def foot_geoms(self) -> np.ndarray:
        return self._ids(mujoco.mjtObj.mjOBJ_GEOM, [f"{n}_foot" for n in LEG_NAMES])

    @cached_property
    def tiptoe_sites(self) -> np.ndarray:
        return self._ids(mujoco.mjtObj.mjOBJ_SITE, [f"{n}_tiptoe" for n in LEG_NAMES])

    @cached_property
    def ground_pairs(self) -> np.ndarray:
        return self._ids(mujoco.mjtObj.mjOBJ_PAIR, [f"{n}_ground" for n in LEG_NAMES])

    @cached_property
    def step_pairs(self) -> np.ndarray:
        return self._ids(mujoco.mjtObj.mjOBJ_PAIR, [f"{n}_step" for n in LEG_NAMES])

    @cached_property
    def step_geoms(self) -> np.ndarray:
        return self._ids(mujoco.mjtObj.mjOBJ_GEOM, [f"{n}_step" for n in LEG_NAMES])

    @cached_property
    def rock_geoms(self) -> np.ndarray:
        """The rocks' geoms (a model built with rocks has ``rock0``, ``rock1`` ...; others have none)."""
        ids = []
        while (geom := mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, f"rock{len(ids)}")) >= 0:
            ids.append(geom)
        return np.array(ids, dtype=int)

    @cached_property
    def floor_geom(self) -> int:
        return int(self._ids(mujoco.mjtObj.mjOBJ_GEOM, ["floor"])[0])

    @cached_property
    def leg_joints(self) -> np.ndarray:
        """Joint ids of [side, thigh, knee] per leg, shape (4, 3)."""
        names = [f"{n}_{j}" for n in LEG_NAMES for j in ("side", "thigh", "knee")]
        return self._ids(mujoco.mjtObj.mjOBJ_JOINT, names).reshape(4, 3)

    @cached_property
    def rocker_tendons(self) -> np.ndarray:
        """Tendon ids of each leg's rocker (θr = thigh + knee, the rocker IDU's output), shape (4,)."""
        return self._ids(mujoco.mjtObj.mjOBJ_TENDON, [f"{n}_rocker" for n in LEG_NAMES])

    @cached_property
    def leg_qpos(self) -> np.ndarray:
        """qpos addresses of [side, thigh, knee] per leg, shape (4, 3)."""
        joints = self._ids(
            mujoco.mjtObj.mjOBJ_JOINT, [f"{n}_{j}" for n in LEG_NAMES for j in ("side", "thigh", "knee")]
        )
        return self.model.jnt_qposadr[joints].reshape(4, 3)

    @cached_property
    def leg_dof(self) -> np.ndarray:
        """dof addresses of [side, thigh, knee] per leg, shape (4, 3)."""
        joints = self._ids(
            mujoco.mjtObj.mjOBJ_JOINT, [f"{n}_{j}" for n in LEG_NAMES for j in ("side", "thigh", "knee")]
        )
        return self.model.jnt_dofadr[joints].reshape(4, 3)

    @cached_property
    def actuators(self) -> np.ndarray:
        """Actuator ids of [side, thigh, rocker] IDUs per leg, shape (4, 3)."""
        names = [f"{n}_{j}_idu" for n in LEG_NAMES for j in ("side", "thigh", "rocker")]
        return self._ids(mujoco.mjtObj.mjOBJ_ACTUATOR, names).reshape(4, 3)

    def sensor_slice(self, first: str, count: int) -> slice:
        sensor = int(self._ids(mujoco.mjtObj.mjOBJ_SENSOR, [first])[0])
        start = int(self.model.sensor_adr[sensor])
        return slice(start, start + count)

    @cached_property
    def joint_angle_sensors(self) -> slice:
        """sensordata slice of the 12 IDU angles [θs, θt, θr] per leg (encoders)."""
        return self.sensor_slice("leg1_side_angle", 12)

    @cached_property
    def foot_contact_sensors(self) -> slice:
        """sensordata slice of the feet's contact forces: per leg, :data:`FOOT_CONTACTS_SENSED` contacts ×
        (normal, tangential, tangential) in the contact frame [N]; unused slots are 0."""
        return self.sensor_slice("leg1_foot_contact", 4 * FOOT_CONTACTS_SENSED * 3)

    @cached_property
    def body_contact_sensor(self) -> int:
        """sensordata address of the number of contacts the body box has (it should have none)."""
        return self.sensor_slice("body_contact", 1).start

    @cached_property
    def joint_speed_sensors(self) -> slice:
        return self.sensor_slice("leg1_side_speed", 12)

    @cached_property
    def joint_torque_sensors(self) -> slice:
        return self.sensor_slice("leg1_side_torque", 12)

    @cached_property
    def imu_quat_sensor(self) -> slice:
        return self.sensor_slice("imu_quat", 4)

    @cached_property
    def imu_gyro_sensor(self) -> slice:
        return self.sensor_slice("imu_gyro", 3)

    @cached_property
    def imu_accel_sensor(self) -> slice:
        return self.sensor_slice("imu_accel", 3)
