"""The integrated drive unit (IDU): what torque it can deliver (000 Sec. 2.3).

The MuJoCo actuators clip every IDU at ``forcerange = ±torque_limit`` (200 N·m), so no torque above the
rating ever reaches the joints. MuJoCo's motors know no speed limit, so the simulation passes every
command through :func:`deliverable_torque` first: above the rated speed (5.24 rad/s) an IDU can no longer
drive its joint faster (its motoring torque is cut to zero), while braking torque, which opposes the
motion and is what a landing asks of it, stays available up to the torque limit.

A faulty IDU (:class:`fllwr_gym.fllwr.params.faults.Faults`) goes through :func:`faulty_idu_torque`: its
capacity is ``scale`` × the limit (0: dead), and its torque loop closes on a torque sensor that reads
``(1 + error) τ + noise``, so the joint gets ``(τ_envelope − noise) / (1 + error)``, within the capacity.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fllwr_gym.kernels import jit

__all__ = ["deliverable_torque", "faulty_idu_torque", "idu_torque"]


@jit
def deliverable_torque(command: float, speed: float, torque_limit: float, speed_limit: float) -> float:
    """Deliverable torque for ``command`` [N·m] at joint ``speed`` [rad/s]: clipped to the torque limit,
    and no motoring past the rated speed."""
    tau = min(max(command, -torque_limit), torque_limit)
    return 0.0 if abs(speed) >= speed_limit and tau * speed > 0.0 else tau


@jit
def faulty_idu_torque(
    command: float,
    speed: float,
    torque_limit: float,
    speed_limit: float,
    scale: float,
    sensor_error: float,
    sensor_noise: float,
) -> float:
    """The torque a faulty IDU puts on its joint for ``command`` [N·m] at its true joint ``speed``
    [rad/s]: the envelope of capacity ``scale × torque_limit`` (0: nothing), tracked by a torque loop on
    a sensor reading ``(1 + sensor_error) τ + sensor_noise`` [N·m], clipped to the capacity."""
    capacity = scale * torque_limit
    if capacity <= 0.0:
        return 0.0
    tau = (deliverable_torque(command, speed, capacity, speed_limit) - sensor_noise) / (1.0 + sensor_error)
    return min(max(tau, -capacity), capacity)


@jit
def _deliverable_torques(command: np.ndarray, speed: np.ndarray, torque_limit: float, speed_limit: float):
    out = np.empty(command.shape[0])
    for i in range(command.shape[0]):
        out[i] = deliverable_torque(command[i], speed[i], torque_limit, speed_limit)
    return out


def idu_torque(
    command: ArrayLike, speed: ArrayLike, torque_limit: float, speed_limit: float
) -> NDArray[np.float64]:
    """:func:`deliverable_torque` elementwise over broadcast ``command`` and ``speed``."""
    command, speed = np.broadcast_arrays(np.asarray(command, dtype=float), np.asarray(speed, dtype=float))
    flat = _deliverable_torques(
        np.ascontiguousarray(command).ravel(), np.ascontiguousarray(speed).ravel(), torque_limit, speed_limit
    )
    return flat.reshape(command.shape)
