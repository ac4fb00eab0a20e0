"""Land a fixed set of conditions and parameter sets and write (or compare) every metric.

    python -m tools.landing_snapshot --out runs/snapshot/before.json
    python -m tools.landing_snapshot --out runs/snapshot/after.json --compare runs/snapshot/before.json

The set: the paper's two cases in both start modes, and ``--random`` landings drawn (seeded) from the
env's default condition ranges with parameter sets drawn from the action space. A refactor must leave
every metric bit-identical (``--compare`` prints each difference and exits 1 if there is one); a physics
change uses the same comparison to report what moved.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fllwr_gym.tuning.cli import field, parse


@dataclass(frozen=True)
class Args:
    out: Path = field(Path("runs/snapshot/landings.json"), "where to write the metrics (JSON)")  # noqa: RUF009
    compare: Path | None = field(None, "an earlier snapshot to compare with, metric by metric")  # noqa: RUF009
    random: int = field(20, "random landings besides the paper cases")
    seed: int = field(0, "seed of the random landings")


def landings(random: int, seed: int):
    """(name, conditions, params, start) of every landing of the snapshot, in order."""
    from fllwr_gym.envs.landing import FLLWRLandingEnv
    from fllwr_gym.params import PAPER_CASES

    for name, conditions in PAPER_CASES.items():
        for start in ("touchdown", "release"):
            yield f"{name}/{start}", conditions, None, start
    env = FLLWRLandingEnv()
    rng = np.random.default_rng(seed)
    for i in range(random):
        conditions = env.sample_conditions(rng)
        action = rng.uniform(-1.0, 1.0, env.action_space.shape).astype(np.float32)
        yield f"random{i}", conditions, env.action_to_params(action), "touchdown"


def snapshot(random: int, seed: int) -> dict[str, dict]:
    from fllwr_gym.simulate import simulate_landing

    out = {}
    for name, conditions, params, start in landings(random, seed):
        result = simulate_landing(conditions, params, start=start)
        out[name] = {
            "conditions": dataclasses.asdict(conditions),
            "metrics": result.metrics,
        }
    return out


def differences(before: dict, after: dict) -> list[str]:
    lines = []
    for name, entry in before.items():
        if name not in after:
            lines.append(f"{name}: missing")
            continue
        for key, old in entry["metrics"].items():
            new = after[name]["metrics"].get(key)
            same = old == new or (
                isinstance(old, float) and isinstance(new, float) and math.isnan(old) and math.isnan(new)
            )
            if not same:
                lines.append(f"{name}: {key} {old!r} -> {new!r}")
    return lines


def main(argv: list[str] | None = None) -> int:
    args = parse(Args, argv, description=__doc__.split("\n\n")[0])
    result = snapshot(args.random, args.seed)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1, default=str))
    print(f"wrote {args.out} ({len(result)} landings)")
    if args.compare is None:
        return 0
    diff = differences(json.loads(args.compare.read_text()), json.loads(args.out.read_text()))
    for line in diff:
        print(line)
    print(f"{len(diff)} metric(s) differ from {args.compare}")
    return 1 if diff else 0


if __name__ == "__main__":
    sys.exit(main())
