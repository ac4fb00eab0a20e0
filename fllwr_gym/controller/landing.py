"""The landing controller of 000 Sec. 4, composed from its parts; it reads only :class:`Sensors`.

Per control tick (4 kHz):

1. **State switching** (Sec. 4.2, :mod:`.phases`): each aerial leg's touchdown is detected (by default
   from the impact's jump of its tiptoe velocity; optionally the paper's virtual tiptoe force of Eq. 19-20
   against the touchdown threshold); the body phase follows.
2. **Trajectory planning** (Sec. 4.3, :mod:`.trajectory`): tiptoes hold Table 1 until full support. At
   full support a level world frame is placed at the body origin (yaw kept), the tiptoes are recorded in
   it, and the body is planned from z = 0 to z = d over T by Eq. 21, starting with the body's estimated
   vertical velocity (the boundary conditions Eq. 22 allows) and ending at rest. Joint references are the
   inverse kinematics of the recorded tiptoes seen from the planned, level body; their rates map the planned
   body velocity through the inverse Jacobian.
3. **Compliance planning** (Sec. 4.4, :mod:`.compliance`): thigh and rocker joints start at (K0, B0);
   transition 1 takes a grounded leg to the zero-tiptoe-force state (K = B = 0, no reference torque: the
   IDUs' net torque is 0 and the leg shrinks passively; the spring is left uncompensated, as the text
   describes the IDU torques going to 0 N·m); transition 2, at full support, to (K2, B2); transition 3,
   ``transition3_start`` later, to B3. A new switch starts from the current value and rate, so
   overlapping transitions stay smooth, with the rate clipped so that no switch leaves the interval
   between the values it switches from and to (:func:`._compiled.bounded_start_rate`). Side joints hold
   (K2, B3) throughout.
4. **Height and attitude stabilizer** (Sec. 4.5, :mod:`.stabilizer`, :mod:`.force_distribution`): during
   full support, PIDs on the estimated height (leg kinematics from the recorded tiptoes; vertical velocity
   from the IMU's acceleration integrated from the navigation's touchdown velocity, pulled towards the
   kinematic estimate) and on IMU roll/pitch give Eq. 29's demand, with the planned body acceleration as
   the inertial term of Eq. 25; the chosen solver splits it into vertical tiptoe forces, mapped to
   reference torques by Eq. 14 (τ_r = Jᵀ F + H).
5. **Joint impedance** (Eq. 18): τ_c = τ_r + K (θ_r − θ) + B (θ̇_r − θ̇) for the 12 IDUs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fllwr_gym import kinematics as K
from fllwr_gym.controller import _compiled as C
from fllwr_gym.controller.compliance import CoefficientSwitch
from fllwr_gym.controller.force_distribution import SOLVERS, distribute
from fllwr_gym.controller.phases import (
    BodyPhase,
    LegPhase,
    detector_index,
    next_body_phase,
    touched_down,
)
from fllwr_gym.controller.stabilizer import PID, joint_impedance, stabilizer_demand
from fllwr_gym.controller.trajectory import BoundaryState, SepticProfile
from fllwr_gym.params import TABLE1_TIPTOES, ComplianceParams, RobotParams
from fllwr_gym.sensors import Sensors

__all__ = ["LandingController", "NominalBody"]


@dataclass(frozen=True)
class NominalBody:
    """What the controller knows of the landing mass (design data, not measurements)."""

    mass: float  # m_b of Eq. 25: robot + payload [kg]
    inertia_xy: tuple[float, float]  # I_bx, I_by about the centre of mass [kg·m²]
    com_offset: tuple[float, float]  # centre of mass in the body frame, x and y [m] (−r_com of Eq. 29)
    gravity: float  # magnitude [m/s²]
    initial_vertical_velocity: float  # v_z when the controller starts, from the lander's navigation [m/s]


VELOCITY_BLEND_TIME = 0.05
"""Time constant with which the vertical-velocity estimate (IMU integration) is pulled towards the leg
kinematics' estimate during full support [s] (assumed: long against the ~2 ms impact transient, when the
feet still move, short against the ~0.35 s compression)."""


class _Coefficient:
    """One impedance coefficient whose value follows the latest smooth switch."""

    def __init__(self, value: float) -> None:
        self._switch: CoefficientSwitch | None = None
        self._constant = value

    def value(self, t: float) -> float:
        return self._constant if self._switch is None else self._switch.value(t)

    def switch_to(self, t: float, target: float, duration: float) -> None:
        start, rate = self.value(t), (0.0 if self._switch is None else self._switch.rate(t))
        rate = C.bounded_start_rate(start, target, duration, rate)  # stay within [start, target]
        self._switch = CoefficientSwitch(t0=t, duration=duration, start=start, end=target, start_rate=rate)


class LandingController:
    """Maps sensor readings to the 12 IDU torque commands, (4, 3) per leg [τs, τt, τr] in N·m."""

    def __init__(
        self,
        robot: RobotParams,
        params: ComplianceParams,
        body: NominalBody,
        control_period: float,
        solver: str = "vtlsa",
        detector: str = "impact",
    ) -> None:
        if solver not in SOLVERS:
            raise ValueError(f"unknown force distribution solver {solver!r}; choose one of {sorted(SOLVERS)}")
        detector_index(detector)
        self.detector = detector
        self.robot, self.params, self.body, self.dt, self.solver = robot, params, body, control_period, solver
        self.leg = robot.leg
        self.hip_pos, self.hip_rot = robot.hip_positions, robot.hip_rotations
        self.q_table1 = K.inverse_kinematics(
            K.body_to_leg(TABLE1_TIPTOES, self.hip_pos, self.hip_rot), self.leg
        )
        self.geometry = C.geometry_array(self.leg)
        self.com_xy = np.asarray(body.com_offset, dtype=float)
        self.inertia_xy = np.asarray(body.inertia_xy, dtype=float)
        self.reset()

    def reset(self) -> None:
        p = self.params
        self.time = 0.0
        self.leg_phase = np.full(4, LegPhase.AERIAL)
        self.body_phase = BodyPhase.LANDING_PREPARATION
        self.touchdown_time = np.full(4, np.nan)
        self.full_support_time = math.nan
        self.stiffness = [_Coefficient(p.k0) for _ in range(4)]
        self.damping = [_Coefficient(p.b0) for _ in range(4)]
        self.transition3_started = False
        self.profile: SepticProfile | None = None
        self.world_tiptoes = np.zeros((4, 3))
        self.height_loop = PID(p.kp_height, p.ki_height, p.kd_height)
        self.attitude_loop = PID(p.kp_attitude, p.ki_attitude, p.kd_attitude, channels=2)
        self.q_ref = self.q_table1.copy()
        self.dq_ref = np.zeros((4, 3))
        self.tau_ref = np.zeros((4, 3))
        self.height_estimate = math.nan
        self.height_reference = math.nan  # the compression plan's z [m], NaN before full support
        self.commanded_stiffness = np.full(4, p.k0)  # thigh/rocker K and B of each leg this tick
        self.commanded_damping = np.full(4, p.b0)
        self.velocity_estimate = self.body.initial_vertical_velocity
        self.virtual_force = np.zeros((4, 3))
        self.tiptoe_velocity: np.ndarray | None = None  # J q̇ of the previous joint sample, leg frames
        self.unreachable = False  # a planned reference left a tiptoe's workspace: the landing cannot go on

    # --- the parts --------------------------------------------------------------------------------------

    def _impacts(self, s: Sensors) -> np.ndarray:
        """The impact detector: legs whose tiptoe velocity relative to the body jumped within one sample."""
        p = self.params
        velocity = C.tiptoe_velocity(s.joint_angle, s.joint_speed, self.geometry)
        jump = (
            np.zeros(4)
            if self.tiptoe_velocity is None
            else np.sqrt(np.sum((velocity - self.tiptoe_velocity) ** 2, axis=1))
        )
        self.tiptoe_velocity = velocity
        others = [max(np.delete(jump, leg)) for leg in range(4)]
        return np.array(
            [
                C.impact(
                    jump[leg],
                    others[leg],
                    self.velocity_estimate,
                    p.touchdown_jump_ratio,
                    p.touchdown_jump_floor,
                    p.touchdown_jump_share,
                )
                for leg in range(4)
            ]
        )

    def _virtual_force_touchdowns(self, s: Sensors) -> np.ndarray:
        """The paper's detector: legs whose virtual tiptoe force (Eq. 19-20) passes the threshold."""
        p = self.params
        tau_virtual = p.virtual_stiffness * (self.q_ref - s.joint_angle) + p.virtual_damping * (
            self.dq_ref - s.joint_speed
        )
        self.virtual_force = C.tiptoe_force(s.joint_angle, tau_virtual, self.geometry)  # Eq. 20
        return touched_down(self.virtual_force[:, 1], p.touchdown_threshold)

    def _detect_touchdown(self, t: float, s: Sensors) -> None:
        p = self.params
        touching = self._impacts(s) if self.detector == "impact" else self._virtual_force_touchdowns(s)
        new = touching & (self.leg_phase == LegPhase.AERIAL)
        for leg in np.flatnonzero(new):
            self.leg_phase[leg] = LegPhase.GROUNDED
            self.touchdown_time[leg] = t
            self.stiffness[leg].switch_to(t, 0.0, p.transition1_duration)  # transition 1
            self.damping[leg].switch_to(t, 0.0, p.transition1_duration)
        phase = next_body_phase(self.body_phase, self.leg_phase)
        if phase == BodyPhase.FULL_SUPPORT and self.body_phase != BodyPhase.FULL_SUPPORT:
            self._start_full_support(t, s)
        self.body_phase = phase

    def _body_state(self, s: Sensors, rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tiptoes in the body frame and the body's velocity in the level world frame (feet not slipping)."""
        omega = np.array([s.roll_rate, s.pitch_rate, 0.0])
        return C.body_state(
            s.joint_angle, s.joint_speed, self.hip_pos, self.hip_rot, self.geometry, rotation, omega
        )

    def _start_full_support(self, t: float, s: Sensors) -> None:
        p = self.params
        self.full_support_time = t
        rotation = C.rotation(s.roll, s.pitch)
        p_body, _ = self._body_state(s, rotation)
        self.world_tiptoes = (rotation @ p_body.T).T  # level world frame at the body origin (Sec. 4.3)
        # Start the compression at the constant deceleration that would stop the body over d, so the legs
        # brake from the first tick (where their lever arms are short) instead of ramping up from zero.
        v0 = self.velocity_estimate
        a0 = v0 * v0 / (2.0 * abs(p.compression)) if p.compression < 0.0 else 0.0
        self.profile = SepticProfile.plan(
            BoundaryState(0.0, velocity=v0, acceleration=a0),
            BoundaryState(p.compression),
            p.compression_duration,
            t0=t,
        )
        self.height_loop.reset()
        self.attitude_loop.reset()
        for leg in range(4):  # transition 2
            self.stiffness[leg].switch_to(t, p.k2, p.transition2_duration)
            self.damping[leg].switch_to(t, p.b2, p.transition2_duration)

    def _plan_full_support(self, t: float, s: Sensors) -> None:
        p = self.params
        if not self.transition3_started and t >= self.full_support_time + p.transition3_start:
            self.transition3_started = True
            for leg in range(4):
                self.damping[leg].switch_to(t, p.b3, p.transition3_duration)
        z_ref, vz_ref, az_ref = self.profile(t)
        self.height_reference = z_ref
        q_ref, dq_ref, reachable = C.references(
            self.world_tiptoes, z_ref, vz_ref, self.hip_pos, self.hip_rot, self.geometry
        )
        if not reachable:
            self.unreachable = True
            return
        self.q_ref, self.dq_ref = q_ref, dq_ref

        rotation = C.rotation(s.roll, s.pitch)
        p_body, body_velocity = self._body_state(s, rotation)
        height = float(np.mean(self.world_tiptoes[:, 2] - (rotation @ p_body.T)[2]))
        self.height_estimate = height
        self.velocity_estimate += (body_velocity[2] - self.velocity_estimate) * self.dt / VELOCITY_BLEND_TIME
        # Eq. 27 plus the planned acceleration: Eq. 25 balances the leg forces against gravity *and* the
        # inertial force of the planned motion, so the compression's deceleration is commanded, not lagged.
        z_accel = az_ref + self.height_loop(z_ref - height, vz_ref - self.velocity_estimate, self.dt)[0]
        angular_accel = self.attitude_loop(
            np.array([-s.roll, -s.pitch]), np.array([-s.roll_rate, -s.pitch_rate]), self.dt
        )
        demand = stabilizer_demand(self.body.mass, self.inertia_xy, z_accel, angular_accel, self.body.gravity)
        tiptoes_xy = p_body[:, :2] - self.com_xy
        if self.solver == "vtlsa":
            forces = C.vtlsa(tiptoes_xy, demand)
        else:
            forces = distribute(tiptoes_xy, demand, self.solver)
        self.tau_ref = C.vertical_force_torques(s.joint_angle, forces, self.hip_rot, self.geometry)  # Eq. 14

    # --- the loop ---------------------------------------------------------------------------------------

    def _estimate_velocity(self, s: Sensors) -> None:
        """Vertical velocity: the IMU's acceleration integrated from the navigation's initial value."""
        self.velocity_estimate += (s.vertical_accel - self.body.gravity) * self.dt

    def __call__(self, t: float, s: Sensors) -> np.ndarray:
        self.time = t
        self._estimate_velocity(s)
        if self.body_phase != BodyPhase.FULL_SUPPORT:
            self._detect_touchdown(t, s)
        if self.body_phase == BodyPhase.FULL_SUPPORT:
            self._plan_full_support(t, s)
            if self.unreachable:
                return np.zeros((4, 3))  # void: the caller ends the landing on ``unreachable``
        p = self.params
        stiffness = np.empty((4, 3))
        damping = np.empty((4, 3))
        stiffness[:, 0], damping[:, 0] = p.k2, p.b3  # side joints (Sec. 4.4)
        for leg in range(4):
            stiffness[leg, 1:] = self.commanded_stiffness[leg] = self.stiffness[leg].value(t)
            damping[leg, 1:] = self.commanded_damping[leg] = self.damping[leg].value(t)
        return joint_impedance(
            self.tau_ref, stiffness, damping, self.q_ref, s.joint_angle, self.dq_ref, s.joint_speed
        )
