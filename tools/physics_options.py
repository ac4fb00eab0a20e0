"""MuJoCo's solver options for this model: what each costs per step and what it moves.

    python -m tools.physics_options --random 50        (about 6 min on one core; --random 5: 1 min)

Lands the paper's two cases in both start modes and ``--random`` seeded landings on flat and as many on
uneven ground (the set of :mod:`tools.landing_snapshot`) with MuJoCo's default options for this model
(``assets/scene.xml``: Newton solver, elliptic cone, 100 iterations, tolerance 1e-8) and with each
variant of :data:`VARIANTS`, on the same conditions and parameters, and prints per variant: µs per
physics step of the whole landing, the largest change of the peak IDU torque [%] and of the lowest body
height [mm] against the default, how many landings changed their success, and whether every landing
stays within the accepted tolerances (:data:`TOLERANCES`). Each variant runs through
:func:`fllwr_gym.simulate_landing`'s ``scenario`` on a copy of the landing's model with the option
changed (nothing else differs). Timing: each landing is landed ``--repeats`` times with every variant,
the variants in an order rotated from landing to landing and repeat to repeat, so that the machine's
drift falls on all of them alike; a variant's cost is the sum over the set of each landing's fastest
run, over its steps. The variants that land bit for bit as the default (``identical``) do the same
work, so their ratios show how far the timing itself can be trusted in that run.

    python -m tools.physics_options --random 10 --repeats 5 --variants "solver PGS" "iterations 5"
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import mujoco

from fllwr_gym.command_line import cli_main, field, parse
from fllwr_gym.fllwr.simulation.simulate import landing_model, simulate_landing
from fllwr_gym.run_info import run_info

from .landing_snapshot import fllwr_landings

TOLERANCES = {"peak_torque": 0.005, "min_body_height": 0.5e-3}
"""Accepted change against the default options: peak torque within ±0.5 % (relative) and lowest body
height within ±0.5 mm [m]."""


def _set(**values: object) -> Callable[[mujoco.MjModel], None]:
    def apply(model: mujoco.MjModel) -> None:
        for name, value in values.items():
            setattr(model.opt, name, value)

    return apply


VARIANTS: dict[str, Callable[[mujoco.MjModel], None]] = {
    "default": _set(),
    "iterations 20": _set(iterations=20),
    "iterations 5": _set(iterations=5),
    "tolerance 1e-6": _set(tolerance=1e-6),
    "tolerance 1e-4": _set(tolerance=1e-4),
    "ls_iterations 10": _set(ls_iterations=10),
    "solver CG": _set(solver=mujoco.mjtSolver.mjSOL_CG),
    "solver PGS": _set(solver=mujoco.mjtSolver.mjSOL_PGS),
    "cone pyramidal": _set(cone=mujoco.mjtCone.mjCONE_PYRAMIDAL),
    "jacobian dense": _set(jacobian=mujoco.mjtJacobian.mjJAC_DENSE),
    "jacobian sparse": _set(jacobian=mujoco.mjtJacobian.mjJAC_SPARSE),
}
"""Each variant changes one of MuJoCo's ``mjOption`` fields on the landing's compiled model."""


@dataclass(frozen=True)
class _OnModel:
    """A :class:`fllwr_gym.fllwr.simulation.simulate.Scenario`: the flight model with one option changed."""

    model: mujoco.MjModel
    nominal_body: None

    def place(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Nothing to place: the scene is the flight scene."""


@dataclass(frozen=True)
class Args:
    random: int = field(50, "random landings on flat ground (as many on uneven ground)")
    seed: int = field(0, "seed of the random landings")
    repeats: int = field(2, "runs of each landing with each variant, interleaved; the fastest counts")
    variants: tuple[str, ...] = field(
        (), "variants to compare with the default (names of VARIANTS; all if none)"
    )
    out: Path = field(Path("runs/physics_options"), "folder for results.json")  # noqa: RUF009


def _scenario(conditions, apply: Callable[[mujoco.MjModel], None]) -> _OnModel:
    """The landing's model with ``apply`` on it; the controller's design data are the model's own, as the
    default landing computes them."""
    model = landing_model(conditions)
    apply(model)
    return _OnModel(model=model, nominal_body=None)


def _row(name: str, metrics: dict) -> dict:
    return {"name": name, **{k: metrics[k] for k in ("peak_torque", "min_body_height", "success")}}


def land_all(
    random: int, seed: int, variants: list[str], repeats: int
) -> tuple[dict[str, list[dict]], dict[str, float]]:
    """Every landing's metrics under each variant, and each variant's µs per physics step over the set
    (each landing's fastest of ``repeats`` runs, the variants' order rotated, see the module's text)."""
    rows: dict[str, list[dict]] = {name: [] for name in variants}
    seconds = dict.fromkeys(variants, 0.0)
    steps = dict.fromkeys(variants, 0)
    for i, (name, conditions, params, start) in enumerate(fllwr_landings(random, seed)):
        scenarios = {variant: _scenario(conditions, VARIANTS[variant]) for variant in variants}
        fastest: dict[str, float] = {}
        landed: dict[str, tuple[dict, int]] = {}
        for repeat in range(repeats):
            shift = (i + repeat) % len(variants)
            for variant in variants[shift:] + variants[:shift]:
                began = time.perf_counter()
                result = simulate_landing(conditions, params, start=start, scenario=scenarios[variant])
                elapsed = time.perf_counter() - began
                row = _row(name, result.metrics)
                if landed.setdefault(variant, (row, len(result.t)))[0] != row:
                    raise RuntimeError(f"variant {variant!r} landed {name} differently on a second run")
                fastest[variant] = min(fastest.get(variant, elapsed), elapsed)
        for variant in variants:
            row, n = landed[variant]
            rows[variant].append(row)
            seconds[variant] += fastest[variant]
            steps[variant] += n
    return rows, {v: 1e6 * seconds[v] / max(steps[v], 1) for v in variants}


def compare(reference: list[dict], rows: list[dict]) -> dict[str, float]:
    torque = max(
        abs(r["peak_torque"] - d["peak_torque"]) / d["peak_torque"]
        for d, r in zip(reference, rows, strict=True)
    )
    height = max(
        abs(r["min_body_height"] - d["min_body_height"]) for d, r in zip(reference, rows, strict=True)
    )
    flips = sum(r["success"] != d["success"] for d, r in zip(reference, rows, strict=True))
    return {"peak_torque": torque, "min_body_height": height, "success_flips": flips}


@cli_main
def main(argv: list[str] | None = None) -> int:
    args = parse(Args, argv, description=__doc__.split("\n\n")[0])
    unknown = [name for name in args.variants if name not in VARIANTS]
    if unknown:
        raise SystemExit(f"unknown variant(s) {unknown}; VARIANTS has {list(VARIANTS)}")
    variants = ["default", *[name for name in (args.variants or VARIANTS) if name != "default"]]
    landed, costs = land_all(args.random, args.seed, variants, max(args.repeats, 1))
    reference = landed["default"]
    print(f"{len(reference)} landings per variant; tolerances: peak torque ±0.5 %, lowest height ±0.5 mm")
    print(f"{'variant':18s} {'µs/step':>8s} {'ratio':>6s} {'Δ peak max':>11s} {'Δ lowest max':>13s} "
          f"{'flips':>6s} within")  # fmt: skip
    results = {}
    for name, rows in landed.items():
        diff = compare(reference, rows)
        within = all(diff[k] <= tol for k, tol in TOLERANCES.items()) and diff["success_flips"] == 0
        identical = rows == reference
        results[name] = {"us_per_step": costs[name], **diff, "within": within, "identical": identical}
        print(
            f"{name:18s} {costs[name]:8.2f} {costs[name] / costs['default']:6.3f} "
            f"{100 * diff['peak_torque']:10.3f}% {1e3 * diff['min_body_height']:11.3f} mm "
            f"{diff['success_flips']:6d} {'yes' if within else 'no'}{' (identical)' if identical else ''}"
        )
    args.out.mkdir(parents=True, exist_ok=True)
    document = {"landings": len(reference), "variants": results, "run": run_info()}
    (args.out / "results.json").write_text(json.dumps(document, indent=1))
    print(f"wrote {args.out / 'results.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
