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

from fllwr_gym.io import conditions_to_dict, params_from_dict, params_to_dict
from fllwr_gym.objectives import landing_constraints
from fllwr_gym.params import PAPER_CASES, ComplianceParams, DescentConditions
from fllwr_gym.simulate import SimulationOptions, simulate_landing
from fllwr_gym.tuning.storage import describe_storage
from fllwr_gym.tuning.sweep import (
    RunSettings,
    SweepSpec,
    best_trial,
    feasible_trials,
    optimize,
    pareto_front,
    trial_metrics,
    trial_params,
    weakest_margin,
)

__all__ = [
    "ATLAS_FORMAT",
    "NO_SAFE_SET",
    "AtlasGrid",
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
SUMMARY_METRICS = (
    "torque_margin",
    "height_margin",
    "peak_torque",
    "peak_command_torque",
    "min_body_height",
    "max_pitch_deg",
    "max_roll_deg",
    "bounce_height",
    "foot_slip",
    "settling_time",
)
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


def _warm_sets(study: optuna.Study, limit: int) -> list[tuple[ComplianceParams, str]]:
    if len(study.directions) > 1:
        front = sorted(pareto_front(study), key=lambda t: (-weakest_margin(t), t.number))[:limit]
    else:
        front = sorted(feasible_trials(study), key=lambda t: (-t.value, t.number))[:limit]
    return [(trial_params(study, t), f"{study.study_name}#{t.number}") for t in front]


def _n_finished(study: optuna.Study) -> int:
    return len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.FAIL)))


def run_atlas(
    prefix: str,
    grid: AtlasGrid,
    template: SweepSpec,
    settings: RunSettings,
    n_trials: int,
    warm_per_neighbour: int = 5,
    log: Any = print,
) -> dict[str, optuna.Study]:
    """Run (or top up to ``n_trials`` finished trials) the study of every cell; returns them by name."""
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
        log(f"  {_summary(best_trial(study))}")
    return studies


def _summary(trial: optuna.trial.FrozenTrial | None) -> str:
    if trial is None:
        return NO_SAFE_SET
    m = trial.user_attrs
    return (
        f"best trial {trial.number}: torque margin {m['torque_margin']:.3f}, "
        f"height margin {m['height_margin']:.3f}"
    )


def atlas_document(
    prefix: str,
    grid: AtlasGrid,
    studies: Mapping[str, optuna.Study],
    template: SweepSpec,
    storage: str | None,
) -> dict[str, Any]:
    """Condition → best set and margins (or ``"no safe set found"``), for every cell."""
    cells = []
    for cell in grid.cells():
        study = studies[grid.study_name(prefix, cell)]
        c = grid.conditions(cell)
        complete = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
        feasible = feasible_trials(study)
        best = best_trial(study)
        entry: dict[str, Any] = {
            "vertical_velocity": c.vertical_velocity,
            "horizontal_velocity": c.horizontal_velocity,
            "payload": c.payload,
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
                params=params_to_dict(trial_params(study, best)),
                metrics={k: metrics[k] for k in SUMMARY_METRICS},
            )
        cells.append(entry)
    return {
        "format": ATLAS_FORMAT,
        "prefix": prefix,
        "storage": describe_storage(storage),
        "grid": grid.to_dict(),
        "objective": template.objective,
        "tuned": list(template.tuned),
        "options": dataclasses.asdict(template.options),
        "cells": cells,
    }


def atlas_lookup(
    atlas: Mapping[str, Any] | str | Path, conditions: DescentConditions
) -> ComplianceParams | None:
    """The best set of the safe cell nearest to ``conditions`` (distance in grid steps); None if none."""
    if not isinstance(atlas, Mapping):
        atlas = json.loads(Path(atlas).read_text())
    grid = atlas["grid"]
    scales = {
        key: (max(np.ptp(grid[axis]), 1e-9))
        for key, axis in (
            ("vertical_velocity", "vertical"),
            ("horizontal_velocity", "horizontal"),
            ("payload", "payload"),
        )
    }
    best, distance = None, math.inf
    for cell in atlas["cells"]:
        if cell["params"] is None:
            continue
        d = math.fsum(((cell[k] - getattr(conditions, k)) / s) ** 2 for k, s in scales.items())
        if d < distance:
            best, distance = cell, d
    return None if best is None else params_from_dict(best["params"])


# --- robustness ------------------------------------------------------------------------------------


def _land(job: tuple[DescentConditions, ComplianceParams, SimulationOptions]) -> dict[str, Any]:
    conditions, params, options = job
    metrics = simulate_landing(conditions, params, options=options).metrics
    safe = all(v <= 0.0 for v in landing_constraints(metrics).values())
    return {
        "vertical_velocity": conditions.vertical_velocity,
        "horizontal_velocity": conditions.horizontal_velocity,
        "payload": conditions.payload,
        "safe": safe,
        "failure_reason": metrics["failure_reason"],
        **{k: metrics[k] for k in SUMMARY_METRICS},
    }


def robustness(
    params: ComplianceParams,
    conditions: Sequence[DescentConditions],
    options: SimulationOptions | None = None,
    n_workers: int = 1,
) -> list[dict[str, Any]]:
    """Land ``params`` in each of ``conditions`` (``n_workers`` processes); one row per landing: the
    condition, ``safe`` (every constraint ≤ 0) and the summary metrics."""
    jobs = [(c, params, options or SimulationOptions()) for c in conditions]
    if n_workers <= 1 or len(jobs) <= 1:
        return [_land(job) for job in jobs]
    with ProcessPoolExecutor(n_workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        return list(pool.map(_land, jobs))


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


def range_velocities(grid: AtlasGrid, points: int, span: float) -> tuple[float, ...]:
    """``points`` vertical velocities from the grid's fastest − ``span`` to its slowest + ``span``
    (within DescentConditions' admissible −6 … −0.05 m/s)."""
    low = max(min(grid.vertical) - span, -6.0)
    high = min(max(grid.vertical) + span, -0.05)
    return tuple(float(v) for v in np.round(np.linspace(low, high, points), 6))


# --- plots -----------------------------------------------------------------------------------------


def plot_parameters(atlas: Mapping[str, Any], path: str | Path) -> Path:
    """001 Fig. 2 analogue: each tuned parameter of the best set against descent speed |v_z|, one line
    per (v_x, payload); cells with no safe set are marked on the horizontal axis."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from fllwr_gym.parameter_space import ParameterSpace

    names = atlas["tuned"]
    space = ParameterSpace(tuple(names))
    cols = 4
    rows = math.ceil(len(names) / cols)
    figure, axes = plt.subplots(rows, cols, figsize=(4.0 * cols, 3.0 * rows), squeeze=False)
    groups = sorted({(c["horizontal_velocity"], c["payload"]) for c in atlas["cells"]})
    for n, name in enumerate(names):
        ax = axes.flat[n]
        low, high, log = space.bounds(name)
        for vx, payload in groups:
            cells = sorted(
                (c for c in atlas["cells"] if (c["horizontal_velocity"], c["payload"]) == (vx, payload)),
                key=lambda c: -c["vertical_velocity"],
            )
            safe = [c for c in cells if c["params"] is not None]
            (line,) = ax.plot(
                [-c["vertical_velocity"] for c in safe],
                [c["params"][name] for c in safe],
                "o-",
                label=f"v_x {vx:g} m/s, {payload:g} kg",
            )
            unsafe = [-c["vertical_velocity"] for c in cells if c["params"] is None]
            if unsafe:
                ax.plot(unsafe, [low] * len(unsafe), "x", color=line.get_color(), markersize=9)
        ax.set_ylim(low, high)
        if log:
            ax.set_yscale("log")
        ax.set_title(name, fontsize=10)
        ax.set_xlabel("descent speed |v_z| [m/s]")
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(names) :]:
        ax.axis("off")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    figure.legend(handles, labels, loc="lower right", fontsize=9)
    figure.suptitle("best safe set per descent condition (× : no safe set found)")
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

    figure, ax = plt.subplots(figsize=(9.0, 0.45 * len(ranges) + 1.6))
    for row, entry in enumerate(ranges):
        speeds = [-r["vertical_velocity"] for r in entry["rows"]]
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
        ax.plot([-entry["vertical_velocity"]], [row], "|", color="black", markersize=16)
    ax.set_yticks(range(len(ranges)))
    ax.set_yticklabels(
        [
            f"set of vz {e['vertical_velocity']:+.2f}, vx {e['horizontal_velocity']:g}, {e['payload']:g} kg"
            for e in ranges
        ],
        fontsize=8,
    )
    ax.set_xlabel("descent speed |v_z| [m/s] (| : the speed the set was tuned for)")
    ax.set_title("range of descent speeds each atlas set lands safely (o safe, × not)")
    ax.grid(axis="x", alpha=0.3)
    figure.tight_layout()
    path = Path(path)
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path
