"""Height and attitude stabilizer (000 Sec. 4.5, Eq. 27-29) and the joint impedance law (Eq. 18).

:func:`pid_step` gives the desired vertical acceleration (Eq. 27) or a roll/pitch angular acceleration
(Eq. 28); :func:`demand_into` turns them into the right-hand side of Eq. 29, which
:mod:`fllwr_gym.fllwr.controller.force_distribution` splits into vertical foot forces;
:func:`impedance_torque` is Eq. 18 for one IDU. :class:`PID`, :func:`stabilizer_demand` and
:func:`joint_impedance` call the same kernels on numpy values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fllwr_gym.kernels import jit

__all__ = [
    "PID",
    "demand_into",
    "impedance_torque",
    "joint_impedance",
    "pid_step",
    "stabilizer_demand",
]

Array = NDArray[np.float64]


@jit
def pid_step(
    kp: float, ki: float, kd: float, error: float, error_rate: float, dt: float, integral: np.ndarray, i: int
) -> float:
    """u = k_p e + k_i ∫e dt + k_d ė on channel ``i``, whose integral ``integral[i]`` advances by e·dt
    first (rectangle rule)."""
    integral[i] += error * dt
    return kp * error + ki * integral[i] + kd * error_rate


@jit
def demand_into(
    mass: float,
    inertia_xy: np.ndarray,
    z_accel: float,
    roll_accel: float,
    pitch_accel: float,
    gravity: float,
    out: np.ndarray,
) -> None:
    """Right-hand side of Eq. 29: (m_b (z̈_b + g), I_bx ω̇_bx, I_by ω̇_by), g the magnitude of gravity."""
    out[0] = mass * (z_accel + gravity)
    out[1] = inertia_xy[0] * roll_accel
    out[2] = inertia_xy[1] * pitch_accel


@jit
def impedance_torque(
    tau_ref: float,
    stiffness: float,
    damping: float,
    theta_ref: float,
    theta: float,
    omega_ref: float,
    omega: float,
) -> float:
    """Eq. 18: τ_c = τ_r + K (θ_r − θ_a) + B (θ̇_r − θ̇_a)."""
    return tau_ref + stiffness * (theta_ref - theta) + damping * (omega_ref - omega)


@jit
def _impedance_torques(tau_ref, stiffness, damping, theta_ref, theta, omega_ref, omega) -> np.ndarray:
    out = np.empty(tau_ref.shape[0])
    for i in range(tau_ref.shape[0]):
        out[i] = impedance_torque(
            tau_ref[i], stiffness[i], damping[i], theta_ref[i], theta[i], omega_ref[i], omega[i]
        )
    return out


@dataclass
class PID:
    """:func:`pid_step` on one or more channels, each with its own integral."""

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
        error, error_rate = (
            np.broadcast_to(np.asarray(v, dtype=float), self.channels) for v in (error, error_rate)
        )
        kp, ki, kd, dt = float(self.kp), float(self.ki), float(self.kd), float(dt)
        return np.array(
            [
                pid_step(kp, ki, kd, error[i], error_rate[i], dt, self.integral, i)
                for i in range(self.channels)
            ]
        )


def stabilizer_demand(
    mass: float, inertia_xy: ArrayLike, z_accel: float, angular_accel: ArrayLike, gravity: float
) -> Array:
    """:func:`demand_into` as a new array."""
    inertia = np.ascontiguousarray(inertia_xy, dtype=float)
    angular = np.asarray(angular_accel, dtype=float)
    out = np.empty(3)
    demand_into(
        float(mass), inertia, float(z_accel), float(angular[0]), float(angular[1]), float(gravity), out
    )
    return out


def joint_impedance(
    tau_ref: ArrayLike,
    stiffness: ArrayLike,
    damping: ArrayLike,
    theta_ref: ArrayLike,
    theta: ArrayLike,
    omega_ref: ArrayLike,
    omega: ArrayLike,
) -> Array:
    """:func:`impedance_torque` elementwise over the broadcast arguments (e.g. the 12 IDUs)."""
    arrays = np.broadcast_arrays(
        *(
            np.asarray(v, dtype=float)
            for v in (tau_ref, stiffness, damping, theta_ref, theta, omega_ref, omega)
        )
    )
    flat = [np.ascontiguousarray(a).ravel() for a in arrays]
    return _impedance_torques(*flat).reshape(arrays[0].shape)
