"""Optuna sweeps of the compliance parameters for one descent condition.

A study is defined by its :class:`SweepSpec` (the descent condition, the objective, the tuned fields
and their base, the simulation options), stored in the study's user attributes so that resuming by
name checks it optimises the same thing. Each trial is one :func:`~fllwr_gym.simulate_landing`:

* objective ``"margins"``: maximise (torque margin, height margin), the two numbers 000 Sec. 5-6
  report; ``"reward"``: maximise the ``FLLWRLanding-v0`` reward
  (:func:`fllwr_gym.objectives.total_reward` of :func:`~fllwr_gym.objectives.landing_reward`);
* constraints: :func:`~fllwr_gym.objectives.landing_constraints`, recorded as the trial's ``constraints``
  list (:func:`record_constraints`, which samplers and optuna-dashboard read); objectives named with
  ``study.set_metric_names``
  (all ≤ 0 ⇔ the landing succeeded); every metric of the landing is a user attribute, the reward terms
  are ``user_attrs["reward_terms"]``, the worker that ran it ``user_attrs["worker"]``;
* search space: :class:`~fllwr_gym.parameter_space.ParameterSpace` bounds, ``suggest_float(log=...)``;
* trial 0 of a new study is the base (by default :data:`~fllwr_gym.params.BASELINE_PARAMS`), then any
  warm-start sets, as enqueued trials.

:func:`optimize` runs ``n_trials`` more trials in ``n_workers`` processes (one: in this process) on one
storage (:mod:`fllwr_gym.tuning.storage`); :func:`export` writes the best and Pareto sets as
parameter-set files (:mod:`fllwr_gym.io`) and the plots.

``SweepSpec.system`` picks what is tuned (:mod:`fllwr_gym.tuning.systems`): ``"fllwr"`` (the default,
all of the above), or ``"impedance-leg"`` / ``"impedance-tripod"``, where one trial is one step of
``ImpedanceLegLanding-v0`` / ``ImpedanceTripodLanding-v0``: ``"margins"`` maximises (torque margin,
bounce margin) under 001 Sec. 4's criteria as constraints, ``"reward"`` the env's reward; the base is
001's Case A and the tuned parameters (m_f, b_f, k_f in x and y) span the env's action range.
"""

from __future__ import annotations

import csv
import math
import multiprocessing
import os
import signal
import sys
import threading
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import optuna
from optuna.trial import FrozenTrial, TrialState

from fllwr_gym.errors import UserError
from fllwr_gym.io import save_param_sets, save_params
from fllwr_gym.objectives import total_reward
from fllwr_gym.params import ComplianceParams
from fllwr_gym.provenance import param_info
from fllwr_gym.run_info import run_info
from fllwr_gym.tuning.storage import (
    RECOVERED_ATTR,
    WORKER_ATTR,
    describe_storage,
    open_storage,
    recover_dead_workers,
    worker_identity,
)
from fllwr_gym.tuning.systems import Landing, System, get_system

__all__ = [
    "OBJECTIVE_NAMES",
    "SAMPLERS",
    "LandingObjective",
    "Progress",
    "RunSettings",
    "SweepError",
    "SweepSpec",
    "TrialSeededSampler",
    "base_trial",
    "best_trial",
    "export",
    "feasible",
    "feasible_trials",
    "improves_on",
    "make_sampler",
    "margins_summary",
    "objective_label",
    "open_study",
    "optimize",
    "parameter_table",
    "pareto_axes",
    "pareto_front",
    "plot_base_and_best",
    "plot_study",
    "study_verdict",
    "trial_metrics",
    "trial_params",
    "trial_reward",
    "trial_seed",
    "verdict",
    "weakest_margin",
    "worker_sampler",
]

Objective = Literal["margins", "reward"]
SamplerName = Literal["tpe", "gp", "nsga2", "random", "cmaes"]
SAMPLERS: tuple[str, ...] = ("tpe", "gp", "nsga2", "random", "cmaes")
OBJECTIVE_NAMES = {"margins": ("torque_margin", "height_margin"), "reward": ("reward",)}
"""Names of each objective mode's values, in order (all maximised), for the FLLWR
(``get_system(name).objective_names`` for any system)."""
SPEC_ATTR = "sweep_spec"
SOURCE_ATTR = "source"
SAMPLER_SEED_ATTR = "sampler_seed"
LANDED_ATTR = "landed_params"
ACTION_ATTR = "action"
REWARD_ATTR = "reward"
CONSTRAINT_NAMES_ATTR = "constraint_names"
"""The trial user attribute naming the values of its ``constraints`` list, in order."""
NON_METRIC_ATTRS = frozenset(
    {WORKER_ATTR, SOURCE_ATTR, "reward_terms", LANDED_ATTR, ACTION_ATTR, REWARD_ATTR, CONSTRAINT_NAMES_ATTR}
)


class SweepError(UserError, ValueError):
    """A sweep that cannot go on for a reason of the input or the machine (a study made for another
    sweep, a full disk in a worker), not a bug."""


@dataclass(frozen=True)
class SweepSpec:
    """What a study optimises (stored with it; a resumed study must have the same).

    ``conditions``, ``tuned``, ``base`` and ``options`` left at None take the system's defaults (for the
    FLLWR: ``DescentConditions()``, ``DEFAULT_TUNED``, ``BASELINE_PARAMS``, ``SimulationOptions()``; for
    the impedance systems: 001 Sec. 5's conditions, all six parameters, Case A, ``EnvOptions()``).
    """

    conditions: Any = None
    objective: Objective = "margins"
    tuned: tuple[str, ...] | None = None
    base: Any = None
    options: Any = None
    system: str = "fllwr"

    def __post_init__(self) -> None:
        system = get_system(self.system)
        for name, default in (
            ("conditions", system.default_conditions),
            ("tuned", system.default_tuned),
            ("base", system.default_base),
            ("options", system.default_options),
        ):
            if getattr(self, name) is None:
                object.__setattr__(self, name, default())
        object.__setattr__(self, "tuned", tuple(self.tuned))
        if self.objective not in system.objective_names:
            raise ValueError(
                f"objective must be one of {sorted(system.objective_names)}, got {self.objective!r}"
            )
        system.check(self.conditions, self.base, self.options)
        self.space()  # validates the tuned names and the base

    @property
    def landing_system(self) -> System:
        return get_system(self.system)

    def space(self) -> Any:
        return self.landing_system.space(tuple(self.tuned), self.base)

    @property
    def objective_names(self) -> tuple[str, ...]:
        return self.landing_system.objective_names[self.objective]

    @property
    def directions(self) -> list[str]:
        return ["maximize"] * len(self.objective_names)

    def to_attrs(self) -> dict[str, Any]:
        system = self.landing_system
        attrs = {
            "conditions": system.conditions_to_dict(self.conditions),
            "objective": self.objective,
            "tuned": list(self.tuned),
            "base": system.params_to_dict(self.base),
            "options": system.options_to_dict(self.options),
        }
        if self.system != "fllwr":  # FLLWR studies keep the attributes they had before systems existed
            attrs["system"] = self.system
        return attrs

    @classmethod
    def from_attrs(cls, attrs: dict[str, Any]) -> SweepSpec:
        name = attrs.get("system", "fllwr")
        system = get_system(name)
        return cls(
            conditions=system.conditions_from_dict(attrs["conditions"]),
            objective=attrs["objective"],
            tuned=tuple(attrs["tuned"]),
            base=system.params_from_dict(attrs["base"]),
            options=system.options_from_dict(attrs["options"]),
            system=name,
        )


@dataclass(frozen=True)
class RunSettings:
    """How trials are run (may change between resumptions of one study)."""

    sampler: SamplerName = "tpe"
    seed: int = 0
    n_startup_trials: int = 10
    n_workers: int = 1
    storage: str | None = None  # None: the default journal file (fllwr_gym.tuning.storage)
    heartbeat_interval: int = 10  # s, RDB storages only
    grace_period: int = 30  # s, RDB storages only
    max_retry: int = 3  # retries of one killed trial at most
    stale_after: float | None = None  # s, journal only: fail unowned RUNNING trials older than this
    progress: bool = True

    def __post_init__(self) -> None:
        if self.sampler not in SAMPLERS:
            raise ValueError(f"sampler must be one of {SAMPLERS}, got {self.sampler!r}")
        if self.n_workers < 1:
            raise ValueError(f"n_workers must be >= 1, got {self.n_workers}")

    def open_storage(self) -> optuna.storages.BaseStorage:
        return open_storage(
            self.storage,
            heartbeat_interval=self.heartbeat_interval,
            grace_period=self.grace_period,
            max_retry=self.max_retry,
        )


def make_sampler(
    name: str, objective: Objective, seed: int, n_startup_trials: int = 10, parallel: bool = False
) -> optuna.samplers.BaseSampler:
    """The sampler ``name``, seeded; constraints reach TPE, GP and NSGA-II through ``set_constraint``
    (random search and CMA-ES ignore them). CMA-ES is single-objective (objective ``"reward"``)."""
    if name == "tpe":
        return optuna.samplers.TPESampler(
            seed=seed, multivariate=True, n_startup_trials=n_startup_trials, constant_liar=parallel
        )
    if name == "gp":
        return optuna.samplers.GPSampler(
            seed=seed, n_startup_trials=n_startup_trials, deterministic_objective=True
        )
    if name == "nsga2":
        return optuna.samplers.NSGAIISampler(seed=seed)
    if name == "random":
        return optuna.samplers.RandomSampler(seed=seed)
    if name == "cmaes":
        if objective != "reward":
            raise ValueError("the cmaes sampler is single-objective: use objective 'reward'")
        warnings.filterwarnings("ignore", "Constraints have been set, but CmaEsSampler", UserWarning)
        return optuna.samplers.CmaEsSampler(seed=seed, n_startup_trials=n_startup_trials)
    raise ValueError(f"sampler must be one of {SAMPLERS}, got {name!r}")


def _same_values(a: dict[str, float], b: dict[str, float]) -> bool:
    return a.keys() == b.keys() and all(a[k] == b[k] for k in a)


def open_study(
    name: str,
    spec: SweepSpec,
    storage: optuna.storages.BaseStorage,
    sampler: optuna.samplers.BaseSampler | None = None,
    warm_start: Sequence[tuple[Any, str]] = (),
) -> optuna.Study:
    """Create study ``name`` (the base as trial 0, then the ``(params, source)`` warm-start sets, each
    once, as enqueued trials) or load it and check it was created for the same ``spec``."""
    study = optuna.create_study(
        study_name=name, storage=storage, sampler=sampler, directions=spec.directions, load_if_exists=True
    )
    stored = study.user_attrs.get(SPEC_ATTR)
    if study.metric_names is None:  # optuna-dashboard's axis and column names
        with warnings.catch_warnings():  # "experimental" since Optuna 3.2, and what the dashboard reads
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            study.set_metric_names(list(spec.objective_names))
    if stored is None:
        study.set_user_attr(SPEC_ATTR, spec.to_attrs())
        space = spec.space()
        queued: list[dict[str, float]] = []
        for params, source in [(spec.base, "base"), *warm_start]:
            values = space.values(params)
            space.from_values(values)  # raises if a warm-start set leaves the tuned ranges
            if any(_same_values(values, q) for q in queued):
                continue
            queued.append(values)
            study.enqueue_trial(values, user_attrs={SOURCE_ATTR: source})
    elif stored != spec.to_attrs():
        old = SweepSpec.from_attrs(stored).to_attrs()
        diff = sorted(k for k in old if old[k] != spec.to_attrs()[k])
        raise SweepError(
            f"study {name!r} exists for another sweep (differs in {diff}); use another --study name"
        )
    return study


class LandingObjective:
    """One trial = one landing of ``spec.conditions`` with the suggested parameters, through the
    system's lander (``simulate_landing`` for the FLLWR, one ``reset`` + ``step`` of the env for the
    impedance systems, which also record the landed set, its action and the env's reward)."""

    def __init__(self, spec: SweepSpec) -> None:
        self.spec = spec
        self.space = spec.space()
        self.land = spec.landing_system.lander(spec.options)

    def __call__(self, trial: optuna.Trial) -> float | tuple[float, ...]:
        trial.set_user_attr(WORKER_ATTR, worker_identity())
        values = {}
        for name in self.space.names:
            low, high, log = self.space.bounds(name)
            values[name] = trial.suggest_float(name, low, high, log=log)
        params = self.space.from_values(values)
        landing: Landing = self.land(self.spec.conditions, params)
        for key, value in landing.metrics.items():
            trial.set_user_attr(key, value)
        trial.set_user_attr("reward_terms", landing.reward_terms)
        if self.spec.system != "fllwr":
            trial.set_user_attr(LANDED_ATTR, self.spec.landing_system.params_to_dict(landing.params))
            trial.set_user_attr(ACTION_ATTR, landing.action)
            trial.set_user_attr(REWARD_ATTR, landing.reward)
        record_constraints(trial, landing.constraints)
        if self.spec.objective == "reward":
            return landing.reward
        return tuple(float(landing.metrics[name]) for name in self.spec.objective_names)


def trial_seed(seed: int, number: int) -> int:
    """Sampler seed of trial ``number``: the storage gives each trial of a study its own number, so
    concurrent workers and sweeps on one study never draw from the same stream, while one worker on the
    same history draws the same trials."""
    return int(np.random.SeedSequence([seed, number]).generate_state(1)[0])


CONSTRAINTS_ATTR = "constraints"
"""The trial system attribute holding the constraint values, a list in the system's order (≤ 0 feasible)."""


def record_constraints(trial: optuna.Trial, constraints: Mapping[str, float]) -> None:
    """Record a trial's constraints as the list ``constraints_func`` writes (system attribute
    ``constraints``), their names as the user attribute ``constraint_names``. Optuna's samplers and
    ``best_trials`` read the list as they read ``set_constraint``'s ``constraints:NAME`` keys, with the
    same values in the same order (so the same trials for the same seed), but key it ``"0"``, ``"1"``,
    ...: :func:`named_constraints` gives the names back. optuna-dashboard (0.21) reads only the list, so
    with ``set_constraint`` it showed no constraints and failed landings on its Pareto front."""
    values = [float(v) for v in constraints.values()]
    if any(math.isnan(v) for v in values):
        raise ValueError(f"constraint values must not be NaN, got {dict(constraints)}")
    trial.set_user_attr(CONSTRAINT_NAMES_ATTR, list(constraints))
    trial.storage.set_trial_system_attr(trial._trial_id, CONSTRAINTS_ATTR, values)


def named_constraints(trial: FrozenTrial) -> dict[str, float]:
    """``{name: value}`` of a trial's constraints (≤ 0 feasible)."""
    names = trial.user_attrs.get(CONSTRAINT_NAMES_ATTR)
    values = list(trial.constraints.values())
    return dict(zip(names, values, strict=True)) if names else dict(trial.constraints)


class TrialSeededSampler(optuna.samplers.BaseSampler):
    """The sampler ``factory(seed)`` makes, made afresh for each trial with :func:`trial_seed` of the
    trial's number (recorded as the trial's ``system_attrs["sampler_seed"]``). Each sampler keeps its
    history in the storage, not in the object, so only its random stream changes: before, every worker
    of a run drew one stream from (seed, finished trials, worker index), and two sweeps started on the
    same study history drew the same points."""

    def __init__(self, factory: Callable[[int], optuna.samplers.BaseSampler], seed: int) -> None:
        self._factory, self._seed = factory, seed
        self._inner = factory(seed)

    def before_trial(self, study: optuna.Study, trial: FrozenTrial) -> None:
        seed = trial_seed(self._seed, trial.number)
        self._inner = self._factory(seed)
        study._storage.set_trial_system_attr(trial._trial_id, SAMPLER_SEED_ATTR, seed)
        self._inner.before_trial(study, trial)

    def infer_relative_search_space(self, study: optuna.Study, trial: FrozenTrial) -> dict[str, Any]:
        return self._inner.infer_relative_search_space(study, trial)

    def sample_relative(
        self, study: optuna.Study, trial: FrozenTrial, search_space: dict[str, Any]
    ) -> dict[str, Any]:
        return self._inner.sample_relative(study, trial, search_space)

    def sample_independent(
        self, study: optuna.Study, trial: FrozenTrial, param_name: str, param_distribution: Any
    ) -> Any:
        return self._inner.sample_independent(study, trial, param_name, param_distribution)

    def after_trial(
        self,
        study: optuna.Study,
        trial: FrozenTrial,
        state: TrialState,
        values: Sequence[float] | None,
    ) -> None:
        self._inner.after_trial(study, trial, state, values)

    def reseed_rng(self) -> None:
        self._inner.reseed_rng()


def worker_sampler(spec: SweepSpec, settings: RunSettings) -> TrialSeededSampler:
    """The sampler of a sweep worker (:class:`TrialSeededSampler` of ``settings.sampler``)."""
    return TrialSeededSampler(
        lambda seed: make_sampler(
            settings.sampler,
            spec.objective,
            seed,
            settings.n_startup_trials,
            parallel=settings.n_workers > 1,
        ),
        settings.seed,
    )


COMPILE_NOTE = "the first trial waits for numba to compile the control loop (about 20 s once; cached after)"
"""Measured: 18.7 s for trial 0 of a fresh worktree's first sweep on a loaded 2-core machine, 0.2-0.6 s
per trial after."""


class Progress:
    """A sweep's progress on ``stream`` (default: stderr). On a terminal: a tqdm bar with the feasible
    count. Elsewhere (a log file, a pipe): a plain line every ``every`` finished trials (default: a tenth
    of the run) and one at the end, "50/200 trials, 41 feasible, best weakest margin 12.3 %", with no
    carriage returns. Both start with one line naming the run and :data:`COMPILE_NOTE`. ``add`` counts a
    finished trial (feasible: :func:`feasible`; its weakest margin over ``margins``)."""

    def __init__(
        self,
        name: str,
        total: int,
        margins: Sequence[str],
        stream: Any = None,
        every: int | None = None,
    ) -> None:
        self.name, self.total, self.margins = name, total, tuple(margins)
        self.stream = sys.stderr if stream is None else stream
        self.every = every or max(1, total // 10)
        self.done = self.feasible = 0
        self.best: float | None = None
        self._printed = 0
        isatty = getattr(self.stream, "isatty", None)
        self.tty = bool(isatty and isatty())
        print(f"{name}: {total} trials; {COMPILE_NOTE}", file=self.stream, flush=True)
        self._bar = None
        if self.tty:
            from tqdm.auto import tqdm

            self._bar = tqdm(total=total, desc=name, unit="trial", file=self.stream, dynamic_ncols=True)

    def line(self) -> str:
        best = "none safe yet" if self.best is None else f"best weakest margin {100 * self.best:.1f} %"
        return f"{self.done}/{self.total} trials, {self.feasible} feasible, {best}"

    def add(self, trial: FrozenTrial) -> None:
        self.done += 1
        if feasible(trial):
            self.feasible += 1
            margin = weakest_margin(trial, self.margins)
            self.best = margin if self.best is None else max(self.best, margin)
        if self._bar is not None:
            self._bar.set_postfix_str(f"{self.feasible} feasible", refresh=False)
            self._bar.update(1)
        elif self.done % self.every == 0 or self.done == self.total:
            self._emit()

    def _emit(self) -> None:
        print(f"{self.name}: {self.line()}", file=self.stream, flush=True)
        self._printed = self.done

    def close(self) -> None:
        """End the bar, or print the last count if it was not printed (a run cut short)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        elif self._printed != self.done:
            self._emit()


def _worker(
    name: str, spec: SweepSpec, settings: RunSettings, n_trials: int, progress: Progress | None = None
) -> None:
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    storage = settings.open_storage()
    study = optuna.load_study(study_name=name, storage=storage, sampler=worker_sampler(spec, settings))

    def recover(study: optuna.Study, _trial: FrozenTrial | None = None) -> None:
        recover_dead_workers(study, max_retry=settings.max_retry, stale_after=settings.stale_after)

    recover(study)
    callbacks: list[Callable[[optuna.Study, FrozenTrial], None]] = [recover]
    if progress is not None:
        callbacks.append(lambda _study, trial: progress.add(trial))
    try:
        study.optimize(LandingObjective(spec), n_trials=n_trials, callbacks=callbacks)
    except AssertionError as error:
        # Optuna 5.1's _run_trial asserts in a `finally` when the storage refused to end the trial (a
        # full disk), hiding that error: report the storage's error, not the assertion.
        cause = _user_error_in(error)
        if cause is None:
            raise
        raise cause from None


def _user_error_in(error: BaseException) -> UserError | None:
    """The :class:`UserError` that ``error`` was raised while handling, if any."""
    seen: set[int] = set()
    while error is not None and id(error) not in seen:
        if isinstance(error, UserError):
            return error
        seen.add(id(error))
        error = error.__context__
    return None


def _finished_by(storage: optuna.storages.BaseStorage, study_id: int, pid: int) -> int:
    """Trials process ``pid`` of this host finished (not those failed for it after it died)."""
    states = (TrialState.COMPLETE, TrialState.FAIL, TrialState.PRUNED)
    me = worker_identity(pid)
    return sum(
        1
        for t in storage.get_all_trials(study_id, deepcopy=False, states=states)
        if isinstance(who := t.user_attrs.get(WORKER_ATTR), dict)
        and (who.get("host"), who.get("pid")) == (me["host"], pid)
        and RECOVERED_ATTR not in t.system_attrs
    )


def _exit_with(parent: int) -> None:
    """End this process (SIGTERM) once process ``parent`` is gone (its pid is no longer our parent's)."""

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.25)
        os.kill(os.getpid(), signal.SIGTERM)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def _worker_process(
    name: str, spec: SweepSpec, settings: RunSettings, n_trials: int, parent: int, errors: Any
) -> None:
    """A worker process: ends with its parent, and reports a :class:`UserError` (a full disk, ...) to
    it as one line, exit status 2."""
    _exit_with(parent)
    try:
        _worker(name, spec, settings, n_trials)
    except UserError as error:
        errors.put(str(error))
        sys.exit(2)


def _why(code: int | None) -> str:
    if code is not None and code < 0:
        try:
            return f"was killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"was killed by signal {-code}"
    return f"exited with status {code}"


def optimize(
    name: str,
    spec: SweepSpec,
    settings: RunSettings,
    n_trials: int,
    warm_start: Sequence[tuple[Any, str]] = (),
    log: Callable[[str], None] | None = None,
) -> optuna.Study:
    """Create or resume study ``name`` and run ``n_trials`` more trials, split over
    ``settings.n_workers`` worker processes (one worker: in this process). Returns the study.

    Several workers: a worker killed by a signal is reported through ``log`` (default: stderr) and
    replaced by a new one that runs the trials it had left (its running trial is failed and queued again,
    :func:`~fllwr_gym.tuning.storage.recover_dead_workers`), ``settings.max_retry`` times per worker at
    most; the other workers go on. A worker that ends on a :class:`UserError` (a full disk) ends the
    sweep with that error, once the others are done; one that fails otherwise (a bug) with a
    ``RuntimeError``. Workers end with this process, however it ends."""
    log = log or (lambda line: print(line, file=sys.stderr, flush=True))
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    storage = settings.open_storage()
    study = open_study(name, spec, storage, warm_start=warm_start)
    shares = [
        n_trials // settings.n_workers + (i < n_trials % settings.n_workers)
        for i in range(settings.n_workers)
    ]
    margins = spec.landing_system.margin_names
    if settings.n_workers == 1:
        progress = Progress(name, n_trials, margins) if settings.progress else None
        try:
            _worker(name, spec, settings, n_trials, progress)
        finally:
            if progress is not None:
                progress.close()
        return optuna.load_study(study_name=name, storage=storage)
    context = multiprocessing.get_context("spawn")
    errors = context.SimpleQueue()

    def launch(share: int) -> Any:
        process = context.Process(
            target=_worker_process,
            args=(name, spec, settings, share, os.getpid(), errors),
            daemon=False,
        )
        process.start()
        return process

    running = {i: (launch(share), share) for i, share in enumerate(shares) if share}
    replaced = dict.fromkeys(running, 0)
    failures: list[str] = []
    states = (TrialState.COMPLETE, TrialState.FAIL, TrialState.PRUNED)
    before = {t.number for t in storage.get_all_trials(study._study_id, deepcopy=False, states=states)}
    progress = Progress(f"{name} ({len(running)} workers)", n_trials, margins) if settings.progress else None
    try:
        while running:
            time.sleep(0.2)
            for i, (process, share) in list(running.items()):
                if process.is_alive():
                    continue
                del running[i]
                process.join()
                code = process.exitcode
                if code == 0:
                    continue
                left = share - _finished_by(storage, study._study_id, process.pid)
                if code < 0 and left > 0 and replaced[i] < settings.max_retry:
                    replaced[i] += 1
                    running[i] = (launch(left), left)
                    log(
                        f"warning: sweep worker {i} (pid {process.pid}) {_why(code)}; its running "
                        f"trial is queued again and a new worker (pid {running[i][0].pid}) runs its "
                        f"{left} remaining trials"
                    )
                else:
                    failures.append(f"sweep worker {i} (pid {process.pid}) {_why(code)}")
                    log(f"warning: {failures[-1]}; {left} of its {share} trials not run")
            if progress is not None:
                for trial in storage.get_all_trials(study._study_id, deepcopy=False, states=states):
                    if trial.number not in before:
                        before.add(trial.number)
                        progress.add(trial)
    finally:
        for process, _ in running.values():
            process.terminate()
        for process, _ in running.values():
            process.join()
        if progress is not None:
            progress.close()
    reported = []
    while not errors.empty():
        reported.append(errors.get())
    if reported:
        raise SweepError(reported[0])
    if failures:
        raise RuntimeError("; ".join(failures))
    return optuna.load_study(study_name=name, storage=storage)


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
        return spec.landing_system.params_from_dict(trial.user_attrs[LANDED_ATTR])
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
    names = study_spec(study).landing_system.margin_names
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
    names = study_spec(study).landing_system.margin_names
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


# --- outputs ---------------------------------------------------------------------------------------


def _source(study: optuna.Study, storage: str, trial: FrozenTrial) -> dict[str, Any]:
    names = study_spec(study).objective_names
    return {
        "storage": storage,
        "study": study.study_name,
        "trial": trial.number,
        "values": dict(zip(names, trial.values, strict=True)),
        "run": run_info(),
    }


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
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns, restval="")
        writer.writeheader()
        writer.writerows({k: "" if v is None else v for k, v in row.items()} for row in rows)
    return path


def export(
    study: optuna.Study, out: str | Path, storage: str | None = None, plots: bool = True
) -> dict[str, Path]:
    """Write ``best.json`` (:func:`best_trial`), ``pareto.json`` (two objectives: the Pareto set, by
    torque margin), each with the versions and git commit that made it (``source.run``), ``trials.csv``
    (:func:`save_trials_csv`) and, with ``plots``, the PNGs of :func:`plot_study` into ``out``. Returns
    the paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    spec = study_spec(study)
    where = describe_storage(storage)
    written: dict[str, Path] = {}
    best = best_trial(study)
    if spec.system != "fllwr":
        written.update(_export_env_sets(study, spec, out, where, best))
    elif best is not None:
        written["best"] = save_params(
            out / "best.json",
            trial_params(study, best),
            conditions=spec.conditions,
            options=spec.options,
            metrics=trial_metrics(best),
            source=_source(study, where, best),
        )
    if len(study.directions) > 1 and spec.system == "fllwr":
        front = pareto_front(study)
        written["pareto"] = save_param_sets(
            out / "pareto.json",
            [(trial_params(study, t), trial_metrics(t), {"trial": t.number}) for t in front],
            conditions=spec.conditions,
            options=spec.options,
            source={"storage": where, "study": study.study_name, "run": run_info()},
        )
    written["trials"] = save_trials_csv(study, out / "trials.csv")
    if plots:
        written.update(plot_study(study, out))
        if spec.system == "fllwr" and base_trial(study) is not None:
            written["landing_comparison"] = plot_base_and_best(study, out / "landing_comparison.png")
    return written


def plot_base_and_best(study: optuna.Study, path: str | Path) -> Path:
    """The base's landing beside :func:`best_trial`'s, landed again on the study's conditions and
    options (:func:`fllwr_gym.tuning.comparison.plot_landing_comparison`); the base alone when it is the
    best or there is no safe set. FLLWR studies only."""
    from fllwr_gym.simulate import simulate_landing
    from fllwr_gym.tuning.comparison import plot_landing_comparison

    spec = study_spec(study)
    base, best = base_trial(study), best_trial(study)
    if base is None:
        raise ValueError(f"study {study.study_name!r} has no completed base trial to plot")
    chosen = [(f"baseline (trial {base.number})", base)]
    if best is not None and best.number != base.number:
        chosen.append((f"tuned: best safe set (trial {best.number})", best))
    landings = [
        (label, simulate_landing(spec.conditions, trial_params(study, trial), options=spec.options))
        for label, trial in chosen
    ]
    return plot_landing_comparison(landings, path, title=f"{study.study_name}: {study_verdict(study)}")


def _export_env_sets(
    study: optuna.Study, spec: SweepSpec, out: Path, where: str, best: FrozenTrial | None
) -> dict[str, Path]:
    from fllwr_gym.tuning.systems import save_env_sets

    written: dict[str, Path] = {}
    if best is not None:
        written["best"] = save_env_sets(
            out / "best.json",
            spec,
            [(trial_params(study, best), best.user_attrs[ACTION_ATTR], trial_metrics(best), None)],
            source=_source(study, where, best),
            single=True,
        )
    if len(study.directions) > 1:
        written["pareto"] = save_env_sets(
            out / "pareto.json",
            spec,
            [
                (trial_params(study, t), t.user_attrs[ACTION_ATTR], trial_metrics(t), {"trial": t.number})
                for t in pareto_front(study)
            ],
            source={"storage": where, "study": study.study_name, "run": run_info()},
        )
    return written


def _save(axes: Any, path: Path) -> Path:
    import matplotlib.pyplot as plt

    first = axes.flat[0] if isinstance(axes, np.ndarray) else axes
    figure = first.get_figure()
    figure.set_size_inches(max(figure.get_size_inches()[0], 8.0), max(figure.get_size_inches()[1], 5.0))
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def objective_label(name: str) -> str:
    """An objective's axis label with its unit: margins (fractions of their limits) in %."""
    words = name.replace("_", " ")
    return f"{words} [%]" if name.endswith("_margin") else words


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
    ax.set_xlabel(objective_label(names[0]))
    ax.set_ylabel(objective_label(names[1]))
    ax.set_title(f"Pareto front of {study.study_name}: {study_verdict(study)}", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return ax


def plot_study(study: optuna.Study, out: str | Path) -> dict[str, Path]:
    """Optimisation history (one PNG per objective), parameter importances (PED-ANOVA, needs no
    scikit-learn) and, for two objectives, the Pareto front, via ``optuna.visualization.matplotlib``.
    A plot the study cannot make yet (too few complete trials) is left out."""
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
            ax = vis.plot_optimization_history(study, target=target, target_name=name)
            ax.set_title(f"{study.study_name}: {name.replace('_', ' ')} of each trial (grey: failed landing)")
            ax.set_ylabel(
                f"{name.replace('_', ' ')}{' [fraction, 0.1 = 10 %]' if name.endswith('_margin') else ''}"
            )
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
    return written


def margins_summary(trial: FrozenTrial | None, system: str = "fllwr") -> str:
    if trial is None:
        return "no safe set found"
    return f"trial {trial.number}: {get_system(system).summary(trial.user_attrs)}"
