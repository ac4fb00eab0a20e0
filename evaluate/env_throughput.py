"""Landings per second through ``FLLWRLanding-v0`` against calling ``simulate_landing`` directly.

    python -m evaluate.env_throughput --repeats 5

For each paper case (000 Sec. 5, default simulation options, the baseline parameters) it times, in
one run and interleaved so that machine load hits both alike, ``env.reset(options={"conditions": case})``
+ ``env.step(baseline action)`` and the direct ``simulate_landing(case, BASELINE_PARAMS)``; it prints
landings/s on one core (this process) for both and the ratio env / direct of the median times (the env
layer's overhead; the target is ≤ 1.05, docs/performance.md); "both" averages the two cases' median
times. The env's landing is checked to equal the direct one.
"""

from __future__ import annotations

import statistics
import time
from dataclasses import dataclass

from fllwr_gym.command_line import cli_main, field, parse, plain
from fllwr_gym.envs.landing import FLLWRLandingEnv
from fllwr_gym.errors import UsageError
from fllwr_gym.fllwr.params import BASELINE_PARAMS, PAPER_CASES
from fllwr_gym.fllwr.simulation.simulate import simulate_landing


def _row(name: str, env_time: float, direct_time: float) -> str:
    return f"{name:<10} {1.0 / env_time:>17.2f} {1.0 / direct_time:>20.2f} {env_time / direct_time:>7.4f}"


@dataclass(frozen=True)
class Args:
    repeats: int = field(5, "timed landings per case and path")


@cli_main
def main(argv: list[str] | None = None) -> int:
    args = parse(Args, argv, plain(__doc__.splitlines()[0]))
    if args.repeats < 1:
        raise UsageError(f"--repeats must be >= 1, got {args.repeats}")

    env = FLLWRLandingEnv()
    action = env.params_to_action(BASELINE_PARAMS)
    totals = {"env": [], "direct": []}
    print(f"{'case':<10} {'env [landings/s]':>17} {'direct [landings/s]':>20} {'ratio':>7}")
    for name, case in PAPER_CASES.items():
        env.reset(options={"conditions": name})
        _, _, _, _, info = env.step(action)  # warm-up (numba compiles, model cache)
        direct = simulate_landing(case, BASELINE_PARAMS)
        if {k: info[k] for k in direct.metrics} != direct.metrics:
            raise SystemExit(f"{name}: the env's landing differs from simulate_landing's")
        times = {"env": [], "direct": []}
        for repeat in range(args.repeats):
            for path in (
                ("env", "direct") if repeat % 2 == 0 else ("direct", "env")
            ):  # alternate who goes first
                start = time.perf_counter()
                if path == "env":
                    env.reset(options={"conditions": name})
                    env.step(action)
                else:
                    simulate_landing(case, BASELINE_PARAMS)
                times[path].append(time.perf_counter() - start)
        env_median, direct_median = statistics.median(times["env"]), statistics.median(times["direct"])
        totals["env"].append(env_median)
        totals["direct"].append(direct_median)
        print(_row(name, env_median, direct_median))
    env_time, direct_time = sum(totals["env"]) / len(PAPER_CASES), sum(totals["direct"]) / len(PAPER_CASES)
    print(_row("both", env_time, direct_time), f"  (mean of the cases' medians of {args.repeats} landings)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
