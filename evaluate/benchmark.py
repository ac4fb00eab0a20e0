"""Cost of one landing against bare physics, measured in one run (the machine is shared and noisy).

Prints, for the paper's vertical landing simulated for a fixed time (no early stop): the wall time of
``simulate_landing`` divided by the wall time of bare ``mj_step`` on the same model, from the same
state, for the same number of steps (median, and minimum, of ``--repeats`` interleaved runs), and the
non-physics cost per control tick (sensors, controller, IDU envelope, recording, checks). The bare
loops replay the landing's delivered IDU torques, so they step through the same contacts as the
landing (a limp robot would not), a row of ``ctrl`` copied per step: once as a Python loop of
``mujoco.mj_step`` (what any Python loop driving MuJoCo pays), once compiled (numba calling MuJoCo's C
``mj_step``, as the landing's compiled loop does: the physics alone, the honest reference for it). The
landing is timed both ways too: its compiled loop (what ``simulate_landing`` runs) and the Python loop
(one ``mj_step`` and one compiled tick per tick from Python, the same landing bit for bit). The bare
loops run with MuJoCo's profiler timer off, as a landing does (the same physics work); one more
compiled bare loop with the timer on (the Python bindings' default) shows what that saves a step. And
one Python bare loop with the bindings' defaults: the timer on, and MuJoCo computing the IMU's
accelerometer in every step, as the MJCF defines it (the landing's loop computes it for the IMU's samples
only, :func:`fllwr_gym.fllwr.simulation.accelerometer.make_accelerometer_lazy`): what a plain Python loop
driving this MJCF pays.

    python -m evaluate.benchmark --repeats 5
"""

from __future__ import annotations

import contextlib
import statistics
import time
from dataclasses import dataclass

import mujoco
import numpy as np

from fllwr_gym import mujoco_runtime
from fllwr_gym.command_line import cli_main, field, parse, user_errors
from fllwr_gym.fllwr.controller.force_distribution import SOLVERS, distribute, distribution_matrix, vtlsa_into
from fllwr_gym.fllwr.model import ModelIndex
from fllwr_gym.fllwr.params import PAPER_CASES, TABLE1_TIPTOES, RobotParams
from fllwr_gym.fllwr.simulation import accelerometer, loop, mujoco_c
from fllwr_gym.fllwr.simulation.simulate import (
    SimulationOptions,
    initial_state,
    landing_model,
    prepare_landing,
)
from fllwr_gym.kernels import jit

TARGET_RATIO = 1.1
"""The target for the ratio full landing / bare mj_step (docs/performance.md)."""
PAPER_TABLE2 = {
    "SVD": 3.81e-5,
    "Ginv": 1.66e-5,
    "TPM": 1.26e-5,
    "Geninv": 5.10e-5,
    "Qrg": 3.57e-5,
    "IMqrg": 2.22e-5,
    "VTLSA": 3.34e-5,
}
"""000 Table 2: time to solve Eq. 29 [s] (MATLAB, the paper's machine)."""


def time_solvers(calls: int = 20000) -> None:
    """Eq. 29 solve time per call for each solver here, beside the paper's Table 2."""
    xy = TABLE1_TIPTOES[:, :2]
    demand = np.array([1500.0, 12.0, -8.0])
    rows = []
    for name in sorted(SOLVERS):
        distribute(xy, demand, name)  # compiled (or loaded from the cache) before it is timed
        start = time.perf_counter()
        for _ in range(calls):
            distribute(xy, demand, name)
        rows.append((f"{name} (from numpy)", (time.perf_counter() - start) / calls))
    matrix, forces = distribution_matrix(xy), np.empty(4)
    vtlsa_into(matrix, demand, forces)
    start = time.perf_counter()
    for _ in range(calls):
        vtlsa_into(matrix, demand, forces)
    rows.append(("vtlsa (the loop's kernel)", (time.perf_counter() - start) / calls))
    print("Eq. 29 solve time per call (this machine) vs 000 Table 2:")
    for name, seconds in rows:
        print(f"  {name:36s} {seconds * 1e6:7.2f} µs")
    print("  paper: " + ", ".join(f"{k} {v * 1e6:.1f} µs" for k, v in PAPER_TABLE2.items()))


@jit
def _bare_steps(step: int, model: int, data: int, ctrl: np.ndarray, controls: np.ndarray) -> None:
    """The compiled bare loop: copy a row of ``controls`` into ``ctrl``, call MuJoCo's C ``mj_step``."""
    for k in range(controls.shape[0]):
        for i in range(ctrl.shape[0]):
            ctrl[i] = controls[k, i]
        mujoco_c.call_mujoco(step, model, data)


def _timed_landing(conditions, options, compiled: bool) -> tuple[float, float, object]:
    """Seconds of one landing as ``simulate_landing`` runs it (:func:`prepare_landing`, advanced to its
    end, finished), of its loop (the advance) alone, and the landing."""
    with contextlib.nullcontext() if compiled else loop.python_loop():
        start = time.perf_counter()
        landing = prepare_landing(conditions, options=options)
        loop_start = time.perf_counter()
        landing.advance(landing.max_steps + 1)
        loop_seconds = time.perf_counter() - loop_start
        result = landing.finish()
    return time.perf_counter() - start, loop_seconds, result


def _replay(
    conditions, robot, options, result, compiled: bool, timed: bool = False, eager: bool = False
) -> tuple[float, float]:
    """Seconds of the bare replay of ``result``'s torques, and how far it ends from the landing. With
    MuJoCo's profiler timer off, as a landing runs
    (:class:`fllwr_gym.mujoco_runtime.profiler_timer_off`), unless ``timed`` (the bindings' default,
    for the physics' own saving); on the landing's model, unless
    ``eager`` (MuJoCo's own accelerometer in every step,
    :func:`fllwr_gym.fllwr.simulation.accelerometer.make_accelerometer_eager`)."""
    with contextlib.nullcontext() if timed else mujoco_runtime.profiler_timer_off():
        return _bare_replay(conditions, robot, options, result, compiled, eager)


def _bare_replay(conditions, robot, options, result, compiled: bool, eager: bool) -> tuple[float, float]:
    steps = result.t.size
    model = landing_model(conditions, robot, options)
    if eager:
        accelerometer.make_accelerometer_eager(model)
    data = mujoco.MjData(model)
    initial_state(model, data, robot, conditions, options)
    controls = np.zeros((steps, model.nu))
    controls[:, ModelIndex(model).actuators.ravel()] = result.joint_torque.reshape(steps, 12)
    if compiled:
        step = mujoco_c.mujoco_function("mj_step")
        start = time.perf_counter()
        _bare_steps(step, model._address, data._address, data.ctrl, controls)
    else:
        start = time.perf_counter()
        for row in controls:
            data.ctrl[:] = row
            mujoco.mj_step(model, data)
    seconds = time.perf_counter() - start
    return seconds, float(np.abs(data.qpos - result.qpos[-1]).max())


@dataclass(frozen=True)
class Args:
    repeats: int = field(5, "interleaved timing pairs", low=1)
    duration: float = field(1.0, "seconds simulated after touchdown", positive=True)


def parse_args(argv: list[str] | None = None) -> Args:
    return parse(Args, argv, __doc__)


@cli_main
def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    conditions = PAPER_CASES["vertical"]
    with user_errors(ValueError):  # a duration SimulationOptions refuses
        options = SimulationOptions(duration_after_touchdown=args.duration, early_stop=False)
    robot = RobotParams()
    for compiled in (True, False):  # compile the kernels, fill caches
        _, _, result = _timed_landing(conditions, options, compiled)
        _replay(conditions, robot, options, result, compiled)
    keys = ("full", "full_python", "loop", "loop_python", "bare", "bare_python", "bare_timed", "as_filed")
    times: dict[str, list[float]] = {key: [] for key in keys}
    errors = []
    for _ in range(args.repeats):
        seconds, loop_seconds, result = _timed_landing(conditions, options, compiled=True)
        times["full"].append(seconds)
        times["loop"].append(loop_seconds)
        seconds, loop_seconds, python_result = _timed_landing(conditions, options, compiled=False)
        times["full_python"].append(seconds)
        times["loop_python"].append(loop_seconds)
        if not np.array_equal(result.qpos, python_result.qpos, equal_nan=True):
            raise AssertionError("the compiled and the Python loop landed differently")
        for key, compiled in (("bare", True), ("bare_python", False)):
            seconds, error = _replay(conditions, robot, options, result, compiled)
            times[key].append(seconds)
            errors.append(error)
        seconds, error = _replay(conditions, robot, options, result, compiled=True, timed=True)
        times["bare_timed"].append(seconds)
        errors.append(error)
        seconds, error = _replay(conditions, robot, options, result, compiled=False, timed=True, eager=True)
        times["as_filed"].append(seconds)
        errors.append(error)
    steps = result.t.size
    median = {key: statistics.median(values) for key, values in times.items()}
    least = {key: min(values) for key, values in times.items()}
    print(f"steps per landing: {steps} ({steps / options.control_rate:.3f} s simulated)")
    print(f"bare replays end {max(errors):.1e} m/rad from the landing's final qpos (same trajectory)")
    print("medians (minima) of", args.repeats, "interleaved runs:")
    rows = (
        ("full landing, compiled loop (simulate_landing)", "full"),
        ("full landing, Python loop (mj_step + tick per tick)", "full_python"),
        ("  its loop alone (run_loop), compiled", "loop"),
        ("  its loop alone (run_loop), Python", "loop_python"),
        ("bare mj_step, compiled loop", "bare"),
        ("bare mj_step, Python loop", "bare_python"),
        ("bare mj_step, compiled loop, profiler timer on", "bare_timed"),
        ("bare mj_step, Python loop, timer + accelerometer on", "as_filed"),
    )
    for label, key in rows:
        print(
            f"  {label:52s} {median[key] * 1e3:7.1f} ms ({least[key] * 1e3:6.1f})  "
            f"{median[key] / steps * 1e6:5.1f} µs/step"
        )
    for label, full, bare in (
        ("compiled landing / compiled bare (the honest ratio)", "full", "bare"),
        ("compiled landing / Python bare", "full", "bare_python"),
        ("Python-loop landing / Python bare", "full_python", "bare_python"),
        ("compiled landing / Python bare, timer + accelerometer on", "full", "as_filed"),
    ):
        ratio, fastest = median[full] / median[bare], least[full] / least[bare]
        extra = (median[full] - median[bare]) / steps * 1e6
        print(
            f"ratio {label}: {ratio:.2f} (fastest runs {fastest:.2f}; target <= {TARGET_RATIO}); "
            f"non-physics {extra:.1f} µs/tick"
        )
    print("(the shared machine's noise only adds time, so the minima are the steadier estimate)")
    saved = (median["bare_timed"] - median["bare"]) / steps * 1e6
    print(
        f"MuJoCo's profiler timer (the bindings' mjcb_time, off in a landing and in the bare loops above): "
        f"{saved:.2f} µs/step ({median['bare_timed'] / median['bare']:.3f} of the bare loop without it)"
    )
    inside = (median["loop"] - median["bare"]) / steps * 1e6
    outside = (median["full"] - median["loop"]) * 1e3
    print(
        f"the compiled landing's non-physics cost: {inside:.1f} µs/tick inside its loop (controller tick, "
        f"records, checks), {outside:.1f} ms outside it (setup, result, metrics)"
    )
    print(f"landings per second (this length, one core): {1.0 / median['full']:.2f}")
    time_solvers()


if __name__ == "__main__":
    main()
