"""The atlas's figures: :func:`plot_parameters` (001 Fig. 2 analogue: the best set per condition) and
:func:`plot_ranges` (001 Fig. 3 analogue: the descent speeds each set lands safely)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from fllwr_gym.atomic import save_figure
from fllwr_gym.provenance import param_info
from fllwr_gym.registry import get_system
from fllwr_gym.tuning.robustness import safe_intervals

__all__ = ["plot_parameters", "plot_ranges"]


_GROUP_LABELS = {
    "horizontal_velocity": "v_x {:g} m/s",
    "payload": "{:g} kg",
    "gravity": "g {:g} m/s²",
    "ground_stiffness": "K {:g} N/m",
}


def _legend_entries(axes: Sequence[Any]) -> tuple[list[Any], list[str]]:
    """The legend handles and labels of all ``axes``, each label once (the first panel's lines, then a
    "no safe set found" marker wherever a panel has one)."""
    entries: dict[str, Any] = {}
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            entries.setdefault(label, handle)
    return list(entries.values()), list(entries)


def plot_parameters(atlas: Mapping[str, Any], path: str | Path) -> Path:
    """001 Fig. 2 analogue: each tuned parameter of the best set against descent speed, one line per
    value of the other axes ((v_x, payload) for the FLLWR, (g, K) for the impedance systems, which
    also get Fig. 2a's ratios k_fy / k_fx and b_fy / b_fx), each axis with its unit; a condition with no
    safe set is a red × at its descent speed near the bottom of the panel ("no safe set found"), one
    row of them per line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    system = get_system(atlas["system"])
    names = list(atlas["tuned"])
    base = system.default_base()
    space = system.space(tuple(names), base)

    def unit(name: str) -> str:
        try:
            return param_info(type(base), name).unit or "-"
        except KeyError:
            return "-"

    panels: list[tuple[str, Any, tuple[float, float, bool]]] = [
        (f"{name} [{unit(name)}]", (lambda p, name=name: p[name]), space.bounds(name)) for name in names
    ]
    if system.presentation.parameter_ratios:
        for top, bottom in system.presentation.parameter_ratios:
            lo_t, hi_t, _ = space.bounds(top)
            lo_b, hi_b, _ = space.bounds(bottom)
            panels.append(
                (
                    f"{top} / {bottom} [-]",
                    (lambda p, t=top, b=bottom: p[t] / p[b]),
                    (lo_t / hi_b, hi_t / lo_b, True),
                )
            )
    first, *others = list(atlas["axes"])
    x_label = {"vertical_velocity": "descent speed |v_z| [m/s]", "velocity": "release speed |ẏ_b0| [m/s]"}
    cols = 4
    rows = math.ceil(len(panels) / cols)
    figure, axes = plt.subplots(rows, cols, figsize=(4.0 * cols, 3.0 * rows), squeeze=False)
    groups = sorted({tuple(c[k] for k in others) for c in atlas["cells"]})
    for n, (name, value, (low, high, log)) in enumerate(panels):
        ax = axes.flat[n]
        for g, group in enumerate(groups):
            cells = sorted(
                (c for c in atlas["cells"] if tuple(c[k] for k in others) == group),
                key=lambda c: -c[first],
            )
            safe = [c for c in cells if c["params"] is not None]
            ax.plot(
                [-c[first] for c in safe],
                [value(c["params"]) for c in safe],
                "o-",
                label=", ".join(_GROUP_LABELS[k].format(v) for k, v in zip(others, group, strict=True)),
            )
            unsafe = [-c[first] for c in cells if c["params"] is None]
            if unsafe:
                ax.plot(unsafe, [0.06 + 0.08 * g] * len(unsafe), "x", color="red", markersize=10, mew=2,
                        mec="red", transform=ax.get_xaxis_transform(), label="no safe set found")  # fmt: skip
        ax.set_ylim(low, high)
        if log:
            ax.set_yscale("log")
        ax.set_title(name, fontsize=10)
        ax.set_ylabel(name)
        ax.set_xlabel(x_label.get(first, first))
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(panels) :]:
        ax.axis("off")
    if len(panels) % cols:  # a free panel at the bottom right takes the legend
        figure.legend(*_legend_entries(axes.flat[: len(panels)]), loc="lower right", fontsize=9)
    else:
        axes.flat[0].legend(*_legend_entries(axes.flat[: len(panels)]), fontsize=8)
    figure.suptitle(system.presentation.atlas_title(atlas.get("options", {}).get("criteria", {})))
    figure.tight_layout()
    path = Path(path)
    save_figure(figure, path, dpi=110)
    plt.close(figure)
    return path


def plot_ranges(ranges: Sequence[Mapping[str, Any]], path: str | Path) -> Path:
    """001 Fig. 3 analogue: for each cell's best set (one row, labelled by the cell it was tuned for),
    the descent speeds tested at that cell's v_x and payload: safe (filled) or not (×), with the safe
    intervals as bars."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    first = "velocity" if ranges and "velocity" in ranges[0] else "vertical_velocity"
    figure, ax = plt.subplots(figsize=(9.0, 0.45 * len(ranges) + 1.6))
    for row, entry in enumerate(ranges):
        speeds = [-r[first] for r in entry["rows"]]
        safe = [r["safe"] for r in entry["rows"]]
        for lo, hi in safe_intervals(speeds, safe):
            ax.plot(
                [lo, hi], [row, row], "-", color="tab:green", linewidth=6, alpha=0.4, solid_capstyle="round"
            )
        ax.plot(
            [s for s, ok in zip(speeds, safe, strict=True) if ok], [row] * sum(safe), "o", color="tab:green"
        )
        ax.plot(
            [s for s, ok in zip(speeds, safe, strict=True) if not ok],
            [row] * (len(safe) - sum(safe)),
            "x",
            color="tab:red",
        )
        ax.plot([-entry[first]], [row], "|", color="black", markersize=16)
    ax.set_yticks(range(len(ranges)))
    if first == "vertical_velocity":
        labels = [
            f"set of vz {e['vertical_velocity']:+.2f}, vx {e['horizontal_velocity']:g}, {e['payload']:g} kg"
            for e in ranges
        ]
        x_label = "descent speed |v_z| [m/s] (| : the speed the set was tuned for)"
    else:
        labels = [
            f"set of v {e['velocity']:+.2f}, g {e['gravity']:g}, K {e['ground_stiffness']:g}" for e in ranges
        ]
        x_label = "release speed |ẏ_b0| [m/s] (| : the speed the set was tuned for)"
    ax.set_yticklabels(labels, fontsize=8)
    ax.set_xlabel(x_label)
    ax.set_title("range of descent speeds each atlas set lands safely (o safe, × not)")
    ax.grid(axis="x", alpha=0.3)
    figure.tight_layout()
    path = Path(path)
    save_figure(figure, path, dpi=110)
    plt.close(figure)
    return path
