"""Land a fixed set of conditions and parameter sets and write (or compare) every metric.

    python -m tools.landing_snapshot --out runs/snapshot/before.json
    python -m tools.landing_snapshot --out runs/snapshot/after.json --compare runs/snapshot/before.json

The set: the paper's two cases in both start modes; ``--random`` landings on flat ground and as many on
uneven ground (slope, steps under the feet, rocks), conditions drawn (seeded) from the env's default
ranges and parameter sets from its action space; and the impedance lander's paper cases (single leg and
tripod) with ``--random`` seeded impedance parameter sets. Each landing records its metrics and a SHA-256
of its time series. A refactor must leave every metric and digest bit-identical (``--compare`` prints each
difference and exits 1 if there is one); a physics change uses the same comparison to report what moved.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fllwr_gym.command_line import field, parse
from fllwr_gym.param_sets import read_json
from fllwr_gym.run_info import run_info

UNEVEN_RANGES: dict[str, tuple[float, float]] = {
    "slope": (0.0, 0.2),
    "slope_direction": (-math.pi, math.pi),
    "foot_offsets": (0.0, 0.08),
    "rock_density": (0.0, 4.0),
    "rock_size": (0.05, 0.2),
    "terrain_seed": (0, 1000),
}
"""Terrain fields drawn for the uneven half of the random landings, in the fields' units (rad, m, 1/m², m)."""


@dataclass(frozen=True)
class Args:
    out: Path = field(Path("runs/snapshot/landings.json"), "where to write the metrics (JSON)")  # noqa: RUF009
    compare: Path | None = field(None, "an earlier snapshot to compare with, metric by metric")  # noqa: RUF009
    random: int = field(50, "random landings on flat ground (as many uneven, a fifth as many impedance)")
    seed: int = field(0, "seed of the random landings")


def _digest(*arrays: np.ndarray) -> str:
    sha = hashlib.sha256()
    for array in arrays:
        sha.update(np.ascontiguousarray(array).tobytes())
    return sha.hexdigest()


def fllwr_landings(random: int, seed: int):
    """(name, conditions, params, start) of every FLLWR landing of the snapshot, in order."""
    from fllwr_gym.envs.landing import DEFAULT_CONDITION_RANGES, FLLWRLandingEnv
    from fllwr_gym.fllwr.params import PAPER_CASES

    for name, conditions in PAPER_CASES.items():
        for start in ("touchdown", "release"):
            yield f"{name}/{start}", conditions, None, start
    flat = FLLWRLandingEnv()
    uneven = FLLWRLandingEnv(condition_ranges={**DEFAULT_CONDITION_RANGES, **UNEVEN_RANGES})
    rng = np.random.default_rng(seed)
    for i in range(random):
        conditions = flat.sample_conditions(rng)
        action = rng.uniform(-1.0, 1.0, flat.action_space.shape).astype(np.float32)
        yield f"random{i}", conditions, flat.action_to_params(action), "touchdown"
    for i in range(random):
        conditions = uneven.sample_conditions(rng)
        action = rng.uniform(-1.0, 1.0, uneven.action_space.shape).astype(np.float32)
        yield f"uneven{i}", conditions, uneven.action_to_params(action), "touchdown"


def impedance_landings(random: int, seed: int):
    """(name, conditions, params, lander) of every impedance-lander landing of the snapshot, in order."""
    from fllwr_gym.impedance_leg.params import CASE_A, CASE_B, ImpedanceConditions, LegParams, TripodParams

    conditions = ImpedanceConditions()
    for lander in (LegParams(), TripodParams()):
        kind = type(lander).__name__
        for case, params in (("A", CASE_A), ("B", CASE_B)):
            yield f"impedance/{kind}/{case}", conditions, params, lander
    rng = np.random.default_rng(seed + 1)
    for i in range(max(1, random // 5)):
        params = dataclasses.replace(
            CASE_A,
            **{
                name: float(getattr(CASE_A, name) * rng.uniform(0.5, 2.0))
                for name in ("m_fy", "b_fy", "k_fy", "b_fx", "k_fx")
            },
        )
        yield f"impedance/random{i}", conditions, params, LegParams()


def snapshot(random: int, seed: int) -> dict[str, dict]:
    from fllwr_gym.fllwr.simulation.simulate import simulate_landing
    from fllwr_gym.impedance_leg.simulate import simulate_impedance_landing

    out = {}
    for name, conditions, params, start in fllwr_landings(random, seed):
        result = simulate_landing(conditions, params, start=start)
        out[name] = {
            "conditions": dataclasses.asdict(conditions),
            "metrics": result.metrics,
            "series": _digest(result.t, result.body_pos, result.joint_torque, result.qpos),
        }
    for name, conditions, params, lander in impedance_landings(random, seed):
        result = simulate_impedance_landing(conditions, params, lander)
        out[name] = {
            "params": dataclasses.asdict(params),
            "metrics": result.metrics,
            "series": _digest(result.t, result.qpos, result.torque, result.ground_force),
        }
    return out


def _same(old: object, new: object) -> bool:
    return old == new or (
        isinstance(old, float) and isinstance(new, float) and math.isnan(old) and math.isnan(new)
    )


def differences(before: dict, after: dict) -> list[str]:
    lines = []
    for name, entry in before.items():
        if name == "run":  # what produced the snapshot (versions, commit), not a landing
            continue
        if name not in after:
            lines.append(f"{name}: missing")
            continue
        for key, old in entry["metrics"].items():
            new = after[name]["metrics"].get(key)
            if not _same(old, new):
                lines.append(f"{name}: {key} {old!r} -> {new!r}")
        if entry.get("series") != after[name].get("series"):
            lines.append(f"{name}: time series differ")
    return lines


def main(argv: list[str] | None = None) -> int:
    args = parse(Args, argv, description=__doc__.split("\n\n")[0])
    result = snapshot(args.random, args.seed)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({**result, "run": run_info()}, indent=1, default=str))
    print(f"wrote {args.out} ({len(result)} landings)")
    if args.compare is None:
        return 0
    diff = differences(read_json(args.compare), read_json(args.out))
    for line in diff:
        print(line)
    print(f"{len(diff)} metric(s) differ from {args.compare}")
    return 1 if diff else 0


if __name__ == "__main__":
    sys.exit(main())
