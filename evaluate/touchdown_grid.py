"""Touchdown detection over a grid of terrains, compliance parameters and descents: early / late counts.

    python -m evaluate.touchdown_grid                      # the CI grid (tests/test_touchdown.py)
    python -m evaluate.touchdown_grid --wide               # 3 descent speeds x 4 grounds, 4320+ legs
    python -m evaluate.touchdown_grid --detector virtual_force
    python -m evaluate.touchdown_grid --wide --jump-share 0 --jump-ratio 0.1   # without the share criterion

For every leg of every landing it compares the time the controller declared the leg grounded with the
ground truth: the first control tick whose contact sensor reads a force on that foot. The joint sensors
of a tick are those of the state one physics step earlier (MuJoCo computes a step's sensors before it
integrates), so the earliest tick at which any joint sensor can show a contact is that first contact tick
plus one: a detection is *early* before the first contact tick and *late* after the tick that follows it.
"""

from __future__ import annotations

import collections
import dataclasses
import functools
import itertools
import sys
from dataclasses import dataclass
from typing import Literal

import numpy as np

from fllwr_gym.command_line import field, parse
from fllwr_gym.envs.landing import DEFAULT_CONDITION_RANGES
from fllwr_gym.fllwr.params import BASELINE_PARAMS, ComplianceParams, DescentConditions
from fllwr_gym.fllwr.simulation.simulate import simulate_landing
from fllwr_gym.parallel import parallel_map
from fllwr_gym.provenance import param_info

_BASE = DescentConditions()
TERRAINS: dict[str, DescentConditions] = {
    "flat": _BASE,
    "tilted start": dataclasses.replace(_BASE, roll=0.08, pitch=-0.06),
    "slope 0.2 rad": dataclasses.replace(_BASE, slope=0.2, slope_direction=0.5),
    "slope 0.35 rad": dataclasses.replace(_BASE, slope=0.35, slope_direction=-2.0),
    "steps": dataclasses.replace(_BASE, foot_offsets=(0.06, 0.03, 0.0, 0.01)),
    "steps on a slope": dataclasses.replace(
        _BASE, slope=0.15, slope_direction=2.5, foot_offsets=(0.0, 0.1, 0.02, 0.05)
    ),
    "rocks": dataclasses.replace(_BASE, rock_density=6.0, rock_size=0.25, terrain_seed=4),
    "rocks on a slope": dataclasses.replace(
        _BASE, slope=0.1, slope_direction=1.0, rock_density=6.0, rock_size=0.3, terrain_seed=9
    ),
}
"""Each kind of terrain the search visits (flat, tilted, sloped, stepped, rocky, combined)."""


def _range(name: str) -> tuple[float, float]:
    """The admissible (low, high) of ``ComplianceParams.name`` (its ``param`` declaration)."""
    info = param_info(ComplianceParams, name)
    return info.low, info.high


K0_VALUES = (_range("k0")[0], 10.0, 100.0, 400.0, 1000.0, _range("k0")[1])
"""K0 from the low end of its admissible range (0) to the high (5000 N·m/rad)."""
B0_VALUES = (_range("b0")[0], 0.1, 10.0, _range("b0")[1])
"""B0 from the low end of its admissible range (0) to the high (200 N·m·s/rad)."""
TRANSITION1_VALUES = _range("transition1_duration")
"""transition1_duration's range [s]: how fast a grounded leg goes limp (it sets the body's rotation)."""
_VZ_LOW, _VZ_HIGH = DEFAULT_CONDITION_RANGES["vertical_velocity"]
_KG_LOW, _KG_HIGH = DEFAULT_CONDITION_RANGES["ground_stiffness"]
_BG_LOW, _BG_HIGH = DEFAULT_CONDITION_RANGES["ground_damping"]
CI_DESCENTS = ((_VZ_HIGH, _BASE.ground_stiffness, _BASE.ground_damping), (_VZ_LOW, _KG_HIGH, _BG_LOW))
"""(v_z [m/s], K_g [N/m], B_g [N·s/m]) of the CI grid: the ends of the env's v_z range (the slow end on the
paper's ground), with the softest-damped ground of its range at the hardest descent."""
WIDE_DESCENTS = tuple(
    (vz, kg, bg)
    for vz in (_VZ_HIGH, _BASE.vertical_velocity, _VZ_LOW)
    for kg, bg in (
        (_KG_LOW, _BG_LOW),
        (_BASE.ground_stiffness, _BASE.ground_damping),
        (_KG_HIGH, _BG_HIGH),
        (_KG_HIGH, _BG_LOW),
    )
)
"""The wide grid: the env's v_z range and the paper's v_z, on the paper's ground and the corners of the
env's ground stiffness × damping ranges."""
SIMULATED_AFTER_TOUCHDOWN = 0.6
"""Seconds simulated after the first contact: every leg has landed by then on every terrain above (the
last, on the 0.35 rad slope at −1 m/s, after 0.48 s) [s]."""


@dataclass(frozen=True)
class LegTouchdown:
    terrain: str
    vertical_velocity: float
    ground_stiffness: float
    ground_damping: float
    k0: float
    b0: float
    transition1_duration: float
    leg: int
    first_contact: float  # s
    detected: float  # s (NaN: never)
    ticks_after_contact: float  # (detected − first_contact) / control period


def _legs(detector: str, job: tuple) -> list[LegTouchdown]:
    """The four legs' rows of one landing of the grid (in a worker of :func:`touchdown_grid`)."""
    name, (vz, kg, bg, k0, b0, t1), conditions, params = job
    result = simulate_landing(
        conditions,
        params,
        duration_after_touchdown=SIMULATED_AFTER_TOUCHDOWN,
        early_stop=False,
        touchdown_detector=detector,
    )
    period = result.t[1] - result.t[0]
    rows = []
    for leg in range(4):
        touching = result.foot_force[:, leg] > 0.0
        first = float(result.t[np.argmax(touching)]) if touching.any() else float("nan")
        detected = float(result.touchdown_detected[leg])
        ticks = round((detected - first) / period, 6)
        rows.append(LegTouchdown(name, vz, kg, bg, k0, b0, t1, leg, first, detected, ticks))
    return rows


def touchdown_grid(
    descents=CI_DESCENTS,
    terrains: dict[str, DescentConditions] | None = None,
    detector: str = "impact",
    base: ComplianceParams = BASELINE_PARAMS,
    n_workers: int = 1,
) -> list[LegTouchdown]:
    """Four rows per landing of the grid (terrain × descent × K0 × B0 × transition 1), the landings on
    ``n_workers`` processes (:func:`~fllwr_gym.parallel.parallel_map`; the rows the same, in the same
    order)."""
    terrains = TERRAINS if terrains is None else terrains
    jobs = [
        (
            name,
            (vz, kg, bg, k0, b0, t1),
            dataclasses.replace(terrain, vertical_velocity=vz, ground_stiffness=kg, ground_damping=bg),
            dataclasses.replace(base, k0=k0, b0=b0, transition1_duration=t1),
        )
        for (name, terrain), (vz, kg, bg), k0, b0, t1 in itertools.product(
            terrains.items(), descents, K0_VALUES, B0_VALUES, TRANSITION1_VALUES
        )
    ]
    legs = parallel_map(functools.partial(_legs, detector), jobs, n_workers, what="landing")
    return [row for rows in legs for row in rows]


def summary(rows: list[LegTouchdown]) -> dict[str, int]:
    """Counts: legs, legs that never touched, detected early, on the first possible tick, one tick later
    (the tick allowed), late, never detected."""
    counts = collections.Counter(legs=len(rows))
    for row in rows:
        if np.isnan(row.first_contact):
            counts["never touched"] += 1
        elif np.isnan(row.detected):
            counts["never detected"] += 1
        elif row.ticks_after_contact < 0:
            counts["early"] += 1
        elif row.ticks_after_contact <= 1:
            counts[f"{row.ticks_after_contact:g} tick(s) after first contact"] += 1
        else:
            counts["late"] += 1
    return dict(counts)


@dataclass(frozen=True)
class Args:
    wide: bool = field(False, "three descent speeds and four grounds instead of the CI grid's two descents")
    detector: Literal["impact", "virtual_force"] = field("impact", "touchdown detector")
    jump_ratio: float | None = field(None, "override touchdown_jump_ratio (impact detector)")
    jump_share: float | None = field(None, "override touchdown_jump_share (impact detector; 0: off)")
    worst: int = field(5, "early or late legs to list")
    n_workers: int = field(1, "landings in parallel processes")


def main(argv: list[str] | None = None) -> int:
    args = parse(Args, argv, description=__doc__.split("\n\n")[0])
    overrides = {"touchdown_jump_ratio": args.jump_ratio, "touchdown_jump_share": args.jump_share}
    base = dataclasses.replace(BASELINE_PARAMS, **{k: v for k, v in overrides.items() if v is not None})
    descents = WIDE_DESCENTS if args.wide else CI_DESCENTS
    rows = touchdown_grid(descents, detector=args.detector, base=base, n_workers=args.n_workers)
    for name, count in summary(rows).items():
        print(f"{name:>36}: {count}")
    bad = [r for r in rows if not np.isnan(r.first_contact) and not 0 <= r.ticks_after_contact <= 1]
    for row in sorted(bad, key=lambda r: r.ticks_after_contact)[: args.worst]:
        print(row)
    return 0


if __name__ == "__main__":
    sys.exit(main())
