"""What the robot senses (000 Sec. 2.4), read from MuJoCo's sensor data at the hardware's rates.

Joint angles and speeds come over EtherCAT every control tick (4 kHz); roll, pitch and their rates come
from the IMU at 0.5 kHz and are held between samples. The controller sees only this: :func:`read_sensors`
fills the controller state's readout fields (``joint_angle``, ``joint_speed``, ``roll`` ... of
:data:`fllwr_gym.fllwr.controller.landing_controller.STATE_DTYPE`) from ``MjData.sensordata`` at the addresses
of its configuration.

With imperfect sensors (:class:`fllwr_gym.fllwr.params.faults.Faults`, configuration flag ``sensor_faults``)
each tick's readout is degraded at the sensor and then delayed: the joint angles rounded to the nearest
whole count of the encoder (``encoder_step`` = 2π / counts), the IMU's five readouts (roll, pitch, their
rates, the vertical specific force) given their bias plus, at each IMU sample, ``imu_noise`` times
:func:`sensor_noise`; the readout goes into a ring of :data:`READOUT_WIDTH` values per tick
(``STATE_DTYPE["readout_ring"]``), and the controller gets the one ``latency_ticks`` ticks old (before
the first tick's: the first tick's). Joint speeds are the IDUs' own velocity estimates, not the
encoder's quantised differences: only delayed.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba.extending import overload

from fllwr_gym.c_entries import call_c, record_address
from fllwr_gym.fllwr.kinematics import world_z_row
from fllwr_gym.fllwr.params.faults import MAX_LATENCY_TICKS
from fllwr_gym.kernels import jit

__all__ = [
    "IMU_CHANNELS",
    "READOUT_RING",
    "READOUT_WIDTH",
    "TORQUE_CHANNEL",
    "read_sensors",
    "roll_pitch",
    "sensor_noise",
]

READOUT_RING = MAX_LATENCY_TICKS + 1
"""Readouts the ring of the controller's state holds (the longest latency + the current one)."""
READOUT_WIDTH = 29
"""Values of one readout: 12 joint angles, 12 joint speeds, roll, pitch, their rates, the vertical
specific force."""
_ANGLES, _SPEEDS, _IMU = 0, 12, 24
IMU_CHANNELS = 5
"""Noise channels 0-4: the IMU's roll, pitch, roll rate, pitch rate, vertical specific force."""
TORQUE_CHANNEL = 8
"""Noise channels 8-19: the torque sensors of the 12 IDUs, leg-major
(:mod:`fllwr_gym.fllwr.hardware.actuation`)."""
_MASK32 = 0xFFFFFFFF


@jit
def _mul32(a: int, b: int) -> int:
    """``a * b mod 2**32`` for 32-bit ``a`` and ``b``, every product below 2**49 (exact in int64, so
    compiled and plain Python agree)."""
    return (a * (b & 0xFFFF) + (((a * (b >> 16)) & 0xFFFF) << 16)) & _MASK32


@jit
def _hash32(x: int) -> int:
    """C. Wellons' ``lowbias32`` integer hash of a 32-bit value."""
    x ^= x >> 16
    x = _mul32(x, 0x7FEB352D)
    x ^= x >> 15
    x = _mul32(x, 0x846CA68B)
    x ^= x >> 16
    return x


@jit
def sensor_noise(seed: int, tick: int, channel: int) -> float:
    """A standard normal number that is a pure function of ``(seed, tick, channel)`` (counter-based:
    hashed integers through Box-Muller), so a landing's noise depends on nothing but its seed and is the
    same whichever order the ticks draw it in, in any thread."""
    key = _hash32(_hash32(_hash32(seed & _MASK32) ^ (tick & _MASK32)) ^ (channel & _MASK32))
    u1 = (key + 1.0) / 4294967296.0  # (0, 1]
    u2 = _hash32(key ^ 0x68E31DA4) / 4294967296.0
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@jit
def roll_pitch(quat: np.ndarray, first: int) -> tuple[float, float]:
    """Roll (about x) and pitch (about y) of a Z-Y-X Euler decomposition of the unit quaternion
    (w, x, y, z) stored at ``quat[first:first + 4]``."""
    w, x, y, z = quat[first], quat[first + 1], quat[first + 2], quat[first + 3]
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    return roll, pitch


@jit
def read_degraded(c, s, sensordata: np.ndarray) -> None:
    """:func:`read_sensors` through imperfect sensors (module docstring)."""
    tick = s.tick
    ring = s.readout_ring
    slot = tick % READOUT_RING
    for leg in range(4):
        for j in range(3):
            angle = sensordata[c.angle_sensor + 3 * leg + j]
            if c.encoder_step > 0.0:
                angle = math.floor(angle / c.encoder_step + 0.5) * c.encoder_step
            ring[slot, _ANGLES + 3 * leg + j] = angle
            ring[slot, _SPEEDS + 3 * leg + j] = sensordata[c.speed_sensor + 3 * leg + j]
    if tick % c.imu_period == 0:
        roll, pitch = roll_pitch(sensordata, c.quat_sensor)
        wx, wy, wz = sensordata[c.gyro_sensor], sensordata[c.gyro_sensor + 1], sensordata[c.gyro_sensor + 2]
        ax, ay, az = (
            sensordata[c.accel_sensor],
            sensordata[c.accel_sensor + 1],
            sensordata[c.accel_sensor + 2],
        )
        up_x, up_y, up_z = world_z_row(roll, pitch)
        ring[slot, _IMU] = roll
        ring[slot, _IMU + 1] = pitch
        ring[slot, _IMU + 2] = wx + (wy * math.sin(roll) + wz * math.cos(roll)) * math.tan(pitch)
        ring[slot, _IMU + 3] = wy * math.cos(roll) - wz * math.sin(roll)
        ring[slot, _IMU + 4] = up_x * ax + up_y * ay + up_z * az
        for i in range(IMU_CHANNELS):
            ring[slot, _IMU + i] += c.imu_bias[i]
            if c.imu_noise[i] > 0.0:
                ring[slot, _IMU + i] += c.imu_noise[i] * sensor_noise(c.noise_seed, tick, i)
    else:  # the IMU's last sample, held
        previous = (tick - 1) % READOUT_RING
        for i in range(IMU_CHANNELS):
            ring[slot, _IMU + i] = ring[previous, _IMU + i]
    seen = max(tick - c.latency_ticks, 0) % READOUT_RING
    for leg in range(4):
        for j in range(3):
            s.joint_angle[leg, j] = ring[seen, _ANGLES + 3 * leg + j]
            s.joint_speed[leg, j] = ring[seen, _SPEEDS + 3 * leg + j]
    s.roll, s.pitch = ring[seen, _IMU], ring[seen, _IMU + 1]
    s.roll_rate, s.pitch_rate = ring[seen, _IMU + 2], ring[seen, _IMU + 3]
    s.vertical_accel = ring[seen, _IMU + 4]
    s.tick += 1


def _degraded_readout(c, s, sensordata: np.ndarray) -> None:
    """:func:`read_degraded` (compiled: through its C function, whose address is ``c.sensor_entry``,
    compiled on the first landing with faulty sensors, so that the perfect robot's does not compile it:
    :func:`fllwr_gym.fllwr.controller.landing_controller.prepare_fault_entries`)."""
    read_degraded(c, s, sensordata)


@overload(_degraded_readout)
def _degraded_readout_compiled(c, s, sensordata):
    def degraded_readout(c, s, sensordata):
        if c.sensor_entry == 0:  # a configuration not prepared for faults: no readout to call
            for leg in range(4):
                for j in range(3):
                    s.joint_angle[leg, j] = s.joint_speed[leg, j] = math.nan
            s.roll = s.pitch = s.roll_rate = s.pitch_rate = s.vertical_accel = math.nan
            s.tick += 1
            return
        arguments = (record_address(c), record_address(s), sensordata.ctypes.data, sensordata.shape[0])
        call_c(c.sensor_entry, _I8, arguments)

    return degraded_readout


_I8 = numba.int64


@jit
def read_sensors(c, s, sensordata: np.ndarray) -> None:
    """One tick's readout into the state ``s``: the joints every tick, the IMU every ``c.imu_period``
    ticks (held in between); through the configured faults where ``c.sensor_faults``."""
    if c.sensor_faults:
        _degraded_readout(c, s, sensordata)
        return
    for leg in range(4):
        for j in range(3):
            s.joint_angle[leg, j] = sensordata[c.angle_sensor + 3 * leg + j]
            s.joint_speed[leg, j] = sensordata[c.speed_sensor + 3 * leg + j]
    if s.tick % c.imu_period == 0:
        roll, pitch = roll_pitch(sensordata, c.quat_sensor)
        # body-frame angular velocity to Z-Y-X Euler rates: φ̇ = ωx + (ωy sin φ + ωz cos φ) tan θ,
        # θ̇ = ωy cos φ − ωz sin φ
        wx, wy, wz = sensordata[c.gyro_sensor], sensordata[c.gyro_sensor + 1], sensordata[c.gyro_sensor + 2]
        s.roll, s.pitch = roll, pitch
        s.roll_rate = wx + (wy * math.sin(roll) + wz * math.cos(roll)) * math.tan(pitch)
        s.pitch_rate = wy * math.cos(roll) - wz * math.sin(roll)
        # the accelerometer's site frame is the body frame; the third row of R_b maps it to world z
        ax, ay, az = (
            sensordata[c.accel_sensor],
            sensordata[c.accel_sensor + 1],
            sensordata[c.accel_sensor + 2],
        )
        up_x, up_y, up_z = world_z_row(roll, pitch)
        s.vertical_accel = up_x * ax + up_y * ay + up_z * az
    s.tick += 1
