"""The atlas: safe compliance sets across a grid of descent conditions, and the robustness of one set.

001 Sec. 4 searches impedance parameters that land softly at each descent velocity (its Fig. 2: chosen
parameters against descent velocity) and shows, for one set, the range of velocities it lands (Fig. 3).
Here, for the FLLWR:

* :func:`run_atlas`: one study per cell of an :class:`AtlasGrid` (vertical speed × horizontal speed ×
  payload), all in one storage, named ``PREFIX/vz=-2.10/vx=+0.40/m=140``. Cells run in grid order; a new
  cell's study starts with the baseline and the best feasible sets (up to ``warm_per_neighbour`` of each
  Pareto front, by weakest margin) of its finished neighbours (cells one grid step away along one axis) as
  enqueued trials. Rerunning tops each study up to ``n_trials``, so an interrupted atlas resumes.
* the atlas document (:func:`atlas_document`): per cell, the best set (:func:`~fllwr_gym.tuning.sweep.
  best_trial`) with its margins, or ``"no safe set found"``; :func:`atlas_lookup` picks the set of the
  nearest safe cell for a condition.
* :func:`robustness`: lands one set over a list of conditions; :func:`safe_intervals` gives the ranges
  of descent speed it lands safely (001's "velocity that provides a soft landing is [-1.25, -0.55]").
* :func:`plot_parameters` (Fig. 2 analogue) and :func:`plot_ranges` (Fig. 3 analogue).

The same functions run the impedance lander of 001 itself (``SweepSpec.system`` ``"impedance-leg"`` /
``"impedance-tripod"``, :mod:`fllwr_gym.tuning.systems`) on an :class:`ImpedanceGrid` (release
velocity × gravity × ground stiffness): every landing is then one step of the env.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import multiprocessing
from collections.abc import Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import optuna
from optuna.trial import TrialState

from fllwr_gym.io import conditions_to_dict
from fllwr_gym.params import PAPER_CASES, ComplianceParams, DescentConditions
from fllwr_gym.provenance import param_info
from fllwr_gym.simulate import SimulationOptions
from fllwr_gym.tuning.storage import describe_storage
from fllwr_gym.tuning.sweep import (
    RunSettings,
    SweepSpec,
    best_trial,
    feasible_trials,
    optimize,
    pareto_front,
    study_spec,
    trial_metrics,
    trial_params,
    weakest_margin,
)
from fllwr_gym.tuning.systems import get_system

__all__ = [
    "ATLAS_FORMAT",
    "NO_SAFE_SET",
    "AtlasGrid",
    "ImpedanceGrid",
    "atlas_document",
    "atlas_lookup",
    "plot_parameters",
    "plot_ranges",
    "robustness",
    "run_atlas",
    "safe_intervals",
]

ATLAS_FORMAT = "fllwr_gym.atlas/1"
NO_SAFE_SET = "no safe set found"
SUMMARY_METRICS = get_system("fllwr").summary_metrics
"""The FLLWR metrics an atlas cell and a robustness row keep (``get_system(name).summary_metrics``)."""
Cell = tuple[int, int, int]


@dataclass(frozen=True)
class AtlasGrid:
    """Descent conditions ``base`` with vertical velocity, horizontal velocity and payload on a grid."""

    vertical: tuple[float, ...] = (-1.5, -2.1, -2.7)
    horizontal: tuple[float, ...] = (0.0, 0.4)
    payload: tuple[float, ...] = (100.0, 140.0)
    base: DescentConditions = field(default_factory=lambda: PAPER_CASES["vertical"])

    def __post_init__(self) -> None:
        for name in ("vertical", "horizontal", "payload"):
            values = tuple(float(v) for v in getattr(self, name))
            if not values or len(set(values)) != len(values):
                raise ValueError(f"AtlasGrid.{name} must hold distinct values, got {values}")
            object.__setattr__(self, name, values)
        for cell in self.cells():
            self.conditions(cell)  # validates every grid point

    @property
    def shape(self) -> tuple[int, int, int]:
        return len(self.vertical), len(self.horizontal), len(self.payload)

    def cells(self) -> list[Cell]:
        """All cells, payload outermost, vertical speed innermost (the order the atlas runs them)."""
        return [
            (i, j, k)
            for k in range(self.shape[2])
            for j in range(self.shape[1])
            for i in range(self.shape[0])
        ]

    def conditions(self, cell: Cell) -> DescentConditions:
        i, j, k = cell
        return dataclasses.replace(
            self.base,
            vertical_velocity=self.vertical[i],
            horizontal_velocity=self.horizontal[j],
            payload=self.payload[k],
        )

    def neighbours(self, cell: Cell) -> list[Cell]:
        out = []
        for axis, step in itertools.product(range(3), (-1, 1)):
            other = list(cell)
            other[axis] += step
            if 0 <= other[axis] < self.shape[axis]:
                out.append((other[0], other[1], other[2]))
        return out

    def study_name(self, prefix: str, cell: Cell) -> str:
        c = self.conditions(cell)
        return f"{prefix}/vz={c.vertical_velocity:+.2f}/vx={c.horizontal_velocity:+.2f}/m={c.payload:g}"

    def to_dict(self) -> dict[str, Any]:
        return {
            "vertical": list(self.vertical),
            "horizontal": list(self.horizontal),
            "payload": list(self.payload),
            "base": conditions_to_dict(self.base),
        }

    system = "fllwr"
    labels = {  # noqa: RUF012 (read-only)
        "vertical_velocity": "descent speed |v_z| [m/s]",
        "horizontal_velocity": "v_x [m/s]",
        "payload": "payload [kg]",
    }

    def axis_values(self) -> dict[str, tuple[float, ...]]:
        """The grid's values per condition field (the system's ``axes``)."""
        return {
            "vertical_velocity": self.vertical,
            "horizontal_velocity": self.horizontal,
            "payload": self.payload,
        }

    def cell_values(self, cell: Cell) -> dict[str, float]:
        return get_system(self.system).axis_values(self.conditions(cell))


@dataclass(frozen=True)
class ImpedanceGrid:
    """001's descent conditions ``base`` with release velocity, gravity and ground stiffness on a grid
    (the atlas of the impedance systems; the interface of :class:`AtlasGrid`)."""

    velocity: tuple[float, ...] = (-0.2, -0.4, -0.8, -1.2, -1.6)
    gravity: tuple[float, ...] = (1.0e-3,)
    ground_stiffness: tuple[float, ...] = (10000.0,)
    base: Any = None
    system: str = "impedance-leg"
    labels = {  # noqa: RUF012 (read-only)
        "velocity": "release speed |ẏ_b0| [m/s]",
        "gravity": "g [m/s²]",
        "ground_stiffness": "ground K [N/m]",
    }

    def __post_init__(self) -> None:
        if get_system(self.system).name == "fllwr":
            raise ValueError("ImpedanceGrid is for the impedance systems; use AtlasGrid for the FLLWR")
        if self.base is None:
            object.__setattr__(self, "base", get_system(self.system).default_conditions())
        for name in ("velocity", "gravity", "ground_stiffness"):
            values = tuple(float(v) for v in getattr(self, name))
            if not values or len(set(values)) != len(values):
                raise ValueError(f"ImpedanceGrid.{name} must hold distinct values, got {values}")
            object.__setattr__(self, name, values)
        for cell in self.cells():
            self.conditions(cell)  # validates every grid point

    @property
    def shape(self) -> tuple[int, int, int]:
        return len(self.velocity), len(self.gravity), len(self.ground_stiffness)

    cells = AtlasGrid.cells
    neighbours = AtlasGrid.neighbours
    cell_values = AtlasGrid.cell_values

    def axis_values(self) -> dict[str, tuple[float, ...]]:
        return {"velocity": self.velocity, "gravity": self.gravity, "ground_stiffness": self.ground_stiffness}

    def conditions(self, cell: Cell) -> Any:
        values = {axis: self.axis_values()[axis][i] for axis, i in zip(self.axis_values(), cell, strict=True)}
        return get_system(self.system).with_axes(self.base, values)

    def study_name(self, prefix: str, cell: Cell) -> str:
        v = self.cell_values(cell)
        return f"{prefix}/v={v['velocity']:+.2f}/g={v['gravity']:g}/K={v['ground_stiffness']:g}"

    def to_dict(self) -> dict[str, Any]:
        return {
            **{axis: list(values) for axis, values in self.axis_values().items()},
            "base": get_system(self.system).conditions_to_dict(self.base),
            "system": self.system,
        }


Grid = AtlasGrid | ImpedanceGrid


def _warm_sets(study: optuna.Study, limit: int) -> list[tuple[ComplianceParams, str]]:
    if len(study.directions) > 1:
        names = study_spec(study).landing_system.margin_names
        front = sorted(pareto_front(study), key=lambda t: (-weakest_margin(t, names), t.number))[:limit]
    else:
        front = sorted(feasible_trials(study), key=lambda t: (-t.value, t.number))[:limit]
    return [(trial_params(study, t), f"{study.study_name}#{t.number}") for t in front]


def _n_finished(study: optuna.Study) -> int:
    return len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.FAIL)))


def run_atlas(
    prefix: str,
    grid: Grid,
    template: SweepSpec,
    settings: RunSettings,
    n_trials: int,
    warm_per_neighbour: int = 5,
    log: Any = print,
) -> dict[str, optuna.Study]:
    """Run (or top up to ``n_trials`` finished trials) the study of every cell; returns them by name."""
    if template.system != grid.system:
        raise ValueError(f"the grid is for system {grid.system!r}, the template for {template.system!r}")
    storage = settings.open_storage()
    existing = {s.study_name for s in optuna.get_all_study_summaries(storage, include_best_trial=False)}
    studies: dict[str, optuna.Study] = {}
    for cell in grid.cells():
        name = grid.study_name(prefix, cell)
        spec = dataclasses.replace(template, conditions=grid.conditions(cell))
        warm: list[tuple[ComplianceParams, str]] = []
        for other in grid.neighbours(cell):
            other_name = grid.study_name(prefix, other)
            if other_name in studies:
                warm += _warm_sets(studies[other_name], warm_per_neighbour)
        done = _n_finished(optuna.load_study(study_name=name, storage=storage)) if name in existing else 0
        todo = max(0, n_trials - done)
        log(f"{name}: {done} trials done, {todo} to run, {len(warm)} warm-start sets from neighbours")
        study = optimize(name, spec, settings, todo, warm_start=warm)
        studies[name] = study
        log(f"  {_summary(best_trial(study), spec.landing_system.margin_names)}")
    return studies


def _summary(trial: optuna.trial.FrozenTrial | None, names: Sequence[str]) -> str:
    if trial is None:
        return NO_SAFE_SET
    margins = ", ".join(f"{n.replace('_', ' ')} {trial.user_attrs[n]:.3f}" for n in names)
    return f"best trial {trial.number}: {margins}"


def atlas_document(
    prefix: str,
    grid: Grid,
    studies: Mapping[str, optuna.Study],
    template: SweepSpec,
    storage: str | None,
) -> dict[str, Any]:
    """Condition → best set and margins (or ``"no safe set found"``), for every cell."""
    system = get_system(grid.system)
    cells = []
    for cell in grid.cells():
        study = studies[grid.study_name(prefix, cell)]
        complete = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
        feasible = feasible_trials(study)
        best = best_trial(study)
        entry: dict[str, Any] = {
            **grid.cell_values(cell),
            "study": study.study_name,
            "n_trials": len(complete),
            "n_feasible": len(feasible),
            "status": "safe" if best is not None else NO_SAFE_SET,
            "params": None,
            "metrics": None,
        }
        if best is not None:
            metrics = trial_metrics(best)
            entry.update(
                trial=best.number,
                source=best.user_attrs.get("source", "sampled"),
                params=system.params_to_dict(trial_params(study, best)),
                metrics={k: metrics[k] for k in system.summary_metrics},
            )
            if "action" in best.user_attrs:
                entry["action"] = best.user_attrs["action"]
        cells.append(entry)
    return {
        "format": ATLAS_FORMAT,
        "system": grid.system,
        "prefix": prefix,
        "storage": describe_storage(storage),
        "grid": grid.to_dict(),
        "axes": {axis: list(values) for axis, values in grid.axis_values().items()},
        "objective": template.objective,
        "tuned": list(template.tuned),
        "options": system.options_to_dict(template.options),
        "cells": cells,
    }


def atlas_lookup(
    atlas: Mapping[str, Any] | str | Path, conditions: DescentConditions
) -> ComplianceParams | None:
    """The best set of the safe cell nearest to ``conditions`` (distance in units of each axis's span);
    None if none."""
    if not isinstance(atlas, Mapping):
        atlas = json.loads(Path(atlas).read_text())
    system = get_system(atlas.get("system", "fllwr"))
    if "axes" in atlas:
        axes = atlas["axes"]
    else:  # written before the atlas named its axes
        grid = atlas["grid"]
        axes = {"vertical_velocity": grid["vertical"], "horizontal_velocity": grid["horizontal"]}
        axes["payload"] = grid["payload"]
    scales = {key: max(np.ptp(values), 1e-9) for key, values in axes.items()}
    wanted = system.axis_values(conditions)
    best, distance = None, math.inf
    for cell in atlas["cells"]:
        if cell["params"] is None:
            continue
        d = math.fsum(((cell[k] - wanted[k]) / s) ** 2 for k, s in scales.items())
        if d < distance:
            best, distance = cell, d
    return None if best is None else system.params_from_dict(best["params"])


# --- robustness ------------------------------------------------------------------------------------


def _row(system_name: str, conditions: Any, landing: Any) -> dict[str, Any]:
    system = get_system(system_name)
    metrics = landing.metrics
    return {
        **system.axis_values(conditions),
        "safe": all(v <= 0.0 for v in landing.constraints.values()),
        "failure_reason": metrics["failure_reason"],
        **{k: metrics[k] for k in system.summary_metrics},
    }


def _land_all(job: tuple[str, Sequence[Any], Any, Any]) -> list[dict[str, Any]]:
    system_name, conditions, params, options = job
    land = get_system(system_name).lander(options)
    return [_row(system_name, c, land(c, params)) for c in conditions]


def robustness(
    params: ComplianceParams | Any,
    conditions: Sequence[DescentConditions | Any],
    options: SimulationOptions | Any | None = None,
    n_workers: int = 1,
    system: str = "fllwr",
) -> list[dict[str, Any]]:
    """Land ``params`` in each of ``conditions`` (``n_workers`` processes); one row per landing: the
    condition (the system's axes), ``safe`` (every constraint ≤ 0) and the summary metrics. ``system``:
    :data:`~fllwr_gym.tuning.systems.SYSTEM_NAMES` (an impedance set lands through its env)."""
    options = get_system(system).default_options() if options is None else options
    if n_workers <= 1 or len(conditions) <= 1:
        return _land_all((system, list(conditions), params, options))
    chunks = [list(conditions[i::n_workers]) for i in range(n_workers)]
    with ProcessPoolExecutor(n_workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        parts = list(pool.map(_land_all, [(system, chunk, params, options) for chunk in chunks if chunk]))
    rows: list[dict[str, Any]] = [{}] * len(conditions)
    for i, part in enumerate(parts):
        rows[i::n_workers] = part
    return rows


def safe_intervals(values: Sequence[float], safe: Sequence[bool]) -> list[tuple[float, float]]:
    """Runs of consecutive safe values, as (lowest, highest) of each run, over the sorted ``values``."""
    order = np.argsort(values)
    runs: list[tuple[float, float]] = []
    current: list[float] = []
    for i in order:
        if safe[i]:
            current.append(float(values[i]))
        elif current:
            runs.append((current[0], current[-1]))
            current = []
    if current:
        runs.append((current[0], current[-1]))
    return runs


def range_velocities(grid: Grid, points: int, span: float) -> tuple[float, ...]:
    """``points`` descent velocities from the grid's fastest − ``span`` to its slowest + ``span``
    (within the system's admissible velocities: −6 … −0.05 m/s for the FLLWR, the env's −2 … −0.1 m/s
    for the impedance systems)."""
    velocities = next(iter(grid.axis_values().values()))
    lowest, highest = get_system(grid.system).velocity_limits()
    low = max(min(velocities) - span, lowest)
    high = min(max(velocities) + span, highest)
    return tuple(float(v) for v in np.round(np.linspace(low, high, points), 6))


# --- plots -----------------------------------------------------------------------------------------


_GROUP_LABELS = {
    "horizontal_velocity": "v_x {:g} m/s",
    "payload": "{:g} kg",
    "gravity": "g {:g} m/s²",
    "ground_stiffness": "K {:g} N/m",
}
_RATIOS = (("k_fy", "k_fx"), ("b_fy", "b_fx"))
"""001 Fig. 2a plots these ratios of the impedance parameters against the descent velocity."""


def _axis_keys(atlas: Mapping[str, Any]) -> list[str]:
    return list(atlas["axes"]) if "axes" in atlas else ["vertical_velocity", "horizontal_velocity", "payload"]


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

    system = get_system(atlas.get("system", "fllwr"))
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
    if system.name != "fllwr":
        for top, bottom in _RATIOS:
            lo_t, hi_t, _ = space.bounds(top)
            lo_b, hi_b, _ = space.bounds(bottom)
            panels.append(
                (
                    f"{top} / {bottom} [-]",
                    (lambda p, t=top, b=bottom: p[t] / p[b]),
                    (lo_t / hi_b, hi_t / lo_b, True),
                )
            )
    first, *others = _axis_keys(atlas)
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
    title = "best safe set per descent condition (red ×: no safe set found)"
    if system.name != "fllwr":
        criteria = atlas["options"]["criteria"]
        title = (
            f"{system.env_id}: best set per release velocity with τ1, τ2 < {criteria['torque_limit']:g} N·m "
            f"and bounce < {criteria['bounce_limit']:g} m (red ×: none found; cf. 001 Fig. 2)"
        )
    figure.suptitle(title)
    figure.tight_layout()
    path = Path(path)
    figure.savefig(path, dpi=110)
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
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path
