"""The safe envelope of parameter sets over two or three condition axes, by bisection of the boundary.

    python -m evaluate.envelope                                   # the baseline over v_z x v_x
    python -m evaluate.envelope --params baseline runs/sweeps/slope/best.json --base slope=0.05 \\
        --labels baseline "best at slope 0.05"
    python -m evaluate.envelope --axes vertical_velocity=-3.5:-0.5 horizontal_velocity=-0.8:0.8 \\
        slope=0:0.3 --cells 5 3 --tolerance 0.02               # three axes: a row per slope
    python -m evaluate.envelope --from-study slope --storage runs/sweeps/journal.log
    python -m evaluate.envelope --system impedance-leg --axes velocity=-2:-0.1 gravity=0.5:3 \\
        --params runs/sweeps/impedance-leg/best.json          # any LandingSystem

The first --axes entry is bisected (default the descent velocity, the most critical), the others (one
or two) span a grid of --cells values each. Every cell is scanned at --scan values of the bisected axis,
then each change between safe and unsafe is bisected to --tolerance (fllwr_gym.tuning.envelope), so a
cell may hold several safe intervals; each round's landings go out as one batch on --n-workers
processes. "Safe": every landing constraint <= 0 (fllwr_gym.fllwr.objectives: peak commanded IDU torque under
200 N·m, nozzle clearance, bounce, tip-over, success). --params takes "baseline" (the system's base set:
BASELINE_PARAMS, Case A) or parameter-set files (best.json; PATH#N for the N-th set of pareto.json);
--from-study the best trial of each named study in --storage. The other conditions: --preset, with
--base FIELD=VALUE replacing fields. Prints each set's safe intervals per cell and the landings spent
against the dense grid of the same resolution; writes OUT/envelope.json (axes, per-cell intervals and
landings, landings spent, parameter sets, run info) and OUT/envelope.png (a panel per set side by side;
three axes: a row per value of the third).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from fllwr_gym.command_line import (
    check_writable,
    cli_main,
    field,
    parse,
    parse_ranges,
    parse_values,
    user_errors,
)
from fllwr_gym.errors import UsageError
from fllwr_gym.fllwr.presentation import search_options
from fllwr_gym.param_sets import load_param_file
from fllwr_gym.registry import DEFAULT_SYSTEM, SystemName, get_system
from fllwr_gym.tuning.envelope import (
    Axis,
    EnvelopeReport,
    EnvelopeSpec,
    SetEnvelope,
    axis_label,
    axis_value,
    bisect_envelope,
    dense_disagreements,
    landing_oracle,
    plot_envelopes,
    save_envelopes,
    symbol_unit,
)

DEFAULT_AXES = ("vertical_velocity=-3.5:-0.5", "horizontal_velocity=-0.8:0.8")


@dataclass(frozen=True)
class Args:
    system: SystemName = field(  # noqa: RUF009 (a str: one of SYSTEM_NAMES)
        DEFAULT_SYSTEM, "what lands: the FLLWR (000) or 001's impedance lander, via its env"
    )
    axes: tuple[str, ...] = field(
        DEFAULT_AXES,
        "condition fields and their ranges, the first bisected, one or two more as a grid "
        f"(default {' '.join(DEFAULT_AXES)})",
        metavar="FIELD=LOW:HIGH",
    )
    cells: tuple[int, ...] = field((5,), "values of each grid axis (one number: all)")
    tolerance: float = field(0.05, "resolution of the boundary along the bisected axis, in its unit")
    scan: int = field(7, "values of the coarse scan along the bisected axis (its ends included)")
    params: tuple[str, ...] = field(
        ("baseline",),
        "sets: 'baseline' (the system's base set) or parameter-set files (PATH#N: the N-th set of the file)",
        metavar="SET",
    )
    from_study: tuple[str, ...] = field((), "studies in --storage whose best trial is a set too")
    storage: str | None = field(None, "journal file or URL of --from-study (default runs/sweeps/journal.log)")
    labels: tuple[str, ...] = field((), "a label per set, in order (--params, then --from-study)")
    preset: Literal["vertical", "parabolic"] = field("vertical", "fllwr: the other conditions (000 Table 3)")
    base: tuple[str, ...] = field((), "fields of the other conditions replaced", metavar="FIELD=VALUE")
    duration: float | None = field(None, "simulated seconds after touchdown at most (default the system's)")
    start: Literal["touchdown", "release"] | None = field(None, "fllwr: start mode (default touchdown)")
    n_workers: int = field(1, "landings in parallel processes", low=1)
    out: Path = field(Path("runs/envelope"), "output folder", path="output")  # noqa: RUF009 (an immutable Path)
    title: str = field("", "the figure's first title line")
    check_dense: bool = field(
        False, "also land the dense grid of the same resolution and count where it disagrees (costly)"
    )


def spec_of(args: Args) -> EnvelopeSpec:
    ranges = parse_ranges(args.axes, flag="--axes")
    if not 1 <= len(ranges) <= 3:
        raise UsageError(f"--axes wants one to three FIELD=LOW:HIGH, got {len(ranges)}")
    axes = [Axis(name, low, high) for name, (low, high) in ranges.items()]
    return EnvelopeSpec(axes[0], tuple(axes[1:]), args.cells, args.tolerance, args.scan)


def base_of(args: Args) -> Any:
    system = get_system(args.system)
    base = (
        system.presentation.presets[args.preset]
        if system.presentation.presets
        else system.default_conditions()
    )
    values = parse_values(args.base, "--base")
    try:
        return system.tuning.with_axes(base, values)
    except (TypeError, ValueError) as error:
        raise UsageError(f"--base {' '.join(args.base)}: {error}") from None


def check_axes(args: Args, spec: EnvelopeSpec, base: Any) -> None:
    """Each axis is a field the system's conditions take at both ends of its range."""
    system = get_system(args.system)
    for axis in (spec.bisected, *spec.grid):
        for value in (axis.low, axis.high):
            try:
                system.tuning.with_axes(base, {axis.name: value})
            except (TypeError, ValueError) as error:
                raise UsageError(f"--axes {axis.name}={axis.low}:{axis.high}: {error}") from None


def param_sets(args: Args) -> list[tuple[str, str, Any]]:
    """(label, source, params) of every set asked for."""
    system = get_system(args.system)
    sets = []
    for item in args.params:
        if item == "baseline":
            sets.append(("baseline", "baseline", system.default_base()))
            continue
        path, _, index = item.partition("#")
        document = load_param_file(path)
        if document.system != system.name:
            raise UsageError(f"--params {path} holds sets of system {document.system!r}, not {system.name!r}")
        i = int(index) if index else 0
        if not -len(document.params) <= i < len(document.params):
            raise UsageError(f"--params {path} holds {len(document.params)} sets, asked for #{i}")
        label = f"{Path(path).parent.name}/{Path(path).name}" + (f"#{i}" if index else "")
        sets.append((label, item, document.params[i]))
    if args.from_study:
        import optuna

        from fllwr_gym.tuning.storage import DEFAULT_JOURNAL, describe_storage, open_storage
        from fllwr_gym.tuning.sweep import best_trial, study_spec, trial_params

        journal = str(DEFAULT_JOURNAL if args.storage is None else args.storage)
        if "://" not in journal and not Path(journal).is_file():  # opening it would make an empty one
            raise UsageError(f"--storage {journal}: no such journal file (--from-study reads its studies)")
        storage = open_storage(args.storage)
        for name in args.from_study:
            try:
                study = optuna.load_study(study_name=name, storage=storage)
            except KeyError:
                raise UsageError(
                    f"--from-study {name}: no such study in {describe_storage(args.storage)}"
                ) from None
            if study_spec(study).system != system.name:
                raise UsageError(f"--from-study {name} tunes system {study_spec(study).system!r}")
            best = best_trial(study)
            if best is None:
                raise UsageError(f"--from-study {name}: no feasible trial")
            source = f"{describe_storage(args.storage)} study {name} trial {best.number}"
            sets.append((f"{name} best (trial {best.number})", source, trial_params(study, best)))
    if not sets:
        raise UsageError("no parameter set: give --params and/or --from-study")
    if args.labels:
        if len(args.labels) != len(sets):
            raise UsageError(f"--labels gives {len(args.labels)} labels for {len(sets)} sets")
        sets = [(label, source, params) for label, (_, source, params) in zip(args.labels, sets, strict=True)]
    return sets


def title_of(args: Args) -> str:
    """The other conditions in words: the preset (fllwr) or the system's, and the --base fields."""
    system = get_system(args.system)
    where = (
        f"{args.preset} preset (000 Table 3)"
        if system.presentation.presets
        else f"{system.name}'s default conditions"
    )
    fields = [
        axis_value(name, value, system.name) for name, value in parse_values(args.base, "--base").items()
    ]
    return f"{system.name}: {where}" + "".join(f", {f}" for f in fields)


def _intervals(intervals: tuple[tuple[float, float], ...]) -> str:
    return " ∪ ".join(f"[{a:g}, {b:g}]" for a, b in intervals)


@cli_main
def main(argv: list[str] | None = None) -> None:
    with user_errors(ValueError, TypeError, OSError):  # bad flag values and files
        args = parse(Args, argv, __doc__)
        system = get_system(args.system)
        spec = spec_of(args)
        base = base_of(args)
        check_axes(args, spec, base)
        sets = param_sets(args)
        options = search_options({}, system.presentation.options_from_flags(args.duration, args.start))
        check_writable(args.out)
    b = spec.bisected
    print(
        f"{system.name}, base conditions {system.presentation.describe(base)} "
        "(the axes replace their fields); "
        f"{axis_label(b.name, system.name)} {b.low:g} … {b.high:g} "
        f"bisected to {spec.step:.4g} ({spec.n_lattice} values), scanned at {len(spec.scan_indices())}; "
        f"{len(spec.cell_points())} cells"
        + "".join(f", {axis_label(a.name, system.name)} {a.low:g} … {a.high:g}" for a in spec.grid)
    )
    symbol, unit = symbol_unit(b.name, system.name)
    done = []
    checks: dict[str, Any] = {}
    for label, source, params in sets:
        start = time.perf_counter()
        envelope = bisect_envelope(spec, landing_oracle(system, params, base, options, args.n_workers))
        seconds = time.perf_counter() - start
        done.append(SetEnvelope(label, source, system.forms.params_to_dict(params), envelope))
        print(
            f"{label}: {envelope.landings} landings in {envelope.rounds} rounds ({seconds:.0f} s), "
            f"{100 * envelope.safe_fraction:.1f} % of the box safe"
        )
        for cell in envelope.cells:
            where = ", ".join(axis_value(k, v, system.name) for k, v in cell.at.items())
            safe = f"{symbol} ∈ {_intervals(cell.intervals)} {unit}".rstrip() if cell.intervals else "none"
            print(f"  {where + ': ' if where else ''}safe {safe}")
        if args.check_dense:
            oracle = landing_oracle(system, params, base, options, args.n_workers)
            landed, wrong = dense_disagreements(envelope, oracle)
            checks[label] = {"landings": landed, "disagree": [{**p, "landed_safe": s} for p, s in wrong]}
            print(f"  dense check: {len(wrong)} of {landed} dense points disagree with the envelope")
            for point, safe in wrong:
                print(f"    {point}: landed {'safe' if safe else 'unsafe'}")
    dense = spec.dense_landings
    spent = [s.envelope.landings for s in done]
    mean = sum(spent) / len(spent)
    print(
        f"landings spent: {', '.join(map(str, spent))} vs {dense} per set for the dense grid of the same "
        f"resolution: {dense / mean:.1f}x fewer"
    )
    report = EnvelopeReport(
        system.name,
        spec,
        system.forms.conditions_to_dict(base),
        system.forms.options_to_dict(options),
        tuple(done),
    )
    json_path = save_envelopes(args.out / "envelope.json", report, dense_check=checks or None)
    marks = {label: check["disagree"] for label, check in checks.items()}
    png_path = plot_envelopes(report, args.out / "envelope.png", args.title or title_of(args), marks)
    print(f"wrote {json_path} and {png_path}")


if __name__ == "__main__":
    main()
