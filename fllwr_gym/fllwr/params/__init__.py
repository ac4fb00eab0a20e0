"""Every physical constant of the FLLWR, with its unit and source, in one place.

Sources: "000 Sec. N / Table N / Eq. N" refers to the seed paper 000_226d4d20c6a43ca9.txt (Yin et al. 2022,
the FLLWR); "assumed (why)" marks a value the paper does not give, chosen as argued in
``assets/README.md``; "calibrated (how)" marks a value fitted to a published number.
Control code reads these through the dataclasses; no number here is repeated elsewhere.

* :mod:`~fllwr_gym.fllwr.params.constants`: lunar gravity, the IDU's ratings, the loop rates, the paper's
  payload and release height, the legs' names and Table 1's tiptoes;
* :mod:`~fllwr_gym.fllwr.params.robot`: :class:`RobotParams` and :data:`NOZZLE_CLEARANCE`;
* :mod:`~fllwr_gym.fllwr.params.conditions`: :class:`GroundParams`, :class:`DescentConditions`,
:data:`PAPER_CASES`;
* :mod:`~fllwr_gym.fllwr.params.compliance`: :class:`ComplianceParams` and :data:`BASELINE_PARAMS`.

This package re-exports every public name of them.
"""

from fllwr_gym.fllwr.params.compliance import (
    BASELINE_PARAMS,
    RESIDUAL_DAMPING_SPAN,
    RESIDUAL_STIFFNESS_SPAN,
    RESIDUAL_TORQUE_SPAN,
    ComplianceParams,
)
from fllwr_gym.fllwr.params.conditions import PAPER_CASES, DescentConditions
from fllwr_gym.fllwr.params.constants import (
    CONTROL_RATE,
    ENCODER_COUNTS,
    GROUND_DAMPING_IMPLICIT_ABOVE,
    IDU_GEAR_RATIO,
    IDU_MASS,
    IDU_MOTOR_MAX_SPEED,
    IDU_MOTOR_PEAK_TORQUE,
    IDU_SPEED_LIMIT,
    IDU_TORQUE_LIMIT,
    IMU_RATE,
    LEG_NAMES,
    LEG_SIGNS,
    LUNAR_GRAVITY,
    PAPER_PAYLOAD,
    PAPER_RELEASE_HEIGHT,
    TABLE1_TIPTOES,
    TORQUE_SENSOR_PRECISION,
    TORQUE_SENSOR_RANGE,
    TOUCHDOWN_JUMP_WINDOW,
    TOUCHDOWN_STOP_FLOOR,
    TOUCHDOWN_STOP_RATIO,
)
from fllwr_gym.fllwr.params.robot import NOZZLE_CLEARANCE, RobotParams
from fllwr_gym.ground import GroundParams

__all__ = [
    "BASELINE_PARAMS",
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
    "NOZZLE_CLEARANCE",
    "PAPER_CASES",
    "PAPER_PAYLOAD",
    "PAPER_RELEASE_HEIGHT",
    "RESIDUAL_DAMPING_SPAN",
    "RESIDUAL_STIFFNESS_SPAN",
    "RESIDUAL_TORQUE_SPAN",
    "TABLE1_TIPTOES",
    "TORQUE_SENSOR_PRECISION",
    "TORQUE_SENSOR_RANGE",
    "TOUCHDOWN_JUMP_WINDOW",
    "TOUCHDOWN_STOP_FLOOR",
    "TOUCHDOWN_STOP_RATIO",
    "ComplianceParams",
    "DescentConditions",
    "GroundParams",
    "RobotParams",
]
