"""The Pareto plot of the baseline calibration (:mod:`evaluate.calibrate_baseline`).

Left: the study's two objectives, both in units of an acceptance band (1 = the band's edge, drawn): the
worst error of the magnitudes (peak torques, lowest heights, parabolic pitch) against the worst error of
the timing (peak torque and lowest height after touchdown). Every trial in grey; those meeting every hard
constraint (the paper's mechanism: thigh peak in the compression, side joints held, no overspeed, settled,
the lowest-height order) in colour, their Pareto front joined; the chosen set marked. Trials that meet every
constraint but the side hold or the thigh peak in orange. Right: those trials' vertical against parabolic
peak IDU torque, with the paper's values and bands. Delivered
torque is clipped at the 200 N·m IDU limit, so no trial can show more.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import optuna

from evaluate.calibrate_baseline import MAGNITUDES, MECHANISM_WORDS, feasible, pareto_front, unmet

Trial = optuna.trial.FrozenTrial
CAP = 6.0
"""Band-unit axes are clipped here."""


def plot_pareto(path: Path, trials: list[Trial], chosen: Trial | None = None) -> None:
    ok = [t for t in trials if feasible(t.user_attrs["constraints"])]
    near = [
        t
        for t in trials
        if not feasible(t.user_attrs["constraints"])
        and set(unmet(t.user_attrs["constraints"])) <= set(MECHANISM_WORDS)
    ]
    fig, (left, right) = plt.subplots(1, 2, figsize=(12, 5))
    coords = [(min(t.values[0], CAP), min(t.values[1], CAP)) for t in trials]
    left.scatter(*zip(*coords, strict=True), s=6, c="0.75", label=f"all trials ({len(trials)})")
    if ok:
        ok_coords = [(min(t.values[0], CAP), min(t.values[1], CAP)) for t in ok]
        left.scatter(
            *zip(*ok_coords, strict=True), s=14, c="tab:blue", label=f"every hard constraint met ({len(ok)})"
        )
        front = [ok_coords[i] for i in pareto_front(ok_coords)]
        left.plot(*zip(*front, strict=True), c="tab:blue", lw=1, label="their Pareto front")
    if near:
        near_coords = [(min(t.values[0], CAP), min(t.values[1], CAP)) for t in near]
        left.scatter(*zip(*near_coords, strict=True), s=14, c="tab:orange",
                     label=f"all met but the side hold / thigh peak ({len(near)})")  # fmt: skip
    left.axvline(1.0, c="k", ls=":", lw=1)
    left.axhline(1.0, c="k", ls=":", lw=1)
    if chosen is not None:
        star = (min(chosen.values[0], CAP), min(chosen.values[1], CAP))
        left.scatter(*star, marker="*", s=220, c="tab:red", label=f"chosen (trial {chosen.number})", zorder=5)
    left.set_xlabel("worst magnitude error [bands] (torque ±10 %, height ±5 %, pitch ±30 %)")
    left.set_ylabel("worst timing error [bands] (±0.03 s after touchdown)")
    left.set_title(f"objectives (clipped at {CAP:g} bands)")
    left.legend(fontsize=8)
    v_paper, v_band, _ = MAGNITUDES["vertical_peak_torque"]
    p_paper, p_band, _ = MAGNITUDES["parabolic_peak_torque"]
    for group, colour, label in ((ok, "tab:blue", "every hard constraint met"),
                                 (near, "tab:orange", "all met but the side hold / thigh peak")):  # fmt: skip
        if group:
            right.scatter([t.user_attrs["vertical_peak_torque"] for t in group],
                          [t.user_attrs["parabolic_peak_torque"] for t in group], s=14, c=colour,
                          label=f"{label} ({len(group)})")  # fmt: skip
    right.axvspan(v_paper - v_band, v_paper + v_band, color="tab:green", alpha=0.15, label="paper ± 10 %")
    right.axhspan(p_paper - p_band, p_paper + p_band, color="tab:green", alpha=0.15)
    right.scatter([v_paper], [p_paper], marker="x", s=80, c="k", label="paper (155, 167.6 N·m)")
    if chosen is not None:
        star = (chosen.user_attrs["vertical_peak_torque"], chosen.user_attrs["parabolic_peak_torque"])
        right.scatter(*star, marker="*", s=220, c="tab:red", label="chosen", zorder=5)
    right.set_xlabel("vertical peak IDU torque [N·m] (delivered, clipped at 200)")
    right.set_ylabel("parabolic peak IDU torque [N·m] (delivered, clipped at 200)")
    right.set_title("peak torques of the trials that land both cases")
    right.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
