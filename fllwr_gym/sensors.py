"""What the robot senses (000 Sec. 2.4), read from MuJoCo at the hardware's rates.

Joint angles, speeds and IDU torques come over EtherCAT every control tick (4 kHz); roll, pitch and their
rates come from the IMU at 0.5 kHz and are held between samples. The controller sees only this.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from fllwr_gym.model import ModelIndex

__all__ = ["SensorReadout", "Sensors", "roll_pitch_from_quat"]


@dataclass
class Sensors:
    """One tick's measurements: joint arrays are (4, 3) [θs, θt, θr] per leg."""

    joint_angle: np.ndarray
    joint_speed: np.ndarray
    joint_torque: np.ndarray
    roll: float = 0.0
    pitch: float = 0.0
    roll_rate: float = 0.0
    pitch_rate: float = 0.0
    vertical_accel: float = 0.0  # IMU specific force along world z (gravity included, 9.81 at rest on Earth)
    imu_fresh: bool = False  # True on the ticks a new IMU sample arrived


def roll_pitch_from_quat(quat: np.ndarray) -> tuple[float, float]:
    """Roll (about x) and pitch (about y) of a Z-Y-X Euler decomposition of a unit quaternion (w, x, y, z)."""
    w, x, y, z = quat
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    return roll, pitch


class SensorReadout:
    """Samples ``MjData`` like the robot's sensors: joints every tick, the IMU every ``imu_period`` ticks."""

    def __init__(self, model: mujoco.MjModel, imu_period: int) -> None:
        if imu_period < 1:
            raise ValueError(f"imu_period must be >= 1 tick, got {imu_period!r}")
        index = ModelIndex(model)
        self._angle = index.joint_angle_sensors
        self._speed = index.joint_speed_sensors
        self._torque = index.joint_torque_sensors
        self._quat = index.imu_quat_sensor
        self._gyro = index.imu_gyro_sensor
        self._accel = index.imu_accel_sensor
        self.imu_period = imu_period
        self._tick = 0
        self.latest = Sensors(np.zeros((4, 3)), np.zeros((4, 3)), np.zeros((4, 3)))

    def reset(self) -> None:
        self._tick = 0

    def read(self, data: mujoco.MjData) -> Sensors:
        s = data.sensordata
        latest = self.latest
        latest.joint_angle = s[self._angle].reshape(4, 3)
        latest.joint_speed = s[self._speed].reshape(4, 3)
        latest.joint_torque = s[self._torque].reshape(4, 3)
        latest.imu_fresh = self._tick % self.imu_period == 0
        if latest.imu_fresh:
            roll, pitch = roll_pitch_from_quat(s[self._quat])
            wx, wy, wz = s[self._gyro]  # body-frame angular velocity
            # Z-Y-X Euler rates from body rates: φ̇ = ωx + (ωy sin φ + ωz cos φ) tan θ, θ̇ = ωy cos φ − ωz sin φ
            latest.roll, latest.pitch = roll, pitch
            latest.roll_rate = wx + (wy * math.sin(roll) + wz * math.cos(roll)) * math.tan(pitch)
            latest.pitch_rate = wy * math.cos(roll) - wz * math.sin(roll)
            ax, ay, az = s[self._accel]  # site frame = body frame; third row of R_b maps it to world z
            latest.vertical_accel = (
                -math.sin(pitch) * ax
                + math.cos(pitch) * math.sin(roll) * ay
                + math.cos(pitch) * math.cos(roll) * az
            )
        self._tick += 1
        return latest
