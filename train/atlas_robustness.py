"""Robustness of one parameter set: which descent conditions of a grid it lands safely.

    python -m train.atlas_robustness --params runs/sweeps/parabolic/best.json --out runs/robustness
    python -m train.atlas_robustness --params runs/sweeps/parabolic/pareto.json --index 3 \\
        --vz -0.8 -1.2 -1.6 -2.0 -2.4 -2.8 -3.2 --vx 0 0.4 0.8 --payload 100 140

Lands the set (any parameter-set file: best.json, pareto.json with --index, a calibration baseline)
at every (vz, vx, payload) of the grid, with the other conditions (slope, terrain, ground, faults ...)
those the file records, the landing it was tuned on (a slope sweep's best.json: its slope), or, with
--preset or where the file records none, the paper case's, and with the simulation options the file
records (--duration replaces their time after touchdown); it prints which. "safe" is every landing
constraint <= 0 (fllwr_gym.fllwr.objectives). Prints the safe vertical-velocity intervals per (vx,
payload) and writes OUT/robustness.json and OUT/robustness.png (per payload: vz × vx, colour the smaller
margin where safe, × where not).

--system impedance-leg / impedance-tripod lands a set of seed 001's lander through its env instead: --params
is a file of an impedance sweep (best.json, pareto.json, an atlas's sets; conditions and options from it)
or --case A / B (001 Table 2 on Sec. 5's conditions), --vz the release velocities (default -2.0 ... -0.1
in 0.05 m/s steps); "safe" is both joint torques and the bounce within the criteria, "soft" the bounce
alone. --vary NAME --values V... lands the set with NAME replaced by each value: with --vary k_fy that is
001 Fig. 3 (the range of descent velocities against k_fy), written as OUT/robustness.png:

    python -m train.atlas_robustness --system impedance-leg --case A --vary k_fy \\
        --values 1 8 30 100 300 1000 --out runs/impedance_fig3
"""

from __future__ import annotations

import dataclasses
import itertools
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from fllwr_gym.command_line import check_writable, cli_main, field, parse, user_errors
from fllwr_gym.errors import UsageError
from fllwr_gym.fllwr.params import PAPER_CASES, DescentConditions
from fllwr_gym.fllwr.simulation.simulate import SimulationOptions
from fllwr_gym.param_sets import (
    conditions_to_dict,
    load_conditions,
    load_options,
    load_param_file,
    load_params,
)
from fllwr_gym.registry import DEFAULT_SYSTEM, EnvOptions, ImpedanceSystem, SystemName, get_system
from fllwr_gym.run_info import run_info
from fllwr_gym.tuning.atlas import robustness, safe_intervals

IMPEDANCE_VZ = tuple(round(-2.0 + 0.05 * i, 2) for i in range(39))
"""Default release velocities of an impedance robustness run: −2.0 … −0.1 m/s, the env's range."""


@dataclass(frozen=True)
class Args:
    system: SystemName = field(  # noqa: RUF009 (a str: one of SYSTEM_NAMES)
        DEFAULT_SYSTEM,
        "what lands: the FLLWR (000) or 001's impedance lander, single leg or tripod, via its env",
    )
    params: Path = field(Path("runs/sweeps/parabolic/best.json"), "parameter-set JSON file to test")  # noqa: RUF009 (an immutable Path)
    index: int = field(0, "which set of a multi-set file (pareto.json; -1: the last)", low=None)
    fill_from_baseline: bool = field(
        False, "take the fields a partial --params set lacks from BASELINE_PARAMS (refused otherwise)"
    )
    preset: Literal["parabolic", "vertical"] | None = field(
        None,
        "conditions other than vz, vx, payload: this paper case's instead of those the --params file "
        "records (default: the file's; vertical where it records none)",
    )
    case: Literal["A", "B"] | None = field(
        None, "001's lander: land 001 Table 2's Case A or B instead of --params"
    )
    vz: tuple[float, ...] = field(
        (),
        "vertical velocities [m/s]: at touchdown (fllwr, default -0.8 -1.2 -1.6 -2.0 -2.4 -2.8 -3.2) or "
        "at release (impedance, default -2.0 ... -0.1 in 0.05 steps)",
    )
    vx: tuple[float, ...] = field((0.0, 0.4, 0.8), "horizontal velocities [m/s]")
    payload: tuple[float, ...] = field((140.0,), "payloads [kg]")
    vary: str = field("", "001's lander: a parameter (e.g. k_fy) replaced by each of --values, one row each")
    values: tuple[float, ...] = field((), "001's lander: the values of --vary (001 Fig. 3: k_fy)")
    duration: float | None = field(
        None,
        "fllwr: simulated seconds after touchdown at most (default: the --params file's options, else 3)",
        positive=True,
    )
    n_workers: int = field(1, "landings in parallel processes", low=1)
    out: Path = field(Path("runs/robustness"), "output folder", path="output")  # noqa: RUF009 (an immutable Path)


def plot(rows: list[dict], args: Args, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    vz, vx = sorted(args.vz), sorted(args.vx)
    figure, axes = plt.subplots(1, len(args.payload), figsize=(5.0 * len(args.payload), 3.6), squeeze=False)
    for ax, payload in zip(axes.flat, args.payload, strict=True):
        grid = np.full((len(vx), len(vz)), np.nan)
        for r in rows:
            if r["payload"] == payload and r["safe"]:
                grid[vx.index(r["horizontal_velocity"]), vz.index(r["vertical_velocity"])] = min(
                    r["torque_margin"], r["height_margin"]
                )
        image = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis", vmin=0.0)
        for r in rows:
            if r["payload"] == payload and not r["safe"]:
                ax.plot(
                    vz.index(r["vertical_velocity"]), vx.index(r["horizontal_velocity"]), "x", color="red"
                )
        ax.set_xticks(range(len(vz)), [f"{v:g}" for v in vz])
        ax.set_yticks(range(len(vx)), [f"{v:g}" for v in vx])
        ax.set_xlabel("v_z at touchdown [m/s]")
        ax.set_ylabel("v_x [m/s]")
        ax.set_title(f"payload {payload:g} kg")
        figure.colorbar(image, ax=ax, label="min(torque, height margin)")
    figure.suptitle(f"{args.params} [{args.index}]: safe landings (× unsafe)")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def impedance_set(args: Args) -> tuple[Any, Any, EnvOptions]:
    """(params, base conditions, env options) of an impedance run: --case, or the file's."""
    system = get_system(args.system)
    if args.case:
        from fllwr_gym.impedance_leg.params import CASE_A, CASE_B

        return (CASE_A if args.case == "A" else CASE_B), system.default_conditions(), EnvOptions()
    document = load_param_file(args.params)
    if not -len(document.params) <= args.index < len(document.params):
        raise UsageError(f"{args.params} holds {len(document.params)} parameter sets, asked for {args.index}")
    return document.params[args.index], document.conditions, document.options


def plot_rows(table: dict[str, list[dict]], title: str, path: Path) -> Path:
    """One row per set (label → rows over release velocity): safe (o), soft only, torques over (o,
    orange), neither (×), with the safe intervals as bars (001 Fig. 3 with --vary k_fy)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, ax = plt.subplots(figsize=(9.0, 0.5 * len(table) + 2.0))
    for n, rows in enumerate(table.values()):
        v = [r["velocity"] for r in rows]
        for lo, hi in safe_intervals(v, [r["safe"] for r in rows]):
            ax.plot([lo, hi], [n, n], "-", color="tab:green", linewidth=7, alpha=0.35, solid_capstyle="round")
        for group, style in (
            ([r for r in rows if r["safe"]], dict(marker="o", color="tab:green", linestyle="")),
            (
                [r for r in rows if not r["safe"] and r["bounce_margin"] >= 0],
                dict(marker="o", color="tab:orange", linestyle="", markersize=4),
            ),
            ([r for r in rows if r["bounce_margin"] < 0], dict(marker="x", color="tab:red", linestyle="")),
        ):
            ax.plot([r["velocity"] for r in group], [n] * len(group), **style)
    ax.plot([], [], "o", color="tab:green", label="safe: τ1, τ2 and bounce within the limits")
    ax.plot([], [], "o", color="tab:orange", markersize=4, label="soft (bounce within), torque over")
    ax.plot([], [], "x", color="tab:red", label="bounces over the limit or fails")
    ax.set_yticks(range(len(table)), list(table), fontsize=8)
    ax.set_xlabel("release velocity ẏ_b0 [m/s]")
    ax.set_title(title, fontsize=9)
    ax.grid(axis="x", alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(0.0, -0.12), ncol=3)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def impedance_main(args: Args) -> None:
    system = get_system(args.system)
    params, base, options = impedance_set(args)
    if bool(args.vary) != bool(args.values):
        raise UsageError("--vary and --values go together")
    velocities = args.vz or IMPEDANCE_VZ
    conditions = [system.tuning.with_axes(base, {"velocity": v}) for v in velocities]
    sets = {"": params}
    if args.vary:
        sets = {f"{args.vary} = {v:g}": dataclasses.replace(params, **{args.vary: v}) for v in args.values}
    table, summary = {}, []
    for label, p in sets.items():
        rows = robustness(p, conditions, options, args.n_workers, system=args.system)
        table[label or "the set"] = rows
        safe = safe_intervals([r["velocity"] for r in rows], [r["safe"] for r in rows])
        soft = safe_intervals([r["velocity"] for r in rows], [r["bounce_margin"] >= 0 for r in rows])
        summary.append({"label": label, "params": dataclasses.asdict(p), "safe": safe, "soft": soft})
        print(
            f"{label or 'the set'}: safe velocity intervals {safe or 'none'}; "
            f"soft (bounce only) {soft or 'none'}"
        )
    args.out.mkdir(parents=True, exist_ok=True)
    source = f"Case {args.case}" if args.case else f"{args.params} [{args.index}]"
    document = {"system": args.system, "params_source": source, "vary": args.vary, "summary": summary,
                "rows": {k: v for k, v in table.items()}, "run": run_info()}  # fmt: skip
    (args.out / "robustness.json").write_text(json.dumps(document, indent=2) + "\n")
    c = options.criteria
    title = (
        f"{source} on {system.forms.env_id}"
        + (f", {args.vary} varied (cf. 001 Fig. 3)" if args.vary else "")
        + f"\nrelease velocities landed within τ1, τ2 < {c.torque_limit:g} N·m and "
        f"bounce < {c.bounce_limit:g} m"
    )
    print(f"wrote {args.out / 'robustness.json'} and {plot_rows(table, title, args.out / 'robustness.png')}")


GRID_FIELDS = ("vertical_velocity", "horizontal_velocity", "payload")
"""The DescentConditions fields the FLLWR grid sets (--vz, --vx, --payload)."""


def base_conditions(args: Args) -> tuple[DescentConditions, str]:
    """(conditions, what they are) the grid varies: --preset's paper case where given, else those the
    --params file records (its other fields than the grid's), else the vertical case."""
    recorded = None if args.preset else load_conditions(args.params)
    if recorded is None:
        preset = args.preset or "vertical"
        why = "--preset" if args.preset else f"{args.params} records none"
        return PAPER_CASES[preset], f"the paper's {preset} case ({why})"
    reference = conditions_to_dict(PAPER_CASES["vertical"])
    differ = [
        f"{k} {v!r}"
        for k, v in conditions_to_dict(recorded).items()
        if k not in GRID_FIELDS and v != reference.get(k)
    ]
    where = (
        "; differing from the vertical case in " + ", ".join(differ) if differ else ", as the vertical case"
    )
    return recorded, f"those of {args.params}{where} (--preset to use a paper case's)"


def landing_options(args: Args) -> tuple[SimulationOptions, str]:
    """(options, where they come from) of the FLLWR landings: the --params file's recorded options (its
    sets were measured with them) where it records any, else the defaults; --duration replaces their
    simulated time after touchdown."""
    recorded = load_options(args.params)
    options = recorded or SimulationOptions()
    where = f"those of {args.params}" if recorded else f"the defaults ({args.params} records none)"
    if args.duration is not None:
        options = dataclasses.replace(options, duration_after_touchdown=args.duration)
        where += f", {args.duration:g} s after touchdown (--duration)"
    return options, where


@cli_main
def main(argv: list[str] | None = None) -> None:
    with user_errors(ValueError, TypeError, OSError):  # bad flag values and files
        args = parse(Args, argv, __doc__)
        if isinstance(get_system(args.system), ImpedanceSystem):  # 001 Fig. 3: velocities x one parameter
            if args.preset:
                raise UsageError("--preset is the FLLWR's; an impedance set lands its file's conditions")
            impedance_main(args)
            return
        if args.vary or args.values or args.case:
            raise UsageError("--vary, --values and --case are for the impedance systems")
        args = dataclasses.replace(args, vz=args.vz or (-0.8, -1.2, -1.6, -2.0, -2.4, -2.8, -3.2))
        params = load_params(args.params, args.index, fill_from_baseline=args.fill_from_baseline)
        base, described = base_conditions(args)
        conditions = [
            dataclasses.replace(base, vertical_velocity=v, horizontal_velocity=x, payload=m)
            for m, x, v in itertools.product(args.payload, args.vx, args.vz)
        ]
        options, options_from = landing_options(args)
        check_writable(args.out)
    print(f"conditions other than vz, vx, payload: {described}")
    print(f"simulation options: {options_from}")
    rows = robustness(params, conditions, options, args.n_workers)
    summary = []
    for m, x in itertools.product(args.payload, args.vx):
        mine = [r for r in rows if r["payload"] == m and r["horizontal_velocity"] == x]
        intervals = safe_intervals([r["vertical_velocity"] for r in mine], [r["safe"] for r in mine])
        summary.append({"payload": m, "horizontal_velocity": x, "safe_vz_intervals": intervals})
        print(f"vx {x:g} m/s, payload {m:g} kg: safe vz intervals {intervals or 'none'}")
    args.out.mkdir(parents=True, exist_ok=True)
    document = {
        "params_file": str(args.params),
        "index": args.index,
        "conditions": conditions_to_dict(base),
        "conditions_from": described,
        "options": dataclasses.asdict(options),
        "options_from": options_from,
        "summary": summary,
        "rows": rows,
        "run": run_info(),
    }
    (args.out / "robustness.json").write_text(json.dumps(document, indent=2) + "\n")
    print(f"wrote {args.out / 'robustness.json'} and {plot(rows, args, args.out / 'robustness.png')}")


if __name__ == "__main__":
    main()
