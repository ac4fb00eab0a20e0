"""Robustness of one parameter set: which descent conditions of a grid it lands safely.

    python -m train.atlas_robustness --params runs/sweeps/parabolic/best.json --out runs/robustness
    python -m train.atlas_robustness --params runs/sweeps/parabolic/pareto.json --index 3 \\
        --vz -0.8 -1.2 -1.6 -2.0 -2.4 -2.8 -3.2 --vx 0 0.4 0.8 --payload 100 140

Lands the set (any parameter-set file: best.json, pareto.json with --index, a calibration baseline)
at every (vz, vx, payload) of the grid, with the other conditions from --preset; "safe" is every
landing constraint <= 0 (fllwr_gym.objectives). Prints the safe vertical-velocity intervals per (vx,
payload) and writes OUT/robustness.json and OUT/robustness.png (per payload: vz × vx, colour the smaller
margin where safe, × where not).
"""

from __future__ import annotations

import dataclasses
import itertools
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from fllwr_gym.io import load_params
from fllwr_gym.params import PAPER_CASES
from fllwr_gym.simulate import SimulationOptions
from fllwr_gym.tuning.atlas import robustness, safe_intervals
from fllwr_gym.tuning.cli import field, parse


@dataclass(frozen=True)
class Args:
    params: Path = field(Path("runs/sweeps/parabolic/best.json"), "parameter-set JSON file to test")  # noqa: RUF009 (an immutable Path)
    index: int = field(0, "which set of a multi-set file (pareto.json)")
    preset: Literal["parabolic", "vertical"] = field("vertical", "conditions other than vz, vx, payload")
    vz: tuple[float, ...] = field(
        (-0.8, -1.2, -1.6, -2.0, -2.4, -2.8, -3.2), "vertical velocities at touchdown [m/s]"
    )
    vx: tuple[float, ...] = field((0.0, 0.4, 0.8), "horizontal velocities [m/s]")
    payload: tuple[float, ...] = field((140.0,), "payloads [kg]")
    duration: float = field(3.0, "simulated seconds after touchdown at most")
    n_workers: int = field(1, "landings in parallel processes")
    out: Path = field(Path("runs/robustness"), "output folder")  # noqa: RUF009 (an immutable Path)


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


def main(argv: list[str] | None = None) -> None:
    args = parse(Args, argv, __doc__)
    params = load_params(args.params, args.index)
    base = PAPER_CASES[args.preset]
    conditions = [
        dataclasses.replace(base, vertical_velocity=v, horizontal_velocity=x, payload=m)
        for m, x, v in itertools.product(args.payload, args.vx, args.vz)
    ]
    rows = robustness(
        params, conditions, SimulationOptions(duration_after_touchdown=args.duration), args.n_workers
    )
    summary = []
    for m, x in itertools.product(args.payload, args.vx):
        mine = [r for r in rows if r["payload"] == m and r["horizontal_velocity"] == x]
        intervals = safe_intervals([r["vertical_velocity"] for r in mine], [r["safe"] for r in mine])
        summary.append({"payload": m, "horizontal_velocity": x, "safe_vz_intervals": intervals})
        print(f"vx {x:g} m/s, payload {m:g} kg: safe vz intervals {intervals or 'none'}")
    args.out.mkdir(parents=True, exist_ok=True)
    document = {"params_file": str(args.params), "index": args.index, "summary": summary, "rows": rows}
    (args.out / "robustness.json").write_text(json.dumps(document, indent=2) + "\n")
    print(f"wrote {args.out / 'robustness.json'} and {plot(rows, args, args.out / 'robustness.png')}")


if __name__ == "__main__":
    main()
