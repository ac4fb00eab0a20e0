"""The files of a sweep: ``best.json`` / ``pareto.json`` (one parameter-set format), ``trials.csv``
and the plots."""

from __future__ import annotations

import csv
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import optuna
from optuna.trial import FrozenTrial

from fllwr_gym.atomic import atomic_path, write_atomic
from fllwr_gym.errors import UserError
from fllwr_gym.param_sets import save_param_file
from fllwr_gym.run_info import run_info
from fllwr_gym.tuning.comparison import plot_landing_comparison
from fllwr_gym.tuning.storage import (
    describe_storage,
)
from fllwr_gym.tuning.sweep.plots import plot_study
from fllwr_gym.tuning.sweep.results import (
    base_trial,
    best_trial,
    feasible,
    pareto_front,
    study_spec,
    study_verdict,
    trial_metrics,
    trial_params,
)
from fllwr_gym.tuning.sweep.robust import CONDITIONS_ATTR, OUTCOMES_ATTR, SUCCESS_RATE_ATTR
from fllwr_gym.tuning.sweep.spec import ACTION_ATTR, named_constraints

# --- outputs ---------------------------------------------------------------------------------------


def _source(study: optuna.Study, storage: str, trial: FrozenTrial) -> dict[str, Any]:
    spec = study_spec(study)
    source = {
        "storage": storage,
        "study": study.study_name,
        "trial": trial.number,
        "values": dict(zip(spec.objective_names, trial.values, strict=True)),
        "run": run_info(),
    }
    if spec.robust is not None:  # the metrics are the statistics over the N conditions of robust.json
        source["robust"] = {**spec.robust.to_attrs(), "statistic": spec.robust.statistic}
    return source


def _robust_entry(trial: FrozenTrial, names: Sequence[str]) -> dict[str, Any]:
    attrs = trial.user_attrs
    return {
        "trial": trial.number,
        "success_rate": attrs[SUCCESS_RATE_ATTR],
        "values": {name: attrs[name] for name in names},
        "outcomes": attrs[OUTCOMES_ATTR],
    }


def save_robust(study: optuna.Study, path: str | Path) -> Path:
    """A robust study's ``robust.json``: its :class:`~fllwr_gym.tuning.sweep.robust.RobustObjective`,
    the N conditions every trial landed (``conditions``, in order) and, for the base set and the best
    one, the success rate, each margin's statistic (``values``) and every landing's outcome."""
    spec = study_spec(study)
    if spec.robust is None:
        raise ValueError(f"study {study.study_name!r} is not a robust study")
    names = (*spec.landing_system.tuning.margin_names, "reward")
    base, best = base_trial(study), best_trial(study)
    document = {
        "study": study.study_name,
        "system": spec.system,
        "robust": spec.robust.to_attrs(),
        "statistic": spec.robust.statistic,
        "base_conditions": spec.landing_system.forms.conditions_to_dict(spec.conditions),
        "conditions": study.user_attrs[CONDITIONS_ATTR],
        "base": _robust_entry(base, names) if base is not None else None,
        "best": _robust_entry(best, names) if best is not None else None,
        "run": run_info(),
    }
    return write_atomic(path, json.dumps(document, indent=1) + "\n")


def trials_table(study: optuna.Study) -> tuple[list[str], list[dict[str, Any]]]:
    """(columns, rows) of every trial, by number: state, times, objective values, feasibility, each
    constraint (``constraint_NAME``), the tuned parameters (``param_NAME``) and every
    scalar user attribute (the landing's metrics, source, worker); lists and dicts are left out."""
    names = list(study.metric_names or study_spec(study).objective_names)
    rows: list[dict[str, Any]] = []
    for t in sorted(study.get_trials(deepcopy=False), key=lambda t: t.number):
        duration = t.duration.total_seconds() if t.duration is not None else None
        row: dict[str, Any] = {
            "number": t.number,
            "state": t.state.name,
            "datetime_start": t.datetime_start.isoformat() if t.datetime_start else None,
            "duration_s": duration,
            **dict(zip(names, t.values or [None] * len(names), strict=True)),
            "feasible": feasible(t),
        }
        row.update({f"constraint_{k}": v for k, v in named_constraints(t).items()})
        row.update({f"param_{k}": v for k, v in t.params.items()})
        row.update({k: v for k, v in t.user_attrs.items() if not isinstance(v, list | dict) and k not in row})
        rows.append(row)
    columns: dict[str, None] = {}
    for row in rows:
        columns.update(dict.fromkeys(row))
    return list(columns), rows


def save_trials_csv(study: optuna.Study, path: str | Path) -> Path:
    """Write :func:`trials_table` as CSV (the csv module: no pandas needed); empty cells where a trial
    lacks a column."""
    columns, rows = trials_table(study)
    path = Path(path)
    with atomic_path(path) as tmp, tmp.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns, restval="")
        writer.writeheader()
        writer.writerows({k: "" if v is None else v for k, v in row.items()} for row in rows)
    return path


def export(
    study: optuna.Study, out: str | Path, storage: str | None = None, plots: bool = True
) -> dict[str, Path]:
    """Write ``best.json`` (:func:`best_trial`), ``pareto.json`` (two objectives: the Pareto set, by
    torque margin), each with the versions and git commit that made it (``source.run``), ``trials.csv``
    (:func:`save_trials_csv`), for a robust study ``robust.json`` (:func:`save_robust`) and, with
    ``plots``, the PNGs of :func:`plot_study` into ``out``. Returns the paths.

    Each file is written whole or not at all (:mod:`fllwr_gym.atomic`): a full disk keeps the previous
    files and raises :class:`ExportError`, one line."""
    try:
        return _export(study, Path(out), storage, plots)
    except OSError as error:
        reason = error.strerror or str(error)
        raise ExportError(
            f"export to {out}: {reason} (errno {error.errno}); the files there are kept as they were and "
            f"the study {study.study_name!r} is kept in {describe_storage(storage)}: free space and run "
            "the command again to export it"
        ) from None


class ExportError(UserError, OSError):
    """A sweep's files could not be written (a full disk); the previous ones are whole."""


def _export(study: optuna.Study, out: Path, storage: str | None, plots: bool) -> dict[str, Path]:
    out.mkdir(parents=True, exist_ok=True)
    spec = study_spec(study)
    where = describe_storage(storage)
    written: dict[str, Path] = {}
    system = spec.landing_system
    best = best_trial(study)

    def entry(trial: FrozenTrial, extra: Mapping[str, Any] | None) -> tuple[Any, Any, Any, Any]:
        return (trial_params(study, trial), trial.user_attrs.get(ACTION_ATTR), trial_metrics(trial), extra)

    header = {"conditions": spec.conditions, "options": spec.options}
    if best is not None:
        written["best"] = save_param_file(
            out / "best.json",
            system,
            [entry(best, None)],
            **header,
            source=_source(study, where, best),
            single=True,
        )
    if len(study.directions) > 1:
        written["pareto"] = save_param_file(
            out / "pareto.json",
            system,
            [entry(t, {"trial": t.number}) for t in pareto_front(study)],
            **header,
            source={"storage": where, "study": study.study_name, "run": run_info()},
        )
    written["trials"] = save_trials_csv(study, out / "trials.csv")
    if spec.robust is not None:
        written["robust"] = save_robust(study, out / "robust.json")
    if plots:
        written.update(plot_study(study, out))
        if system.tuning.replays and base_trial(study) is not None:
            written["landing_comparison"] = plot_base_and_best(study, out / "landing_comparison.png")
    return written


def plot_base_and_best(study: optuna.Study, path: str | Path) -> Path:
    """The base's landing beside :func:`best_trial`'s, landed again on the study's conditions and
    options (:func:`fllwr_gym.tuning.comparison.plot_landing_comparison`); the base alone when it is the
    best or there is no safe set. Systems that replay a landing only (``TuningPart.replays``)."""
    spec = study_spec(study)
    system = spec.landing_system.with_options(spec.options)
    base, best = base_trial(study), best_trial(study)
    if base is None:
        raise ValueError(f"study {study.study_name!r} has no completed base trial to plot")
    chosen = [(f"baseline (trial {base.number})", base)]
    if best is not None and best.number != base.number:
        chosen.append((f"tuned: best safe set (trial {best.number})", best))
    landings = [
        (label, system.tuning.replay(spec.conditions, trial_params(study, trial))) for label, trial in chosen
    ]
    return plot_landing_comparison(landings, path, title=f"{study.study_name}: {study_verdict(study)}")
