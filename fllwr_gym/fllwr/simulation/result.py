"""What a landing returns: :class:`LandingResult`, its time series assembled from the loop's records."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fllwr_gym.fllwr.params import ComplianceParams, DescentConditions
from fllwr_gym.fllwr.simulation.record import RECORD_LAYOUT, record_width

__all__ = ["SERIES_NAMES", "LandingResult", "result_from_records"]


@dataclass
class LandingResult:
    """Time series (one row per control tick) and a flat dict of metrics (see
    :mod:`fllwr_gym.fllwr.simulation.metrics`)."""

    conditions: DescentConditions
    params: ComplianceParams
    metrics: dict[str, float | bool | str]
    t: np.ndarray
    body_pos: np.ndarray  # (T, 3) body origin, world [m]
    body_vel: np.ndarray  # (T, 3) [m/s]
    rpy: np.ndarray  # (T, 3) roll, pitch, yaw [rad]
    joint_torque: np.ndarray  # (T, 4, 3) delivered IDU torque [N·m]
    command_torque: np.ndarray  # (T, 4, 3) commanded by the controller, before the IDU envelope [N·m]
    joint_speed: np.ndarray  # (T, 4, 3) [rad/s]
    foot_force: np.ndarray  # (T, 4) ground normal force on each foot [N]
    foot_pos: np.ndarray  # (T, 4, 3) tiptoe positions, world [m]
    leg_phase: np.ndarray  # (T, 4) LegPhase values
    body_phase: np.ndarray  # (T,) BodyPhase values
    stiffness: np.ndarray  # (T, 4) commanded thigh/rocker stiffness of each leg (000 Sec. 4.4) [N·m/rad]
    damping: np.ndarray  # (T, 4) commanded thigh/rocker damping of each leg [N·m·s/rad]
    height_reference: np.ndarray  # (T,) planned body z relative to full support (Eq. 21; NaN before) [m]
    qpos: np.ndarray  # (T, nq) the full MuJoCo state's positions, for replay on landing_model(...)
    touchdown_detected: np.ndarray = field(default_factory=lambda: np.full(4, np.nan))  # s, per leg


SERIES_NAMES = (*RECORD_LAYOUT, "qpos")
"""The per-tick time series of a :class:`LandingResult`."""
_INTEGER_SERIES = ("leg_phase", "body_phase")


_BLOCKS = tuple(
    (name, first, first + int(np.prod(shape)), shape) for name, (first, shape) in RECORD_LAYOUT.items()
)


def result_from_records(
    records: np.ndarray, conditions: DescentConditions, params: ComplianceParams
) -> LandingResult:
    """The landing's series from the loop's ``records`` (one row per tick, :data:`RECORD_LAYOUT`): views
    of its columns, not copies (the result owns ``records`` from here on; copying 4,000 ticks' series
    cost a millisecond a landing), but for the phases, converted to ``int8``."""
    n = records.shape[0]
    arrays = {}
    for name, start, stop, shape in _BLOCKS:
        block = records[:, start:stop].reshape(n, *shape)
        arrays[name] = block.astype(np.int8) if name in _INTEGER_SERIES else block
    arrays["qpos"] = records[:, record_width(0) :]
    return LandingResult(conditions=conditions, params=params, metrics={}, **arrays)
