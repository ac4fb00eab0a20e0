"""Cost of one landing against bare physics, measured in one run (the machine is shared and noisy).

Prints, for the paper's vertical landing simulated for a fixed time (no early stop): the wall time of
``simulate_landing`` divided by the wall time of bare ``mj_step`` on the same model, from the same state,
for the same number of steps (median of ``--repeats`` interleaved pairs), and the non-physics cost per
control tick (sensors, controller, IDU envelope, recording).

    python -m evaluate.benchmark --repeats 5
"""

from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import dataclass

import mujoco

from fllwr_gym.params import PAPER_CASES, RobotParams
from fllwr_gym.simulate import SimulationOptions, _initial_state, _prepare_model, simulate_landing

TARGET_RATIO = 1.5
"""The issue's target for full episode / bare mj_step."""


@dataclass(frozen=True)
class Args:
    repeats: int = 5
    duration: float = 1.0  # s simulated after touchdown


def parse_args() -> Args:
    defaults = Args()
    formatter = argparse.RawDescriptionHelpFormatter
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=formatter)
    parser.add_argument("--repeats", type=int, default=defaults.repeats, help="interleaved timing pairs")
    parser.add_argument("--duration", type=float, default=defaults.duration, help="seconds after touchdown")
    return Args(**vars(parser.parse_args()))


def main() -> None:
    args = parse_args()
    conditions = PAPER_CASES["vertical"]
    options = SimulationOptions(duration_after_touchdown=args.duration, early_stop=False)
    simulate_landing(conditions, options=options)  # compile the kernels, fill caches
    robot = RobotParams()
    full, bare, steps = [], [], 0
    for _ in range(args.repeats):
        start = time.perf_counter()
        result = simulate_landing(conditions, options=options)
        full.append(time.perf_counter() - start)
        steps = result.t.size
        model = _prepare_model(robot, conditions, options)
        data = mujoco.MjData(model)
        _initial_state(model, data, robot, conditions, options)
        start = time.perf_counter()
        for _ in range(steps):
            mujoco.mj_step(model, data)
        bare.append(time.perf_counter() - start)
    t_full, t_bare = statistics.median(full), statistics.median(bare)
    print(f"steps per landing: {steps} ({steps * model.opt.timestep:.3f} s simulated)")
    print(f"full landing: {t_full * 1e3:.1f} ms  bare mj_step: {t_bare * 1e3:.1f} ms")
    print(f"bare mj_step: {t_bare / steps * 1e6:.1f} µs/step")
    print(f"ratio full / bare: {t_full / t_bare:.2f}  (target <= {TARGET_RATIO})")
    print(f"non-physics cost per tick: {(t_full - t_bare) / steps * 1e6:.1f} µs")
    print(f"landings per second (this length, one core): {1.0 / t_full:.2f}")


if __name__ == "__main__":
    main()
