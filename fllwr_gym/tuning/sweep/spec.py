"""What a study optimises (:class:`SweepSpec`), how trials run (:class:`RunSettings`), the seeded
samplers and one trial (:class:`LandingObjective`)."""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import optuna
from optuna.trial import FrozenTrial, TrialState

from fllwr_gym.errors import UserError
from fllwr_gym.fllwr.objectives import check_margin
from fllwr_gym.registry import DEFAULT_SYSTEM, Landing, get_system
from fllwr_gym.tuning.part import TunableSystem
from fllwr_gym.tuning.storage import (
    STORAGE_TIMEOUT,
    WORKER_ATTR,
    backend_of,
    open_storage,
    worker_identity,
)
from fllwr_gym.tuning.sweep.robust import (
    CONDITIONS_ATTR,
    DIGEST_ATTR,
    OUTCOMES_ATTR,
    STATISTIC_ATTR,
    SUCCESS_RATE_ATTR,
    RobustObjective,
    conditions_digest,
    conditions_json,
    evaluate,
    land_all,
)

Objective = Literal["margins", "reward"]
SamplerName = Literal["tpe", "gp", "nsga2", "random", "cmaes"]
SAMPLERS: tuple[str, ...] = ("tpe", "gp", "nsga2", "random", "cmaes")
MAX_SEED = 2**32 - 1
"""The largest seed the samplers take (numpy's)."""
SPEC_ATTR = "sweep_spec"
SOURCE_ATTR = "source"
SAMPLER_SEED_ATTR = "sampler_seed"
SAMPLED_BY_ATTR = "sampled_by"
"""The trial system attribute naming what drew a sampled trial's parameters: ``"<sampler>"`` where the
sampler's model did (``sample_relative`` gave them), ``"<sampler> startup"`` where it fell back to its
independent draws (TPE, GP and CMA-ES: random, before ``n_startup_trials`` trials finished). Enqueued
trials (the base, warm-start sets) have none: their ``user_attrs["source"]`` names them."""
LANDED_ATTR = "landed_params"
ACTION_ATTR = "action"
REWARD_ATTR = "reward"
CONSTRAINT_NAMES_ATTR = "constraint_names"
"""The trial user attribute naming the values of its ``constraints`` list, in order."""
NON_METRIC_ATTRS = frozenset(
    {
        WORKER_ATTR,
        SOURCE_ATTR,
        "reward_terms",
        LANDED_ATTR,
        ACTION_ATTR,
        REWARD_ATTR,
        CONSTRAINT_NAMES_ATTR,
        OUTCOMES_ATTR,
        STATISTIC_ATTR,
        DIGEST_ATTR,
    }
)


class SweepError(UserError, ValueError):
    """A sweep that cannot go on for a reason of the input or the machine (a study made for another
    sweep, a full disk in a worker), not a bug."""


def landing_system(name: str, margin: float = 0.0) -> TunableSystem[Any, Any, Any]:
    """The system ``name`` with a design ``margin`` (the systems that have one; 0: as registered)."""
    system = get_system(name)
    return dataclasses.replace(system, margin=margin) if margin != 0.0 else system


@dataclass(frozen=True)
class SweepSpec:
    """What a study optimises (stored with it; a resumed study must have the same).

    ``conditions``, ``tuned``, ``base`` and ``options`` left at None take the system's defaults (for the
    FLLWR: ``DescentConditions()``, ``DEFAULT_TUNED``, ``BASELINE_PARAMS``, ``SimulationOptions()``; for
    the impedance systems: 001 Sec. 5's conditions, all six parameters, Case A, ``EnvOptions()``).
    ``robust``: None, one landing of ``conditions`` per trial; a :class:`RobustObjective`, N landings of
    conditions drawn around them (:mod:`fllwr_gym.tuning.sweep.robust`). ``margin``: the design margin a
    safe landing must keep (the FLLWR: torque and height margins ≥ it, joints ≤ (1 − it) × the IDU
    rating; 0: the limits themselves).
    """

    conditions: Any = None
    objective: Objective = "margins"
    tuned: tuple[str, ...] | None = None
    base: Any = None
    options: Any = None
    system: str = DEFAULT_SYSTEM
    robust: RobustObjective | None = None
    margin: float = 0.0

    def __post_init__(self) -> None:
        system = get_system(self.system)
        if not hasattr(system, "margin"):
            if self.margin != 0.0:
                raise ValueError(f"margin = {self.margin!r}: the {self.system} system has no design margin")
        else:
            object.__setattr__(self, "margin", check_margin(self.margin))
        for name, default in (
            ("conditions", system.default_conditions),
            ("tuned", system.tuning.default_tuned),
            ("base", system.default_base),
            ("options", system.default_options),
        ):
            if getattr(self, name) is None:
                object.__setattr__(self, name, default())
        object.__setattr__(self, "tuned", tuple(self.tuned))
        if self.objective not in system.tuning.objective_names:
            raise ValueError(
                f"objective must be one of {sorted(system.tuning.objective_names)}, got {self.objective!r}"
            )
        system.tuning.check(self.conditions, self.base, self.options)
        self.space()  # validates the tuned names and the base
        if self.robust is not None:
            if not isinstance(self.robust, RobustObjective):
                raise ValueError(f"robust must be a RobustObjective or None, got {self.robust!r}")
            self.robust_conditions()  # validates the ranged fields against the system's

    def robust_conditions(self) -> list[Any]:
        """The N conditions every trial of a robust study lands (``[]`` for a one-condition study)."""
        if self.robust is None:
            return []
        return self.robust.draw(self.landing_system, self.conditions)

    @property
    def landing_system(self) -> TunableSystem[Any, Any, Any]:
        return landing_system(self.system, self.margin)

    def space(self) -> Any:
        return self.landing_system.space(tuple(self.tuned), self.base)

    @property
    def objective_names(self) -> tuple[str, ...]:
        return self.landing_system.tuning.objective_names[self.objective]

    @property
    def directions(self) -> list[str]:
        return ["maximize"] * len(self.objective_names)

    def to_attrs(self) -> dict[str, Any]:
        system = self.landing_system
        attrs = {
            "conditions": system.forms.conditions_to_dict(self.conditions),
            "objective": self.objective,
            "tuned": list(self.tuned),
            "base": system.forms.params_to_dict(self.base),
            "options": system.forms.options_to_dict(self.options),
        }
        attrs["system"] = self.system
        if self.robust is not None:  # absent otherwise: one-condition studies keep their stored form
            attrs["robust"] = self.robust.to_attrs()
        if self.margin != 0.0:  # likewise
            attrs["margin"] = self.margin
        return attrs

    @classmethod
    def from_attrs(cls, attrs: dict[str, Any]) -> SweepSpec:
        name = attrs.get("system", DEFAULT_SYSTEM)  # studies made before systems existed name none
        system = get_system(name)
        return cls(
            conditions=system.forms.conditions_from_dict(attrs["conditions"]),
            objective=attrs["objective"],
            tuned=tuple(attrs["tuned"]),
            base=system.forms.params_from_dict(attrs["base"]),
            options=system.forms.options_from_dict(attrs["options"]),
            system=name,
            robust=RobustObjective.from_attrs(attrs["robust"]) if attrs.get("robust") else None,
            margin=float(attrs.get("margin", 0.0)),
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
    storage_timeout: float = STORAGE_TIMEOUT  # s, RDB storages only: wait for a database that went away
    progress: bool = True
    landing_workers: int = 1  # robust studies: processes landing one trial's N conditions
    # robust studies: a concurrent.futures.Executor landing them instead (a Dask cluster's; n_workers 1)
    landing_executor: Any = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        if self.sampler not in SAMPLERS:
            raise ValueError(f"sampler must be one of {SAMPLERS}, got {self.sampler!r}")
        counts = {
            "seed": (self.seed, 0, MAX_SEED),
            "n_startup_trials": (self.n_startup_trials, 0, None),
            "n_workers": (self.n_workers, 1, None),
            "heartbeat_interval": (self.heartbeat_interval, 1, None),
            "grace_period": (self.grace_period, 1, None),
            "max_retry": (self.max_retry, 0, None),
            "landing_workers": (self.landing_workers, 1, None),
        }
        for name, (value, low, high) in counts.items():
            if not isinstance(value, int) or isinstance(value, bool):
                raise ValueError(f"{name} must be an integer, got {value!r}")
            if value < low or (high is not None and value > high):
                bound = f">= {low}" if high is None else f"in [{low}, {high}]"
                raise ValueError(f"{name} must be {bound}, got {value}")
        if self.landing_executor is not None:
            if not callable(getattr(self.landing_executor, "submit", None)):
                kind = type(self.landing_executor).__name__
                raise ValueError(f"landing_executor must be a concurrent.futures.Executor, got {kind}")
            if self.n_workers != 1:
                raise ValueError(
                    "landing_executor needs n_workers=1: the sweep's worker processes cannot share one "
                    "executor (start a sweep per machine on one storage instead, each with its own)"
                )
        if self.stale_after is not None and not (math.isfinite(self.stale_after) and self.stale_after > 0):
            raise ValueError(f"stale_after must be a finite number of seconds > 0, got {self.stale_after}")
        timeout = self.storage_timeout
        if (
            isinstance(timeout, bool)
            or not isinstance(timeout, int | float)
            or not (math.isfinite(timeout) and timeout > 0)
        ):
            raise ValueError(f"storage_timeout must be a finite number of seconds > 0, got {timeout!r}")

    def check(self, spec: SweepSpec) -> None:
        """Refuse settings that do not fit ``spec`` (before any study is created)."""
        if self.sampler == "cmaes" and spec.objective != "reward":
            raise SweepError(
                f"the cmaes sampler is single-objective: add --objective reward (got {spec.objective!r})"
            )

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


RESUMABLE_OPTIONS = ("stop_when_decided",)
"""Options a study may resume with changed: the outcome-decided stop keeps every constraint and
objective value a trial records (``evaluate.decided_stopping``), so trials with and without it compare."""


def comparable_options(options: Any) -> Any:
    """An options dict without the :data:`RESUMABLE_OPTIONS` (anything else as it is): what two landings'
    options must share for their recorded metrics to compare."""
    if not isinstance(options, dict):
        return options
    return {k: v for k, v in options.items() if k not in RESUMABLE_OPTIONS}


def _resumable(attrs: dict[str, Any]) -> dict[str, Any]:
    """A spec's attributes with :func:`comparable_options`, for comparing a resumed study's."""
    return {**attrs, "options": comparable_options(attrs["options"])} if "options" in attrs else attrs


def open_study(
    name: str,
    spec: SweepSpec,
    storage: optuna.storages.BaseStorage,
    sampler: optuna.samplers.BaseSampler | None = None,
    warm_start: Sequence[tuple[Any, str]] = (),
) -> optuna.Study:
    """Create study ``name`` (the base as trial 0, then the ``(params, source)`` warm-start sets, each
    once, as enqueued trials) or load it and check it was created for the same ``spec`` (a robust
    study: and that the spec still draws the conditions it recorded). The spec is stored last, so that
    called again after a lost connection cut it short, it queues only the sets not queued yet."""
    space = spec.space()
    for params, source in [(spec.base, "base"), *warm_start]:  # before the study exists
        try:
            space.from_values(space.values(params))
        except (ValueError, TypeError) as error:
            raise SweepError(f"warm-start set {source}: {error}") from None
    study = optuna.create_study(
        study_name=name, storage=storage, sampler=sampler, directions=spec.directions, load_if_exists=True
    )
    stored = study.user_attrs.get(SPEC_ATTR)
    if study.metric_names is None:  # optuna-dashboard's axis and column names
        with warnings.catch_warnings():  # "experimental" since Optuna 3.2, and what the dashboard reads
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            study.set_metric_names(list(spec.objective_names))
    drawn = conditions_json(spec.landing_system, spec.robust_conditions())
    if stored is None:  # new, or its making was cut short (a lost connection): made whole, each set once
        space = spec.space()
        queued = [t.system_attrs.get("fixed_params", t.params) for t in study.get_trials(deepcopy=False)]
        for params, source in [(spec.base, "base"), *warm_start]:
            values = space.values(params)
            space.from_values(values)  # raises if a warm-start set leaves the tuned ranges
            if any(_same_values(values, q) for q in queued):
                continue
            queued.append(values)
            study.enqueue_trial(values, user_attrs={SOURCE_ATTR: source})
        if spec.robust is not None:
            study.set_user_attr(CONDITIONS_ATTR, drawn)
        study.set_user_attr(SPEC_ATTR, spec.to_attrs())  # last: a study that holds its spec is whole
    elif _resumable(SweepSpec.from_attrs(stored).to_attrs()) != _resumable(spec.to_attrs()):
        old, new = _resumable(SweepSpec.from_attrs(stored).to_attrs()), _resumable(spec.to_attrs())
        diff = sorted(k for k in old.keys() | new.keys() if old.get(k) != new.get(k))
        if (
            "options" in diff
            and isinstance(old.get("options"), dict)
            and isinstance(new.get("options"), dict)
        ):
            o, n = old["options"], new["options"]
            diff.remove("options")
            diff += sorted(f"options.{k}" for k in o.keys() | n.keys() if o.get(k) != n.get(k))
        raise SweepError(
            f"study {name!r} exists for another sweep (differs in {diff}); use another --study name"
        )
    elif spec.robust is not None and study.user_attrs.get(CONDITIONS_ATTR) != drawn:
        raise SweepError(
            f"study {name!r} landed other conditions than its spec draws now (the condition sampler "
            "changed since it was made); use another --study name"
        )
    return study


class LandingObjective:
    """One trial = one landing of ``spec.conditions`` with the suggested parameters, through the
    system's lander (``simulate_landing`` for the FLLWR, one ``reset`` + ``step`` of the env for the
    impedance systems, which also record the landed set, its action and the env's reward).

    A robust spec: one trial = the same N landings of ``spec.robust_conditions()`` (drawn once, here),
    on ``landing_workers`` processes (or through ``landing_executor``, a
    :class:`concurrent.futures.Executor`: the same landings, in the same order), summed up by
    :func:`~fllwr_gym.tuning.sweep.robust.evaluate`."""

    def __init__(self, spec: SweepSpec, landing_workers: int = 1, landing_executor: Any = None) -> None:
        self.spec = spec
        self.space = spec.space()
        self.land = spec.landing_system.tuning.lander(spec.options)
        self.landing_workers = landing_workers
        self.landing_executor = landing_executor
        self.conditions = spec.robust_conditions()
        self.digest = conditions_digest(spec.landing_system, self.conditions) if spec.robust else ""

    def __call__(self, trial: optuna.Trial) -> float | tuple[float, ...]:
        trial.set_user_attr(WORKER_ATTR, worker_identity())
        values = {}
        for name in self.space.names:
            low, high, log = self.space.bounds(name)
            values[name] = trial.suggest_float(name, low, high, log=log)
        params = self.space.from_values(values)
        if self.spec.robust is not None:
            return self._robust(trial, params)
        landing: Landing = self.land(self.spec.conditions, params)
        attrs = {**landing.metrics, "reward_terms": landing.reward_terms}
        if self.spec.landing_system.tuning.rounds_params:
            attrs[LANDED_ATTR] = self.spec.landing_system.forms.params_to_dict(landing.params)
            attrs[ACTION_ATTR] = landing.action
            attrs[REWARD_ATTR] = landing.reward
        set_user_attrs(trial, attrs)
        record_constraints(trial, landing.constraints)
        if self.spec.objective == "reward":
            return landing.reward
        return tuple(float(landing.metrics[name]) for name in self.spec.objective_names)

    def _robust(self, trial: optuna.Trial, params: Any) -> float | tuple[float, ...]:
        spec, system = self.spec, self.spec.landing_system
        assert spec.robust is not None
        landings = land_all(
            spec.system,
            spec.options,
            params,
            self.conditions,
            self.landing_workers,
            margin=spec.margin,
            executor=self.landing_executor,
        )
        names = [
            n for n in dict.fromkeys((*system.tuning.margin_names, *spec.objective_names)) if n != "reward"
        ]
        result = evaluate(spec.robust, landings, names)
        attrs = {
            SUCCESS_RATE_ATTR: result.success_rate,
            **{name: result.values[name] for name in names},
            REWARD_ATTR: result.values["reward"],
            STATISTIC_ATTR: spec.robust.statistic,
            DIGEST_ATTR: self.digest,
            OUTCOMES_ATTR: result.outcomes,
        }
        if system.tuning.rounds_params:  # the landed set does not depend on the condition
            attrs[LANDED_ATTR] = system.forms.params_to_dict(landings[0].params)
            attrs[ACTION_ATTR] = landings[0].action
        set_user_attrs(trial, attrs)
        record_constraints(trial, result.constraints)
        if spec.objective == "reward":
            return result.values["reward"]
        return tuple(result.values[name] for name in spec.objective_names)


def trial_seed(seed: int, number: int) -> int:
    """Sampler seed of trial ``number``: the storage gives each trial of a study its own number, so
    concurrent workers and sweeps on one study never draw from the same stream, while one worker on the
    same history draws the same trials."""
    return int(np.random.SeedSequence([seed, number]).generate_state(1)[0])


def set_user_attrs(trial: optuna.Trial, attrs: Mapping[str, Any]) -> None:
    """``trial.set_user_attr`` of every item of ``attrs``, in order; on a database in one transaction
    (:meth:`~fllwr_gym.tuning.storage.ReconnectingRDBStorage.set_trial_user_attrs`: one commit for a
    trial's metrics instead of one each), on a journal one record each (its syncs deferred to the
    trial's end)."""
    many = getattr(backend_of(trial.storage), "set_trial_user_attrs", None)
    if many is None:
        for key, value in attrs.items():
            trial.set_user_attr(key, value)
        return
    many(trial._trial_id, attrs)
    trial._cached_frozen_trial.user_attrs.update(attrs)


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

    def __init__(
        self, factory: Callable[[int], optuna.samplers.BaseSampler], seed: int, name: str = ""
    ) -> None:
        self._factory, self._seed, self._name = factory, seed, name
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
        params = self._inner.sample_relative(study, trial, search_space)
        if self._name:  # what drew the trial (SAMPLED_BY_ATTR); the sampling itself is unchanged
            by = self._name if params else f"{self._name} startup"
            study._storage.set_trial_system_attr(trial._trial_id, SAMPLED_BY_ATTR, by)
        return params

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
        name=settings.sampler,
    )
