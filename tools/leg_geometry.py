"""Which IDU a leg geometry loads most in the buffering stroke, and whether the spring lowers the peak.

The paper does not print the leg's dimensions. It states what they do (000 Sec. 3.2): in buffering the
thigh IDU's torque amplitude exceeds the shank's, and the spring between thigh and shank, by taking torque
off the thigh and putting it on the shank, lowers the peak. This tool checks those facts for a geometry
with a quasi-static model of the paper's landing: the body (180 kg) follows the controller's smooth
compression plan (Eq. 21 from 2.1 m/s to rest, :func:`fllwr_gym.fllwr.controller.trajectory.compression_plan`
at ρ = 1) from the touchdown height 0.77 m down to ``--lowest``; each leg pushes a quarter of
m (g + a_plan) straight up through the Table 1 tiptoe; the joint torques are Eq. 14, τ = Jᵀ F + H
(Eq. 7, 12-13), with and without the spring; joint speeds follow the plan's velocity through the IK.

    fllwr leg-geometry                # the chosen geometry and its neighbourhood
    fllwr leg-geometry --hips 0.3 --thighs 0.5 --shanks 1.0

prints one row per geometry: the peak thigh and rocker torques, which is larger and when (after
touchdown), the peak with the spring removed, the largest joint speed, and the knee's range. Dynamics,
ground damping, impedance and the legs' mass are left out: the landing's own figures come from the
simulation (``fllwr reproduce``).
"""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass

import numpy as np

from fllwr_gym.command_line import cli_main, field, parse, user_errors
from fllwr_gym.errors import UsageError
from fllwr_gym.fllwr import kinematics
from fllwr_gym.fllwr.controller.trajectory import BoundaryState, SepticProfile
from fllwr_gym.fllwr.params import IDU_SPEED_LIMIT, LUNAR_GRAVITY, PAPER_PAYLOAD, TABLE1_TIPTOES, RobotParams

TOUCHDOWN_HEIGHT = -TABLE1_TIPTOES[0, 2] + RobotParams().foot_radius
"""Body origin height when the Table 1 feet touch flat ground [m]."""


def with_slack_spring(robot: RobotParams) -> RobotParams:
    """``robot`` with the spring's free length equal to its length at Table 1 (slack in flight)."""
    q0 = kinematics.inverse_kinematics(
        kinematics.body_to_leg(TABLE1_TIPTOES[0], robot.hip_positions[0], robot.hip_rotations[0]), robot.leg
    )
    return dataclasses.replace(robot, spring_rest_length=float(kinematics.spring_length(q0, robot.leg)))


def buffering(robot: RobotParams, speed: float = 2.1, lowest: float = 0.40) -> dict[str, float] | None:
    """The quasi-static buffering figures of ``robot`` (module docstring); None if Table 1 or the stroke
    is out of the leg's reach."""
    mass = robot.robot_mass + PAPER_PAYLOAD
    depth = lowest - TOUCHDOWN_HEIGHT
    duration = 2.0 * abs(depth) / speed
    plan = SepticProfile.plan(BoundaryState(0.0, -speed), BoundaryState(depth), duration)
    times = np.linspace(0.0, duration, 300)
    states = np.array([plan(t) for t in times])
    heights, velocities = TOUCHDOWN_HEIGHT + states[:, 0], states[:, 1]
    force = mass * (LUNAR_GRAVITY + states[:, 2]) / 4.0
    targets = np.column_stack(
        [np.full_like(heights, TABLE1_TIPTOES[0, 0]), np.full_like(heights, TABLE1_TIPTOES[0, 1]),
         robot.foot_radius - heights]
    )  # fmt: skip
    try:
        q = kinematics.inverse_kinematics(
            kinematics.body_to_leg(targets, robot.hip_positions[0], robot.hip_rotations[0]), robot.leg
        )
    except ValueError:
        return None
    if not np.all(np.isfinite(q)):
        return None
    tiptoe_force = np.zeros((heights.size, 3))
    tiptoe_force[:, 1] = force  # leg frame: y_l is the body's z
    legs = np.einsum("tij,ti->tj", kinematics.jacobian(q, robot.leg), tiptoe_force)
    torque = np.abs(legs + kinematics.spring_correction(q, robot.leg))
    speeds = np.abs(np.gradient(q, heights, axis=0) * velocities[:, None])
    knee = np.degrees(q[:, 1] - q[:, 2])
    return {
        "peak_time": float(times[int(np.argmax(torque[:, 1:].max(axis=1)))]),
        "thigh": float(torque[:, 1].max()),
        "rocker": float(torque[:, 2].max()),
        "without_spring": float(np.abs(legs[:, 1:]).max()),
        "speed": float(speeds[:, 1:].max()),
        "knee_min": float(knee.min()),
        "knee_max": float(knee.max()),
    }


@dataclass(frozen=True)
class Args:
    hips: tuple[float, ...] = field((0.40, 0.45, 0.50), "hip offsets |x| = |y| [m]")
    thighs: tuple[float, ...] = field((0.50, 0.525, 0.55), "thigh lengths L_t [m]")
    shanks: tuple[float, ...] = field((0.925, 0.95, 0.975), "shank lengths L_s [m]")
    speed: float = field(2.1, "touchdown speed [m/s] (000 Table 3)", positive=True)
    lowest: float = field(
        0.40,
        "lowest body height of the stroke [m], below the touchdown height (000 Sec. 5: 0.3983)",
        positive=True,
    )


@cli_main
def main(argv: list[str] | None = None) -> None:
    args = parse(Args, argv, __doc__)
    if not args.lowest < TOUCHDOWN_HEIGHT:
        raise UsageError(f"--lowest {args.lowest}: must be below the touchdown height {TOUCHDOWN_HEIGHT:g} m")
    with user_errors(ValueError):  # a geometry RobotParams refuses
        robots = {
            (hip, thigh, shank): with_slack_spring(
                dataclasses.replace(
                    RobotParams(), hip_offset=hip, body_half_width=hip, thigh_length=thigh, shank_length=shank
                )
            )
            for hip, thigh, shank in itertools.product(args.hips, args.thighs, args.shanks)
        }
    print(
        "| hip [m] | L_t [m] | L_s [m] | thigh peak [N·m] | rocker peak [N·m] | larger | peak at [s] | peak "
        "without spring [N·m] | spring lowers the peak | joint speed [rad/s] | knee B [°] |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for (hip, thigh, shank), robot in robots.items():
        row = buffering(robot, args.speed, args.lowest)
        if row is None:
            print(f"| {hip} | {thigh} | {shank} | out of reach | | | | | | | |")
            continue
        peak = max(row["thigh"], row["rocker"])
        print(
            f"| {hip} | {thigh} | {shank} | {row['thigh']:.1f} | {row['rocker']:.1f} | "
            f"{'thigh' if row['thigh'] >= row['rocker'] else 'rocker'} | {row['peak_time']:.3f} | "
            f"{row['without_spring']:.1f} | "
            f"{'yes' if peak < row['without_spring'] else 'no'} | {row['speed']:.2f}"
            f"{' (over the rating)' if row['speed'] > IDU_SPEED_LIMIT else ''} | "
            f"{row['knee_min']:.0f}-{row['knee_max']:.0f} |"
        )


if __name__ == "__main__":
    main()
