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

import argparse
import dataclasses
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from fllwr_gym.controller.force_distribution import SOLVERS
from fllwr_gym.metrics import LEVEL_TOLERANCE
from fllwr_gym.params import (
    BASELINE_PARAMS,
    LEG_NAMES,
    NOZZLE_CLEARANCE,
    PAPER_CASES,
    ComplianceParams,
    DescentConditions,
    RobotParams,
)
from fllwr_gym.simulate import START_GAP, LandingResult, simulate_landing
from fllwr_gym.tuning.cli import cli_main, plain, program, report

DURATION_AFTER_TOUCHDOWN = 3.5  # s: covers the paper's ~3 s return to level in the parabolic case
JOINTS = ("side", "thigh", "rocker")
TIME_KEYS = (
    "touchdown_time",
    "peak_torque_time",
    "min_body_height_time",
    "zero_vz_time",
    "full_support_time",
)

# 000 Sec. 5 (text of Fig. 13-14); None where the paper gives no number. A (low, high) pair is a bound.
PAPER: dict[str, dict[str, object]] = {
    "vertical": {
        "touchdown_time": 1.367,
        "touchdown_velocity": -2.1,
        "peak_torque": 155.0,
        "peak_torque_time": 1.578,
        "torque_margin": 0.225,
        "min_body_height": 0.3983,
        "min_body_height_time": 1.708,
        "zero_vz_time": 1.708,
        "height_margin": (0.3983 - NOZZLE_CLEARANCE) / NOZZLE_CLEARANCE,
        "max_roll_deg": (0.0, 2.0),  # "vary in a small range close to zero"; the issue asks < 2°
        "max_pitch_deg": (0.0, 2.0),
        "pitch_extreme_deg": None,
        "pitch_level_time": None,
    },
    "parabolic": {
        "touchdown_time": 1.367,
        "touchdown_velocity": -2.1,
        "peak_torque": 167.6,
        "peak_torque_time": 1.635,
        "torque_margin": 0.162,
        "min_body_height": 0.3965,
        "min_body_height_time": 1.684,
        "zero_vz_time": 1.684,
        "height_margin": (0.3965 - NOZZLE_CLEARANCE) / NOZZLE_CLEARANCE,
        "max_roll_deg": (0.0, 2.0),  # "remains in the initial value zero"
        "max_pitch_deg": 7.898,
        "pitch_extreme_deg": -7.898,
        "pitch_level_time": 3.0,  # "quickly stabilized to be zero in about 3 s"
    },
}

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
    ("pitch_extreme_deg", "pitch extreme [deg]", ".3f", 1.0),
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
    out: Path = Path("runs/reproduce")
    start: str = "release"  # "release" (000 Sec. 5's timeline) or "touchdown"
    solver: str = "vtlsa"  # force distribution of the stabilizer
    params: Path | None = None  # JSON of ComplianceParams fields; None: BASELINE_PARAMS


def parse_args(argv: list[str] | None = None) -> Args:
    defaults = Args()
    parser = argparse.ArgumentParser(
        prog=program(),
        description=plain(__doc__.split("\n\n")[0]),
        epilog="Writes summary.json, fig13_vertical.png, fig14_parabolic.png and compliance_planning.png "
        "into --out.",
    )
    parser.add_argument(
        "--out", type=Path, default=defaults.out, help=f"output folder (default: {defaults.out})"
    )
    parser.add_argument(
        "--start",
        choices=("release", "touchdown"),
        default=defaults.start,
        help="release: drop from rest at 2.25 m, the paper's timeline (touches down at 2.20 m/s); "
        "touchdown: start just above the ground at exactly v_z = -2.1 m/s (default: %(default)s)",
    )
    parser.add_argument(
        "--solver",
        choices=sorted(SOLVERS),
        default=defaults.solver,
        help="force distribution of the height/attitude stabilizer (default: %(default)s)",
    )
    parser.add_argument(
        "--params",
        type=Path,
        default=None,
        metavar="PATH",
        help='JSON object of ComplianceParams fields (e.g. {"k2": 900.0}) replacing those of the '
        "baseline set; unnamed fields keep their baseline values (default: the baseline set)",
    )
    ns = parser.parse_args(argv)
    return Args(out=ns.out, start=ns.start, solver=ns.solver, params=ns.params)


def load_params(path: Path | None) -> ComplianceParams:
    """BASELINE_PARAMS with the fields named in the JSON file at ``path`` replaced (validated)."""
    if path is None:
        return BASELINE_PARAMS
    data = json.loads(path.read_text())
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a JSON object of ComplianceParams fields")
    known = {f.name for f in dataclasses.fields(ComplianceParams)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ValueError(f"{path}: unknown ComplianceParams fields {unknown}; known: {sorted(known)}")
    return dataclasses.replace(BASELINE_PARAMS, **data)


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


# --- figures ------------------------------------------------------------------------------------------

JOINT_STYLE = {"side": ":", "thigh": "-", "rocker": "--"}
LEG_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red")


def _mark_peak(ax: plt.Axes, paper: dict[str, object], ours: dict[str, object], sign: float) -> None:
    ax.plot(
        paper["peak_torque_time"],
        sign * float(paper["peak_torque"]),
        "k*",
        ms=12,
        label=f"paper peak {paper['peak_torque']:g} N·m @ {paper['peak_torque_time']:g} s",
    )
    ax.plot(
        ours["peak_torque_time"],
        sign * float(ours["peak_torque"]),
        "mx",
        ms=10,
        mew=2,
        label=f"our peak {ours['peak_torque']:.1f} N·m ({ours['peak_torque_joint']})",
    )


def _torque_panel(
    ax: plt.Axes,
    t: np.ndarray,
    result: LandingResult,
    legs: tuple[int, ...],
    paper: dict[str, object],
    ours: dict[str, object],
    limit: float,
) -> None:
    # In the parabolic case legs 1/4 and 2/3 mirror each other about the x-z plane and their thigh and
    # rocker curves coincide: the second leg of a pair is drawn thinner with hollow markers, and the
    # legend names each joint whose curve lies on the first leg's.
    markers = {"side": "o", "thigh": "s", "rocker": "^"}
    for i, leg in enumerate(legs):
        for j, joint in enumerate(JOINTS):
            label = f"leg {leg + 1} {joint}"
            style: dict[str, object] = {"lw": 2.2}
            if i > 0:
                style = {"lw": 0.8, "marker": markers[joint], "ms": 4, "mfc": "none",
                         "markevery": max(1, len(t) // 25)}  # fmt: skip
                first = result.joint_torque[:, legs[0], j]
                if np.allclose(
                    result.joint_torque[:, leg, j], first, rtol=1e-3, atol=1e-3 * np.abs(first).max()
                ):
                    label += f" (coincides with leg {legs[0] + 1})"
            ax.plot(t, result.joint_torque[:, leg, j], JOINT_STYLE[joint], color=LEG_COLOURS[leg],
                    label=label, **style)  # fmt: skip
    for bound in (limit, -limit):
        ax.axhline(bound, color="grey", lw=0.8, ls="-.")
    ax.text(t[0], limit, " IDU limit", va="bottom", fontsize=7, color="grey")
    leg, _, joint = str(ours["peak_torque_joint"]).partition("_")
    peak_leg = LEG_NAMES.index(leg) if leg in LEG_NAMES else -1
    if peak_leg in legs:
        k = int(np.argmin(np.abs(t - float(ours["peak_torque_time"]))))
        sign = 1.0 if result.joint_torque[k, peak_leg, JOINTS.index(joint)] >= 0.0 else -1.0
        _mark_peak(ax, paper, ours, sign)
    ax.set_ylabel("joint torque [N·m]")
    shown = result.joint_torque[:, list(legs)]
    ax.set_ylim(min(-0.1 * limit, 1.15 * shown.min()), max(1.15 * limit, 1.15 * shown.max()))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc="center right")


def _attitude_panel(ax: plt.Axes, t: np.ndarray, result: LandingResult, paper: dict[str, object]) -> None:
    ax.plot(t, np.degrees(result.rpy[:, 0]), label="roll")
    ax.plot(t, np.degrees(result.rpy[:, 1]), label="pitch")
    extreme = paper["pitch_extreme_deg"]
    if extreme is not None:
        ax.axhline(float(extreme), color="k", ls=":", lw=1.0, label=f"paper pitch extreme {extreme}°")
    for bound in (LEVEL_TOLERANCE, -LEVEL_TOLERANCE):
        ax.axhline(math.degrees(bound), color="grey", ls="--", lw=0.6)
    ax.set_ylabel("angle [deg]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)


def mark_lowest(ax: plt.Axes, paper: dict[str, object], ours: dict[str, object]) -> None:
    """Mark the paper's and our lowest body height."""
    ax.plot(
        paper["min_body_height_time"],
        paper["min_body_height"],
        "k*",
        ms=12,
        label=f"paper lowest z {paper['min_body_height']:g} m @ {paper['min_body_height_time']:g} s",
    )
    ax.plot(
        ours["min_body_height_time"],
        ours["min_body_height"],
        "mx",
        ms=10,
        mew=2,
        label=f"our lowest z {ours['min_body_height']:.4f} m",
    )


def _height_panel(
    ax: plt.Axes, t: np.ndarray, result: LandingResult, paper: dict[str, object], ours: dict[str, object]
) -> None:
    ax.plot(t, result.body_pos[:, 2], color="tab:blue", label="body height z")
    ax.axhline(NOZZLE_CLEARANCE, color="tab:red", ls="--", lw=0.8, label="nozzle clearance 0.2575 m")
    mark_lowest(ax, paper, ours)
    ax.set_ylabel("body height [m]")
    ax.grid(alpha=0.3)
    twin = ax.twinx()
    twin.plot(t, result.body_vel[:, 2], color="tab:green", label="v_z")
    twin.axhline(0.0, color="tab:green", lw=0.5, ls=":")
    twin.set_ylabel("vertical velocity [m/s]")
    handles = ax.get_legend_handles_labels()[0] + twin.get_legend_handles_labels()[0]
    ax.legend(handles, [h.get_label() for h in handles], fontsize=7, loc="center right")


def _touchdown_line(axes: list[plt.Axes], ours: dict[str, object]) -> None:
    for ax in axes:
        ax.axvline(float(ours["touchdown_time"]), color="grey", lw=0.6, ls=":")


def figure13(result: LandingResult, ours: dict[str, object], offset: float, path: Path) -> None:
    t = result.t + offset
    paper, limit = PAPER["vertical"], RobotParams().torque_limit
    fig = plt.figure(figsize=(13, 12), constrained_layout=True)
    grid = fig.add_gridspec(3, 2, height_ratios=(1, 1, 1))
    torque_axes = [fig.add_subplot(grid[i // 2, i % 2]) for i in range(4)]
    for leg, ax in enumerate(torque_axes):
        _torque_panel(ax, t, result, (leg,), paper, ours, limit)
        ax.set_title(f"(a{leg + 1}) leg {leg + 1}: side, thigh and rocker IDU torques", fontsize=10)
    ax_att = fig.add_subplot(grid[2, 0])
    _attitude_panel(ax_att, t, result, paper)
    ax_att.set_title("(b) roll and pitch", fontsize=10)
    ax_h = fig.add_subplot(grid[2, 1])
    _height_panel(ax_h, t, result, paper, ours)
    ax_h.set_title("(c) body height and vertical velocity", fontsize=10)
    axes = [*torque_axes, ax_att, ax_h]
    _touchdown_line(axes, ours)
    for ax in axes:
        ax.set_xlabel("time since release [s]")
    fig.suptitle("Vertical landing (000 Fig. 13): 180 kg, v_x = 0, lunar gravity")
    fig.savefig(path, dpi=120)
    plt.close(fig)


def figure14(result: LandingResult, ours: dict[str, object], offset: float, path: Path) -> None:
    t = result.t + offset
    paper, limit = PAPER["parabolic"], RobotParams().torque_limit
    fig, axes = plt.subplots(2, 2, figsize=(13, 9), constrained_layout=True)
    _torque_panel(axes[0, 0], t, result, (0, 3), paper, ours, limit)
    axes[0, 0].set_title("(a) joint torques of legs 1 and 4", fontsize=10)
    _torque_panel(axes[0, 1], t, result, (1, 2), paper, ours, limit)
    axes[0, 1].set_title("(b) joint torques of legs 2 and 3", fontsize=10)
    _attitude_panel(axes[1, 0], t, result, paper)
    axes[1, 0].set_title("(c) roll and pitch", fontsize=10)
    ax = axes[1, 1]
    ax.plot(t, result.body_pos[:, 0], color="tab:purple", label="x")
    ax.plot(t, result.body_pos[:, 2], color="tab:blue", label="z")
    mark_lowest(ax, paper, ours)
    ax.axhline(NOZZLE_CLEARANCE, color="tab:red", ls="--", lw=0.8, label="nozzle clearance 0.2575 m")
    ax.set_ylabel("body position [m]")
    ax.grid(alpha=0.3)
    twin = ax.twinx()
    twin.plot(t, result.body_vel[:, 0], color="tab:purple", ls="--", label="v_x")
    twin.plot(t, result.body_vel[:, 2], color="tab:green", ls="--", label="v_z")
    twin.axhline(0.0, color="grey", lw=0.5, ls=":")
    twin.set_ylabel("body velocity [m/s]")
    handles = ax.get_legend_handles_labels()[0] + twin.get_legend_handles_labels()[0]
    ax.legend(handles, [h.get_label() for h in handles], fontsize=7, loc="center right")
    ax.set_title("(d) body position and velocity", fontsize=10)
    _touchdown_line(list(axes.ravel()), ours)
    for a in axes.ravel():
        a.set_xlabel("time since release [s]")
    fig.suptitle("Parabolic landing (000 Fig. 14): 180 kg, v_x = 0.4 m/s, lunar gravity")
    fig.savefig(path, dpi=120)
    plt.close(fig)


# --- main -----------------------------------------------------------------------------------------------


UNEVEN_STEPS = (0.06, 0.03, 0.0, 0.0)
"""Steps under legs 1-4 of the compliance-planning figure [m]: leg 1 lands first, then 2, then 3 and 4."""


def figure_compliance(result: LandingResult, path: Path) -> None:
    """Stiffness and damping of each leg's thigh/rocker IDUs against time since the first contact."""
    first = result.metrics["touchdown_time"]
    full = result.metrics["full_support_time"]
    p = result.params
    end = full + p.transition3_start + p.transition3_duration + 0.1
    keep = (result.t >= first - 0.02) & (result.t <= end)
    t = (result.t[keep] - first) * 1000.0
    fig, (ax_k, ax_b) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for leg in range(4):
        label = f"leg {leg + 1} (step {UNEVEN_STEPS[leg] * 100:g} cm)"
        ax_k.plot(t, result.stiffness[keep, leg], color=colours[leg], label=label)
        ax_b.plot(t, result.damping[keep, leg], color=colours[leg], label=label)
        for ax in (ax_k, ax_b):
            ax.axvline((result.touchdown_detected[leg] - first) * 1000.0, color=colours[leg], ls=":", lw=1)
    for ax in (ax_k, ax_b):
        ax.axvline((full - first) * 1000.0, color="k", ls="--", lw=1)
        ax.axvline((full + p.transition3_start - first) * 1000.0, color="0.5", ls="--", lw=1)
        ax.grid(alpha=0.3)
    ax_k.annotate("full support: transition 2", ((full - first) * 1000.0, p.k0), xytext=(4, -12),
                  textcoords="offset points", fontsize=8)  # fmt: skip
    ax_b.annotate("transition 3", ((full + p.transition3_start - first) * 1000.0, p.b3), xytext=(4, -12),
                  textcoords="offset points", fontsize=8)  # fmt: skip
    ax_k.set_ylabel("stiffness K [N·m/rad]")
    ax_b.set_ylabel("damping B [N·m·s/rad]")
    ax_b.set_xlabel("time since the first contact [ms] (dotted: each leg's detected touchdown, transition 1)")
    ax_k.legend(fontsize=8, loc="center right")
    ax_k.set_title(
        f"Compliance planning (000 Sec. 4.4): K0 {p.k0:.0f} → 0 → K2 {p.k2:.0f} N·m/rad, "
        f"B0 {p.b0:.1f} → 0 → B2 {p.b2:.1f} → B3 {p.b3:.0f} N·m·s/rad",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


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
    args.out.mkdir(parents=True, exist_ok=True)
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

    figure13(results["vertical"], values["vertical"], offsets["vertical"], args.out / "fig13_vertical.png")
    figure14(
        results["parabolic"], values["parabolic"], offsets["parabolic"], args.out / "fig14_parabolic.png"
    )
    uneven = simulate_landing(
        dataclasses.replace(PAPER_CASES["vertical"], foot_offsets=UNEVEN_STEPS),
        params,
        start=args.start,
        solver=args.solver,
        early_stop=False,
        duration_after_touchdown=DURATION_AFTER_TOUCHDOWN,
    )
    figure_compliance(uneven, args.out / "compliance_planning.png")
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
    }
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(
        f"\nwrote {args.out / 'summary.json'}, fig13_vertical.png, fig14_parabolic.png, "
        "compliance_planning.png"
    )
    return summary


if __name__ == "__main__":
    main()
