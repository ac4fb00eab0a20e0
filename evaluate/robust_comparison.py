"""Does robust tuning matter? The baseline, the nominal best and the robust best compared on held-out
conditions from one uncertainty, and with one IDU dead.

    python -m evaluate.robust_comparison                                  # docs/results/robust.md
    python -m evaluate.robust_comparison --trials 30 --robust 4 --heldout 40 --out runs/robust_small

The *uncertainty* is ``--ranges`` around the paper case ``--preset``: what a lander designer does not
know before the descent (touchdown velocity, payload, slope) and what the hardware does not deliver
(latency, the navigation's v_z error, IMU noise). Three parameter sets, each found with a stated budget
of landings:

* ``baseline``: :data:`~fllwr_gym.fllwr.params.BASELINE_PARAMS` (no landings);
* ``nominal``: the best of a one-condition sweep at the paper case (``--trials`` landings);
* ``robust``: the best of a robust sweep (``--robust`` conditions drawn from the uncertainty, the same
  for every trial, the worst case of each margin (``--cvar``), every drawn landing safe): ``--trials`` ×
  ``--robust`` landings.

Each sweep is a TPE study (trial 0 the baseline) in ``OUT/journal.log``; a rerun resumes them up to
``--trials`` instead of adding trials. Held out: ``--heldout`` conditions drawn from the uncertainty with
``--heldout-seed`` (no sweep's draw), landed two ways: as drawn (``uncertain``) and with one IDU dead,
the i-th condition's IDU i mod 12 (``one dead IDU``: every IDU of every leg in turn; sets tuned for a
dead IDU: ``evaluate.fault_tolerance``). Per set and held-out landing: success (every constraint ≤ 0),
the worst and the CVaR_0.1 (mean of the worst 10 %) of the torque and height margins, and the failures
by reason; the torque margin is the commanded peak's, 1 − τ_cmd / 200 N·m (negative: a command
saturated an IDU). Written into OUT: ``summary.json`` (every number, the sets, the conditions, run info),
``sets/*.json`` (parameter-set files: ``fllwr_gym.param_sets.load_param_file``, ``evaluate.envelope
--params``), ``comparison.png``.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from fllwr_gym.command_line import SEED, check_writable, cli_main, field, parse, parse_ranges, user_errors
from fllwr_gym.fllwr.params import BASELINE_PARAMS, PAPER_CASES, ComplianceParams, DescentConditions
from fllwr_gym.fllwr.params.faults import IDU_NAMES
from fllwr_gym.param_sets import save_param_file
from fllwr_gym.registry import get_system
from fllwr_gym.run_info import run_info
from fllwr_gym.tuning.sweep import RobustObjective, RunSettings, SweepSpec, finished_trials, optimize
from fllwr_gym.tuning.sweep.results import best_trial, trial_params
from fllwr_gym.tuning.sweep.robust import cvar, land_all

UNCERTAINTY = (
    "vertical_velocity=-2.6:-1.6",
    "horizontal_velocity=-0.3:0.3",
    "payload=100:140",
    "slope=0:0.08",
    "faults.latency=0:0.004",
    "faults.velocity_error=-0.2:0.2",
    "faults.imu_noise=0:0.0035",
)
"""The default uncertainty (assumed): ±0.5 m/s of touchdown speed around 000 Table 3's −2.1 m/s, ±0.3 m/s
of drift, 100-140 kg of payload (000 Sec. 2: up to 140 kg), up to 4.6° of slope, up to 4 ms of sensor
latency (16 control ticks), ±0.2 m/s of navigation error in v_z, up to 0.2° of IMU noise per sample."""

CVAR_REPORTED = 0.1
"""The α of the CVaR columns: the mean of the worst 10 % of the held-out landings."""
MARGINS = ("torque_margin", "height_margin")


@dataclass(frozen=True)
class Args:
    out: Path = field(  # noqa: RUF009
        Path("runs/robust_comparison"), "output folder (studies resume in OUT/journal.log)", path="output"
    )
    preset: Literal["vertical", "parabolic"] = field("vertical", "the paper case the uncertainty is around")
    ranges: tuple[str, ...] = field(
        UNCERTAINTY, "the uncertainty, FIELD=LOW:HIGH each", metavar="FIELD=LOW:HIGH"
    )
    trials: int = field(60, "trials of each sweep", low=1)
    robust: int = field(8, "conditions each robust trial lands", low=1)
    cvar: float = field(0.0, "the robust sweeps' statistic: 0 the worst case, else CVaR_ALPHA")
    heldout: int = field(100, "held-out conditions", low=1)
    heldout_seed: int = field(10_000, "seed of the held-out draw (not a sweep's)", **SEED)
    seed: int = field(0, "seed of the samplers and of the robust sweeps' draw", **SEED)
    n_workers: int = field(2, "processes landing a robust trial's conditions and the held-out sets", low=1)


def with_dead_idu(conditions: DescentConditions, leg: int, idu: str) -> DescentConditions:
    return dataclasses.replace(conditions, faults=conditions.faults.with_idu(leg, idu, scale=0.0))


def every_idu_in_turn(conditions: list[DescentConditions]) -> list[DescentConditions]:
    """The i-th condition with IDU i mod 12 dead (leg-major: leg 1 side, thigh, rocker, leg 2 ...)."""
    return [with_dead_idu(c, 1 + (i % 12) // 3, IDU_NAMES[i % 3]) for i, c in enumerate(conditions)]


def tuned_set(
    name: str, spec: SweepSpec, args: Args, storage: Path
) -> tuple[ComplianceParams, int, dict[str, Any]]:
    """The best set of study ``name`` run (or resumed) to ``args.trials`` trials, the landings its
    trials spent and the best trial's summary."""
    settings = RunSettings(
        seed=args.seed, storage=str(storage), progress=False, landing_workers=args.n_workers
    )
    done = finished_trials(settings.open_storage(), name)
    study = optimize(name, spec, settings, max(0, args.trials - done), log=print)
    best = best_trial(study)
    per_trial = spec.robust.n if spec.robust is not None else 1
    spent = len(study.trials) * per_trial
    if best is None:
        print(f"  {name}: no feasible trial in {len(study.trials)}; its set is the baseline")
        return BASELINE_PARAMS, spent, {"trial": None}
    summary = {"trial": best.number, **{m: best.user_attrs.get(m) for m in MARGINS}}
    return trial_params(study, best), spent, summary


def margin(landing: Any, name: str) -> float:
    """The torque margin of the *commanded* peak, 1 − τ_cmd / 200 N·m, minus the torque constraint
    (negative where a command saturated an IDU; the delivered torque is clipped, so its margin is 0 in
    every saturated landing); the height margin as the landing measured it (up to its end or failure)."""
    if name == "torque_margin":
        return -float(landing.constraints["torque"])
    return float(landing.metrics[name])


def heldout_stats(landings: list[Any]) -> dict[str, Any]:
    safe = [landing.safe for landing in landings]
    stats: dict[str, Any] = {"n": len(landings), "success": sum(safe) / len(safe)}
    for name in MARGINS:
        values = [margin(landing, name) for landing in landings]
        stats[f"{name}_worst"] = min(values)
        stats[f"{name}_cvar"] = cvar(values, CVAR_REPORTED)
        stats[f"{name}_mean"] = math.fsum(values) / len(values)
    reasons = Counter(
        str(landing.metrics.get("failure_reason") or "")
        for landing, ok in zip(landings, safe, strict=True)
        if not ok
    )
    stats["failures"] = dict(sorted(reasons.items()))
    return stats


def table(results: dict[str, dict[str, Any]], spent: dict[str, int], heldout_name: str) -> str:
    lines = [
        f"held out: {heldout_name}",
        "",
        "| set | landings to find | success | torque m. worst | torque m. CVaR 0.1 | height m. worst | "
        "height m. CVaR 0.1 | failures |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | --- |",
    ]
    for method, by_heldout in results.items():
        s = by_heldout[heldout_name]
        failures = ", ".join(f"{k} {v}" for k, v in s["failures"].items()) or "-"
        lines.append(
            f"| {method} | {spent[method]} | {100 * s['success']:.0f} % | "
            f"{100 * s['torque_margin_worst']:.1f} % | "
            f"{100 * s['torque_margin_cvar']:.1f} % | {100 * s['height_margin_worst']:.1f} % | "
            f"{100 * s['height_margin_cvar']:.1f} % | {failures} |"
        )
    return "\n".join(lines)


def parameter_table(sets: dict[str, ComplianceParams], tuned: tuple[str, ...]) -> str:
    from fllwr_gym.provenance import param_info

    methods = list(sets)
    lines = ["| parameter | " + " | ".join(methods) + " |", "| --- |" + " ---: |" * len(methods)]
    for name in tuned:
        unit = param_info(ComplianceParams, name).unit
        values = " | ".join(f"{getattr(sets[m], name):.4g}" for m in methods)
        lines.append(f"| {name} [{unit}] | {values} |")
    return "\n".join(lines)


def plot(results: dict[str, dict[str, Any]], spent: dict[str, int], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods = list(results)
    heldouts = list(next(iter(results.values())))
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    width = 0.8 / len(methods)
    x = np.arange(len(heldouts))
    panels = (
        ("success", "held-out success [%]"),
        ("torque_margin_cvar", "torque margin, CVaR 0.1 [%]"),
        ("height_margin_cvar", "height margin, CVaR 0.1 [%]"),
    )
    for ax, (key, label) in zip(axes, panels, strict=True):
        for i, method in enumerate(methods):
            values = [100 * results[method][h][key] for h in heldouts]
            ax.bar(
                x + (i - (len(methods) - 1) / 2) * width,
                values,
                width,
                label=f"{method} ({spent[method]} landings)",
            )
        ax.set_xticks(x, heldouts, fontsize=8)
        ax.set_ylabel(label)
        ax.axhline(0.0, color="k", lw=0.6)
        ax.grid(axis="y", alpha=0.3)
    axes[0].set_ylim(0, 100)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(methods), fontsize=8, frameon=False)
    n = next(iter(next(iter(results.values())).values()))["n"]
    fig.suptitle(
        f"{n} held-out conditions from the uncertainty, as drawn and with a dead IDU"
        " (failed landings included; torque margin of the commanded peak)",
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)


@cli_main
def main(argv: list[str] | None = None) -> int:
    with user_errors(ValueError, TypeError):  # bad flag values, before any study
        args = parse(Args, argv, description=__doc__.split("\n\n")[0])
        ranges = parse_ranges(args.ranges)
        system = get_system("fllwr")
        nominal = PAPER_CASES[args.preset]
        robust = RobustObjective(ranges, n=args.robust, seed=args.seed, cvar=args.cvar)
        system.condition_space(ranges)
        check_writable(args.out)
    storage = args.out / "journal.log"
    specs = {
        "nominal": SweepSpec(conditions=nominal),
        "robust": SweepSpec(conditions=nominal, robust=robust),
    }
    sets: dict[str, ComplianceParams] = {"baseline": BASELINE_PARAMS}
    spent: dict[str, int] = {"baseline": 0}
    best: dict[str, Any] = {}
    for method, spec in specs.items():
        name = f"{args.preset}-{method}"
        print(f"sweep {name}: {args.trials} trials", flush=True)
        sets[method], spent[method], best[method] = tuned_set(name, spec, args, storage)

    space = system.condition_space(ranges)
    rng = np.random.default_rng(args.heldout_seed)
    drawn = [space.sample(rng, nominal) for _ in range(args.heldout)]
    heldouts = {
        "uncertain": drawn,
        "one dead IDU": every_idu_in_turn(drawn),
    }
    options = system.default_options()
    results: dict[str, dict[str, Any]] = {}
    for method, params in sets.items():
        results[method] = {}
        for heldout_name, conditions in heldouts.items():
            landings = land_all("fllwr", options, params, conditions, n_workers=args.n_workers)
            results[method][heldout_name] = heldout_stats(landings)
        print(f"landed {method} on {len(heldouts) * args.heldout} held-out conditions", flush=True)

    print(f"\nuncertainty: {' '.join(args.ranges)} around the {args.preset} paper case")
    print(f"sweeps: TPE, {args.trials} trials each, robust: {robust.describe()}\n")
    for heldout_name in heldouts:
        print(table(results, spent, heldout_name) + "\n")
    tuned = specs["nominal"].tuned
    print("the sets (tuned fields):\n")
    print(parameter_table(sets, tuned))

    sets_dir = args.out / "sets"
    sets_dir.mkdir(exist_ok=True)
    for method, params in sets.items():
        save_param_file(
            sets_dir / f"{method}.json",
            system,
            [(params, None, None, {"label": method, "landings_spent": spent[method]})],
            conditions=nominal,
            options=options,
            source={"script": "evaluate.robust_comparison", "set": method},
            single=True,
        )
    plot(results, spent, args.out / "comparison.png")
    summary = {
        "args": {k: (str(v) if isinstance(v, Path) else v) for k, v in dataclasses.asdict(args).items()},
        "uncertainty": {k: list(v) for k, v in ranges.items()},
        "landings_spent": spent,
        "best_trials": best,
        "sets": {m: system.forms.params_to_dict(p) for m, p in sets.items()},
        "results": results,
        "heldout_conditions": [system.forms.conditions_to_dict(c) for c in drawn],
        "run_info": run_info(),
    }
    (args.out / "summary.json").write_text(json.dumps(summary, indent=1, default=str) + "\n")
    print(f"\nwrote {args.out / 'summary.json'}, {args.out / 'comparison.png'}, {sets_dir}/")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
