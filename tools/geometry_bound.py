"""Quasi-static lower bound on the peak IDU torque of a landing, for a choice of leg geometry.

The least constant torque limit T such that the four legs, each pushing with the largest vertical foot
force that keeps both sagittal IDUs under T (lever arms from Eq. 7, spring from Eq. 12-13), do the work
needed to stop the falling mass (kinetic + potential energy) between 0.75 m and the lowest body height.
Ground damping and dynamics are ignored. Used to choose the geometry in assets/README.md:

    fllwr geometry-bound --hip 0.45 --thigh 0.525 --shank 0.95 --spring 8000

(the defaults are the shipped robot's, ``RobotParams()``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fllwr_gym.command_line import cli_main, field, parse, user_errors
from fllwr_gym.errors import UsageError
from fllwr_gym.fllwr import kinematics
from fllwr_gym.fllwr.params import LUNAR_GRAVITY, TABLE1_TIPTOES, RobotParams

from .leg_geometry import with_slack_spring


def peak_torque_bound(robot: RobotParams, mass: float, speed: float, lowest: float) -> float:
    heights = np.linspace(-TABLE1_TIPTOES[0, 2], lowest, 400)
    targets = np.column_stack(
        [np.full_like(heights, TABLE1_TIPTOES[0, 0]), np.full_like(heights, TABLE1_TIPTOES[0, 1]), -heights]
    )
    q = kinematics.inverse_kinematics(
        kinematics.body_to_leg(targets, robot.hip_positions[0], robot.hip_rotations[0]), robot.leg
    )
    lever = -kinematics.jacobian(q, robot.leg)[
        :, 1, 1:
    ]  # IDU torque per newton of downward push (thigh, rocker)
    spring = kinematics.spring_correction(q, robot.leg)[:, 1:]
    energy = 0.5 * mass * speed**2 + mass * LUNAR_GRAVITY * (heights[0] - lowest)
    low, high = 1.0, 1000.0
    for _ in range(60):
        limit = 0.5 * (low + high)
        with np.errstate(divide="ignore", invalid="ignore"):
            cap = np.where(
                lever > 1e-9,
                (limit - spring) / lever,
                np.where(lever < -1e-9, (-limit - spring) / lever, np.inf),
            )
        force = np.clip(cap.min(axis=1), 0.0, None)
        work = 4.0 * np.trapezoid(force[::-1], heights[::-1])
        low, high = (low, limit) if work >= energy else (limit, high)
    return high


SHIPPED = RobotParams()
"""The shipped robot, whose geometry the flags default to."""


@dataclass(frozen=True)
class Args:
    hip: float = field(SHIPPED.hip_offset, "hip offset |x| = |y| [m]")
    thigh: float = field(SHIPPED.thigh_length, "thigh length [m]")
    shank: float = field(SHIPPED.shank_length, "shank length [m]")
    spring: float = field(SHIPPED.spring_stiffness, "spring stiffness [N/m]")
    mass: float = field(180.0, "landing mass [kg]", positive=True)
    speed: float = field(2.1, "touchdown speed [m/s]", positive=True)
    lowest: float = field(0.398, "lowest body height allowed [m], below the touchdown height", positive=True)


@cli_main
def main(argv: list[str] | None = None) -> None:
    args = parse(Args, argv, __doc__)
    touchdown = float(-TABLE1_TIPTOES[0, 2])
    if not args.lowest < touchdown:
        raise UsageError(f"--lowest {args.lowest}: must be below the touchdown height {touchdown:g} m")
    with user_errors(ValueError):  # a geometry RobotParams refuses, or one the legs cannot reach
        robot = RobotParams(
            hip_offset=args.hip,
            body_half_width=args.hip,
            thigh_length=args.thigh,
            shank_length=args.shank,
            spring_stiffness=args.spring,
        )
        robot = with_slack_spring(robot)  # slack at Table 1 for any geometry, as assets/README.md chooses it
        bound = peak_torque_bound(robot, args.mass, args.speed, args.lowest)
    print(
        f"hip {args.hip} m, thigh {args.thigh} m, shank {args.shank} m, spring {args.spring} N/m: "
        f"peak IDU torque >= {bound:.1f} N·m"
    )


if __name__ == "__main__":
    main()
