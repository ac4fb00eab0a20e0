"""The atlas: an Optuna sweep per descent condition of a grid, warm-started from its neighbours.

    python -m train.atlas --out runs/atlas       # the 3 × 2 × 2 default grid, 40 trials each, ~6 min
    python -m train.atlas --vz -1.5 -2.1 -2.7 --vx 0 0.4 --payload 100 140 --n-trials 40 --n-workers 2
    python -m train.atlas --system impedance-leg --out runs/impedance_atlas     # 001's lander, via its env

One study per cell (vertical velocity × horizontal velocity × payload), all in one storage (by default
OUT/journal.log), named
PREFIX/vz=.../vx=.../m=...; a cell starts from the baseline and its finished neighbours' best feasible
sets. Rerunning tops each study up to --n-trials. Writes OUT/atlas.json (condition -> best parameters
and margins, or "no safe set found"), OUT/atlas_parameters.png (001 Fig. 2: chosen parameters against
descent speed) and OUT/atlas_ranges.png + OUT/atlas_ranges.json (001 Fig. 3: the descent speeds each
cell's set lands safely, at that cell's horizontal speed and payload).

--system impedance-leg / impedance-tripod runs the same atlas on seed 001's lander through its env
(ImpedanceLegLanding-v0 / ImpedanceTripodLanding-v0): the grid is release velocity (--vz) × --gravity ×
--ground-stiffness; each cell maximises (torque margin, bounce margin) with 001 Sec. 4's criteria as
constraints (--torque-limit on both joints, --bounce-limit), starting from Case A; atlas_parameters.png
then also shows Fig. 2a's ratios k_fy/k_fx and b_fy/b_fx, and the ranges figure spans the env's release
velocities. --vx and --payload are FLLWR-only. Every default below is the library's (AtlasGrid,
ImpedanceGrid, Criteria, RunSettings, SweepSpec, run_atlas).
"""

from __future__ import annotations

import dataclasses
import inspect
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from fllwr_gym.atomic import write_json_atomic
from fllwr_gym.command_line import (
    SEED,
    check_writable,
    cli_main,
    field,
    parse,
    user_errors,
)
from fllwr_gym.fllwr.params import ComplianceParams
from fllwr_gym.fllwr.presentation import StopFlags, TerrainFlags, stop_overrides, terrain_overrides
from fllwr_gym.fllwr.simulation.simulate import SimulationOptions
from fllwr_gym.parameter_space import tunable_fields
from fllwr_gym.registry import EnvOptions, get_system
from fllwr_gym.run_info import run_info
from fllwr_gym.tuning.atlas import (
    AtlasGrid,
    ImpedanceGrid,
    atlas_document,
    check_atlas,
    check_range_figure,
    grid_type,
    plot_parameters,
    plot_ranges,
    range_velocities,
    robustness,
    run_atlas,
    safe_intervals,
)
from fllwr_gym.tuning.sweep import RunSettings, SweepSpec

_GRID = AtlasGrid()
_IMPEDANCE_GRID = ImpedanceGrid()
_IMPEDANCE_OPTIONS = EnvOptions()
_SETTINGS = RunSettings()
_WARM_PER_NEIGHBOUR = inspect.signature(run_atlas).parameters["warm_per_neighbour"].default


@dataclass(frozen=True)
class Args(TerrainFlags, StopFlags):
    system: Literal["fllwr", "impedance-leg", "impedance-tripod"] = field(
        "fllwr", "what to tune: the FLLWR (000) or 001's impedance lander, single leg or tripod, via its env"
    )
    prefix: str = field("atlas", "study name prefix of the atlas's studies")
    vz: tuple[float, ...] = field(
        (),
        "vertical velocities of the grid [m/s]: at touchdown (fllwr, default "
        f"{' '.join(map(str, _GRID.vertical))}) or at release (impedance, default "
        f"{' '.join(map(str, _IMPEDANCE_GRID.velocity))})",
    )
    vx: tuple[float, ...] = field(_GRID.horizontal, "horizontal velocities of the grid [m/s]")
    payload: tuple[float, ...] = field(_GRID.payload, "payloads of the grid [kg]")
    gravity: tuple[float, ...] = field(_IMPEDANCE_GRID.gravity, "impedance: gravities of the grid [m/s²]")
    ground_stiffness: tuple[float, ...] = field(
        _IMPEDANCE_GRID.ground_stiffness, "impedance: ground stiffnesses K of the grid [N/m]"
    )
    torque_limit: float = field(
        _IMPEDANCE_OPTIONS.criteria.torque_limit, "impedance: per-joint peak torque limit [N·m] (001 Sec. 4)"
    )
    bounce_limit: float = field(
        _IMPEDANCE_OPTIONS.criteria.bounce_limit,
        "impedance: limit of the main mass's bounce [m] (001 Sec. 4)",
    )
    n_trials: int = field(40, "trials per cell (studies are topped up to this)")
    n_workers: int = field(
        _SETTINGS.n_workers, "worker processes per cell's study (and for the range landings)"
    )
    objective: Literal["margins", "reward"] = field(SweepSpec.objective, "what each cell's study maximises")
    margin: float = field(
        0.0,
        "design margin a safe landing must keep (FLLWR): torque and height margins >= it, joint speeds <= "
        "(1 - it) x the IDU rating; 0: the limits themselves",
    )
    sampler: Literal["tpe", "gp", "nsga2", "random", "cmaes"] = field(
        _SETTINGS.sampler, "sampler of every cell"
    )
    seed: int = field(_SETTINGS.seed, "sampler seed", **SEED)
    n_startup_trials: int = field(
        _SETTINGS.n_startup_trials, "random trials before the sampler models the results"
    )
    warm_per_neighbour: int = field(
        _WARM_PER_NEIGHBOUR, "best feasible sets taken from each finished neighbour"
    )
    tune: tuple[str, ...] = field(
        (),
        f"fields to tune: fllwr, of {' '.join(tunable_fields(ComplianceParams))}; impedance, of m_fx m_fy "
        "b_fx b_fy k_fx k_fy (default: the system's set, DEFAULT_TUNED or all six)",
    )
    duration: float | None = field(
        None,
        "simulated seconds after touchdown at most (fllwr: default "
        f"{SimulationOptions().duration_after_touchdown:g}; impedance: SimOptions.window, "
        f"{_IMPEDANCE_OPTIONS.sim.window:g})",
    )
    storage: str | None = field(None, "journal path or postgresql:// URL; default OUT/journal.log")
    storage_timeout: float = field(
        _SETTINGS.storage_timeout,
        "RDB storage: seconds to wait for a database that stopped answering (a restart) before the atlas "
        "ends; a trial it interrupted is failed and run again, the cells done are kept",
    )
    range_points: int = field(9, "descent speeds per set for the ranges figure (0: skip it)")
    range_span: float = field(0.6, "the ranges figure extends the grid's speeds by this on each side [m/s]")
    out: Path = field(Path("runs/atlas"), "output folder", path="output")  # noqa: RUF009 (an immutable Path)
    progress: bool = field(
        _SETTINGS.progress,
        "progress per cell: a bar on a terminal, else a plain line every tenth of its trials",
    )


def _fllwr_grid(args: Args) -> AtlasGrid:
    return AtlasGrid(
        vertical=args.vz or _GRID.vertical,
        horizontal=args.vx,
        payload=args.payload,
        base=dataclasses.replace(_GRID.base, **terrain_overrides(args)),
    )


def _impedance_grid(args: Args) -> ImpedanceGrid:
    return ImpedanceGrid(
        velocity=args.vz or _IMPEDANCE_GRID.velocity,
        gravity=args.gravity,
        ground_stiffness=args.ground_stiffness,
        system=args.system,
    )


_GRID_OF_FLAGS = {AtlasGrid: _fllwr_grid, ImpedanceGrid: _impedance_grid}
"""How the flags make each kind of grid (the system's :func:`grid_type` picks one)."""


def grid_and_template(args: Args) -> tuple[AtlasGrid | ImpedanceGrid, SweepSpec]:
    grid = _GRID_OF_FLAGS[grid_type(args.system)](args)
    options = get_system(args.system).presentation.options_from_flags(
        duration=args.duration, torque_limit=args.torque_limit, bounce_limit=args.bounce_limit
    )
    options = stop_overrides(args, options)
    template = SweepSpec(
        conditions=grid.base,
        objective=args.objective,
        tuned=args.tune or None,
        options=options,
        system=args.system,
        margin=args.margin,
    )
    return grid, template


@cli_main
def main(argv: list[str] | None = None) -> None:
    with user_errors(ValueError, TypeError, OSError):  # bad flag values
        args = parse(Args, argv, __doc__)
        check_range_figure(args.range_points, args.range_span)  # before the atlas runs
        storage = args.storage or str(check_writable(args.out) / "journal.log")
        grid, template = grid_and_template(args)
        system = get_system(args.system)
        settings = RunSettings(
            sampler=args.sampler,
            seed=args.seed,
            n_startup_trials=args.n_startup_trials,
            n_workers=args.n_workers,
            storage=storage,
            storage_timeout=args.storage_timeout,
            progress=args.progress,
        )
        check_atlas(template, settings, args.n_trials, args.warm_per_neighbour)
    studies = run_atlas(args.prefix, grid, template, settings, args.n_trials, args.warm_per_neighbour)
    atlas = {**atlas_document(args.prefix, grid, studies, template, storage), "run": run_info()}
    args.out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(args.out / "atlas.json", atlas)
    print(f"wrote {args.out / 'atlas.json'} and {plot_parameters(atlas, args.out / 'atlas_parameters.png')}")
    if args.range_points <= 0:
        return
    speeds = range_velocities(grid, args.range_points, args.range_span)
    first, *others = system.tuning.axes
    ranges = []
    for cell in atlas["cells"]:
        if cell["params"] is None:
            continue
        at = {k: cell[k] for k in system.tuning.axes}
        conditions = [system.tuning.with_axes(grid.base, {**at, first: v}) for v in speeds]
        params = system.forms.params_from_dict(cell["params"])
        rows = robustness(params, conditions, template.options, args.n_workers, system=args.system)
        safe = safe_intervals([r[first] for r in rows], [r["safe"] for r in rows])
        ranges.append({**at, "rows": rows, "safe_vz_intervals": safe})
        where = ", ".join(f"{k} {cell[k]:g}" for k in others)
        print(f"  set of {first} {cell[first]:+.2f} ({where}): safe {first} intervals {safe}")
    write_json_atomic(args.out / "atlas_ranges.json", ranges)  # a list, as before
    atlas["ranges"] = {"file": "atlas_ranges.json", "run": run_info()}  # what produced it, beside the list
    write_json_atomic(args.out / "atlas.json", atlas)
    print(f"wrote {args.out / 'atlas_ranges.json'} and {plot_ranges(ranges, args.out / 'atlas_ranges.png')}")


if __name__ == "__main__":
    main()
