"""Height and attitude stabilizer (000 Sec. 4.5, Eq. 27-29) and the joint impedance law (Eq. 18).

:class:`PID` gives the desired vertical acceleration (Eq. 27) or roll/pitch angular accelerations (Eq. 28);
:func:`stabilizer_demand` turns them into the right-hand side of Eq. 29, which
:mod:`fllwr_gym.controller.force_distribution` splits into vertical foot forces.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["PID", "joint_impedance", "stabilizer_demand"]

Array = NDArray[np.float64]


@dataclass
class PID:
    """u = k_p e + k_i ∫e dt + k_d ė, on one or more channels (rectangle-rule integral)."""

    kp: float
    ki: float
    kd: float
    channels: int = 1
    integral: Array = field(init=False)

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "kd"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"PID.{name} must be a finite number >= 0, got {value!r}")
        self.integral = np.zeros(self.channels)

    def reset(self) -> None:
        self.integral[:] = 0.0

    def __call__(self, error: ArrayLike, error_rate: ArrayLike, dt: float) -> Array:
        error = np.asarray(error, dtype=float)
        self.integral += error * dt
        return self.kp * error + self.ki * self.integral + self.kd * np.asarray(error_rate, dtype=float)


def stabilizer_demand(
    mass: float, inertia_xy: ArrayLike, z_accel: float, angular_accel: ArrayLike, gravity: float
) -> Array:
    """Right-hand side of Eq. 29: (m_b (z̈_b + g), I_bx ω̇_bx, I_by ω̇_by), g the magnitude of gravity."""
    inertia_xy = np.asarray(inertia_xy, dtype=float)
    angular_accel = np.asarray(angular_accel, dtype=float)
    return np.array(
        [mass * (z_accel + gravity), inertia_xy[0] * angular_accel[0], inertia_xy[1] * angular_accel[1]]
    )


def joint_impedance(
    tau_ref: ArrayLike,
    stiffness: ArrayLike,
    damping: ArrayLike,
    theta_ref: ArrayLike,
    theta: ArrayLike,
    omega_ref: ArrayLike,
    omega: ArrayLike,
) -> Array:
    """Eq. 18: τ_c = τ_r + K (θ_r − θ_a) + B (θ̇_r − θ̇_a), elementwise over the 12 IDUs."""
    return (
        np.asarray(tau_ref, dtype=float)
        + np.asarray(stiffness, dtype=float)
        * (np.asarray(theta_ref, dtype=float) - np.asarray(theta, dtype=float))
        + np.asarray(damping, dtype=float)
        * (np.asarray(omega_ref, dtype=float) - np.asarray(omega, dtype=float))
    )
