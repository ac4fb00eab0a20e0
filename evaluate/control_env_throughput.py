"""Env steps per second of ``FLLWRLandingControl-v0`` (the pausing loop) against landings per second of
``FLLWRLanding-v0``.

    python -m evaluate.control_env_throughput --repeats 5

For each paper case (000 Sec. 5, default simulation options, the baseline schedule) it times, in one run
and interleaved so that machine load hits both alike, a whole episode of ``FLLWRLandingControl-v0`` at
zero action (``reset`` + every ``step``, one per ``agent_period``) and ``reset`` + ``step`` of
``FLLWRLanding-v0`` at the baseline's action, as CPU time of this process (one core). It prints env
steps/s and episodes/s of the first, landings/s of the second and the ratio of their median times (the
cost of pausing the landing every agent step); both land the same landing (checked).
"""

from __future__ import annotations

import statistics
import time
from dataclasses import dataclass

import numpy as np

from fllwr_gym.command_line import cli_main, field, parse, plain, user_errors
from fllwr_gym.envs.landing import FLLWRLandingEnv
from fllwr_gym.envs.landing_control import AGENT_PERIOD, AGENT_PERIOD_RANGE, FLLWRLandingControlEnv
from fllwr_gym.fllwr.params import BASELINE_PARAMS, PAPER_CASES


@dataclass(frozen=True)
class Args:
    repeats: int = field(5, "timed episodes per case and env", low=1)
    agent_period: float = field(
        AGENT_PERIOD,
        "FLLWRLandingControl-v0's agent step [s], a whole number of control ticks",
        low=AGENT_PERIOD_RANGE[0],
        high=AGENT_PERIOD_RANGE[1],
    )


def _episode(env: FLLWRLandingControlEnv, case: str) -> tuple[int, dict]:
    env.reset(options={"conditions": case})
    zero = np.zeros(env.action_space.shape, np.float32)
    steps = 0
    while True:
        _, _, terminated, truncated, info = env.step(zero)
        steps += 1
        if terminated or truncated:
            return steps, info


@cli_main
def main(argv: list[str] | None = None) -> int:
    args = parse(Args, argv, plain(__doc__.splitlines()[0]))
    with user_errors(ValueError):  # an agent step of no whole number of control ticks
        control = FLLWRLandingControlEnv(agent_period=args.agent_period)
    one_step = FLLWRLandingEnv()
    action = one_step.params_to_action(BASELINE_PARAMS)
    print(f"agent step {1000 * control.agent_period:g} ms ({control.ticks_per_step} control ticks), CPU time")
    print(f"{'case':<10} {'steps':>6} {'env steps/s':>12} {'episodes/s':>11} {'landings/s':>11} {'ratio':>7}")
    for case in PAPER_CASES:
        steps, info = _episode(control, case)  # warm-up (numba compiles, model cache)
        one_step.reset(options={"conditions": case})
        *_, one_info = one_step.step(action)
        if (
            info["reward_failure"] != one_info["reward_failure"]
            or info["peak_torque"] != one_info["peak_torque"]
        ):
            raise SystemExit(f"{case}: the paused landing differs from FLLWRLanding-v0's")
        times: dict[str, list[float]] = {"control": [], "one_step": []}
        for repeat in range(args.repeats):
            for path in ("control", "one_step") if repeat % 2 == 0 else ("one_step", "control"):
                start = time.process_time()
                if path == "control":
                    _episode(control, case)
                else:
                    one_step.reset(options={"conditions": case})
                    one_step.step(action)
                times[path].append(time.process_time() - start)
        episode, landing = statistics.median(times["control"]), statistics.median(times["one_step"])
        print(
            f"{case:<10} {steps:>6} {steps / episode:>12.0f} {1.0 / episode:>11.2f} {1.0 / landing:>11.2f} "
            f"{episode / landing:>7.3f}"
        )
    print(f"(medians of {args.repeats} episodes / landings per case)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
