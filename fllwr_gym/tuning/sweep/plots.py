"""The PNGs of a sweep: optimisation history, PED-ANOVA importances, the Pareto front, and a robust
study's landings of the base and best sets over its N conditions."""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import optuna
from optuna.trial import FrozenTrial, TrialState

from fllwr_gym.atomic import save_figure
from fllwr_gym.provenance import param_info
from fllwr_gym.tuning.sweep.results import (
    base_trial,
    best_trial,
    feasible,
    pareto_front,
    study_spec,
    study_verdict,
)
from fllwr_gym.tuning.sweep.robust import OUTCOMES_ATTR


def _save(axes: Any, path: Path) -> Path:
    import matplotlib.pyplot as plt

    first = axes.flat[0] if isinstance(axes, np.ndarray) else axes
    figure = first.get_figure()
    figure.set_size_inches(max(figure.get_size_inches()[0], 8.0), max(figure.get_size_inches()[1], 5.0))
    figure.tight_layout()
    save_figure(figure, path, dpi=110)
    plt.close(figure)
    return path


def objective_label(name: str, statistic: str = "") -> str:
    """An objective's axis label with its unit: margins (fractions of their limits) in %; a robust
    study's with its statistic first ("worst case torque margin [%]")."""
    words = f"{statistic} {name.replace('_', ' ')}".strip()
    return f"{words} [%]" if name.endswith("_margin") else words


TORQUE_MARGIN_NOTE = (
    "torque margin: of the delivered peak, which the IDU clips at its limit (a saturated landing reads 0 %; "
    "its command went over)"
)
"""Under every plot of a torque margin: the delivered torque cannot exceed the limit."""


def _statistic(study: optuna.Study) -> str:
    robust = study_spec(study).robust
    return robust.statistic if robust is not None else ""


def pareto_axes(study: optuna.Study) -> Any:
    """The two-objective trials on new axes, margins in %: failed landings (constraints violated) grey,
    safe ones blue, the feasible Pareto front (:func:`pareto_front`) joined in red, the base set
    (:func:`base_trial`) a black square and the chosen best set (:func:`best_trial`) a gold star."""
    import matplotlib.pyplot as plt

    names = study_spec(study).objective_names
    scale = [100.0 if name.endswith("_margin") else 1.0 for name in names]

    def xy(trials: Sequence[FrozenTrial]) -> tuple[list[float], list[float]]:
        return [t.values[0] * scale[0] for t in trials], [t.values[1] * scale[1] for t in trials]

    complete = [t for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)) if t.values]
    safe = [t for t in complete if feasible(t)]
    failed = [t for t in complete if not feasible(t)]
    front = sorted(pareto_front(study), key=lambda t: t.values[0])
    _, ax = plt.subplots(figsize=(8.0, 6.0))
    if failed:
        ax.scatter(*xy(failed), marker="x", color="0.6", label=f"failed landing ({len(failed)})")
    if safe:
        ax.scatter(*xy(safe), color="tab:blue", alpha=0.6, label=f"safe landing ({len(safe)})")
    if front:
        ax.plot(*xy(front), "o-", color="tab:red", mfc="none", ms=9, label=f"Pareto front ({len(front)})")
    base, best = base_trial(study), best_trial(study)
    if base is not None:
        ax.plot(*xy([base]), "ks", ms=10, mfc="none", mew=2, label=f"base set (trial {base.number})")
    if best is not None:
        ax.plot(
            *xy([best]), "*", color="gold", mec="k", ms=16, label=f"chosen best set (trial {best.number})"
        )
    ax.set_xlabel(objective_label(names[0], _statistic(study)))
    ax.set_ylabel(objective_label(names[1], _statistic(study)))
    ax.set_title(f"Pareto front of {study.study_name}: {study_verdict(study)}", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    if "torque_margin" in names:
        _note(ax, TORQUE_MARGIN_NOTE)
    return ax


def _note(ax: Any, text: str) -> None:
    """``text`` in small type under the axes."""
    ax.annotate(text, (0.0, -0.14), xycoords="axes fraction", fontsize=7, color="0.3", va="top")


def plot_study(study: optuna.Study, out: str | Path) -> dict[str, Path]:
    """Optimisation history (one PNG per objective), parameter importances (PED-ANOVA, needs no
    scikit-learn) and, for two objectives, the Pareto front, via ``optuna.visualization.matplotlib``;
    a robust study's :func:`plot_robust`. A plot the study cannot make yet (too few complete trials) is
    left out."""
    import matplotlib

    matplotlib.use("Agg")
    from optuna.importance import PedAnovaImportanceEvaluator
    from optuna.visualization import matplotlib as vis

    out = Path(out)
    names = study_spec(study).objective_names
    complete = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    written: dict[str, Path] = {}
    if len(complete) < 2:
        return written
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for i, name in enumerate(names):
            target = None if len(names) == 1 else (lambda t, i=i: t.values[i])
            shown = target
            if name.endswith("_margin"):  # in %, as every other margin the package shows
                shown = lambda t, i=i: 100.0 * t.values[i]  # noqa: E731
            ax = vis.plot_optimization_history(study, target=shown, target_name=name)
            ax.set_title(f"{study.study_name}: {name.replace('_', ' ')} of each trial (grey: failed landing)")
            ax.set_ylabel(objective_label(name, _statistic(study)))
            if name == "torque_margin":
                _note(ax, TORQUE_MARGIN_NOTE)
            written[f"history_{name}"] = _save(ax, out / f"history_{name}.png")
            try:
                ax = vis.plot_param_importances(
                    study, evaluator=PedAnovaImportanceEvaluator(), target=target, target_name=name
                )
                ax.set_title("", loc="left")  # optuna's "Hyperparameter Importances"
                ax.set_title(f"{study.study_name}: PED-ANOVA importances for {name.replace('_', ' ')}")
                ax.set_xlabel("PED-ANOVA importance (share of the total, sums to 1)")
                ax.set_ylabel("tuned parameter")
                written[f"importances_{name}"] = _save(ax, out / f"importances_{name}.png")
            except (ValueError, RuntimeError, ZeroDivisionError) as error:  # too few trials for PED-ANOVA
                print(f"importances of {name} not plotted: {error}")
        if len(names) > 1:
            written["pareto_front"] = _save(pareto_axes(study), out / "pareto_front.png")
    if study_spec(study).robust is not None and base_trial(study) is not None:
        written["robust_conditions"] = plot_robust(study, out / "robust_conditions.png")
    return written


def _unit(conditions: Any, name: str) -> str:
    try:
        unit = param_info(type(conditions), name).unit
    except (KeyError, TypeError):  # a component of a tuple field (foot_offset_1), not a field
        return ""
    return f" [{unit}]" if unit and unit != "-" else ""


def plot_robust(study: optuna.Study, path: str | Path) -> Path:
    """A robust study's N landings of the base set and of :func:`best_trial`: each margin (one panel
    each, in %) against the first ranged condition field; a dot a safe landing, a cross a failed one,
    the dashed line the margin's statistic (what the trial maximised)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    spec = study_spec(study)
    robust = spec.robust
    if robust is None:
        raise ValueError(f"study {study.study_name!r} is not a robust study")
    system = spec.landing_system
    space = robust.space(system)
    axis = space.observation_names[0]
    x = [space.flatten(c)[axis] for c in spec.robust_conditions()]
    base, best = base_trial(study), best_trial(study)
    chosen = [("base", base, "k")]
    if best is not None and base is not None and best.number != base.number:
        chosen.append(("best", best, "tab:orange"))
    names = system.tuning.margin_names
    figure, axes = plt.subplots(1, len(names), figsize=(5.0 * len(names), 4.5), squeeze=False)
    for ax, name in zip(axes[0], names, strict=True):
        for label, trial, color in chosen:
            if trial is None:
                continue
            outcomes = trial.user_attrs[OUTCOMES_ATTR]
            y = [100.0 * v for v in outcomes[name]]
            safe = outcomes["safe"]
            ax.scatter(
                [a for a, ok in zip(x, safe, strict=True) if ok],
                [b for b, ok in zip(y, safe, strict=True) if ok],
                color=color,
                s=25,
                label=f"{label} (trial {trial.number}): {sum(safe)}/{len(safe)} safe",
            )
            ax.scatter(
                [a for a, ok in zip(x, safe, strict=True) if not ok],
                [b for b, ok in zip(y, safe, strict=True) if not ok],
                color=color,
                marker="x",
                s=40,
            )
            ax.axhline(
                100.0 * trial.user_attrs[name],
                color=color,
                ls="--",
                lw=1,
                label=f"{label}: {robust.statistic} {100.0 * trial.user_attrs[name]:.1f} %",
            )
        ax.set_xlabel(f"{axis.replace('_', ' ')}{_unit(spec.conditions, axis)}")
        ax.set_ylabel(objective_label(name))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    figure.suptitle(f"{study.study_name}: {robust.describe()} (x: failed landing)", fontsize=9)
    return _save(axes, Path(path))
