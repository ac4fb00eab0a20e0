"""The atlas: safe compliance sets across a grid of descent conditions, and the robustness of one set.

001 Sec. 4 searches impedance parameters that land softly at each descent velocity (its Fig. 2: chosen
parameters against descent velocity) and shows, for one set, the range of velocities it lands (Fig. 3).
Here, for the FLLWR:

* :func:`run_atlas`: one study per cell of an :class:`~fllwr_gym.tuning.atlas_grid.AtlasGrid` (vertical
  speed × horizontal speed × payload), all in one storage, named ``PREFIX/vz=-2.10/vx=+0.40/m=140``. Cells
  run in grid order; a new cell's study starts with the baseline and the best feasible sets (up to
  ``warm_per_neighbour`` of each Pareto front, by weakest margin) of its finished neighbours (cells one
  grid step away along one axis) as enqueued trials. Rerunning tops each study up to ``n_trials``, so an
  interrupted atlas resumes.
* the atlas document (:func:`atlas_document`): per cell, the best set (:func:`~fllwr_gym.tuning.sweep.
  best_trial`) with its margins, or ``"no safe set found"``.

Beside it: the grids (:mod:`~fllwr_gym.tuning.atlas_grid`), a set read off the document for a condition
(:mod:`~fllwr_gym.tuning.atlas_query`: the nearest safe cell's, or interpolated between cells), the
robustness of one set (:mod:`~fllwr_gym.tuning.robustness`) and the figures
(:mod:`~fllwr_gym.tuning.atlas_plots`); this module re-exports their public names.

The same functions run the impedance lander of 001 itself (``SweepSpec.system`` ``"impedance-leg"`` /
``"impedance-tripod"``, :mod:`fllwr_gym.registry`) on an ``ImpedanceGrid`` (release velocity ×
gravity × ground stiffness): every landing is then one step of the env.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import optuna
from optuna.trial import TrialState

from fllwr_gym.fllwr.params import ComplianceParams
from fllwr_gym.registry import get_system
from fllwr_gym.tuning.atlas_grid import AtlasGrid, Cell, Grid, ImpedanceGrid, grid_type
from fllwr_gym.tuning.atlas_plots import plot_parameters, plot_ranges
from fllwr_gym.tuning.atlas_query import ATLAS_FORMAT, atlas_interpolated, atlas_lookup, load_atlas
from fllwr_gym.tuning.robustness import check_range_figure, range_velocities, robustness, safe_intervals
from fllwr_gym.tuning.storage import WaitingStorage, describe_storage
from fllwr_gym.tuning.sweep import (
    RunSettings,
    SweepSpec,
    best_trial,
    check_run,
    feasible_trials,
    finished_trials,
    optimize,
    pareto_front,
    study_spec,
    trial_metrics,
    trial_params,
    weakest_margin,
)

__all__ = [
    "ATLAS_FORMAT",
    "NO_SAFE_SET",
    "AtlasGrid",
    "Cell",
    "Grid",
    "ImpedanceGrid",
    "atlas_document",
    "atlas_interpolated",
    "atlas_lookup",
    "check_atlas",
    "check_range_figure",
    "grid_type",
    "load_atlas",
    "plot_parameters",
    "plot_ranges",
    "range_velocities",
    "robustness",
    "run_atlas",
    "safe_intervals",
]

NO_SAFE_SET = "no safe set found"


def _warm_sets(study: optuna.Study, limit: int) -> list[tuple[ComplianceParams, str]]:
    if len(study.directions) > 1:
        names = study_spec(study).landing_system.tuning.margin_names
        front = sorted(pareto_front(study), key=lambda t: (-weakest_margin(t, names), t.number))[:limit]
    else:
        front = sorted(feasible_trials(study), key=lambda t: (-t.value, t.number))[:limit]
    return [(trial_params(study, t), f"{study.study_name}#{t.number}") for t in front]


def check_atlas(template: SweepSpec, settings: RunSettings, n_trials: int, warm_per_neighbour: int) -> None:
    """Refuse an atlas run before anything is created (counts < 0, settings that do not fit)."""
    check_run(template, settings, n_trials)
    if (
        not isinstance(warm_per_neighbour, int)
        or isinstance(warm_per_neighbour, bool)
        or warm_per_neighbour < 0
    ):
        raise ValueError(f"--warm-per-neighbour must be an integer >= 0, got {warm_per_neighbour!r}")


def run_atlas(
    prefix: str,
    grid: Grid,
    template: SweepSpec,
    settings: RunSettings,
    n_trials: int,
    warm_per_neighbour: int = 5,
    log: Any = print,
) -> dict[str, optuna.Study]:
    """Run (or top up to ``n_trials`` finished trials) the study of every cell; returns them by name.

    The storage is opened once (a database that does not answer then ends the atlas at once); after
    that, every read and each cell's start wait for a database that stopped answering (a restart
    between two cells), as a sweep's trials do: ``settings.storage_timeout`` seconds at most, then one
    :class:`~fllwr_gym.tuning.storage.StorageUnavailableError`. The studies returned read the same way."""
    check_atlas(template, settings, n_trials, warm_per_neighbour)
    if template.system != grid.system:
        raise ValueError(f"the grid is for system {grid.system!r}, the template for {template.system!r}")
    storage = settings.open_storage()
    what = describe_storage(settings.storage)
    reads = WaitingStorage(storage, timeout=settings.storage_timeout, what=what)
    studies: dict[str, optuna.Study] = {}
    for cell in grid.cells():
        name = grid.study_name(prefix, cell)
        spec = dataclasses.replace(template, conditions=grid.conditions(cell))
        warm: list[tuple[ComplianceParams, str]] = []
        for other in grid.neighbours(cell):
            other_name = grid.study_name(prefix, other)
            if other_name in studies:
                warm += _warm_sets(studies[other_name], warm_per_neighbour)
        done = finished_trials(reads, name)
        todo = max(0, n_trials - done)
        log(f"{name}: {done} trials done, {todo} to run, {len(warm)} warm-start sets from neighbours")
        study = optimize(name, spec, settings, todo, warm_start=warm, storage=storage)
        studies[name] = study
        log(f"  {_summary(best_trial(study), spec.landing_system.tuning.margin_names)}")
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
                params=system.forms.params_to_dict(trial_params(study, best)),
                metrics={k: metrics[k] for k in system.tuning.summary_metrics},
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
        "options": system.forms.options_to_dict(template.options),
        "cells": cells,
    }
