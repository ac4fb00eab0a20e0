"""The FLLWR's and its mission's constants that no dataclass field holds: lunar gravity, the IDU's ratings,
the loop rates, the paper's payload and release height, the legs' names and Table 1's tiptoes."""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "CONTROL_RATE",
    "ENCODER_COUNTS",
    "GROUND_DAMPING_IMPLICIT_ABOVE",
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
    "TOUCHDOWN_JUMP_WINDOW",
    "TOUCHDOWN_STOP_FLOOR",
    "TOUCHDOWN_STOP_RATIO",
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
which side of the 100:1 reducer it sits: :class:`fllwr_gym.fllwr.params.faults.Faults` reads it on the joint
side)."""
TORQUE_SENSOR_RANGE = 250.0
"""Measurement range of each IDU's torque sensor, ± [N·m] (000 Sec. 2.3)."""
TORQUE_SENSOR_PRECISION = 0.001
"""Precision of each IDU's torque sensor, 0.1 % (of its range: 0.25 N·m) [-] (000 Sec. 2.3)."""

CONTROL_RATE = 4000.0
"""EtherCAT joint loop rate: joint torque, angle, velocity sensing and torque commands [Hz] (000 Sec. 2.4)."""
IMU_RATE = 500.0
"""IMU roll/pitch sampling rate [Hz] (000 Sec. 2.4)."""
TOUCHDOWN_JUMP_WINDOW = 1.0 / CONTROL_RATE
"""Time over which the impact touchdown detector measures the change of a tiptoe's velocity relative to
the body, 0.25 ms [s] (calibrated: one joint sample at 000 Sec. 2.4's 4 kHz, the window on which
``evaluate.touchdown_grid`` calibrated the ``touchdown_jump_*`` thresholds of
:class:`~fllwr_gym.fllwr.params.ComplianceParams`). A fixed time, not one sample: the ground decelerates a
foot at a finite rate (measured on the paper's vertical case: its velocity relative to the body changes by
0.51 m/s in the first 0.25 ms, by 0.020 m/s in each of the first 10 µs samples at 100 kHz), so the
change within one sample shrinks with the sample time: above about 20 kHz it stays under the 0.105 m/s
threshold (0.05 × 2.1 m/s) and a one-sample detector sees the touchdown 2.6 s late (24-32 kHz) or never
(100 kHz). Over a fixed window the change is the same at every rate, and so is the detector's margin
over sensor noise. At control rates below 4 kHz the window is one sample (longer than 0.25 ms)."""

TOUCHDOWN_STOP_RATIO = 0.5
"""Fraction of the estimated descent speed at which a tiptoe moving up relative to the body (along the
body's z) marks a touchdown once some leg has landed: the impact detector's stopped-foot criterion
(:func:`fllwr_gym.fllwr.controller.phases.stopped_foot`) [-]. Why: a foot the ground has stopped moves up
relative to the still-falling body at the body's full descent speed, however softly the ground brakes it
(000 Sec. 4.2: a touchdown whose force rises slowly is the one the impact criterion misses); an aerial leg
swung by the landed legs' pull on the body moves at a fraction of it. Calibrated on
``evaluate.touchdown_grid``'s 8 terrains × K0 × B0 × transition 1 (384 landings a descent) over the 12
descents of its ``--wide`` grid and the CI grid (v_z −1/−2.1/−3 m/s on K_g 6000-24000 N/m, B_g
1000-4000 N·s/m: grounds the 0.25 ms jump criterion detects exactly one tick after the first contact),
with a floor of 0.1 m/s: at 0.3 eleven aerial legs were declared grounded 0.5-19 ms early, at 0.5 one (an
undamped K0 = 5000 N·m/rad leg ringing at 0.24 m/s while the body, slowed to 0.48 m/s, settled on rocks
on a slope), which :data:`TOUCHDOWN_STOP_FLOOR` rejects; with both, all 4608 landings of these grids keep
every detection time, failure and metric they had before the speed criteria (and at 0.5 the stopped-foot
criterion sees a later leg on steps of a soft, undamped ground 11-15 ms after its contact)."""
TOUCHDOWN_STOP_FLOOR = 0.3
"""Least upward speed of a tiptoe relative to the body for the stopped-foot criterion (with
:data:`TOUCHDOWN_STOP_RATIO`) [m/s] (calibrated with it: above the 0.24 m/s at which an undamped stiff
aerial leg rang on that grid, while the body's descent had slowed to under 0.5 m/s; on the soft, weakly
damped grounds this criterion is for, raising it from 0.1 to 0.3 m/s changed no detection). Below a
descent of 0.6 m/s it, not the ratio, is the threshold, so a leg that lands after the body has nearly
stopped is left to the 0.25 ms jump criterion."""

GROUND_DAMPING_IMPLICIT_ABOVE = 0.75
"""Step ratio h Â B_g (physics step × the foot's inverse inertia × ground damping) above which the ground's
damping is integrated implicitly (backward Euler, :func:`fllwr_gym.fllwr.model.ground_contact_parameters`)
rather than explicitly [-] (calibrated: where the two integrations err equally against the same landing at
100 kHz, h Â B_g ≤ 0.04, on 000 Sec. 5's vertical case at 4 kHz with Â = 0.615 1/kg: peak torque
+0.26 / +0.60 N·m at h Â B_g = 0.62, +0.62 / +0.60 N·m at 0.77, +2.85 / +0.58 N·m at 1.0 explicit /
implicit; the explicit step is unstable from 2: at 4 kHz B_g = 13 000 N·s/m failed and 20 000 diverged).
Across the switch the landing moves by 0.1 N·m and 0.6 mm at 4 kHz (B_g 4870 / 4880 N·s/m), 0.4 N·m and
0.1 mm at 100 kHz (121 000 / 123 000). The paper's ground is 0.31 at 4 kHz and 0.62 at 2 kHz, explicit at
every admitted rate."""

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
