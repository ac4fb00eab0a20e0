"""Optuna sweeps of the compliance parameters for one descent condition.

A study is defined by its :class:`SweepSpec` (the descent condition, the objective, the tuned fields
and their base, the simulation options), stored in the study's user attributes so that resuming by
name checks it optimises the same thing. Each trial is one :func:`~fllwr_gym.simulate_landing`:

* objective ``"margins"``: maximise (torque margin, height margin), the two numbers 000 Sec. 5-6
  report; ``"reward"``: maximise the ``FLLWRLanding-v0`` reward
  (:func:`fllwr_gym.fllwr.objectives.total_reward` of :func:`~fllwr_gym.fllwr.objectives.landing_reward`);
* constraints: :func:`~fllwr_gym.fllwr.objectives.landing_constraints`, recorded as the trial's
  ``constraints`` list (:func:`~.spec.record_constraints`, which samplers and optuna-dashboard read);
  objectives named with ``study.set_metric_names`` (all ≤ 0 ⇔ the landing succeeded); every metric of the
  landing is a user attribute, the reward terms are ``user_attrs["reward_terms"]``, the worker that ran it
  ``user_attrs["worker"]``;
* search space: :class:`~fllwr_gym.parameter_space.ParameterSpace` bounds, ``suggest_float(log=...)``;
* trial 0 of a new study is the base (by default :data:`~fllwr_gym.fllwr.params.BASELINE_PARAMS`), then any
  warm-start sets, as enqueued trials.

:func:`optimize` runs ``n_trials`` more trials in ``n_workers`` processes (one: in this process) on one
storage (:mod:`fllwr_gym.tuning.storage`); :func:`export` writes the best and Pareto sets as
parameter-set files (:mod:`fllwr_gym.param_sets`) and the plots.

The package by concern: :mod:`.spec` (what a study optimises, its sampler and one trial), :mod:`.run`
(workers and :func:`optimize`), :mod:`.results` (reading a study: feasible, Pareto, best, verdict),
:mod:`.export` (the files) and :mod:`.plots` (the PNGs).

``SweepSpec.system`` picks what is tuned (:mod:`fllwr_gym.registry`, any
:class:`~fllwr_gym.task.LandingSystem`): the FLLWR (the default, all of the above), or 001's
impedance lander, single leg or tripod, where one trial is one step of its env: ``"margins"``
maximises (torque margin, bounce margin) under 001 Sec. 4's criteria as constraints, ``"reward"``
the env's reward; the base is
001's Case A and the tuned parameters (m_f, b_f, k_f in x and y) span the env's action range.

``SweepSpec.robust`` (a :class:`RobustObjective`, :mod:`.robust`) makes a trial N landings instead of
one: the same N conditions for every trial, drawn once from ranges of condition fields around the
spec's conditions; the objectives are the worst case or the CVaR_α of each margin over them, the
constraint the success rate (``min_success − rate ≤ 0``); ``robust.json`` and ``robust_conditions.png``
show the base's and the best set's landings.
"""

from fllwr_gym.tuning.sweep.export import export
from fllwr_gym.tuning.sweep.plots import pareto_axes
from fllwr_gym.tuning.sweep.results import (
    base_trial,
    best_trial,
    feasible,
    feasible_trials,
    improves_on,
    margins_summary,
    parameter_table,
    pareto_front,
    study_spec,
    study_verdict,
    trial_metrics,
    trial_origin,
    trial_params,
    trial_reward,
    verdict,
    weakest_margin,
)
from fllwr_gym.tuning.sweep.robust import RobustObjective, cvar, tail_size
from fllwr_gym.tuning.sweep.run import COMPILE_NOTE, Progress, check_run, finished_trials, optimize
from fllwr_gym.tuning.sweep.spec import (
    SAMPLER_SEED_ATTR,
    LandingObjective,
    RunSettings,
    SweepError,
    SweepSpec,
    make_sampler,
    named_constraints,
    open_study,
    trial_seed,
    worker_sampler,
)

__all__ = [
    "COMPILE_NOTE",
    "SAMPLER_SEED_ATTR",
    "LandingObjective",
    "Progress",
    "RobustObjective",
    "RunSettings",
    "SweepError",
    "SweepSpec",
    "base_trial",
    "best_trial",
    "check_run",
    "cvar",
    "export",
    "feasible",
    "feasible_trials",
    "finished_trials",
    "improves_on",
    "make_sampler",
    "margins_summary",
    "named_constraints",
    "open_study",
    "optimize",
    "parameter_table",
    "pareto_axes",
    "pareto_front",
    "study_spec",
    "study_verdict",
    "tail_size",
    "trial_metrics",
    "trial_origin",
    "trial_params",
    "trial_reward",
    "trial_seed",
    "verdict",
    "weakest_margin",
    "worker_sampler",
]
