"""Optuna sweep of the landing controller's compliance parameters for one descent condition.

    python -m train.sweep --preset parabolic --n-trials 100              # TPE, two objectives
    python -m train.sweep --study para-reward --objective reward --sampler cmaes
    python -m train.sweep --n-trials 100 --n-workers 2                   # two processes, one journal
    python -m train.sweep --storage postgresql://user:pw@host/db         # many machines (docs/sweeps.md)
    python -m train.sweep --system impedance-leg --vz -0.2 --n-trials 200  # 001's lander, via its env
    python -m train.sweep --preset vertical --robust 8 --ranges vertical_velocity=-2.4:-1.8  # robust
    python -m train.sweep --preset parabolic --no-stop-when-decided      # every landing to its end

Each trial is one landing; objectives: ``margins`` (maximise torque margin and height margin, 000 Sec.
5-6) or ``reward`` (the FLLWRLanding-v0 reward); the landing's success constraints go to the sampler
via trial.set_constraint; trial 0 is the baseline. The study resumes by name (running the command
again adds --n-trials trials). Writes OUT/best.json, OUT/pareto.json (two objectives) and the plots;
best.json loads with fllwr_gym.param_sets.load_params / load_conditions / load_options.
Browse a study live: optuna-dashboard runs/sweeps/journal.log (or the PostgreSQL URL).

Each FLLWR landing stops once every metric its constraints and objectives read is decided
(SimulationOptions.stop_when_decided, fllwr_gym.fllwr.simulation.stopping; on by default,
--no-stop-when-decided turns it off): the same feasible set and constraint values (python -m
evaluate.decided_stopping measures it), in fewer ticks; a study resumes with it on or off. --stop-when-failed
also stops a landing at once when it fails for good (its violations are then those up to the stop): part of
the study's options, a study resumes only with the setting it was made with.

--system impedance-leg / impedance-tripod sweeps the impedance filter of seed 001's lander instead, one
trial = one step of ImpedanceLegLanding-v0 / ImpedanceTripodLanding-v0 (fllwr_gym.registry): the
condition is 001 Sec. 5's (released from 10.85 m at --vz, default -0.4 m/s, on --gravity, default 1 mm/s²,
--ground-stiffness, --ground-damping), objectives (torque margin, bounce margin) under Sec. 4's criteria
(--torque-limit 100 N·m for both joints, --bounce-limit 0.8 m) as constraints, or the env's reward; trial
0 is Case A; --preset, --vx, --vy, --payload, the terrain flags (--slope, --slope-direction,
--foot-offsets, --rock-density, --rock-size, --terrain-seed) and --start are FLLWR-only. Its best.json and
pareto.json also hold each set's env action; fllwr_gym.param_sets.load_param_file reads the files of every
system.

--robust N makes each trial land N conditions instead of one: drawn once from --ranges FIELD=LOW:HIGH
(condition fields, the syntax of train.policy; the other fields stay at the condition above) with
--robust-seed (default --seed), the same N for every trial (common random numbers). The objectives are
then the worst case (--cvar 0, the default) or the CVaR_ALPHA (--cvar ALPHA: the mean of each margin's
worst ceil(ALPHA·N) values; 1: the mean) of each margin over the N landings, the one constraint
min_success − success rate ≤ 0 (--min-success, default 1: every drawn landing must succeed, as one
landing must in a one-condition sweep); OUT/robust.json holds the conditions and the base's and best
set's landings, robust_conditions.png plots them. A study keeps its spec: a robust one resumes only
with the same --robust, --ranges, --robust-seed, --cvar and --min-success (the default study name gets
"-robust"). --landing-workers runs one trial's N landings on that many processes.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from fllwr_gym.command_line import (
    SEED,
    check_writable,
    cli_main,
    field,
    parse,
    parse_ranges,
    parse_values,
    user_errors,
)
from fllwr_gym.errors import UsageError
from fllwr_gym.fllwr.params import ComplianceParams, DescentConditions
from fllwr_gym.fllwr.presentation import StopFlags, TerrainFlags, stop_overrides, terrain_overrides
from fllwr_gym.fllwr.simulation.simulate import SimulationOptions
from fllwr_gym.param_sets import load_param_file
from fllwr_gym.parameter_space import tunable_fields
from fllwr_gym.registry import DEFAULT_SYSTEM, SystemName, get_system
from fllwr_gym.tuning.storage import DEFAULT_JOURNAL, STORAGE_TIMEOUT, describe_storage
from fllwr_gym.tuning.sweep import (
    RobustObjective,
    RunSettings,
    SweepSpec,
    base_trial,
    best_trial,
    check_run,
    export,
    feasible_trials,
    margins_summary,
    optimize,
    parameter_table,
    study_verdict,
    trial_origin,
)

_DEFAULT_OPTIONS = SimulationOptions()


@dataclass(frozen=True)
class Args(TerrainFlags, StopFlags):
    system: SystemName = field(  # noqa: RUF009 (a str: one of SYSTEM_NAMES)
        DEFAULT_SYSTEM,
        "what to tune: the FLLWR (000) or 001's impedance lander, single leg or tripod, via its env",
    )
    study: str = field("", "study name, resumed if it exists (default: the preset's or the system's name)")
    preset: Literal["parabolic", "vertical"] = field(
        "parabolic", "descent condition (000 Table 3) to start from"
    )
    vz: float | None = field(
        None, "override: vertical velocity [m/s], negative down: at touchdown (fllwr), at release (impedance)"
    )
    vx: float | None = field(None, "override: horizontal (forward) velocity at touchdown [m/s]")
    vy: float | None = field(None, "override: lateral velocity at touchdown [m/s]")
    payload: float | None = field(None, "override: payload [kg] (the robot itself is 40 kg)")
    gravity: float | None = field(None, "override: gravity [m/s²]")
    faults: tuple[str, ...] = field(
        (),
        "fllwr: faults and sensor imperfection of every landing, NAME=VALUE each, NAME a "
        "fllwr_gym.fllwr.params.faults.Faults field or component (idu_scale.leg1_rocker=0: a dead IDU; "
        "latency=0.004; "
        "locked_joints.leg2_thigh=1)",
        metavar="NAME=VALUE",
    )
    ground_stiffness: float | None = field(None, "override: ground stiffness K [N/m]")
    ground_damping: float | None = field(None, "override: ground damping B [N·s/m]")
    torque_limit: float | None = field(
        None, "001's lander: per-joint peak torque limit [N·m] (001 Sec. 4: 100)"
    )
    bounce_limit: float | None = field(
        None, "001's lander: limit of the main mass's bounce [m] (001 Sec. 4: 0.8)"
    )
    objective: Literal["margins", "reward"] = field(
        "margins", "what to maximise: (torque margin, height margin) or the env reward"
    )
    margin: float = field(
        0.0,
        "design margin a safe landing must keep (FLLWR): torque and height margins >= it, joint speeds <= "
        "(1 - it) x the IDU rating; 0: the limits themselves",
    )
    sampler: Literal["tpe", "gp", "nsga2", "random", "cmaes"] = field(
        "tpe", "tpe is multivariate; cmaes is single-objective (--objective reward)"
    )
    robust: int = field(
        0,
        "conditions each trial lands, drawn once from --ranges, the same for every trial (0: one, the "
        "condition)",
    )
    ranges: tuple[str, ...] = field(
        (),
        "--robust: the condition distribution, FIELD=LOW:HIGH each; fllwr: FIELD of "
        f"{' '.join(f.name for f in dataclasses.fields(DescentConditions))}; impedance: velocity height "
        "gravity ground_stiffness ground_damping friction",
        metavar="FIELD=LOW:HIGH",
    )
    cvar: float | None = field(
        None,
        "--robust: maximise each margin's CVaR_ALPHA, the mean of its worst ceil(ALPHA·N) values "
        "(default 0: the worst case; 1: the mean)",
    )
    min_success: float | None = field(
        None, "--robust: success rate over the N conditions a feasible set needs (default 1: all of them)"
    )
    robust_seed: int | None = field(None, "--robust: seed of the N conditions (default: --seed)", **SEED)
    landing_workers: int = field(1, "--robust: processes landing one trial's N conditions")
    n_trials: int = field(50, "trials to add in this run (over all workers)")
    n_workers: int = field(1, "worker processes on this machine sharing the study")
    seed: int = field(0, "sampler seed (same seed and study history -> same trials with one worker)", **SEED)
    n_startup_trials: int = field(10, "random trials before TPE / GP / CMA-ES model the results")
    tune: tuple[str, ...] = field(
        (),
        "fields to tune, the rest stay at the base: fllwr, of "
        f"{' '.join(tunable_fields(ComplianceParams))}; impedance, of m_fx m_fy b_fx b_fy k_fx k_fy "
        "(default: the system's set, DEFAULT_TUNED or all six)",
    )
    duration: float | None = field(
        None,
        f"simulated seconds after touchdown at most (fllwr: stops once settled, default "
        f"{_DEFAULT_OPTIONS.duration_after_touchdown:g}; impedance: SimOptions.window, default 6)",
    )
    start: Literal["touchdown", "release"] = field(_DEFAULT_OPTIONS.start, "start mode of the landing")
    enqueue: tuple[Path, ...] = field(
        (), "parameter-set JSON files to try first in a new study (warm start)", path="input"
    )
    fill_from_baseline: bool = field(
        False, "take the fields a partial --enqueue set lacks from BASELINE_PARAMS (refused otherwise)"
    )
    storage: str | None = field(
        None, f"journal file path or SQLAlchemy URL (postgresql://...); default {DEFAULT_JOURNAL}"
    )
    heartbeat_interval: int = field(10, "RDB storage: seconds between a worker's heartbeats")
    grace_period: int = field(30, "RDB storage: seconds without heartbeat after which a trial is failed")
    max_retry: int = field(3, "times a killed worker's trial is retried at most")
    stale_after: float | None = field(
        None, "journal: also fail RUNNING trials of unknown or remote workers older than this [s]"
    )
    storage_timeout: float = field(
        STORAGE_TIMEOUT,
        "RDB storage: seconds to wait for a database that stopped answering (a restart) before the sweep "
        "ends; the trial it interrupted is failed and run again",
    )
    out: Path | None = field(None, "output folder (default runs/sweeps/STUDY)", path="output")  # noqa: RUF009
    plots: bool = field(True, "write the PNG plots")
    progress: bool = field(True, "show a progress bar")


_FLAG_FIELDS = (
    ("vx", "horizontal_velocity"),
    ("vy", "lateral_velocity"),
    ("payload", "payload"),
    ("gravity", "gravity"),
    ("ground_stiffness", "ground_stiffness"),
    ("ground_damping", "ground_damping"),
)
"""(flag, condition field) of the overrides other than --vz (the system's descent velocity) and the
terrain; a field the system's conditions lack is not overridden."""


def conditions_of(args: Args) -> Any:
    """The system's conditions (the FLLWR: the --preset; 001's lander: Sec. 5's) with the overrides."""
    system = get_system(args.system)
    base = (
        system.presentation.presets[args.preset]
        if system.presentation.presets
        else system.default_conditions()
    )
    overrides = {system.tuning.axes[0]: args.vz, **{name: getattr(args, flag) for flag, name in _FLAG_FIELDS}}
    overrides = {k: v for k, v in overrides.items() if v is not None} | terrain_overrides(args)
    known = set(system.forms.conditions_to_dict(base)) | set(system.env.condition_info(base))
    flag_of = {
        system.tuning.axes[0]: "--vz",
        **{name: "--" + flag.replace("_", "-") for flag, name in _FLAG_FIELDS},
    }
    unknown = [flag_of.get(k, "--" + k.replace("_", "-")) for k in overrides if k not in known]
    if unknown:
        raise UsageError(f"{' '.join(unknown)}: not a condition of --system {args.system}")
    conditions = system.tuning.with_axes(base, {k: v for k, v in overrides.items() if k in known})
    return faults_of(args, system, conditions)


def faults_of(args: Args, system: Any, conditions: Any) -> Any:
    """``conditions`` with the --faults values (``UsageError`` naming a malformed item, a name the
    system's conditions lack or a bad value)."""
    if not args.faults:
        return conditions
    values = {f"faults.{name}": value for name, value in parse_values(args.faults, "--faults").items()}
    known = set(system.env.condition_info(conditions))
    unknown = sorted(name.removeprefix("faults.") for name in values if name not in known)
    if unknown:
        names = " ".join(sorted(n.removeprefix("faults.") for n in known if n.startswith("faults.")))
        raise UsageError(f"--faults: unknown name(s) {unknown} for --system {args.system}; known: {names}")
    try:
        return system.tuning.with_axes(conditions, values)
    except ValueError as error:
        raise UsageError(f"--faults: {error}") from None


def robust_of(args: Args) -> RobustObjective | None:
    """The robust objective of --robust, --ranges, --cvar, --min-success, --robust-seed (None without
    --robust; ``UsageError`` for the others given without it, or --robust without --ranges)."""
    if args.robust < 0:
        raise UsageError(f"--robust must be >= 0 (0: one condition), got {args.robust}")
    if not args.robust:
        given = [
            flag
            for flag, value in (
                ("--ranges", args.ranges),
                ("--cvar", args.cvar),
                ("--min-success", args.min_success),
                ("--robust-seed", args.robust_seed),
            )
            if value not in (None, ())
        ]
        if given:
            raise UsageError(f"{' '.join(given)} need --robust N (the conditions each trial lands)")
        return None
    if not args.ranges:
        raise UsageError("--robust N needs --ranges FIELD=LOW:HIGH ... (the fields to vary)")
    return RobustObjective(
        ranges=parse_ranges(args.ranges),
        n=args.robust,
        seed=args.seed if args.robust_seed is None else args.robust_seed,
        cvar=0.0 if args.cvar is None else args.cvar,
        min_success=1.0 if args.min_success is None else args.min_success,
    )


def spec_of(args: Args) -> SweepSpec:
    system = get_system(args.system)
    limits = (("--torque-limit", args.torque_limit), ("--bounce-limit", args.bounce_limit))
    if args.system == "fllwr" and any(value is not None for _, value in limits):
        given = " ".join(flag for flag, value in limits if value is not None)
        raise UsageError(f"{given}: for the impedance systems (the FLLWR's limits are its robot's)")
    options = system.presentation.options_from_flags(
        args.duration, args.start, args.torque_limit, args.bounce_limit
    )
    options = stop_overrides(args, options)
    return SweepSpec(
        conditions=conditions_of(args),
        objective=args.objective,
        tuned=args.tune or None,
        options=options,
        system=args.system,
        robust=robust_of(args),
        margin=args.margin,
    )


@cli_main
def main(argv: list[str] | None = None) -> None:
    with user_errors(ValueError, TypeError, OSError):  # bad flag values and files
        args = parse(Args, argv, __doc__)
        system = get_system(args.system)
        spec = spec_of(args)
        name = args.study or (args.preset if system.presentation.presets else args.system) + (
            "-robust" if spec.robust else ""
        )
        settings = RunSettings(
            sampler=args.sampler,
            seed=args.seed,
            n_startup_trials=args.n_startup_trials,
            n_workers=args.n_workers,
            storage=args.storage,
            heartbeat_interval=args.heartbeat_interval,
            grace_period=args.grace_period,
            max_retry=args.max_retry,
            stale_after=args.stale_after,
            storage_timeout=args.storage_timeout,
            progress=args.progress,
            landing_workers=args.landing_workers,
        )
        warm = [
            (params, str(path))
            for path in args.enqueue
            for params in load_param_file(path, fill_from_base=args.fill_from_baseline).params
        ]
        check_run(spec, settings, args.n_trials, warm)  # before anything is created
        out = check_writable(args.out or Path("runs/sweeps") / name)
    study = optimize(name, spec, settings, args.n_trials, warm_start=warm)
    written = export(study, out, args.storage, plots=args.plots)
    baseline, best = base_trial(study), best_trial(study)
    print(
        f"study {name!r} in {describe_storage(args.storage)}: {len(study.trials)} trials, "
        f"{len(feasible_trials(study))} feasible"
    )
    print(f"  landing   {system.presentation.describe(spec.conditions)}")
    if spec.robust is not None:
        print(f"  robust    {spec.robust.describe()}")
    print(f"  base      {margins_summary(baseline, args.system) if baseline else 'not run yet'}")
    print(f"  best      {margins_summary(best, args.system)}")
    if best is not None:
        print(f"  best from {trial_origin(best)}")
    print(f"  {study_verdict(study)}")
    if best is not None and (baseline is None or best.number != baseline.number):
        print(parameter_table(study, best, baseline))
    for key, path in written.items():
        print(f"  {key}: {path}")


if __name__ == "__main__":
    main()
