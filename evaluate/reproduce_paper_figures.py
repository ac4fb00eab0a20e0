"""The figures of :mod:`evaluate.reproduce_paper`: 000 Fig. 13 (vertical landing), Fig. 14 (parabolic
landing) and the compliance planning of 000 Sec. 4.4 on uneven ground, each drawn from a
:class:`~fllwr_gym.fllwr.simulation.simulate.LandingResult`, the values ``reproduce_paper.case_values`` read
off it and the paper's numbers (``reproduce_paper.PAPER``)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from fllwr_gym.fllwr.params import LEG_NAMES, NOZZLE_CLEARANCE, RobotParams
from fllwr_gym.fllwr.simulation.metrics import LEVEL_TOLERANCE, PAPER_PITCH_SIGN
from fllwr_gym.fllwr.simulation.simulate import LandingResult

__all__ = ["figure13", "figure14", "figure_compliance"]

JOINTS = ("side", "thigh", "rocker")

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
    ax.plot(t, PAPER_PITCH_SIGN * np.degrees(result.rpy[:, 1]), label="pitch (000's sign)")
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
    ax.axhline(
        NOZZLE_CLEARANCE, color="tab:red", ls="--", lw=0.8, label=f"nozzle clearance {NOZZLE_CLEARANCE:g} m"
    )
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


def figure13(
    result: LandingResult, ours: dict[str, object], paper: dict[str, object], offset: float, path: Path
) -> None:
    """000 Fig. 13's layout: the vertical landing ``result`` against ``paper``'s numbers."""
    t = result.t + offset
    limit = RobotParams().torque_limit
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


def figure14(
    result: LandingResult, ours: dict[str, object], paper: dict[str, object], offset: float, path: Path
) -> None:
    """000 Fig. 14's layout: the parabolic landing ``result`` against ``paper``'s numbers."""
    t = result.t + offset
    limit = RobotParams().torque_limit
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
    ax.axhline(
        NOZZLE_CLEARANCE, color="tab:red", ls="--", lw=0.8, label=f"nozzle clearance {NOZZLE_CLEARANCE:g} m"
    )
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


def figure_compliance(result: LandingResult, steps: Sequence[float], path: Path) -> None:
    """Stiffness and damping of each leg's thigh/rocker IDUs against time since the first contact, for a
    landing with ``steps`` [m] under legs 1-4."""
    first = result.metrics["touchdown_time"]
    full = result.metrics["full_support_time"]
    p = result.params
    end = full + p.transition3_start + p.transition3_duration + 0.1
    keep = (result.t >= first - 0.02) & (result.t <= end)
    t = (result.t[keep] - first) * 1000.0
    fig, (ax_k, ax_b) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for leg in range(4):
        label = f"leg {leg + 1} (step {steps[leg] * 100:g} cm)"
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
