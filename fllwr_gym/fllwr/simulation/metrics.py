"""Landing metrics from a simulated landing's time series (definitions from 000 Sec. 5-6).

Torque margin = 1 − peak |τ| / 200 N·m (000 Sec. 5: 155 N·m ↔ 22.5 %); height margin =
(h_min − 0.2575 m) / 0.2575 m (000 Sec. 6); joint speed margin = 1 − peak |θ̇| / 5.236 rad/s, the IDU's
rated speed (000 Sec. 2.3). Every metric is a finite float, bool or str: an event that did not happen
(no touchdown, never settled) reads −1.0, so failed landings never carry NaN.

**Joint speed.** ``peak_joint_speed`` is the largest |θ̇| of any of the twelve IDU joints (side θs, thigh
θt, rocker θr = thigh + knee, 000's angles) from the first contact on, from the recorded joint angles:
(θ_k − θ_{k−1}) / (t_k − t_{k−1}) is MuJoCo's own joint velocity after step k (its Euler integrator
moves each hinge by qvel·dt), the ground truth, whatever the controller's sensors read. The IDU model
(:func:`fllwr_gym.fllwr.hardware.actuation.deliverable_torque`) stops motoring at the rated speed but keeps
braking at any speed, as a back-driven gearbox does: the ground can push a joint past its rating. So the
rating is judged as a requirement on the landing, not enforced by the model: a landing whose peak exceeds
``RobotParams.speed_limit`` fails as ``joint_overspeed``.

**Settled.** A tick after the first contact is settled when the body origin's height lies within
:data:`SETTLE_HEIGHT_TOLERANCE` of its height at the end of the simulated window and its vertical
speed within :data:`SETTLE_SPEED`; the landing is ``settled`` when every tick of the window's last
:data:`SETTLE_HOLD` is, and ``settling_time`` is then the time after the first contact from which on
every tick is settled (−1 if the landing never settled). A landing that has not settled by the end of
its window (``SimulationOptions.duration_after_touchdown``) fails as ``not_settled``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from fllwr_gym.fllwr.model.terrain import Terrain
from fllwr_gym.fllwr.params import LEG_NAMES, NOZZLE_CLEARANCE, RobotParams
from fllwr_gym.fllwr.simulation.stopping import CALM_SPEED, SETTLE_TIME

if TYPE_CHECKING:
    from fllwr_gym.fllwr.simulation.result import LandingResult

__all__ = [
    "BOUNCE_LIMIT",
    "FAILURE_REASONS",
    "LEG_QPOS",
    "LEVEL_TOLERANCE",
    "PAPER_PITCH_SIGN",
    "SETTLE_HEIGHT_TOLERANCE",
    "SETTLE_HOLD",
    "SETTLE_SPEED",
    "flagged_runs",
    "joint_speeds",
    "landing_metrics",
]

BOUNCE_LIMIT = 0.005
"""A foot that rises more than this above where it touched down has bounced: the landing fails [m]
(assumed; low-damping 'solutions' that hop must not count as safe, ../shared/DESIGN.md)."""
LEVEL_TOLERANCE = math.radians(0.5)
"""Roll/pitch within which the body counts as level (the 0.5° level criterion) [rad]."""
PAPER_PITCH_SIGN = -1.0
"""Our body pitch (``LandingResult.rpy[:, 1]``, about +y: nose down when the body moves along +x) times
this is pitch in 000's sign (its parabolic landing, moving along +x, pitches to −7.898°, Sec. 5). Every
reported pitch (the ``pitch_extreme_deg`` metric, tables, plots) is in 000's sign."""
SETTLE_HEIGHT_TOLERANCE = 0.005
"""Body height band around its final value within which the landing counts as settled [m] (assumed:
BOUNCE_LIMIT's 5 mm, 2 % of the nozzle clearance)."""
SETTLE_SPEED = 0.02
"""Body vertical speed under which the landing counts as settled [m/s] (assumed: a hundredth of the
paper's 2.1 m/s touchdown; at least :data:`~fllwr_gym.fllwr.simulation.stopping.CALM_SPEED`, so a landing the
early stop ends as calm has settled)."""
SETTLE_HOLD = SETTLE_TIME
"""How long before the end of its window a landing must have been settled to count as settled [s]:
the early stop's calm hold, :data:`~fllwr_gym.fllwr.simulation.stopping.SETTLE_TIME` (0.2 s, assumed).
SETTLE_SPEED × SETTLE_HOLD = 4 mm lies inside SETTLE_HEIGHT_TOLERANCE, so a hold at SETTLE_SPEED or slower
keeps the height band too (what the outcome-decided stop checks,
:mod:`fllwr_gym.fllwr.simulation.stopping`)."""
assert CALM_SPEED <= SETTLE_SPEED and SETTLE_SPEED * SETTLE_HOLD < SETTLE_HEIGHT_TOLERANCE
LEG_QPOS = slice(7, 19)
"""The qpos columns of the legs' joints (``ModelIndex.leg_qpos``: [side, thigh, knee] per leg, after the
free joint's 7), the robot's joints coming first in every scene (``simulate.Scenario``)."""
FAILURE_REASONS = (
    "no_touchdown",
    "torque_saturated",
    "height_violation",
    "bounced",
    "joint_overspeed",
    "not_settled",
)
"""The failure reasons :func:`landing_metrics` judges from the series, in the order it checks them (the
loop's stop reasons, e.g. ``diverged``, ``tipped_over``, ``body_hit_ground``, come first)."""
NEVER = -1.0
JOINTS = ("side", "thigh", "rocker")


def joint_speeds(result: LandingResult) -> np.ndarray:
    """The twelve IDU joints' speeds [rad/s] (000's angles: side, thigh, rocker = thigh + knee), shape
    (T − 1, 4, 3), row r − 1 the speed after step r: the recorded angles' difference quotients, which
    are MuJoCo's joint velocities (module docstring)."""
    q = result.qpos[:, LEG_QPOS].reshape(-1, 4, 3)
    angles = np.concatenate([q[:, :, :2], (q[:, :, 1] + q[:, :, 2])[:, :, None]], axis=2)
    return np.diff(angles, axis=0) / np.diff(result.t)[:, None, None]


def _joint_speed_metrics(result: LandingResult, after: np.ndarray, limit: float) -> dict[str, float | str]:
    """``peak_joint_speed`` [rad/s], its joint and time, and ``joint_speed_margin`` (1 − peak / rating)
    from the first contact on (0, '' and −1 before any contact)."""
    speed = np.abs(joint_speeds(result)) if result.t.size > 1 else np.zeros((0, 4, 3))
    rows = np.flatnonzero(after[1:])
    if not rows.size:
        peak, joint, when = 0.0, "", NEVER
    else:
        flat = speed[rows].reshape(rows.size, 12)
        row, column = divmod(int(np.argmax(flat)), 12)
        leg, j = divmod(column, 3)
        peak, joint, when = (
            float(flat[row, column]),
            f"{LEG_NAMES[leg]}_{JOINTS[j]}",
            float(result.t[rows[row] + 1]),
        )
    return {
        "peak_joint_speed": peak,
        "peak_joint_speed_joint": joint,
        "peak_joint_speed_time": when,
        "joint_speed_margin": 1.0 - peak / limit,
    }


def _settle_metrics(
    result: LandingResult, after: np.ndarray, first_contact: float
) -> dict[str, float | bool]:
    """``settled``, ``settling_time`` [s after the first contact] and ``settle_excess`` [-]: over the
    window's last SETTLE_HOLD, the largest of |z − z_end| / SETTLE_HEIGHT_TOLERANCE and |v_z| /
    SETTLE_SPEED, minus 1 (≤ 0 exactly when settled; module docstring)."""
    t, z, vz = result.t, result.body_pos[:, 2], result.body_vel[:, 2]
    ratio = np.maximum(np.abs(z - z[-1]) / SETTLE_HEIGHT_TOLERANCE, np.abs(vz) / SETTLE_SPEED)
    tail = after & (t >= t[-1] - SETTLE_HOLD)
    long_enough = t[-1] - first_contact >= SETTLE_HOLD
    excess = float(ratio[tail].max()) - 1.0 if long_enough else max(float(ratio[after].max()) - 1.0, 1.0)
    settled = long_enough and excess <= 0.0
    unsettled = np.flatnonzero(after & (ratio > 1.0))
    settling = float(t[unsettled[-1]] - first_contact) if unsettled.size else 0.0
    return {"settled": settled, "settling_time": settling if settled else NEVER, "settle_excess": excess}


def _compression_metrics(result: LandingResult) -> dict[str, float]:
    """How the body followed the active compression (Eq. 21-22) planned at full support: the plan's own
    lowest point against d (``plan_overshoot`` > 0: the septic plan itself dips below d), the body's
    (``compression_overshoot`` > 0: the body went below d), and the largest tracking error between them
    (``compression_tracking_error``), all in metres of body z relative to its height at full support.
    −1 when full support was never reached."""
    planned = np.isfinite(result.height_reference)
    if not planned.any():
        return {"plan_overshoot": NEVER, "compression_overshoot": NEVER, "compression_tracking_error": NEVER}
    start = int(np.argmax(planned))
    # Row r holds the plan of tick r, which saw the state of one step earlier: the body of row r - 1.
    body = result.body_pos[max(start - 1, 0) : -1, 2]
    plan = result.height_reference[start : start + body.size]
    relative = body - body[0]
    d = result.params.compression
    return {
        "plan_overshoot": float(d - plan.min()),
        "compression_overshoot": float(d - relative.min()),
        "compression_tracking_error": float(np.abs(relative - plan).max()),
    }


def landing_metrics(
    result: LandingResult,
    *,
    robot: RobotParams,
    first_contact: float,
    failure: str,
    energy_dissipated: float,
    full_support_time: float,
) -> dict[str, float | bool | str]:
    t = result.t
    c = result.conditions
    limit = robot.torque_limit
    metrics: dict[str, float | bool | str] = {}
    touched = not math.isnan(first_contact) and t.size > 0
    after = t >= first_contact if touched else np.zeros(t.shape, bool)

    if t.size:
        # the first tick of the largest |τ| and, in it, the first joint (row-major order: leg, joint)
        tau = np.abs(result.joint_torque.reshape(t.size, 12))
        row, column = divmod(int(np.argmax(tau)), 12)
        leg, joint = divmod(column, 3)
        metrics["peak_torque"] = float(tau[row, column])
        metrics["peak_torque_time"] = float(t[row])
        metrics["peak_torque_joint"] = f"{LEG_NAMES[leg]}_{JOINTS[joint]}"
        metrics["peak_command_torque"] = float(np.abs(result.command_torque).max())
    else:
        metrics.update(peak_torque=0.0, peak_torque_time=NEVER, peak_torque_joint="", peak_command_torque=0.0)
    metrics["torque_margin"] = 1.0 - metrics["peak_torque"] / limit

    # Nozzle clearance: the body origin above the ground straight below it (plane, step or rock).
    height = Terrain.from_conditions(c).height_above(result.body_pos)
    if touched and after.any():
        k = int(np.argmin(np.where(after, height, np.inf)))
        metrics["min_body_height"] = float(height[k])
        metrics["min_body_height_time"] = float(t[k])
        roll, pitch = result.rpy[after, 0], result.rpy[after, 1]
        metrics["max_roll_deg"] = float(np.degrees(np.abs(roll).max()))
        metrics["max_pitch_deg"] = float(np.degrees(np.abs(pitch).max()))
        metrics["pitch_extreme_deg"] = PAPER_PITCH_SIGN * float(np.degrees(pitch[np.argmax(np.abs(pitch))]))
        vz = result.body_vel[:, 2]
        rising = np.flatnonzero(after & (vz >= 0.0))
        metrics["zero_vz_time"] = float(t[rising[0]]) if rising.size else NEVER
        tilted = np.flatnonzero(
            after & (np.maximum(np.abs(result.rpy[:, 0]), np.abs(result.rpy[:, 1])) > LEVEL_TOLERANCE)
        )
        metrics["level_time"] = float(t[tilted[-1]] - first_contact) if tilted.size else 0.0
        metrics.update(_settle_metrics(result, after, first_contact))
        metrics["touchdown_velocity"] = float(result.body_vel[np.argmax(after), 2])
    else:
        metrics.update(
            min_body_height=float(height.min()) if t.size else NEVER,
            min_body_height_time=NEVER,
            max_roll_deg=0.0,
            max_pitch_deg=0.0,
            pitch_extreme_deg=0.0,
            zero_vz_time=NEVER,
            level_time=NEVER,
            settled=False,
            settling_time=NEVER,
            settle_excess=1.0,
            touchdown_velocity=0.0,
        )
    metrics["height_margin"] = (metrics["min_body_height"] - NOZZLE_CLEARANCE) / NOZZLE_CLEARANCE
    metrics.update(_joint_speed_metrics(result, after, robot.speed_limit))
    metrics.update(_compression_metrics(result))
    metrics["touchdown_time"] = float(first_contact) if touched else NEVER
    metrics["full_support_time"] = NEVER if math.isnan(full_support_time) else float(full_support_time)

    bounce, slip = 0.0, 0.0
    for leg in range(4 if t.size else 0):
        force = result.foot_force[:, leg]
        first = int(np.argmax(force > 0.0))
        if not force[first] > 0.0:  # never in contact
            continue
        foot = result.foot_pos[first:, leg]
        airborne = force[first:] <= 0.0
        if airborne.any():
            bounce = max(bounce, float((foot[airborne, 2] - foot[0, 2]).max()))
        # the largest horizontal distance from where it touched down (the norm's own arithmetic: the
        # square root of dx² + dy², taken of the largest square, as the root is monotonic)
        dx, dy = foot[:, 0] - foot[0, 0], foot[:, 1] - foot[0, 1]
        slip = max(slip, float(np.sqrt((dx * dx + dy * dy).max())))
    metrics["bounce_height"] = max(bounce, 0.0)
    metrics["foot_slip"] = slip
    metrics["energy_dissipated"] = float(energy_dissipated) if math.isfinite(energy_dissipated) else 0.0
    metrics["duration"] = float(t[-1]) if t.size else 0.0

    reason = failure
    if not reason and not touched:
        reason = "no_touchdown"
    if not reason and metrics["peak_command_torque"] > limit:
        reason = "torque_saturated"
    if not reason and metrics["min_body_height"] <= NOZZLE_CLEARANCE:
        reason = "height_violation"
    if not reason and metrics["bounce_height"] > BOUNCE_LIMIT:
        reason = "bounced"
    if not reason and metrics["peak_joint_speed"] > robot.speed_limit:
        reason = "joint_overspeed"
    if not reason and not metrics["settled"]:
        reason = "not_settled"
    metrics["success"] = reason == ""
    metrics["failure_reason"] = reason
    return metrics


def flagged_runs(
    values: Sequence[float], flags: Sequence[bool], step: float | None = None
) -> list[tuple[float, float]]:
    """Runs of consecutive flagged values on a uniform grid, as (first, last) pairs in grid order.

    A run of one value comes back as (v, v): the paper's "[−1.25, −0.55] ∪ {−0.45} ∪ {−0.4}" is
    ``[(-0.55, -1.25), (-0.45, -0.45), (-0.4, -0.4)]`` up to order.
    """
    if len(values) != len(flags):
        raise ValueError(f"values and flags differ in length: {len(values)} != {len(flags)}")
    if step is None:
        step = float(np.median(np.abs(np.diff(values)))) if len(values) > 1 else 0.0
    runs: list[tuple[float, float]] = []
    start = None
    for i, (value, flag) in enumerate(zip(values, flags, strict=True)):
        contiguous = i > 0 and abs(value - values[i - 1]) <= 1.5 * step
        if flag and start is not None and contiguous:
            continue
        if start is not None:
            runs.append((values[start], values[i - 1]))
            start = None
        if flag:
            start = i
    if start is not None:
        runs.append((values[start], values[-1]))
    return runs
