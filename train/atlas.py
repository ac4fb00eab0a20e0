"""The atlas: an Optuna sweep per descent condition of a grid, warm-started from its neighbours.

    python -m train.atlas --out runs/atlas       # the 3 × 2 × 2 default grid, 40 trials each, ~6 min
    python -m train.atlas --vz -1.5 -2.1 -2.7 --vx 0 0.4 --payload 100 140 --n-trials 40 --n-workers 2

One study per cell (vertical velocity × horizontal velocity × payload), all in one storage (by default
OUT/journal.log), named
PREFIX/vz=.../vx=.../m=...; a cell starts from the baseline and its finished neighbours' best feasible
sets. Rerunning tops each study up to --n-trials. Writes OUT/atlas.json (condition -> best parameters
and margins, or "no safe set found"), OUT/atlas_parameters.png (001 Fig. 2: chosen parameters against
descent speed) and OUT/atlas_ranges.png + OUT/atlas_ranges.json (001 Fig. 3: the descent speeds each
cell's set lands safely, at that cell's horizontal speed and payload).
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from fllwr_gym.io import params_from_dict
from fllwr_gym.parameter_space import DEFAULT_TUNED
from fllwr_gym.simulate import SimulationOptions
from fllwr_gym.tuning.atlas import (
    AtlasGrid,
    atlas_document,
    plot_parameters,
    plot_ranges,
    range_velocities,
    robustness,
    run_atlas,
    safe_intervals,
)
from fllwr_gym.tuning.cli import field, parse
from fllwr_gym.tuning.sweep import RunSettings, SweepSpec

_GRID = AtlasGrid()


@dataclass(frozen=True)
class Args:
    prefix: str = field("atlas", "study name prefix of the atlas's studies")
    vz: tuple[float, ...] = field(_GRID.vertical, "vertical velocities at touchdown of the grid [m/s]")
    vx: tuple[float, ...] = field(_GRID.horizontal, "horizontal velocities of the grid [m/s]")
    payload: tuple[float, ...] = field(_GRID.payload, "payloads of the grid [kg]")
    n_trials: int = field(40, "trials per cell (studies are topped up to this)")
    n_workers: int = field(1, "worker processes per cell's study (and for the range landings)")
    objective: Literal["margins", "reward"] = field("margins", "what each cell's study maximises")
    sampler: Literal["tpe", "gp", "nsga2", "random", "cmaes"] = field("tpe", "sampler of every cell")
    seed: int = field(0, "sampler seed")
    n_startup_trials: int = field(10, "random trials before the sampler models the results")
    warm_per_neighbour: int = field(5, "best feasible sets taken from each finished neighbour")
    tune: tuple[str, ...] = field(DEFAULT_TUNED, "ComplianceParams fields to tune")
    duration: float = field(3.0, "simulated seconds after touchdown at most")
    storage: str | None = field(None, "journal path or postgresql:// URL; default OUT/journal.log")
    range_points: int = field(9, "descent speeds per set for the ranges figure (0: skip it)")
    range_span: float = field(0.6, "the ranges figure extends the grid's speeds by this on each side [m/s]")
    out: Path = field(Path("runs/atlas"), "output folder")  # noqa: RUF009 (an immutable Path)
    progress: bool = field(False, "progress bar per cell")


def main(argv: list[str] | None = None) -> None:
    args = parse(Args, argv, __doc__)
    storage = args.storage or str(args.out / "journal.log")
    grid = AtlasGrid(vertical=args.vz, horizontal=args.vx, payload=args.payload)
    template = SweepSpec(
        conditions=grid.base,
        objective=args.objective,
        tuned=args.tune,
        options=SimulationOptions(duration_after_touchdown=args.duration),
    )
    settings = RunSettings(
        sampler=args.sampler,
        seed=args.seed,
        n_startup_trials=args.n_startup_trials,
        n_workers=args.n_workers,
        storage=storage,
        progress=args.progress,
    )
    studies = run_atlas(args.prefix, grid, template, settings, args.n_trials, args.warm_per_neighbour)
    atlas = atlas_document(args.prefix, grid, studies, template, storage)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "atlas.json").write_text(json.dumps(atlas, indent=2) + "\n")
    print(f"wrote {args.out / 'atlas.json'} and {plot_parameters(atlas, args.out / 'atlas_parameters.png')}")
    if args.range_points <= 0:
        return
    speeds = range_velocities(grid, args.range_points, args.range_span)
    ranges = []
    for cell in atlas["cells"]:
        if cell["params"] is None:
            continue
        base = grid.base
        conditions = [
            dataclasses.replace(
                base,
                vertical_velocity=v,
                horizontal_velocity=cell["horizontal_velocity"],
                payload=cell["payload"],
            )
            for v in speeds
        ]
        rows = robustness(params_from_dict(cell["params"]), conditions, template.options, args.n_workers)
        safe = safe_intervals([r["vertical_velocity"] for r in rows], [r["safe"] for r in rows])
        ranges.append(
            {
                **{k: cell[k] for k in ("vertical_velocity", "horizontal_velocity", "payload")},
                "rows": rows,
                "safe_vz_intervals": safe,
            }
        )
        print(
            f"  set of vz {cell['vertical_velocity']:+.2f} vx {cell['horizontal_velocity']:g} "
            f"m {cell['payload']:g}: safe vz intervals {safe}"
        )
    (args.out / "atlas_ranges.json").write_text(json.dumps(ranges, indent=2) + "\n")
    print(f"wrote {args.out / 'atlas_ranges.json'} and {plot_ranges(ranges, args.out / 'atlas_ranges.png')}")


if __name__ == "__main__":
    main()
