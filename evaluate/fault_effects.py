"""The baseline landing with one fault at a time: peak torque, lowest height, safe or not.

    python -m evaluate.fault_effects                       # the vertical paper case (docs/results/faults.md)
    python -m evaluate.fault_effects --case parabolic --seeds 5 --json runs/faults.json

Each row lands the paper case (000 Sec. 5, touchdown start) with the baseline compliance set and one
:class:`fllwr_gym.fllwr.params.faults.Faults` changed from the perfect robot: a dead rocker ("knee") IDU on
each leg in turn, a dead thigh IDU, every IDU at 80 % capacity, a locked rocker and a locked thigh, the
datasheet's sensors (4096-count encoders, 0.25 N·m torque-sensor noise), a 5 % torque-sensor gain error, 2 and
5 ms of latency, IMU noise (``--seeds`` seeds), an IMU pitch bias, ±0.3 m/s of navigation error in v_z and a
payload 0.1 m off centre. Peak torque is the largest IDU torque the joints got [N·m] (the commanded one
beside it), the lowest height that of the body origin [m]; safe: no failure (000 Sec. 6's 200 N·m and
0.2575 m, no bounce, no tip-over).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from fllwr_gym.command_line import cli_main, field, parse
from fllwr_gym.fllwr.params import PAPER_CASES, DescentConditions
from fllwr_gym.fllwr.params.faults import Faults
from fllwr_gym.fllwr.simulation.simulate import simulate_landing
from fllwr_gym.parallel import parallel_map

IMU_NOISE = Faults(imu_noise=0.0035, imu_rate_noise=0.02, imu_accel_noise=0.05)
"""The IMU noise of the table (assumed, a tactical-grade unit at 0.5 kHz: 0.2° of roll and pitch,
0.02 rad/s of rate, 0.05 m/s² of vertical specific force, each one standard deviation per sample)."""


def single_faults(seeds: int) -> dict[str, Faults]:
    """Each single fault of the table by its label (the noisy ones once per seed)."""
    perfect = Faults()
    cases = {"none (perfect robot)": perfect}
    for leg in (1, 2, 3, 4):
        cases[f"dead rocker IDU, leg {leg}"] = perfect.with_idu(leg, "rocker", scale=0.0)
    cases["dead thigh IDU, leg 1"] = perfect.with_idu(1, "thigh", scale=0.0)
    cases["every IDU at 80 % capacity"] = Faults(idu_scale=((0.8, 0.8, 0.8),) * 4)
    cases["locked rocker IDU, leg 1"] = perfect.with_idu(1, "rocker", locked=True)
    cases["locked thigh IDU, leg 1"] = perfect.with_idu(1, "thigh", locked=True)
    for seed in range(seeds):
        cases[f"datasheet sensors (seed {seed})"] = Faults.datasheet_sensors(noise_seed=seed)
    cases["torque sensors +5 % gain"] = Faults(torque_sensor_error=0.05)
    cases["latency 2 ms"] = Faults(latency=0.002)
    cases["latency 5 ms"] = Faults(latency=0.005)
    for seed in range(seeds):
        cases[f"IMU noise (seed {seed})"] = dataclasses.replace(IMU_NOISE, noise_seed=seed)
    cases["IMU pitch bias 1°"] = Faults(imu_bias=(0.0, 0.0175))
    cases["v_z told 0.3 m/s slower"] = Faults(velocity_error=0.3)
    cases["v_z told 0.3 m/s faster"] = Faults(velocity_error=-0.3)
    cases["payload CoM 0.1 m forward"] = Faults(payload_com_offset=(0.1, 0.0, 0.0))
    return cases


def _land(base: DescentConditions, job: tuple[str, Faults]) -> dict:
    label, faults = job
    m = simulate_landing(dataclasses.replace(base, faults=faults)).metrics
    return {
        "fault": label,
        "faults": faults.describe(),
        "peak_torque": m["peak_torque"],
        "peak_command_torque": m["peak_command_torque"],
        "min_body_height": m["min_body_height"],
        "safe": bool(m["success"]),
        "failure_reason": m["failure_reason"],
    }


def fault_effects(case: str = "vertical", seeds: int = 3, n_workers: int | None = 1) -> list[dict]:
    """One row per single fault (:func:`single_faults`) of paper case ``case``."""
    base = PAPER_CASES[case]
    return parallel_map(
        functools.partial(_land, base), list(single_faults(seeds).items()), n_workers, what="fault"
    )


def table(rows: list[dict]) -> str:
    """The rows as a Markdown table."""
    lines = [
        "| fault | peak torque [N·m] | peak command [N·m] | lowest height [m] | safe |",
        "| --- | ---: | ---: | ---: | --- |",
    ]
    for r in rows:
        safe = "yes" if r["safe"] else f"no ({r['failure_reason']})"
        lines.append(
            f"| {r['fault']} | {r['peak_torque']:.1f} | {r['peak_command_torque']:.1f} | "
            f"{r['min_body_height']:.4f} | {safe} |"
        )
    return "\n".join(lines)


@dataclass(frozen=True)
class Args:
    case: Literal["vertical", "parabolic"] = field("vertical", "the paper case (000 Table 3) landed")
    seeds: int = field(3, "seeds of each noisy fault (datasheet sensors, IMU noise)", low=1)
    n_workers: int = field(1, "worker processes", low=1)
    json: Path | None = field(None, "also write the rows here (JSON)", path="output-file")  # noqa: RUF009


@cli_main
def main(argv: list[str] | None = None) -> int:
    args = parse(Args, argv, description=__doc__.split("\n\n")[0])
    rows = fault_effects(args.case, args.seeds, args.n_workers)
    print(f"{args.case} paper case, baseline compliance set, touchdown start; one fault per row:\n")
    print(table(rows))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rows, indent=1) + "\n")
        print(f"\nwrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
