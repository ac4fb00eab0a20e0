"""Land the baseline over a grid of descent speeds, payloads and slopes, and count how each landing ends.

The compression the controller plans at full support starts at the body's own vertical velocity and only
decelerates it (:func:`fllwr_gym.fllwr.controller.trajectory.compression_plan`): a slow touchdown plans a
shallower stroke, a fast one stops sooner within d. So no landing of the grid should fail because the
plan asks the legs for less than the body's weight (the feet leave the ground: ``bounced``). The grid:

    python -m evaluate.slow_descents --speeds 0.05 0.1 0.2 0.3 0.5 1.0 1.5 2.1 2.5 3.0 \\
        --payloads 0 70 140 --slopes 0 0.15

prints one row per landing (peak commanded torque, lowest height, bounce, outcome) and a count of the
outcomes; ``--out`` writes the rows as CSV.
"""

from __future__ import annotations

import collections
import csv
import itertools
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fllwr_gym.command_line import cli_main, field, parse, report
from fllwr_gym.fllwr.params import DescentConditions
from fllwr_gym.fllwr.simulation.simulate import simulate_landing


@dataclass(frozen=True)
class Args:
    speeds: tuple[float, ...] = field((0.05, 0.3, 1.0, 2.1, 3.0), "touchdown speeds |v_z| [m/s]")
    payloads: tuple[float, ...] = field((0.0, 140.0), "payloads [kg]")
    slopes: tuple[float, ...] = field((0.0, 0.15), "ground slopes [rad]")
    out: Path | None = field(None, "CSV file for the rows", path="output-file")  # noqa: RUF009


def grid_conditions(speeds, payloads, slopes) -> list[tuple[float, float, float, DescentConditions]]:
    """(speed, payload, slope, conditions) of each landing of the grid (``ValueError`` for a value
    ``DescentConditions`` refuses)."""
    return [
        (
            speed,
            payload,
            slope,
            DescentConditions(vertical_velocity=-float(speed), payload=float(payload), slope=float(slope)),
        )
        for speed, payload, slope in itertools.product(speeds, payloads, slopes)
    ]


def grid_rows(speeds, payloads, slopes) -> list[dict[str, object]]:
    """One row per landing of the grid (the baseline set, flat or sloped ground)."""
    rows = []
    for speed, payload, slope, conditions in grid_conditions(speeds, payloads, slopes):
        result = simulate_landing(conditions)
        m = result.metrics
        plan = result.height_reference[np.isfinite(result.height_reference)]
        rows.append(
            {
                "speed": float(speed),
                "payload": float(payload),
                "slope": float(slope),
                "planned_depth": float(plan.min()) if plan.size else 0.0,
                "peak_command_torque": float(m["peak_command_torque"]),
                "min_body_height": float(m["min_body_height"]),
                "bounce_height": float(m["bounce_height"]),
                "outcome": str(m["failure_reason"]) or "success",
            }
        )
    return rows


@cli_main
def main(argv: list[str] | None = None) -> None:
    args = parse(Args, argv, __doc__)
    try:  # every condition of the grid, before any landing
        grid_conditions(args.speeds, args.payloads, args.slopes)
    except ValueError as error:
        report(f"--speeds, --payloads, --slopes: {error}")
    rows = grid_rows(args.speeds, args.payloads, args.slopes)
    print("| |v_z| [m/s] | payload [kg] | slope [rad] | planned depth [m] | peak cmd [N·m] | lowest [m] | "
          "bounce [mm] | outcome |")  # fmt: skip
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for r in rows:
        print(
            f"| {r['speed']:.2f} | {r['payload']:.0f} | {r['slope']:.2f} | {r['planned_depth']:.3f} | "
            f"{r['peak_command_torque']:.1f} | {r['min_body_height']:.4f} | "
            f"{1000 * r['bounce_height']:.1f} | {r['outcome']} |"
        )
    counts = collections.Counter(r["outcome"] for r in rows)
    print(f"{len(rows)} landings: " + ", ".join(f"{n} {k}" for k, n in counts.most_common()))
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        with args.out.open("w", newline="") as stream:
            writer = csv.DictWriter(stream, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)


if __name__ == "__main__":
    main()
