"""Fault-tolerant landing: with one IDU dead, is there a safe compliance set, what does it look like, and
how much of the safe envelope survives?

    python -m evaluate.fault_tolerance                 # docs/results/faults.md, "Fault-tolerant landing"
    python -m evaluate.fault_tolerance --trials 40 --vz -2.1 -1.0 --out runs/fault_tolerance_small

For each IDU of leg ``--leg`` (side, thigh, rocker; the legs are alike at the vertical paper case,
``evaluate.fault_effects``) dead (``Faults.idu_scale`` 0: it delivers nothing, the controller does not
know) and each touchdown speed of ``--vz``: a one-condition TPE sweep of ``--trials`` landings at the
vertical paper case (trial 0 the baseline), in ``OUT/journal.log`` (a rerun resumes the studies up to
``--trials``). Reported: feasible trials, the baseline's and the best set's outcome and margins, the best
sets' parameters beside the baseline's. Then, for each dead IDU, the safe envelope over v_z × that IDU's
capacity (0: dead … 1: healthy; ``fllwr_gym.tuning.envelope``, v_z bisected to ``--tolerance``) of the
baseline and of the best set found for it at the fastest ``--vz`` where a sweep found one: how much of
the healthy robot's range survives as the IDU fails. Written into OUT: ``summary.json`` (every number,
the sets, run info), ``sets/dead-LEG-IDU-vzV.json`` (parameter-set files), ``envelope-IDU.json`` and
``envelope-IDU.png``.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fllwr_gym.command_line import SEED, check_writable, cli_main, field, parse
from fllwr_gym.fllwr.params import BASELINE_PARAMS, PAPER_CASES, ComplianceParams
from fllwr_gym.fllwr.params.faults import IDU_NAMES
from fllwr_gym.param_sets import save_param_file
from fllwr_gym.provenance import param_info
from fllwr_gym.registry import get_system
from fllwr_gym.run_info import run_info
from fllwr_gym.tuning.envelope import (
    Axis,
    EnvelopeReport,
    EnvelopeSpec,
    SetEnvelope,
    bisect_envelope,
    landing_oracle,
    plot_envelopes,
    save_envelopes,
)
from fllwr_gym.tuning.sweep import RunSettings, SweepSpec, finished_trials, optimize
from fllwr_gym.tuning.sweep.results import base_trial, best_trial, feasible_trials, trial_params

MARGINS = ("torque_margin", "height_margin")


@dataclass(frozen=True)
class Args:
    out: Path = field(  # noqa: RUF009
        Path("runs/fault_tolerance"), "output folder (studies resume in OUT/journal.log)", path="output"
    )
    leg: int = field(1, "the leg whose IDUs fail, one at a time (1-4)", low=1, high=4)
    vz: tuple[float, ...] = field((-2.1, -1.5, -1.0), "touchdown vertical velocities of the sweeps [m/s]")
    trials: int = field(100, "trials of each sweep", low=1)
    seed: int = field(0, "sampler seed", **SEED)
    vz_range: tuple[float, float] = field((-3.0, -0.3), "the envelopes' v_z axis, LOW HIGH [m/s]")
    capacities: int = field(5, "values of the dead IDU's capacity axis, 0 … 1, in the envelopes", low=2)
    tolerance: float = field(0.05, "the envelopes' v_z resolution [m/s]", positive=True)
    n_workers: int = field(2, "processes landing the envelopes", low=1)


def sweep_one(args: Args, idu: str, vz: float, storage: Path) -> dict[str, Any]:
    """The sweep with ``idu`` of ``args.leg`` dead at touchdown speed ``vz``: its outcome as a dict."""
    base = PAPER_CASES["vertical"]
    conditions = dataclasses.replace(
        base, vertical_velocity=vz, faults=base.faults.with_idu(args.leg, idu, scale=0.0)
    )
    name = f"dead-leg{args.leg}-{idu}-vz{abs(vz):g}"
    settings = RunSettings(seed=args.seed, storage=str(storage), progress=False)
    done = finished_trials(settings.open_storage(), name)
    study = optimize(name, SweepSpec(conditions=conditions), settings, max(0, args.trials - done), log=print)
    base_t, best = base_trial(study), best_trial(study)

    def outcome(trial: Any) -> dict[str, Any]:
        attrs = trial.user_attrs
        return {
            "trial": trial.number,
            "safe": bool(attrs.get("success")),
            "failure_reason": attrs.get("failure_reason") or "",
            "peak_command_torque": attrs.get("peak_command_torque"),
            **{m: attrs.get(m) for m in MARGINS},
        }

    return {
        "study": name,
        "idu": idu,
        "vz": vz,
        "trials": len(study.trials),
        "feasible": len(feasible_trials(study)),
        "baseline": outcome(base_t) if base_t is not None else None,
        "best": outcome(best) if best is not None else None,
        "best_params": trial_params(study, best) if best is not None else None,
    }


def outcome_text(o: dict[str, Any] | None) -> str:
    if o is None:
        return "none found"
    if not o["safe"]:
        return f"fails ({o['failure_reason']}, τ_cmd {o['peak_command_torque']:.0f} N·m)"
    return f"safe: {100 * o['torque_margin']:.1f} % / {100 * o['height_margin']:.1f} %"


@cli_main
def main(argv: list[str] | None = None) -> int:
    args = parse(Args, argv, description=__doc__.split("\n\n")[0])
    system = get_system("fllwr")
    check_writable(args.out)
    storage = args.out / "journal.log"
    rows = []
    for idu in IDU_NAMES:
        for vz in args.vz:
            print(f"sweep: leg {args.leg} {idu} IDU dead, v_z {vz:g} m/s, {args.trials} trials", flush=True)
            rows.append(sweep_one(args, idu, vz, storage))

    print(
        f"\none dead IDU of leg {args.leg}, vertical paper case (140 kg, v_x 0) at each v_z; TPE, "
        f"{args.trials} trials per sweep, trial 0 the baseline; margins torque / height\n"
    )
    print("| dead IDU | v_z [m/s] | feasible trials | baseline | best set |")
    print("| --- | ---: | ---: | --- | --- |")
    for r in rows:
        print(
            f"| {r['idu']} | {r['vz']:g} | {r['feasible']} / {r['trials']} | {outcome_text(r['baseline'])} | "
            f"{outcome_text(r['best'] if r['feasible'] else None)} |"
        )

    found = {
        idu: max((r for r in rows if r["idu"] == idu and r["feasible"]), key=lambda r: -r["vz"], default=None)
        for idu in IDU_NAMES
    }
    sets: dict[str, ComplianceParams] = {"baseline": BASELINE_PARAMS}
    for idu, r in found.items():
        if r is not None:
            sets[f"best, {idu} dead, v_z {r['vz']:g}"] = r["best_params"]
    tuned = SweepSpec().tuned
    print("\nthe best sets found with a dead IDU (at the fastest v_z with a feasible trial):\n")
    print("| parameter | " + " | ".join(sets) + " |")
    print("| --- |" + " ---: |" * len(sets))
    for name in tuned:
        unit = param_info(ComplianceParams, name).unit
        print(f"| {name} [{unit}] | " + " | ".join(f"{getattr(p, name):.4g}" for p in sets.values()) + " |")

    sets_dir = args.out / "sets"
    sets_dir.mkdir(exist_ok=True)
    for r in rows:
        if r["feasible"]:
            save_param_file(
                sets_dir / f"dead-leg{args.leg}-{r['idu']}-vz{abs(r['vz']):g}.json",
                system,
                [(r["best_params"], None, r["best"], {"label": f"best, {r['idu']} dead, v_z {r['vz']:g}"})],
                source={"script": "evaluate.fault_tolerance", "study": r["study"]},
                single=True,
            )

    envelopes: dict[str, Any] = {}
    options = system.default_options()
    for idu in IDU_NAMES:
        capacity = f"faults.idu_scale.leg{args.leg}_{idu}"
        spec = EnvelopeSpec(
            Axis("vertical_velocity", *args.vz_range),
            (Axis(capacity, 0.0, 1.0),),
            (args.capacities,),
            args.tolerance,
        )
        env_sets = [("baseline", "BASELINE_PARAMS", BASELINE_PARAMS)]
        if found[idu] is not None:
            env_sets.append(
                (
                    f"best, {idu} dead, v_z {found[idu]['vz']:g}",
                    found[idu]["study"],
                    found[idu]["best_params"],
                )
            )
        base = PAPER_CASES["vertical"]
        done = []
        for label, source, params in env_sets:
            envelope = bisect_envelope(spec, landing_oracle(system, params, base, options, args.n_workers))
            done.append(SetEnvelope(label, source, system.forms.params_to_dict(params), envelope))
        report = EnvelopeReport(
            system.name,
            spec,
            system.forms.conditions_to_dict(base),
            system.forms.options_to_dict(options),
            tuple(done),
        )
        save_envelopes(args.out / f"envelope-{idu}.json", report)
        plot_envelopes(
            report,
            args.out / f"envelope-{idu}.png",
            f"leg {args.leg} {idu} IDU from dead (0) to healthy (1): where each set lands safely",
        )
        envelopes[idu] = {}
        print(
            f"\nenvelope, leg {args.leg} {idu} IDU capacity 0 … 1 × v_z "
            f"{args.vz_range[0]:g} … {args.vz_range[1]:g} m/s "
            f"(to {spec.step:.3g} m/s):"
        )
        for s in done:
            by_capacity = {}
            for cell in s.envelope.cells:
                c = cell.at[capacity]
                fastest = min((lo for lo, _ in cell.intervals), default=None)
                slowest = max((hi for _, hi in cell.intervals), default=None)
                by_capacity[f"{c:g}"] = {"intervals": [list(i) for i in cell.intervals]}
                where = "no safe v_z" if fastest is None else f"safe v_z {fastest:g} … {slowest:g} m/s"
                print(
                    f"  {s.label}: capacity {c:g}: {where}"
                    + (f" ({len(cell.intervals)} intervals)" if len(cell.intervals) > 1 else "")
                )
            envelopes[idu][s.label] = {
                "landings": s.envelope.landings,
                "safe_fraction": s.envelope.safe_fraction,
                "by_capacity": by_capacity,
            }

    summary = {
        "args": {k: (str(v) if isinstance(v, Path) else v) for k, v in dataclasses.asdict(args).items()},
        "sweeps": [
            {
                **{k: v for k, v in r.items() if k != "best_params"},
                "best_params": system.forms.params_to_dict(r["best_params"]) if r["best_params"] else None,
            }
            for r in rows
        ],
        "envelopes": envelopes,
        "run_info": run_info(),
    }
    (args.out / "summary.json").write_text(json.dumps(summary, indent=1, default=str) + "\n")
    print(f"\nwrote {args.out / 'summary.json'}, {args.out}/envelope-*.png, {sets_dir}/")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
