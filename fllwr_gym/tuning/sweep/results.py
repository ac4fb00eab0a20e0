"""Reading a study: feasible trials, the Pareto front, the base and best trials, the verdict."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import optuna
from optuna.trial import FrozenTrial, TrialState

from fllwr_gym.fllwr.objectives import total_reward
from fllwr_gym.fllwr.params import ComplianceParams
from fllwr_gym.provenance import param_info
from fllwr_gym.registry import DEFAULT_SYSTEM, get_system
from fllwr_gym.tuning.sweep.robust import OUTCOMES_ATTR, STATISTIC_ATTR, SUCCESS_RATE_ATTR
from fllwr_gym.tuning.sweep.spec import (
    LANDED_ATTR,
    NON_METRIC_ATTRS,
    REWARD_ATTR,
    SAMPLED_BY_ATTR,
    SOURCE_ATTR,
    SPEC_ATTR,
    SweepSpec,
)

# --- reading results -------------------------------------------------------------------------------


def feasible(trial: FrozenTrial) -> bool:
    """A complete trial whose every constraint is ≤ 0 (the landing succeeded)."""
    return (
        trial.state == TrialState.COMPLETE
        and bool(trial.constraints)
        and all(v <= 0.0 for v in trial.constraints.values())
    )


def feasible_trials(study: optuna.Study) -> list[FrozenTrial]:
    return [t for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)) if feasible(t)]


def trial_metrics(trial: FrozenTrial) -> dict[str, Any]:
    """The landing metrics a trial recorded (its user attributes less the bookkeeping ones)."""
    return {k: v for k, v in trial.user_attrs.items() if k not in NON_METRIC_ATTRS}


def trial_reward(trial: FrozenTrial) -> float:
    """The reward of a trial's landing (the env's own value for the impedance systems)."""
    if REWARD_ATTR in trial.user_attrs:
        return float(trial.user_attrs[REWARD_ATTR])
    return total_reward(trial.user_attrs["reward_terms"])


def study_spec(study: optuna.Study) -> SweepSpec:
    """The :class:`SweepSpec` a study was created for."""
    return SweepSpec.from_attrs(study.user_attrs[SPEC_ATTR])


def trial_params(study: optuna.Study, trial: FrozenTrial) -> ComplianceParams | Any:
    """The full parameter set a trial landed with (impedance systems: as rounded through the env's
    float32 action, which the trial recorded)."""
    spec = study_spec(study)
    if LANDED_ATTR in trial.user_attrs:
        return spec.landing_system.forms.params_from_dict(trial.user_attrs[LANDED_ATTR])
    return spec.space().from_values(trial.params)


def pareto_front(study: optuna.Study) -> list[FrozenTrial]:
    """The feasible trials no other feasible trial dominates (all objectives maximised), by first value."""
    trials = feasible_trials(study)
    values = [np.asarray(t.values) for t in trials]
    front = [
        t
        for t, v in zip(trials, values, strict=True)
        if not any(np.all(w >= v) and np.any(w > v) for w in values)
    ]
    unique: dict[tuple[float, ...], FrozenTrial] = {}
    for t in sorted(front, key=lambda t: (tuple(t.values), t.number)):
        unique.setdefault(tuple(t.values), t)  # repeated values (a retried or re-queued set) once
    return list(unique.values())


def weakest_margin(trial: FrozenTrial, names: Sequence[str] = ("torque_margin", "height_margin")) -> float:
    """min(torque margin, height margin) of a trial's landing: how close it came to either limit
    (``names``: the system's margins, torque and bounce margin for the impedance systems)."""
    return min(trial.user_attrs[name] for name in names)


def base_trial(study: optuna.Study) -> FrozenTrial | None:
    """The completed trial of the study's base set (trial 0 of a new study), if there is one."""
    for trial in study.trials:
        if trial.user_attrs.get(SOURCE_ATTR) == "base" and trial.state == optuna.trial.TrialState.COMPLETE:
            return trial
    return None


def improves_on(trial: FrozenTrial, base: FrozenTrial, names: Sequence[str]) -> bool:
    """Every margin in ``names`` at least the base's, and one of them larger."""
    mine = [trial.user_attrs[name] for name in names]
    theirs = [base.user_attrs[name] for name in names]
    return all(a >= b for a, b in zip(mine, theirs, strict=True)) and mine != theirs


def verdict(
    base: Mapping[str, float] | None,
    base_feasible: bool,
    best: Mapping[str, float] | None,
    n_trials: int,
    best_is_base: bool = False,
) -> str:
    """The sweep's one-sentence outcome from the margins (``{name: value}``) of the base and of the best
    set (None: there is none) and whether the base landed safely. A base that failed (or has not run):
    "safe set found" or "no safe set found in N trials"; a safe base: the best set is the base, equals
    it, "improves on every margin of the base" or "trades a margin against the base"."""
    if base is None or not base_feasible:
        fails = "the base has not run" if base is None else "the base fails"
        if best is None:
            return f"no safe set found in {n_trials} trials ({fails})"
        return f"safe set found where {fails}"
    if best is None:
        raise ValueError("a safe base is itself a safe set: best cannot be None")
    if best_is_base:
        return "best is the base: no trial improves on every margin of it"
    mine, theirs = [best[k] for k in base], [base[k] for k in base]
    if mine == theirs:
        return "best equals the base on every margin"
    if all(a >= b for a, b in zip(mine, theirs, strict=True)):
        return "best improves on every margin of the base"
    return "best trades a margin against the base"


def study_verdict(study: optuna.Study) -> str:
    """:func:`verdict` of a study's base and :func:`best_trial`, over its complete trials."""
    names = study_spec(study).landing_system.tuning.margin_names
    base, best = base_trial(study), best_trial(study)
    return verdict(
        {k: base.user_attrs[k] for k in names} if base is not None else None,
        base is not None and feasible(base),
        {k: best.user_attrs[k] for k in names} if best is not None else None,
        len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))),
        best_is_base=best is not None and base is not None and best.number == base.number,
    )


def best_trial(study: optuna.Study) -> FrozenTrial | None:
    """The feasible trial chosen as "best"; None if there is none. One objective: the highest value.
    Two: among the Pareto set's members that improve on a feasible base set (:func:`improves_on`), or
    the whole Pareto set where none does, the one with the largest weakest margin
    (:func:`weakest_margin`, ties: higher reward): the set that stays farthest from both limits without
    giving up a margin the base had."""
    if len(study.directions) == 1:
        candidates = feasible_trials(study)
        return max(candidates, key=lambda t: (t.value, -t.number)) if candidates else None
    candidates = pareto_front(study)
    if not candidates:
        return None
    names = study_spec(study).landing_system.tuning.margin_names
    base = base_trial(study)
    if base is not None and feasible(base):
        candidates = [t for t in candidates if improves_on(t, base, names)] or candidates
    return max(candidates, key=lambda t: (weakest_margin(t, names), trial_reward(t), -t.number))


def parameter_table(study: optuna.Study, best: FrozenTrial, base: FrozenTrial | None) -> str:
    """The tuned parameters of ``best`` beside those of ``base``, a line each with its unit."""
    space = study_spec(study).space()
    chosen = trial_params(study, best)
    values = space.values(chosen)
    reference = space.values(trial_params(study, base)) if base is not None else {}
    lines = [f"  {'parameter':24s} {'unit':12s} {'base':>12s} {'best':>12s}"]
    for name, value in values.items():
        try:
            unit = param_info(type(chosen), name).unit
        except KeyError:
            unit = ""
        was = f"{reference[name]:12.5g}" if name in reference else f"{'-':>12s}"
        lines.append(f"  {name:24s} {unit:12s} {was} {value:12.5g}")
    return "\n".join(lines)


_SAMPLER_LABELS = {
    "tpe": "a multivariate TPE suggestion (TPE's model of the trials finished before it)",
    "tpe startup": "a random startup trial of TPE (drawn before --n-startup-trials trials finished)",
    "gp": "a GP suggestion (the Gaussian process of the trials finished before it)",
    "gp startup": "a random startup trial of GP (drawn before --n-startup-trials trials finished)",
    "cmaes": "a CMA-ES suggestion",
    "cmaes startup": "a random startup trial of CMA-ES (drawn before --n-startup-trials trials finished)",
    "nsga2": "an NSGA-II offspring (crossover of earlier trials)",
    "nsga2 startup": "an NSGA-II random trial (its first generation)",
    "random startup": "a random-search trial",
}


def trial_origin(trial: FrozenTrial) -> str:
    """Where a trial's parameter set came from: the base set, an enqueued set (its file), or the
    sampler (:data:`~fllwr_gym.tuning.sweep.spec.SAMPLED_BY_ATTR`: its model or its random startup)."""
    source = trial.user_attrs.get(SOURCE_ATTR)
    if source == "base":
        return "the base set, enqueued as the study's first trial"
    if source is not None:
        return f"the enqueued set {source}"
    by = trial.system_attrs.get(SAMPLED_BY_ATTR)
    return _SAMPLER_LABELS.get(by, f"the sampler ({by})" if by else "the sampler")


def margins_summary(trial: FrozenTrial | None, system: str = DEFAULT_SYSTEM) -> str:
    """One line on a trial: its landing's summary (``Presentation.summary``), or for a robust trial
    (:func:`robust_summary`) its success over the N conditions and the statistic of each margin."""
    if trial is None:
        return "no safe set found"
    if OUTCOMES_ATTR in trial.user_attrs:
        return f"trial {trial.number}: {robust_summary(trial, system)}"
    return f"trial {trial.number}: {get_system(system).presentation.summary(trial.user_attrs)}"


def robust_summary(trial: FrozenTrial, system: str = DEFAULT_SYSTEM) -> str:
    """How a robust trial landed: "lands 7/8 conditions (88 %), worst case: torque margin 12.3 %,
    height margin 40.1 %; fails: 1 × torque_saturated" (the margins: their statistic over the N
    landings; then how many failed for each reason, the failure reason or else the violated
    constraints)."""
    attrs = trial.user_attrs
    outcomes = attrs[OUTCOMES_ATTR]
    safe = outcomes["safe"]
    violated = {k.removeprefix("constraint_"): v for k, v in outcomes.items() if k.startswith("constraint_")}
    reasons: dict[str, int] = {}
    for i, ok in enumerate(safe):
        if not ok:
            why = outcomes["failure_reason"][i] or "+".join(k for k, v in violated.items() if v[i] > 0.0)
            reasons[why] = reasons.get(why, 0) + 1
    margins = ", ".join(
        f"{name.replace('_', ' ')} {100 * attrs[name]:.1f} %"
        for name in get_system(system).tuning.margin_names
    )
    fails = f"; fails: {', '.join(f'{n} × {why}' for why, n in reasons.items())}" if reasons else ""
    return (
        f"lands {sum(safe)}/{len(safe)} conditions ({100 * attrs[SUCCESS_RATE_ATTR]:.0f} %), "
        f"{attrs[STATISTIC_ATTR]}: {margins}{fails}"
    )
