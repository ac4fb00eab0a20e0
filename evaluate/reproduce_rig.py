"""The rig experiments of 000 Sec. 6.2 (Fig. 18-19) as a prediction: experiment vs rig vs flight.

The rig (:mod:`fllwr_gym.fllwr.simulation.rig`: Eq. 32's counterweights and rope, the rail, Earth gravity on
every body, sandy soil from the literature) is fixed from the paper and the literature; nothing in it was
fitted to the numbers below, which appear only here. Both predictions use the documented controller
(``BASELINE_PARAMS``) and the experiments' timeline (release from rest at 2.25 m, t = 0 at the release).
Prints, for each figure 000 Sec. 6.2 gives, the experiment, our rig prediction and our flight prediction
(:func:`fllwr_gym.simulate_landing`, the lunar landing of Sec. 5), then the ablations that explain the
gaps, and writes into ``--out``:

* ``fig18_rig_vertical.png`` / ``fig19_rig_parabolic.png``: (a)-(d) IDU torques of legs 1-4, (e) roll and
  pitch, (f) body position and velocity, in the layout of 000 Fig. 18 (rig solid, flight dashed,
  experiment's numbers marked);
* ``rig_tornado.png``: the sensitivity of the rig's peak thigh torque and lowest height to each assumed rig
  value over its range (:data:`TORNADO`), both experiments;
* ``summary.json``: every number printed.

Signs: 000 reports the experiments' thigh torques and the parabolic pitch as negative; our thigh torque
in compression and our pitch under a forward drift (the body noses down, a positive rotation about +y)
are positive, so both are printed and drawn with the sign flipped (×(−1)) in the "000 sign" rows.

    python -m evaluate.reproduce_rig --out runs/reproduce_rig          (about 20 s; --no-tornado: 6 s)
"""

from __future__ import annotations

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

from fllwr_gym.command_line import cli_main, field, parse
from fllwr_gym.fllwr.params import NOZZLE_CLEARANCE, PAPER_CASES, RobotParams
from fllwr_gym.fllwr.simulation.metrics import PAPER_PITCH_SIGN
from fllwr_gym.fllwr.simulation.rig import (
    RIG_CASES,
    RigParams,
    rig_joint_addresses,
    rig_model,
    simulate_rig_landing,
)
from fllwr_gym.fllwr.simulation.simulate import LandingResult, simulate_landing
from fllwr_gym.provenance import param_info
from fllwr_gym.run_info import run_info

from .reproduce_paper_figures import JOINT_STYLE, JOINTS, LEG_COLOURS

DURATION_AFTER_TOUCHDOWN = 3.5  # s
CALM_VX = 0.01
"""|v_x| under which the horizontal velocity counts as "stabilized to zero" [m/s] (assumed)."""
PAPER_SIGN = PAPER_PITCH_SIGN
"""Our thigh torque and body pitch series × PAPER_SIGN = the sign 000 Sec. 6.2 prints (see the module
docstring; the ``pitch_extreme_deg`` metric is in that sign already)."""

# 000 Sec. 6.2, text of Fig. 18-19. None: the paper gives no number.
EXPERIMENT: dict[str, dict[str, float | None]] = {
    "vertical": {
        "touchdown_time": 1.313,
        "min_body_height": 0.3867,
        "deceleration": 0.192,
        "peak_thigh_torque": -166.6,
        "pitch_extreme_deg": -3.135,
        "z_oscillation": 1.0,  # "lasts about 1 s"
        "vx_zero_time": None,
        "torque_margin": 0.167,
        "height_margin": 0.501,
    },
    "parabolic": {
        "touchdown_time": 1.46,
        "min_body_height": 0.3512,
        "deceleration": 0.189,
        "peak_thigh_torque": -179.4,
        "pitch_extreme_deg": -8.583,
        "z_oscillation": 1.142,
        "vx_zero_time": 1.893,
        "torque_margin": 0.103,
        "height_margin": 0.364,
    },
}

ROWS: tuple[tuple[str, str, str], ...] = (
    ("touchdown_time", "touchdown time [s]", ".3f"),
    ("min_body_height", "lowest body height [m]", ".4f"),
    ("deceleration", "deceleration, TD to v_z = 0 [s]", ".3f"),
    ("peak_thigh_torque", "peak thigh torque, 000 sign [N·m]", ".1f"),
    ("pitch_extreme_deg", "pitch extreme, 000 sign [deg]", ".3f"),
    ("z_oscillation", "z oscillation (settling) [s]", ".3f"),
    ("vx_zero_time", "v_x to zero after TD [s]", ".3f"),
    ("torque_margin", "torque margin [%]", ".1f"),
    ("height_margin", "height margin [%]", ".1f"),
)
EXTRA_ROWS: tuple[tuple[str, str, str], ...] = (
    ("peak_torque", "peak IDU torque, any joint [N·m]", ".1f"),
    ("peak_torque_joint", "joint of that peak", "s"),
    ("peak_thigh_time", "time of peak thigh torque [s]", ".3f"),
    ("bounce_height_mm", "foot bounce [mm]", ".2f"),
    ("min_rope_tension", "least rope tension after TD [N]", ".1f"),
    ("rope_slack_time", "rope slack after TD [s]", ".3f"),
    ("success", "success (our metrics)", "s"),
    ("failure_reason", "failure reason", "s"),
)

TORNADO: dict[str, tuple[float, float]] = {
    "soil_stiffness": (4.4e5, 3.0e6),
    "soil_damping": (0.0, 2000.0),
    "rope_stiffness": (2.0e4, 1.0e6),
    "counterweight_friction": (0.0, 40.0),
    "rail_friction": (0.0, 20.0),
    "rail_carriage_mass": (1.0, 20.0),
    "soil_friction": (0.5, 0.8),
}
"""Each assumed rig value's range (the ones its :class:`RigParams` source names)."""


def _options() -> dict[str, object]:
    return {"start": "release", "duration_after_touchdown": DURATION_AFTER_TOUCHDOWN}


def rig_prediction(case: str, rig: RigParams | None = None) -> LandingResult:
    return simulate_rig_landing(case, rig or RigParams(), **_options())


def flight_prediction(case: str) -> LandingResult:
    return simulate_landing(PAPER_CASES[case], **_options())


def rope_tension(result: LandingResult, rig: RigParams) -> np.ndarray:
    """The rope's tension along a rig landing [N], from the recorded rig joints (k × stretch, ≥ 0)."""
    addresses = rig_joint_addresses(rig_model(rig))
    length = result.qpos[:, addresses["rig_z"][0]] + result.qpos[:, addresses["rig_cw1"][0]]
    return rig.rope_stiffness * np.maximum(0.0, -length)


def figures(result: LandingResult, rig: RigParams | None = None) -> dict[str, object]:
    """The numbers 000 Sec. 6.2 gives, measured on one of our landings (times on the release axis)."""
    m = result.metrics
    td = float(m["touchdown_time"])
    after = result.t >= td
    thigh = result.joint_torque[:, :, 1]
    k, leg = np.unravel_index(int(np.argmax(np.where(after[:, None], np.abs(thigh), -1.0))), thigh.shape)
    fast = np.flatnonzero(after & (np.abs(result.body_vel[:, 0]) >= CALM_VX))
    moving = abs(float(result.conditions.horizontal_velocity)) > 0.0
    values: dict[str, object] = {
        "touchdown_time": td,
        "min_body_height": m["min_body_height"],
        "deceleration": float(m["zero_vz_time"]) - td if m["zero_vz_time"] != -1.0 else math.nan,
        "peak_thigh_torque": PAPER_SIGN * float(thigh[k, leg]),
        "peak_thigh_time": float(result.t[k]),
        "peak_thigh_after_td": float(result.t[k]) - td,
        "touchdown_vx": float(result.body_vel[int(np.argmax(after)), 0]),
        "touchdown_vz": float(m["touchdown_velocity"]),
        "pitch_at_td_deg": PAPER_SIGN * math.degrees(float(result.rpy[int(np.argmax(after)), 1])),
        "pitch_extreme_deg": float(m["pitch_extreme_deg"]),  # the metric is in 000's sign already
        "z_oscillation": m["settling_time"],
        "vx_zero_time": (float(result.t[fast[-1]]) - td if fast.size else 0.0) if moving else None,
        "torque_margin": 1.0 - abs(float(thigh[k, leg])) / RobotParams().torque_limit,
        "height_margin": (float(m["min_body_height"]) - NOZZLE_CLEARANCE) / NOZZLE_CLEARANCE,
        "peak_torque": m["peak_torque"],
        "peak_torque_joint": m["peak_torque_joint"],
        "bounce_height_mm": 1000.0 * float(m["bounce_height"]),
        "success": m["success"],
        "failure_reason": m["failure_reason"],
        "min_rope_tension": None,
        "rope_slack_time": None,
    }
    if rig is not None:
        tension = rope_tension(result, rig)[after]
        values["min_rope_tension"] = float(tension.min())
        values["rope_slack_time"] = float(np.count_nonzero(tension <= 0.0) * (result.t[1] - result.t[0]))
    return values


def _fmt(value: object, fmt: str) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if fmt == "s" or isinstance(value, bool | str):
        return str(value) or "-"
    scale = 100.0 if "%" in fmt else 1.0
    return f"{float(value) * scale:{fmt.replace('%', '')}}"


def _pct(key: str) -> bool:
    return key.endswith("margin")


def table(values: dict[str, dict[str, dict[str, object]]]) -> str:
    """Rows: figures; per case, columns: experiment, rig, flight, rig − experiment."""
    header = f"{'figure':<36}" + "".join(
        f"| {case + ' exp':>15} {'rig':>9} {'flight':>9} {'rig-exp':>9} " for case in values
    )
    lines = [header, "-" * len(header)]
    for key, label, fmt in ROWS:
        fmt = fmt + "%" if _pct(key) else fmt
        line = f"{label:<36}"
        for case, v in values.items():
            exp, rig, flight = EXPERIMENT[case][key], v["rig"][key], v["flight"][key]
            gap = "" if exp is None or rig is None else _fmt(float(rig) - float(exp), fmt)
            line += f"| {_fmt(exp, fmt):>15} {_fmt(rig, fmt):>9} {_fmt(flight, fmt):>9} {gap:>9} "
        lines.append(line)
    lines.append("-" * len(header))
    for key, label, fmt in EXTRA_ROWS:
        line = f"{label:<36}"
        for v in values.values():
            line += f"| {'':>15} {_fmt(v['rig'][key], fmt):>9} {_fmt(v['flight'][key], fmt):>9} {'':>9} "
        lines.append(line)
    return "\n".join(lines)


ABLATIONS: dict[str, RigParams] = {
    "rig (as modelled)": RigParams(),
    "counterweight 1 inertia off": RigParams(counterweight_inertia=False),
    "rig on the flight soil (K_g, B_g, mu 0.8)": RigParams(
        soil_stiffness=12000.0, soil_damping=2000.0, soil_friction=0.8
    ),
    "rig without friction": RigParams(counterweight_friction=0.0, rail_friction=0.0),
    "stiff rope (1e6 N/m)": RigParams(rope_stiffness=1.0e6),
}
ABLATION_KEYS = ("deceleration", "min_body_height", "peak_thigh_torque", "peak_thigh_after_td", "peak_torque",
                 "pitch_extreme_deg", "vx_zero_time", "min_rope_tension", "rope_slack_time")  # fmt: skip
FALL_VARIANTS: dict[str, RigParams] = {
    "rig (as modelled)": RigParams(),
    "no friction": RigParams(counterweight_friction=0.0, rail_friction=0.0),
    "counterweight friction 40 N": RigParams(counterweight_friction=40.0),
    "rail friction 20 N": RigParams(rail_friction=20.0),
}
"""Rig values that act during the 1.4 s fall from 2.25 m (release timeline)."""
FALL_KEYS = ("touchdown_time", "touchdown_vz", "touchdown_vx", "pitch_at_td_deg", "min_body_height",
             "peak_thigh_torque", "pitch_extreme_deg")  # fmt: skip
TOUCHDOWN = {"start": "touchdown", "duration_after_touchdown": DURATION_AFTER_TOUCHDOWN}
"""The ablations start 2 mm above the ground at exactly 000 Table 3's v_z = −2.1 m/s (and v_x): a variant
that changes the fall (friction off, counterweight inertia off) then still lands in the same state."""


def ablation_table(
    rows: dict[str, dict[str, dict[str, object]]], keys: tuple[str, ...] = ABLATION_KEYS
) -> str:
    header = f"{'variant':<44}{'case':<10}" + "".join(f"{k[:14]:>15}" for k in keys)
    lines = [header, "-" * len(header)]
    for name, cases in rows.items():
        for case, v in cases.items():
            cells = "".join(f"{_fmt(v.get(k), '.3f' if 'torque' not in k else '.1f'):>15}" for k in keys)
            lines.append(f"{name:<44}{case:<10}{cells}")
    return "\n".join(lines)


def kinematic_check() -> str:
    """What the experiment's own numbers allow: from touchdown (body at the Table 1 stance, 0.75 m plus the
    foot's radius) to the lowest height at v_z = −2.1 m/s, the compression takes at least Δz / v0 (full
    speed to the bottom, then an instant stop) and 2 Δz / v0 at a constant deceleration."""
    start = 0.75 + RobotParams().foot_radius
    lines = ["Experiment's deceleration against its own stroke (touchdown at z = 0.77 m, v_z = -2.1 m/s):"]
    for case, exp in EXPERIMENT.items():
        stroke = start - float(exp["min_body_height"])
        lines.append(
            f"  {case:<10} stroke {stroke:.3f} m: >= {stroke / 2.1:.3f} s at full speed, "
            f"{2 * stroke / 2.1:.3f} s at constant deceleration; measured {exp['deceleration']} s"
        )
    return "\n".join(lines)


# --- figures ------------------------------------------------------------------------------------------


def _torque_panel(ax, rig: LandingResult, flight: LandingResult, leg: int, exp: dict[str, object]) -> None:
    for j, joint in enumerate(JOINTS):
        ax.plot(rig.t, rig.joint_torque[:, leg, j], JOINT_STYLE[joint], color=LEG_COLOURS[leg], lw=1.6,
                label=f"rig {joint}")  # fmt: skip
    ax.plot(
        flight.t, flight.joint_torque[:, leg, 1], "-", color="grey", lw=0.9, alpha=0.8, label="flight thigh"
    )
    peak = PAPER_SIGN * float(exp["peak_thigh_torque"])  # in our sign
    ax.axhline(
        peak, color="k", ls=":", lw=1.0, label=f"experiment peak thigh {exp['peak_thigh_torque']} N·m (×−1)"
    )
    ax.axvline(float(exp["touchdown_time"]), color="k", lw=0.8, ls="--", label="experiment touchdown")
    limit = RobotParams().torque_limit
    for bound in (limit, -limit):
        ax.axhline(bound, color="grey", lw=0.6, ls="-.")
    ax.set_ylabel("joint torque [N·m] (our sign)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6.5, ncol=2, loc="lower right")


def _attitude_panel(ax, rig: LandingResult, flight: LandingResult, exp: dict[str, object]) -> None:
    ax.plot(rig.t, np.degrees(rig.rpy[:, 0]), color="tab:blue", label="rig roll")
    ax.plot(rig.t, PAPER_SIGN * np.degrees(rig.rpy[:, 1]), color="tab:orange", label="rig pitch (000 sign)")
    ax.plot(flight.t, PAPER_SIGN * np.degrees(flight.rpy[:, 1]), "--", color="tab:orange", lw=0.9,
            label="flight pitch (000 sign)")  # fmt: skip
    ax.axhline(float(exp["pitch_extreme_deg"]), color="k", ls=":", lw=1.0,
               label=f"experiment pitch extreme {exp['pitch_extreme_deg']}°")  # fmt: skip
    ax.set_ylabel("angle [deg]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)


def _motion_panel(ax, rig: LandingResult, flight: LandingResult, exp: dict[str, object], ours: dict) -> None:
    ax.plot(rig.t, rig.body_pos[:, 2], color="tab:blue", label="rig z")
    ax.plot(flight.t, flight.body_pos[:, 2], "--", color="tab:blue", lw=0.9, label="flight z")
    if rig.conditions.horizontal_velocity:
        ax.plot(rig.t, rig.body_pos[:, 0], color="tab:purple", label="rig x")
    low_t = float(exp["touchdown_time"]) + float(exp["deceleration"])
    ax.plot(
        low_t, exp["min_body_height"], "k*", ms=12, label=f"experiment lowest z {exp['min_body_height']} m"
    )
    ax.plot(float(ours["touchdown_time"]) + float(ours["deceleration"]), ours["min_body_height"], "mx", ms=10,
            mew=2, label=f"rig lowest z {float(ours['min_body_height']):.4f} m")  # fmt: skip
    ax.axhline(NOZZLE_CLEARANCE, color="tab:red", ls="--", lw=0.8, label="nozzle clearance")
    ax.set_ylabel("body position [m]")
    ax.grid(alpha=0.3)
    twin = ax.twinx()
    twin.plot(rig.t, rig.body_vel[:, 2], color="tab:green", label="rig v_z")
    twin.plot(flight.t, flight.body_vel[:, 2], "--", color="tab:green", lw=0.9, label="flight v_z")
    if rig.conditions.horizontal_velocity:
        twin.plot(rig.t, rig.body_vel[:, 0], color="tab:olive", label="rig v_x")
        twin.plot(flight.t, flight.body_vel[:, 0], "--", color="tab:olive", lw=0.9, label="flight v_x")
        if exp["vx_zero_time"] is not None:
            twin.axvline(float(exp["touchdown_time"]) + float(exp["vx_zero_time"]), color="tab:olive", ls=":",
                         lw=1.0, label="experiment v_x = 0")  # fmt: skip
    twin.axhline(0.0, color="grey", lw=0.5, ls=":")
    twin.set_ylabel("body velocity [m/s]")
    handles = ax.get_legend_handles_labels()[0] + twin.get_legend_handles_labels()[0]
    ax.legend(handles, [h.get_label() for h in handles], fontsize=6.5, loc="center right", ncol=2)


def figure(case: str, rig: LandingResult, flight: LandingResult, ours: dict, path: Path) -> None:
    exp = EXPERIMENT[case]
    number = 18 if case == "vertical" else 19
    fig = plt.figure(figsize=(13, 12), constrained_layout=True)
    grid = fig.add_gridspec(3, 2)
    letters = "abcdef"
    axes = []
    for leg in range(4):
        ax = fig.add_subplot(grid[leg // 2, leg % 2])
        _torque_panel(ax, rig, flight, leg, exp)
        ax.set_title(f"({letters[leg]}) leg {leg + 1}: side, thigh, rocker IDU torques", fontsize=10)
        axes.append(ax)
    ax = fig.add_subplot(grid[2, 0])
    _attitude_panel(ax, rig, flight, exp)
    ax.set_title("(e) body roll and pitch", fontsize=10)
    axes.append(ax)
    ax = fig.add_subplot(grid[2, 1])
    _motion_panel(ax, rig, flight, exp, ours)
    ax.set_title("(f) body position and velocity", fontsize=10)
    axes.append(ax)
    end = max(float(ours["touchdown_time"]), float(exp["touchdown_time"])) + 2.0
    for ax in axes:
        ax.set_xlim(0.9, end)
        ax.set_xlabel("time since release [s]")
    fig.suptitle(f"{case.capitalize()} landing on the 5-DoF rig (000 Fig. {number}): rig prediction (solid), "
                 "flight prediction (dashed/grey), experiment's numbers (black)")  # fmt: skip
    fig.savefig(path, dpi=110)
    plt.close(fig)


def tornado(base: dict[str, dict[str, object]]) -> dict[str, dict[str, dict[str, tuple[float, float]]]]:
    """Per case, per assumed value: (peak |thigh| torque, lowest height) at the low and the high end, each
    landed in the experiment's stated touchdown state (:data:`TOUCHDOWN`), so that a value acts on the
    landing only (its effect on the fall: :data:`FALL_VARIANTS`)."""
    out: dict[str, dict[str, dict[str, tuple[float, float]]]] = {}
    for case in RIG_CASES:
        out[case] = {}
        for name, (low, high) in TORNADO.items():
            ends = []
            for value in (low, high):
                rig = dataclasses.replace(RigParams(), **{name: value})
                f = figures(simulate_rig_landing(case, rig, **TOUCHDOWN))
                ends.append((abs(float(f["peak_thigh_torque"])), float(f["min_body_height"])))
            out[case][name] = {"low": ends[0], "high": ends[1]}
    return out


def tornado_figure(sens: dict, base: dict[str, dict[str, object]], path: Path) -> None:
    fig, axes = plt.subplots(2, 2, figsize=(13, 8), constrained_layout=True)
    for col, case in enumerate(RIG_CASES):
        for row, (metric, label) in enumerate(
            (("torque", "peak |thigh torque| [N·m]"), ("height", "lowest height [m]"))
        ):
            ax = axes[row, col]
            i = 0 if metric == "torque" else 1
            centre = (
                abs(float(base[case]["peak_thigh_torque"]))
                if i == 0
                else float(base[case]["min_body_height"])
            )
            items = sorted(sens[case].items(), key=lambda kv: abs(kv[1]["high"][i] - kv[1]["low"][i]))
            for y, (name, ends) in enumerate(items):
                lo, hi = ends["low"][i] - centre, ends["high"][i] - centre
                ax.barh(y, lo, left=centre, color="tab:blue", alpha=0.8, label="low end" if y == 0 else None)
                ax.barh(y, hi, left=centre, color="tab:red", alpha=0.8, label="high end" if y == 0 else None)
                low, high = TORNADO[name]
                unit = param_info(RigParams, name).unit
                ax.text(
                    max(centre + lo, centre + hi), y, f"  {low:g} … {high:g} {unit}", va="center", fontsize=7
                )
            ax.set_yticks(range(len(items)), [name for name, _ in items], fontsize=8)
            ax.axvline(centre, color="k", lw=0.8)
            exp = EXPERIMENT[case]["peak_thigh_torque" if i == 0 else "min_body_height"]
            ax.axvline(abs(float(exp)), color="k", ls=":", lw=1.0, label="experiment")
            ax.set_xlabel(label)
            ax.set_title(f"{case}: {label}", fontsize=10)
            ax.grid(alpha=0.3, axis="x")
            ax.legend(fontsize=7, loc="lower right")
            lo_x, hi_x = ax.get_xlim()
            ax.set_xlim(lo_x, hi_x + 0.45 * (hi_x - lo_x))
    fig.suptitle(
        "Sensitivity of the rig prediction to each assumed rig value: bars from the prediction to its value\n"
        "at the low / high end of the range (landed at v_z = -2.1 m/s; 200 N·m is the IDU limit)"
    )
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _json(value: object) -> object:
    if isinstance(value, dict):
        return {str(k): _json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


@dataclass(frozen=True)
class Args:
    out: Path = field(Path("runs/reproduce_rig"), "output folder", path="output")  # noqa: RUF009
    tornado: bool = field(True, "the sensitivity sweep (28 landings); --no-tornado skips it")


@cli_main
def main(argv: list[str] | None = None) -> dict[str, object]:
    args = parse(Args, argv, __doc__.split("\n\n")[0])
    args.out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    values: dict[str, dict[str, dict[str, object]]] = {}
    for case in RIG_CASES:
        rig_result, flight_result = rig_prediction(case), flight_prediction(case)
        values[case] = {"rig": figures(rig_result, RigParams()), "flight": figures(flight_result)}
        path = args.out / ("fig18_rig_vertical.png" if case == "vertical" else "fig19_rig_parabolic.png")
        figure(case, rig_result, flight_result, values[case]["rig"], path)
    print("Experiment (000 Sec. 6.2) vs our rig prediction vs our flight prediction (release at t = 0):\n")
    print(table(values))
    ablations = {
        name: {case: figures(simulate_rig_landing(case, rig, **TOUCHDOWN), rig) for case in RIG_CASES}
        for name, rig in ABLATIONS.items()
    }
    ablations["flight (lunar, 180 kg rigid lander)"] = {
        case: figures(simulate_landing(PAPER_CASES[case], **TOUCHDOWN)) for case in RIG_CASES
    }
    print("\nTouchdown state of the predictions (release at 2.25 m): v_z, v_x [m/s]")
    for case, v in values.items():
        for who in ("rig", "flight"):
            print(f"  {case:<10}{who:<7}{v[who]['touchdown_vz']:+.3f} {v[who]['touchdown_vx']:+.3f}")
    print("\n" + kinematic_check())
    print("\nAblations, each landed at exactly v_z = -2.1 m/s (times after touchdown), the gaps:\n")
    print(ablation_table(ablations))
    fall = {
        name: {case: figures(rig_prediction(case, rig), rig) for case in RIG_CASES}
        for name, rig in FALL_VARIANTS.items()
    }
    print("\nThe fall on the rig (release from 2.25 m at rest; the 000 sign for torque and pitch):\n")
    print(ablation_table(fall, FALL_KEYS))
    summary: dict[str, object] = {
        "experiment": EXPERIMENT,
        "predictions": values,
        "ablations": ablations,
        "fall": fall,
        "kinematic_check": kinematic_check(),
    }
    if args.tornado:
        base = ablations["rig (as modelled)"]
        sens = tornado(base)
        tornado_figure(sens, base, args.out / "rig_tornado.png")
        summary["tornado"] = sens
        print("\nTornado, landed at v_z = -2.1 m/s: peak |thigh torque| [N·m], lowest z [m], low/high:\n")
        for case, rows in sens.items():
            for name, ends in sorted(rows.items(), key=lambda kv: -abs(kv[1]["high"][0] - kv[1]["low"][0])):
                (t0, h0), (t1, h1) = ends["low"], ends["high"]
                print(f"  {case:<10}{name:<24} torque {t0:7.1f} … {t1:7.1f}   height {h0:.4f} … {h1:.4f}")
    summary["run"] = run_info()
    (args.out / "summary.json").write_text(json.dumps(_json(summary), indent=2))
    print(f"\nwrote {args.out}/ in {time.perf_counter() - start:.1f} s")
    return summary


if __name__ == "__main__":
    main()
