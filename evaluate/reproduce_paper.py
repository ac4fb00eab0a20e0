"""Reproduce the FLLWR landing simulations of 000 Sec. 5 (vertical and parabolic landing, Fig. 13-14).

Runs both ``PAPER_CASES`` (180 kg, v_z = −2.1 m/s, v_x = 0 / 0.4 m/s, lunar gravity, K_g = 12000 N/m,
B_g = 2000 N·s/m) through :func:`fllwr_gym.simulate_landing` for 3.5 s after touchdown, prints the
paper's numbers next to ours with the relative difference, and writes into ``--out``:

* ``summary.json``: both cases' metrics, the paper's numbers and the options used;
* ``fig13_vertical.png``: (a1)-(a4) side/thigh/rocker IDU torques of legs 1-4, (b) roll and pitch,
  (c) body height and vertical velocity, in the layout of 000 Fig. 13;
* ``fig14_parabolic.png``: torques of (a) legs 1 & 4 and (b) legs 2 & 3, (c) roll and pitch, (d) body
  position x/z and velocity, in the layout of 000 Fig. 14;
* ``compliance_planning.png``: each leg's commanded thigh/rocker stiffness and damping through the three
  transitions (000 Sec. 4.4, Fig. 11) in the vertical case on uneven ground (:data:`UNEVEN_STEPS` under
  the feet), so that the legs land one after another.

The time axis is absolute, release at t = 0, like the paper's. With ``--start release`` (the default,
the paper's timeline) the body is dropped from rest at 2.25 m; it then touches down at 2.20 m/s, not the
−2.1 m/s of Table 3, which the paper's own 2.25 m release cannot give. ``--start touchdown`` lands at
exactly −2.1 m/s; its times are shifted by the free fall from rest that reaches that speed, so release is
still at t = 0. The simulation is deterministic; there is no seed.

    python -m evaluate.reproduce_paper --out runs/reproduce
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from fllwr_gym.command_line import check_writable, cli_main, field, parse, plain, report
from fllwr_gym.fllwr.controller.force_distribution import SOLVERS
from fllwr_gym.fllwr.params import (
    BASELINE_PARAMS,
    PAPER_CASES,
    ComplianceParams,
    DescentConditions,
)
from fllwr_gym.fllwr.simulation.metrics import LEVEL_TOLERANCE
from fllwr_gym.fllwr.simulation.options import START_GAP
from fllwr_gym.fllwr.simulation.simulate import LandingResult, simulate_landing
from fllwr_gym.param_sets import load_params as load_param_set
from fllwr_gym.param_sets import read_json
from fllwr_gym.run_info import run_info

from .paper_sec5 import PAPER
from .reproduce_paper_figures import figure13, figure14, figure_compliance

DURATION_AFTER_TOUCHDOWN = 3.5  # s: covers the paper's ~3 s return to level in the parabolic case
TIME_KEYS = (
    "touchdown_time",
    "peak_torque_time",
    "min_body_height_time",
    "zero_vz_time",
    "full_support_time",
)

ROWS: tuple[tuple[str, str, str, float], ...] = (
    # (key, label, format, display scale)
    ("touchdown_time", "touchdown time [s]", ".4f", 1.0),
    ("touchdown_velocity", "v_z at touchdown [m/s]", ".3f", 1.0),
    ("peak_torque", "peak IDU torque [N·m]", ".1f", 1.0),
    ("peak_torque_time", "time of peak torque [s]", ".4f", 1.0),
    ("torque_margin", "torque margin [%]", ".1f", 100.0),
    ("min_body_height", "lowest body height [m]", ".4f", 1.0),
    ("min_body_height_time", "time of lowest height [s]", ".4f", 1.0),
    ("zero_vz_time", "v_z = 0 time [s]", ".4f", 1.0),
    ("height_margin", "height margin [%]", ".1f", 100.0),
    ("max_roll_deg", "max |roll| [deg]", ".3f", 1.0),
    ("max_pitch_deg", "max |pitch| [deg]", ".3f", 1.0),
    ("pitch_extreme_deg", "pitch extreme, 000 sign [deg]", ".3f", 1.0),
    ("pitch_level_time", "|pitch| < 0.5° after TD [s]", ".3f", 1.0),
)
OURS_ONLY: tuple[tuple[str, str, str, float], ...] = (
    ("peak_torque_joint", "joint of the peak torque", "s", 1.0),
    ("peak_command_torque", "peak commanded torque [N·m]", ".1f", 1.0),
    ("foot_slip", "foot slip [mm]", ".2f", 1000.0),
    ("bounce_height", "bounce height [mm]", ".2f", 1000.0),
    ("settling_time", "settling time after TD [s]", ".3f", 1.0),
    ("energy_dissipated", "energy dissipated [J]", ".1f", 1.0),
    ("success", "success", "s", 1.0),
    ("failure_reason", "failure reason", "s", 1.0),
)


@dataclass(frozen=True)
class Args:
    out: Path = field(Path("runs/reproduce"), "output folder", path="output")  # noqa: RUF009
    start: Literal["release", "touchdown"] = field(
        "release",
        "release: drop from rest at 2.25 m, the paper's timeline (touches down at 2.20 m/s); "
        "touchdown: start just above the ground at exactly v_z = -2.1 m/s",
    )
    solver: Literal[tuple(sorted(SOLVERS))] = field(  # type: ignore[valid-type]
        "vtlsa", "force distribution of the height/attitude stabilizer"
    )
    params: Path | None = field(  # noqa: RUF009
        None,
        'JSON object of ComplianceParams fields (e.g. {"k2": 900.0}) replacing those of the '
        "baseline set, or a parameter-set file (a sweep's best.json; its first set); unnamed fields keep "
        "their baseline values (default: the baseline set)",
        path="input",
    )


DESCRIPTION = (
    plain(__doc__.split("\n\n")[0])
    + "\n\nWrites summary.json, fig13_vertical.png, fig14_parabolic.png and compliance_planning.png"
    " into --out."
)


def parse_args(argv: list[str] | None = None) -> Args:
    return parse(Args, argv, DESCRIPTION)


def load_params(path: Path | None) -> ComplianceParams:
    """BASELINE_PARAMS with the fields named in the JSON file at ``path`` replaced (validated); a
    parameter-set file (``params`` or ``sets``: :func:`fllwr_gym.param_sets.load_params`) gives its first
    set."""
    if path is None:
        return BASELINE_PARAMS
    data = read_json(path)
    if isinstance(data, dict) and ("params" in data or "sets" in data):
        return load_param_set(path, fill_from_baseline=True)
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a JSON object of ComplianceParams fields")
    known = {f.name for f in dataclasses.fields(ComplianceParams)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ValueError(f"{path}: unknown ComplianceParams fields {unknown}; known: {sorted(known)}")
    try:
        return dataclasses.replace(BASELINE_PARAMS, **data)
    except (TypeError, ValueError) as error:  # a value of the wrong type or out of its range
        raise ValueError(f"{path}: {error}") from None


def release_time_offset(conditions: DescentConditions, start: str) -> float:
    """Time to add to a landing's clock so that t = 0 is a release from rest (the paper's axis) [s]."""
    if start == "release":
        return 0.0
    v_start = math.sqrt(conditions.vertical_velocity**2 - 2.0 * conditions.gravity * START_GAP)
    return v_start / conditions.gravity


def pitch_level_time(result: LandingResult) -> float:
    """Time after the first touchdown from which |pitch| stays below 0.5° [s] (−1: never level at the end)."""
    td = result.metrics["touchdown_time"]
    after = result.t >= td
    tilted = np.flatnonzero(after & (np.abs(result.rpy[:, 1]) >= LEVEL_TOLERANCE))
    if not tilted.size:
        return 0.0
    if tilted[-1] == result.t.size - 1:
        return -1.0
    return float(result.t[tilted[-1] + 1] - td)


def case_values(result: LandingResult, offset: float) -> dict[str, object]:
    """The metrics on the paper's time axis, plus the pitch-only level time."""
    values: dict[str, object] = dict(result.metrics)
    for key in TIME_KEYS:
        if values[key] != -1.0:
            values[key] = float(values[key]) + offset
    values["pitch_level_time"] = pitch_level_time(result)
    return values


def _fmt(value: object, fmt: str, scale: float) -> str:
    if value is None:
        return "-"
    if isinstance(value, tuple):
        return f"<{value[1] * scale:g}"
    if fmt == "s" or isinstance(value, bool | str):
        return str(value) or "-"
    return f"{float(value) * scale:{fmt}}"


def _diff(paper: object, ours: object) -> str:
    if paper is None or isinstance(ours, bool | str):
        return ""
    if isinstance(paper, tuple):
        return "within" if paper[0] <= float(ours) <= paper[1] else "OUTSIDE"
    if float(paper) == 0.0:
        return ""
    return f"{(float(ours) - float(paper)) / abs(float(paper)) * 100.0:+.1f}%"


def table(values: dict[str, dict[str, object]]) -> str:
    names = list(values)
    header = f"{'quantity':<30}" + "".join(
        f"| {name + ' paper':>16} {'ours':>10} {'diff':>8} " for name in names
    )
    lines = [header, "-" * len(header)]
    for key, label, fmt, scale in ROWS:
        line = f"{label:<30}"
        for name in names:
            paper, ours = PAPER[name][key], values[name][key]
            line += f"| {_fmt(paper, fmt, scale):>16} {_fmt(ours, fmt, scale):>10} {_diff(paper, ours):>8} "
        lines.append(line)
    lines.append("-" * len(header))
    for key, label, fmt, scale in OURS_ONLY:
        line = f"{label:<30}"
        for name in names:
            line += f"| {'':>16} {_fmt(values[name][key], fmt, scale):>19} "
        lines.append(line)
    return "\n".join(lines)


# --- main -----------------------------------------------------------------------------------------------


UNEVEN_STEPS = (0.06, 0.03, 0.0, 0.0)
"""Steps under legs 1-4 of the compliance-planning figure [m]: leg 1 lands first, then 2, then 3 and 4."""


def _json_ready(value: object) -> object:
    if isinstance(value, tuple):
        return {"low": value[0], "high": value[1]}
    if isinstance(value, Path):
        return str(value)
    return value


@cli_main
def main(argv: list[str] | None = None) -> dict[str, object]:
    args = parse_args(argv)
    try:
        params = load_params(args.params)
    except (OSError, ValueError, TypeError) as error:  # bad file, bad JSON, unknown or invalid field
        report(f"reproduce_paper: --params: {error}")
    check_writable(args.out)
    results: dict[str, LandingResult] = {}
    values: dict[str, dict[str, object]] = {}
    offsets: dict[str, float] = {}
    for name, conditions in PAPER_CASES.items():
        started = time.perf_counter()
        results[name] = simulate_landing(
            conditions,
            params,
            start=args.start,
            solver=args.solver,
            early_stop=False,
            duration_after_touchdown=DURATION_AFTER_TOUCHDOWN,
        )
        offsets[name] = release_time_offset(conditions, args.start)
        values[name] = case_values(results[name], offsets[name])
        print(f"{name}: simulated {results[name].t[-1]:.2f} s in {time.perf_counter() - started:.1f} s")

    source = "baseline (BASELINE_PARAMS)" if args.params is None else str(args.params)
    print(f"\nstart={args.start}, solver={args.solver}, params: {source}; times since release\n")
    print(table(values))

    figure13(
        results["vertical"],
        values["vertical"],
        PAPER["vertical"],
        offsets["vertical"],
        args.out / "fig13_vertical.png",
    )
    figure14(
        results["parabolic"],
        values["parabolic"],
        PAPER["parabolic"],
        offsets["parabolic"],
        args.out / "fig14_parabolic.png",
    )
    uneven = simulate_landing(
        dataclasses.replace(PAPER_CASES["vertical"], foot_offsets=UNEVEN_STEPS),
        params,
        start=args.start,
        solver=args.solver,
        early_stop=False,
        duration_after_touchdown=DURATION_AFTER_TOUCHDOWN,
    )
    figure_compliance(uneven, UNEVEN_STEPS, args.out / "compliance_planning.png")
    summary = {
        "options": {k: _json_ready(v) for k, v in dataclasses.asdict(args).items()},
        "duration_after_touchdown": DURATION_AFTER_TOUCHDOWN,
        "params": dataclasses.asdict(params),
        "time_offset_s": offsets,
        "cases": {
            name: {
                "conditions": dataclasses.asdict(PAPER_CASES[name]),
                "metrics": results[name].metrics,  # on the simulation's own clock
                "paper_axis": {k: values[name][k] for k in (*TIME_KEYS, "pitch_level_time")},
                "touchdown_detected": [  # per leg, paper axis; None: never detected
                    None if math.isnan(t) else t + offsets[name] for t in results[name].touchdown_detected
                ],
                "paper": {k: _json_ready(v) for k, v in PAPER[name].items()},
            }
            for name in PAPER_CASES
        },
        "run": run_info(),
    }
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(
        f"\nwrote {args.out / 'summary.json'}, fig13_vertical.png, fig14_parabolic.png, "
        "compliance_planning.png"
    )
    return summary


if __name__ == "__main__":
    main()
