"""The impedance controller of 001 Sec. 3 (Eq. 9-14), for one leg or several on one main mass.

Per leg, the impedance filter (Eq. 9) acts on the foot's position relative to the main mass, measured
from its value before touchdown (Eq. 10): x̃ = (x_f − x_b) − (x_f0 − x_b0), ỹ likewise, so ỹ > 0 is a
compressed leg. Desired filter accelerations

    ẍ̃_d = (−b_fx ẋ̃ − k_fx x̃) / m_fx,        ÿ̃_d = (f_y − b_fy ẏ̃ − k_fy ỹ) / m_fy,

become desired joint accelerations through Eq. 12 (a q̈_d + n = (ẍ̃_d, ÿ̃_d); this is Eq. 13), and the
computed torque of Eq. 14, τ = M_g q̈_d + C_g − J_gᵀ f_ex, with M_g, C_g, J_g the Schur complements of
Eq. 6 that eliminate the unactuated main mass, makes the legs follow them whatever the main mass does.

Sign of the force term. f_y is the vertical ground reaction on the foot, positive upwards (Eq. 7's
f_imp). The text prints −f_ex,y on the right of Eq. 9; with f_ex,y = f_imp the leg would extend when
pushed, pressing the foot into the ground (measured: Case A then bounces 5.8 m and Case B straightens its
leg within 40 ms), while the reported behaviour (Case A lands softly; a virtual spring that absorbs the
impact, 001 Sec. 4) is that of +f_imp. ``docs/impedance_leg.md`` gives the numbers.

The dynamics terms (M, C and the generalised ground force Jᵀ f_ex) are inputs: the simulation passes
MuJoCo's (``mj_fullM``, ``qfrc_bias``, ``qfrc_constraint``); ``fllwr_gym.impedance_leg.dynamics`` has the
closed form of the single leg, and the tests check that both give the same torques.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from fllwr_gym.impedance_leg.dynamics import relative_kinematics, schur_terms
from fllwr_gym.impedance_leg.params import KNEE_SINGULARITY, ImpedanceParams, LegParams

__all__ = ["ImpedanceController", "LegFilterState", "filter_accelerations"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class LegFilterState:
    """One leg's filter coordinates (Eq. 10) and the Eq. 12 terms at the current state."""

    x: float  # x̃ [m]
    y: float  # ỹ [m]
    xd: float  # ẋ̃ [m/s]
    yd: float  # ẏ̃ [m/s]
    a: Array  # ∂(x_f − x_b, y_f − y_b)/∂(q1, q2) [m]
    n: Array  # ȧ q̇ [m/s²]


def filter_accelerations(params: ImpedanceParams, state: LegFilterState, f_y: float) -> tuple[float, float]:
    """(ẍ̃_d, ÿ̃_d) of the impedance filter, Eq. 9, for the vertical ground reaction f_y [N] on the foot."""
    ax = (-params.b_fx * state.xd - params.k_fx * state.x) / params.m_fx
    ay = (f_y - params.b_fy * state.yd - params.k_fy * state.y) / params.m_fy
    return ax, ay


class ImpedanceController:
    """Eq. 9-14 for ``n_legs`` identical legs whose joints follow one unactuated coordinate (y_b).

    ``qpos``/``qvel`` are ordered ``[y_b, q1, q2 (leg 0), q1, q2 (leg 1), ...]``. The reference posture
    (x_f0 − x_b0, y_f0 − y_b0) is the leg's initial posture from :class:`LegParams`.
    """

    def __init__(self, params: ImpedanceParams, leg: LegParams, n_legs: int = 1) -> None:
        if not isinstance(params, ImpedanceParams):
            raise ValueError(f"params must be an ImpedanceParams, got {params!r}")
        if not isinstance(leg, LegParams):
            raise ValueError(f"leg must be a LegParams, got {leg!r}")
        if n_legs < 1:
            raise ValueError(f"n_legs must be >= 1, got {n_legs!r}")
        self.params = params
        self.leg = leg
        self.n_legs = n_legs
        self.reference, _, _ = relative_kinematics(leg.hip_angle, leg.knee_angle, 0.0, 0.0, leg)

    def leg_state(self, qpos: Array, qvel: Array, i: int) -> LegFilterState:
        """The filter coordinates of leg ``i``."""
        j = 1 + 2 * i
        rel, a, n = relative_kinematics(qpos[j], qpos[j + 1], qvel[j], qvel[j + 1], self.leg)
        vel = a @ qvel[j : j + 2]
        return LegFilterState(
            x=rel[0] - self.reference[0], y=rel[1] - self.reference[1], xd=vel[0], yd=vel[1], a=a, n=n
        )

    def leg_states(self, qpos: Array, qvel: Array) -> list[LegFilterState]:
        """The filter coordinates of every leg."""
        return [self.leg_state(qpos, qvel, i) for i in range(self.n_legs)]

    def desired_joint_accelerations(
        self, qpos: Array, qvel: Array, f_y: Array, states: list[LegFilterState] | None = None
    ) -> Array:
        """q̈_d of all legs (Eq. 13), shape (2 n_legs,). Raises ``FloatingPointError`` at a singular leg."""
        states = self.leg_states(qpos, qvel) if states is None else states
        qdd = np.empty(2 * self.n_legs)
        for i, state in enumerate(states):
            (a11, a12), (a21, a22) = state.a
            det = a11 * a22 - a12 * a21
            # det = −l1 l2 sin q2 (Eq. 12): zero for a straight or folded knee.
            if abs(det) < KNEE_SINGULARITY * self.leg.thigh_length * self.leg.shank_length:
                raise FloatingPointError(
                    f"leg {i} straight or folded: |sin q2| = {abs(math.sin(qpos[2 + 2 * i])):.3f}"
                )
            ax, ay = filter_accelerations(self.params, state, float(f_y[i]))
            rx, ry = ax - state.n[0], ay - state.n[1]
            qdd[2 * i] = (a22 * rx - a12 * ry) / det
            qdd[2 * i + 1] = (a11 * ry - a21 * rx) / det
        return qdd

    def torques(
        self,
        qpos: Array,
        qvel: Array,
        mass: Array,
        bias: Array,
        ground_force: Array,
        f_y: Array,
        states: list[LegFilterState] | None = None,
    ) -> Array:
        """Joint torques of Eq. 14, shape (2 n_legs,) [N·m].

        ``mass`` (nv × nv) and ``bias`` (nv) are M and C of Eq. 1; ``ground_force`` (nv) is the generalised
        ground force Jᵀ f_ex of all feet; ``f_y`` (n_legs) the vertical ground reaction on each foot [N];
        ``states`` the legs' :meth:`leg_states` at (qpos, qvel) if already computed.
        """
        qdd = self.desired_joint_accelerations(qpos, qvel, f_y, states)
        m_g, c_g, q_g = schur_terms(mass, bias, ground_force, 1)
        return m_g @ qdd + c_g - q_g
