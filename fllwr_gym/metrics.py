"""Landing metrics from a simulated landing's time series (definitions from 000 Sec. 5-6).

Torque margin = 1 − peak |τ| / 200 N·m (000 Sec. 5: 155 N·m ↔ 22.5 %); height margin =
(h_min − 0.2575 m) / 0.2575 m (000 Sec. 6). Every metric is a finite float, bool or str: an event that
did not happen (no touchdown, never settled) reads −1.0, so failed landings never carry NaN.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from fllwr_gym.params import LEG_NAMES, NOZZLE_CLEARANCE, RobotParams
from fllwr_gym.terrain import Terrain

if TYPE_CHECKING:
    from fllwr_gym.simulate import LandingResult

__all__ = ["BOUNCE_LIMIT", "LEVEL_TOLERANCE", "PAPER_PITCH_SIGN", "flagged_runs", "landing_metrics"]

BOUNCE_LIMIT = 0.005
"""A foot that rises more than this above where it touched down has bounced: the landing fails [m]
(assumed; low-damping 'solutions' that hop must not count as safe, ../shared/DESIGN.md)."""
LEVEL_TOLERANCE = math.radians(0.5)
"""Roll/pitch within which the body counts as level (the issue's 0.5° criterion) [rad]."""
PAPER_PITCH_SIGN = -1.0
"""Our body pitch (``LandingResult.rpy[:, 1]``, about +y: nose down when the body moves along +x) times
this is pitch in 000's sign (its parabolic landing, moving along +x, pitches to −7.898°, Sec. 5). Every
reported pitch (the ``pitch_extreme_deg`` metric, tables, plots) is in 000's sign."""
SETTLE_HEIGHT_TOLERANCE = 0.005
"""Body height band around its final value within which the landing counts as settled [m] (assumed)."""
NEVER = -1.0
JOINTS = ("side", "thigh", "rocker")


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
    height = result.body_pos[:, 2] - Terrain.from_conditions(c).height(result.body_pos[:, :2])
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
        unsettled = np.flatnonzero(
            after & ((np.abs(height - height[-1]) > SETTLE_HEIGHT_TOLERANCE) | (np.abs(vz) > 0.02))
        )
        metrics["settling_time"] = float(t[unsettled[-1]] - first_contact) if unsettled.size else 0.0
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
            settling_time=NEVER,
            touchdown_velocity=0.0,
        )
    metrics["height_margin"] = (metrics["min_body_height"] - NOZZLE_CLEARANCE) / NOZZLE_CLEARANCE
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
