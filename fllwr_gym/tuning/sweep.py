"""Optuna sweeps of the compliance parameters for one descent condition.

A study is defined by its :class:`SweepSpec` (the descent condition, the objective, the tuned fields
and their base, the simulation options), stored in the study's user attributes so that resuming by
name checks it optimises the same thing. Each trial is one :func:`~fllwr_gym.simulate_landing`:

* objective ``"margins"``: maximise (torque margin, height margin), the two numbers 000 Sec. 5-6
  report; ``"reward"``: maximise the ``FLLWRLanding-v0`` reward
  (:func:`fllwr_gym.objectives.total_reward` of :func:`~fllwr_gym.objectives.landing_reward`);
* constraints: :func:`~fllwr_gym.objectives.landing_constraints` via ``trial.set_constraint``
  (all ≤ 0 ⇔ the landing succeeded); every metric of the landing is a user attribute, the reward terms
  are ``user_attrs["reward_terms"]``, the worker that ran it ``user_attrs["worker"]``;
* search space: :class:`~fllwr_gym.parameter_space.ParameterSpace` bounds, ``suggest_float(log=...)``;
* trial 0 of a new study is the base (by default :data:`~fllwr_gym.params.BASELINE_PARAMS`), then any
  warm-start sets, as enqueued trials.

:func:`optimize` runs ``n_trials`` more trials in ``n_workers`` processes (one: in this process) on one
storage (:mod:`fllwr_gym.tuning.storage`); :func:`export` writes the best and Pareto sets as
parameter-set files (:mod:`fllwr_gym.io`) and the plots.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import optuna
from optuna.trial import FrozenTrial, TrialState

from fllwr_gym.io import (
    conditions_from_dict,
    conditions_to_dict,
    options_from_dict,
    save_param_sets,
    save_params,
)
from fllwr_gym.objectives import landing_constraints, landing_reward, total_reward
from fllwr_gym.parameter_space import DEFAULT_TUNED, ParameterSpace
from fllwr_gym.params import BASELINE_PARAMS, ComplianceParams, DescentConditions
from fllwr_gym.simulate import SimulationOptions, simulate_landing
from fllwr_gym.tuning.storage import (
    WORKER_ATTR,
    describe_storage,
    open_storage,
    recover_dead_workers,
    worker_identity,
)

__all__ = [
    "OBJECTIVE_NAMES",
    "SAMPLERS",
    "LandingObjective",
    "RunSettings",
    "SweepSpec",
    "best_trial",
    "export",
    "feasible",
    "feasible_trials",
    "make_sampler",
    "margins_summary",
    "open_study",
    "optimize",
    "pareto_front",
    "plot_study",
    "trial_metrics",
    "trial_params",
    "trial_reward",
    "weakest_margin",
]

Objective = Literal["margins", "reward"]
SamplerName = Literal["tpe", "gp", "nsga2", "random", "cmaes"]
SAMPLERS: tuple[str, ...] = ("tpe", "gp", "nsga2", "random", "cmaes")
OBJECTIVE_NAMES = {"margins": ("torque_margin", "height_margin"), "reward": ("reward",)}
"""Names of each objective mode's values, in order (all maximised)."""
SPEC_ATTR = "sweep_spec"
SOURCE_ATTR = "source"
NON_METRIC_ATTRS = frozenset({WORKER_ATTR, SOURCE_ATTR, "reward_terms"})


@dataclass(frozen=True)
class SweepSpec:
    """What a study optimises (stored with it; a resumed study must have the same)."""

    conditions: DescentConditions = field(default_factory=DescentConditions)
    objective: Objective = "margins"
    tuned: tuple[str, ...] = DEFAULT_TUNED
    base: ComplianceParams = BASELINE_PARAMS
    options: SimulationOptions = field(default_factory=SimulationOptions)

    def __post_init__(self) -> None:
        if self.objective not in OBJECTIVE_NAMES:
            raise ValueError(f"objective must be one of {sorted(OBJECTIVE_NAMES)}, got {self.objective!r}")
        self.space()  # validates the tuned names and the base

    def space(self) -> ParameterSpace:
        return ParameterSpace(tuple(self.tuned), self.base)

    @property
    def directions(self) -> list[str]:
        return ["maximize"] * len(OBJECTIVE_NAMES[self.objective])

    def to_attrs(self) -> dict[str, Any]:
        return {
            "conditions": conditions_to_dict(self.conditions),
            "objective": self.objective,
            "tuned": list(self.tuned),
            "base": dataclasses.asdict(self.base),
            "options": dataclasses.asdict(self.options),
        }

    @classmethod
    def from_attrs(cls, attrs: dict[str, Any]) -> SweepSpec:
        return cls(
            conditions=conditions_from_dict(attrs["conditions"]),
            objective=attrs["objective"],
            tuned=tuple(attrs["tuned"]),
            base=ComplianceParams(**attrs["base"]),
            options=options_from_dict(attrs["options"]),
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
    warm_start: Sequence[tuple[ComplianceParams, str]] = (),
) -> optuna.Study:
    """Create study ``name`` (the base as trial 0, then the ``(params, source)`` warm-start sets, each
    once, as enqueued trials) or load it and check it was created for the same ``spec``."""
    study = optuna.create_study(
        study_name=name, storage=storage, sampler=sampler, directions=spec.directions, load_if_exists=True
    )
    stored = study.user_attrs.get(SPEC_ATTR)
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
        raise ValueError(
            f"study {name!r} exists for another sweep (differs in {diff}); use another --study name"
        )
    return study


class LandingObjective:
    """One trial = one landing of ``spec.conditions`` with the suggested parameters."""

    def __init__(self, spec: SweepSpec) -> None:
        self.spec = spec
        self.space = spec.space()

    def __call__(self, trial: optuna.Trial) -> float | tuple[float, float]:
        trial.set_user_attr(WORKER_ATTR, worker_identity())
        values = {}
        for name in self.space.names:
            low, high, log = self.space.bounds(name)
            values[name] = trial.suggest_float(name, low, high, log=log)
        params = self.space.from_values(values)
        metrics = simulate_landing(self.spec.conditions, params, options=self.spec.options).metrics
        for key, value in metrics.items():
            trial.set_user_attr(key, value)
        terms = landing_reward(metrics)
        trial.set_user_attr("reward_terms", terms)
        for key, value in landing_constraints(metrics).items():
            trial.set_constraint(key, value)
        if self.spec.objective == "reward":
            return total_reward(terms)
        return float(metrics["torque_margin"]), float(metrics["height_margin"])


def _run_seed(seed: int, n_existing: int, worker: int) -> int:
    """Sampler seed of one worker of one run: a fresh stream per resumption and per worker, yet the same
    for the same (seed, study history length, worker)."""
    return int(np.random.SeedSequence([seed, n_existing, worker]).generate_state(1)[0])


def _worker(
    name: str, spec: SweepSpec, settings: RunSettings, n_trials: int, worker: int, n_existing: int
) -> None:
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    storage = settings.open_storage()
    sampler = make_sampler(
        settings.sampler,
        spec.objective,
        _run_seed(settings.seed, n_existing, worker),
        settings.n_startup_trials,
        parallel=settings.n_workers > 1,
    )
    study = optuna.load_study(study_name=name, storage=storage, sampler=sampler)

    def recover(study: optuna.Study, _trial: FrozenTrial | None = None) -> None:
        recover_dead_workers(study, max_retry=settings.max_retry, stale_after=settings.stale_after)

    recover(study)
    study.optimize(
        LandingObjective(spec),
        n_trials=n_trials,
        callbacks=[recover],
        show_progress_bar=settings.progress and settings.n_workers == 1,
    )


def _finished(storage: optuna.storages.BaseStorage, study_id: int) -> int:
    states = (TrialState.COMPLETE, TrialState.FAIL, TrialState.PRUNED)
    return len(storage.get_all_trials(study_id, deepcopy=False, states=states))


def optimize(
    name: str,
    spec: SweepSpec,
    settings: RunSettings,
    n_trials: int,
    warm_start: Sequence[tuple[ComplianceParams, str]] = (),
) -> optuna.Study:
    """Create or resume study ``name`` and run ``n_trials`` more trials, split over
    ``settings.n_workers`` worker processes (one worker: in this process). Returns the study."""
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    storage = settings.open_storage()
    study = open_study(name, spec, storage, warm_start=warm_start)
    n_existing = len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.FAIL)))
    shares = [
        n_trials // settings.n_workers + (i < n_trials % settings.n_workers)
        for i in range(settings.n_workers)
    ]
    if settings.n_workers == 1:
        _worker(name, spec, settings, n_trials, 0, n_existing)
        return optuna.load_study(study_name=name, storage=storage)
    context = multiprocessing.get_context("spawn")
    processes = [
        context.Process(target=_worker, args=(name, spec, settings, share, i, n_existing), daemon=False)
        for i, share in enumerate(shares)
        if share
    ]
    for process in processes:
        process.start()
    start = _finished(storage, study._study_id)
    bar = None
    if settings.progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=n_trials, desc=f"{name} ({len(processes)} workers)")
    while any(p.is_alive() for p in processes):
        time.sleep(0.5)
        if bar is not None:
            bar.n = min(_finished(storage, study._study_id) - start, n_trials)
            bar.refresh()
    if bar is not None:
        bar.n = min(_finished(storage, study._study_id) - start, n_trials)
        bar.close()
    codes = [p.exitcode for p in processes]
    if any(codes):
        raise RuntimeError(f"sweep workers exited with codes {codes}")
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
    return total_reward(trial.user_attrs["reward_terms"])


def trial_params(study: optuna.Study, trial: FrozenTrial) -> ComplianceParams:
    """The full parameter set a trial landed with."""
    return SweepSpec.from_attrs(study.user_attrs[SPEC_ATTR]).space().from_values(trial.params)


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


def weakest_margin(trial: FrozenTrial) -> float:
    """min(torque margin, height margin) of a trial's landing: how close it came to either limit."""
    return min(trial.user_attrs["torque_margin"], trial.user_attrs["height_margin"])


def best_trial(study: optuna.Study) -> FrozenTrial | None:
    """The feasible trial chosen as "best"; None if there is none. One objective: the highest value.
    Two: the Pareto set's member with the largest weakest margin (:func:`weakest_margin`, ties: higher
    reward): the set that stays farthest from both the torque limit and the clearance."""
    if len(study.directions) == 1:
        candidates = feasible_trials(study)
        return max(candidates, key=lambda t: (t.value, -t.number)) if candidates else None
    candidates = pareto_front(study)
    if not candidates:
        return None
    return max(candidates, key=lambda t: (weakest_margin(t), trial_reward(t), -t.number))


# --- outputs ---------------------------------------------------------------------------------------


def _source(study: optuna.Study, storage: str, trial: FrozenTrial) -> dict[str, Any]:
    names = OBJECTIVE_NAMES[study.user_attrs[SPEC_ATTR]["objective"]]
    return {
        "storage": storage,
        "study": study.study_name,
        "trial": trial.number,
        "values": dict(zip(names, trial.values, strict=True)),
    }


def export(
    study: optuna.Study, out: str | Path, storage: str | None = None, plots: bool = True
) -> dict[str, Path]:
    """Write ``best.json`` (:func:`best_trial`), ``pareto.json`` (two objectives: the Pareto set, by
    torque margin) and, with ``plots``, the PNGs of :func:`plot_study` into ``out``. Returns the paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    spec = SweepSpec.from_attrs(study.user_attrs[SPEC_ATTR])
    where = describe_storage(storage)
    written: dict[str, Path] = {}
    best = best_trial(study)
    if best is not None:
        written["best"] = save_params(
            out / "best.json",
            trial_params(study, best),
            conditions=spec.conditions,
            options=spec.options,
            metrics=trial_metrics(best),
            source=_source(study, where, best),
        )
    if len(study.directions) > 1:
        front = pareto_front(study)
        written["pareto"] = save_param_sets(
            out / "pareto.json",
            [(trial_params(study, t), trial_metrics(t), {"trial": t.number}) for t in front],
            conditions=spec.conditions,
            options=spec.options,
            source={"storage": where, "study": study.study_name},
        )
    if plots:
        written.update(plot_study(study, out))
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


def plot_study(study: optuna.Study, out: str | Path) -> dict[str, Path]:
    """Optimisation history (one PNG per objective), parameter importances (PED-ANOVA, needs no
    scikit-learn) and, for two objectives, the Pareto front, via ``optuna.visualization.matplotlib``.
    A plot the study cannot make yet (too few complete trials) is left out."""
    import matplotlib

    matplotlib.use("Agg")
    from optuna.importance import PedAnovaImportanceEvaluator
    from optuna.visualization import matplotlib as vis

    out = Path(out)
    names = OBJECTIVE_NAMES[study.user_attrs[SPEC_ATTR]["objective"]]
    complete = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    written: dict[str, Path] = {}
    if len(complete) < 2:
        return written
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for i, name in enumerate(names):
            target = None if len(names) == 1 else (lambda t, i=i: t.values[i])
            ax = vis.plot_optimization_history(study, target=target, target_name=name)
            written[f"history_{name}"] = _save(ax, out / f"history_{name}.png")
            try:
                ax = vis.plot_param_importances(
                    study, evaluator=PedAnovaImportanceEvaluator(), target=target, target_name=name
                )
                written[f"importances_{name}"] = _save(ax, out / f"importances_{name}.png")
            except (ValueError, RuntimeError, ZeroDivisionError) as error:  # too few trials for PED-ANOVA
                print(f"importances of {name} not plotted: {error}")
        if len(names) > 1:
            ax = vis.plot_pareto_front(study, target_names=list(names))
            written["pareto_front"] = _save(ax, out / "pareto_front.png")
    return written


def margins_summary(trial: FrozenTrial | None) -> str:
    if trial is None:
        return "no safe set found"
    m = trial.user_attrs
    return (
        f"trial {trial.number}: torque margin {100 * m['torque_margin']:.1f} %, height margin "
        f"{100 * m['height_margin']:.1f} %, peak {m['peak_torque']:.1f} N·m, "
        f"lowest {m['min_body_height']:.4f} m"
    )
