"""The integrated drive unit (IDU): what torque it can deliver (000 Sec. 2.3).

The MuJoCo actuators clip every IDU at ``forcerange = ±torque_limit`` (200 N·m), so no torque above the
rating ever reaches the joints. MuJoCo's motors know no speed limit, so the simulation passes every
command through :func:`idu_torque` first: above the rated speed (5.24 rad/s) an IDU can no longer drive
its joint faster (its motoring torque is cut to zero), while braking torque, which opposes the motion
and is what a landing asks of it, stays available up to the torque limit.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["idu_torque"]


def idu_torque(
    command: ArrayLike, speed: ArrayLike, torque_limit: float, speed_limit: float
) -> NDArray[np.float64]:
    """Deliverable torque for commanded ``command`` [N·m] at joint ``speed`` [rad/s]."""
    tau = np.clip(np.asarray(command, dtype=float), -torque_limit, torque_limit)
    speed = np.asarray(speed, dtype=float)
    motoring_past_limit = (np.abs(speed) >= speed_limit) & (tau * speed > 0.0)
    return np.where(motoring_past_limit, 0.0, tau)
