"""The FLLWR's and its mission's constants that no dataclass field holds: lunar gravity, the IDU's ratings,
the loop rates, the paper's payload and release height, the legs' names and Table 1's tiptoes."""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "CONTROL_RATE",
    "ENCODER_COUNTS",
    "IDU_GEAR_RATIO",
    "IDU_MASS",
    "IDU_MOTOR_MAX_SPEED",
    "IDU_MOTOR_PEAK_TORQUE",
    "IDU_SPEED_LIMIT",
    "IDU_TORQUE_LIMIT",
    "IMU_RATE",
    "LEG_NAMES",
    "LEG_SIGNS",
    "LUNAR_GRAVITY",
    "PAPER_PAYLOAD",
    "PAPER_RELEASE_HEIGHT",
    "TABLE1_TIPTOES",
    "TORQUE_SENSOR_PRECISION",
    "TORQUE_SENSOR_RANGE",
]

LUNAR_GRAVITY = 1.633
"""Gravitational acceleration on the Moon [m/s²] (000 Sec. 5, g_m)."""

IDU_MOTOR_PEAK_TORQUE = 2.0
"""Peak torque of the IDU's motor [N·m] (000 Sec. 2.3)."""
IDU_GEAR_RATIO = 100.0
"""Transmission ratio of the IDU's reducer [-] (000 Sec. 2.3)."""
IDU_MOTOR_MAX_SPEED = 5000.0 * 2.0 * math.pi / 60.0
"""Maximum motor speed, 5000 r/min [rad/s] (000 Sec. 2.3)."""
IDU_TORQUE_LIMIT = IDU_MOTOR_PEAK_TORQUE * IDU_GEAR_RATIO
"""Per-IDU joint torque limit, 2 N·m × 100 = 200 N·m (000 Sec. 2.3, Sec. 5 "rated peak torque")."""
IDU_SPEED_LIMIT = IDU_MOTOR_MAX_SPEED / IDU_GEAR_RATIO
"""Per-IDU joint speed limit, 5000 r/min / 100 = 5.236 rad/s (000 Sec. 2.3)."""
IDU_MASS = 1.1
"""Mass of one IDU [kg] (000 Sec. 2.3)."""
ENCODER_COUNTS = 4096
"""Counts per turn of each IDU's rotary encoder [counts/rev] (000 Sec. 2.3; the paper does not say on
which side of the 100:1 reducer it sits: :class:`fllwr_gym.faults.Faults` reads it on the joint side)."""
TORQUE_SENSOR_RANGE = 250.0
"""Measurement range of each IDU's torque sensor, ± [N·m] (000 Sec. 2.3)."""
TORQUE_SENSOR_PRECISION = 0.001
"""Precision of each IDU's torque sensor, 0.1 % (of its range: 0.25 N·m) [-] (000 Sec. 2.3)."""

CONTROL_RATE = 4000.0
"""EtherCAT joint loop rate: joint torque, angle, velocity sensing and torque commands [Hz] (000 Sec. 2.4)."""
IMU_RATE = 500.0
"""IMU roll/pitch sampling rate [Hz] (000 Sec. 2.4)."""

PAPER_PAYLOAD = 140.0
"""Payload of the paper's landings [kg] (000 Sec. 5: 180 kg total = 40 kg robot + 140 kg)."""
PAPER_RELEASE_HEIGHT = 2.25
"""Body height when the engines are cut in the paper's simulations [m] (000 Sec. 5)."""

LEG_NAMES = ("leg1", "leg2", "leg3", "leg4")
LEG_SIGNS = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
"""Signs of (x, y) of each leg's hip and tiptoe in the body frame, following 000 Table 1's numbering."""

TABLE1_TIPTOES = np.array(
    [[0.788, 0.788, -0.750], [-0.788, 0.788, -0.750], [-0.788, -0.788, -0.750], [0.788, -0.788, -0.750]]
)
"""Initial tiptoe positions before landing, body frame [m] (000 Table 1)."""
