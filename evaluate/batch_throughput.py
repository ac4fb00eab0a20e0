"""Landings per second per core: ``simulate_landing``, the env and ``simulate_landings`` on 1 and 2 workers.

    python -m evaluate.batch_throughput                 # 40 landings per case and path, best of 2 rounds
    python -m evaluate.batch_throughput --landings 80 --rounds 3 --workers 2

For each paper case (000 Sec. 5, default simulation options, the baseline parameters) it lands the case
``--landings`` times along each path, in one run:

* ``simulate_landing``: a loop of direct calls in this process;
* ``env``: ``gym.make("FLLWRLanding-v0")``, ``reset(options={"conditions": case})`` + ``step(baseline
  action)`` per landing;
* ``simulate_landings ×1``: one call with ``n_workers=1`` (in this process, no pool);
* ``simulate_landings ×N``: one call with ``n_workers=--workers`` (the pool started and warmed before).

Each round runs the four paths in a rotated order (machine load hits them alike); a path's figure is its
best round (least wall time). It prints landings/s and landings/s per core (the N-worker batch divides
by N), the ratios env / direct, ×1 / direct and ×N / ×1 (the speed-up of N workers), and, first, the
pool's start: the wall time of starting N fresh workers and landing one vertical case on each, and
each worker's first landing against its second (the numba kernels loaded from their on-disk cache,
the model prepared). Every path's landings are checked to equal the direct one's metrics.
"""

from __future__ import annotations

import math
import os
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass

import gymnasium as gym

import fllwr_gym  # noqa: F401 (registers FLLWRLanding-v0)
from fllwr_gym.command_line import cli_main, field, parse, plain
from fllwr_gym.errors import UsageError
from fllwr_gym.fllwr.params import BASELINE_PARAMS, PAPER_CASES
from fllwr_gym.fllwr.simulation.batch import simulate_landings
from fllwr_gym.fllwr.simulation.simulate import simulate_landing
from fllwr_gym.parallel import parallel_map, shutdown_pool

PATHS = ("simulate_landing", "env", "batch1", "batchN", "processes")
START_DELAY = 4.0
"""Seconds from launching the control's processes to their common start (each imports and lands once
before it)."""


def _solo(name: str, n: int, start_at: float) -> None:
    """A control process: one landing of case ``name`` (numba, the model), then, from ``start_at`` (a
    ``time.time()``), ``n`` more; prints the ``time.time()`` it ended."""
    simulate_landing(PAPER_CASES[name], BASELINE_PARAMS)
    time.sleep(max(0.0, start_at - time.time()))
    for _ in range(n):
        simulate_landing(PAPER_CASES[name], BASELINE_PARAMS)
    print(time.time())


def _processes(name: str, n: int, workers: int) -> float:
    """The control: ``workers`` independent processes (no pool, nothing sent back) landing ``n`` in all,
    started together; their wall time [s]."""
    start_at = time.time() + START_DELAY
    shares = [n // workers + (i < n % workers) for i in range(workers)]
    module = __spec__.name if __spec__ is not None else "evaluate.batch_throughput"  # fllwr_gym.evaluate...
    command = [sys.executable, "-m", module, "--solo", name]
    children = [
        subprocess.Popen([*command, str(k), repr(start_at)], stdout=subprocess.PIPE, text=True)
        for k in shares
    ]
    ends = [float(child.communicate()[0].split()[-1]) for child in children]
    if any(child.returncode for child in children) or time.time() < start_at:
        raise SystemExit("a control process failed")
    return max(ends) - start_at


def _first_landings(case: str) -> tuple[int, float, float]:
    """In a fresh worker: (pid, its first landing's wall time, its second's) [s]."""
    times = []
    for _ in range(2):
        start = time.perf_counter()
        simulate_landing(PAPER_CASES[case], BASELINE_PARAMS)
        times.append(time.perf_counter() - start)
    return os.getpid(), times[0], times[1]


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(
        (isinstance(a[k], float) and math.isnan(a[k]) and math.isnan(b[k])) or a[k] == b[k] for k in a
    )


def _time(path: str, name: str, n: int, env: gym.Env, action, workers: int) -> tuple[float, list[dict]]:
    case = PAPER_CASES[name]
    start = time.perf_counter()
    if path == "simulate_landing":
        metrics = [simulate_landing(case, BASELINE_PARAMS).metrics for _ in range(n)]
    elif path == "env":
        metrics = []
        for _ in range(n):
            env.reset(options={"conditions": name})
            metrics.append(env.step(action)[4])
    elif path == "processes":
        return _processes(name, n, workers), []
    else:
        metrics = simulate_landings(
            [case] * n, BASELINE_PARAMS, n_workers=1 if path == "batch1" else workers, metrics_only=True
        )
    return time.perf_counter() - start, metrics


@dataclass(frozen=True)
class Args:
    landings: int = field(40, "landings per case, path and round")
    rounds: int = field(2, "rounds (each path's best is reported)")
    workers: int = field(2, "workers of the parallel batch")


@cli_main
def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["--solo"]:  # a control process of _processes: --solo CASE N START (not in --help)
        name, n, start_at = argv[1:4]
        _solo(name, int(n), float(start_at))
        return 0
    args = parse(Args, argv, plain(__doc__.splitlines()[0]))
    for flag in ("landings", "rounds", "workers"):
        if getattr(args, flag) < 1:
            raise UsageError(f"--{flag} must be >= 1, got {getattr(args, flag)}")
    workers = args.workers

    shutdown_pool()
    start = time.perf_counter()
    firsts = parallel_map(_first_landings, ["vertical"] * workers, workers, chunksize=1)
    pool_start = time.perf_counter() - start
    env = gym.make("FLLWRLanding-v0")
    action = env.unwrapped.params_to_action(BASELINE_PARAMS)
    env.reset(options={"conditions": "vertical"})
    env.step(action)  # this process: numba loads the kernels, the models are prepared
    reference = {name: simulate_landing(case, BASELINE_PARAMS).metrics for name, case in PAPER_CASES.items()}

    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    print(
        f"{os.cpu_count()} cores (load average {load} at the start); {workers} workers; "
        f"{args.landings} landings per case, path and round"
    )
    loads = [first - second for _, first, second in firsts]
    print(
        f"pool start: {pool_start:.2f} s for {workers} fresh workers each landing the vertical case twice; "
        f"a worker's first landing {statistics.mean(f for _, f, _ in firsts):.2f} s against "
        f"{statistics.mean(s for _, _, s in firsts):.3f} s for its second: {statistics.mean(loads):.2f} s "
        "of numba loading the cached kernels and preparing the model, once per worker"
    )
    best: dict[tuple[str, str], float] = {}
    for round_ in range(args.rounds):
        for name in PAPER_CASES:
            order = PATHS[round_ % len(PATHS) :] + PATHS[: round_ % len(PATHS)]
            for path in order:
                wall, metrics = _time(path, name, args.landings, env, action, workers)
                if not all(_same({k: m[k] for k in reference[name]}, reference[name]) for m in metrics):
                    raise SystemExit(f"{name}: a landing through {path} differs from simulate_landing's")
                key = (name, path)
                best[key] = min(best.get(key, math.inf), wall)
    env.close()
    print(f"load average at the end: {', '.join(f'{x:.2f}' for x in os.getloadavg())}")

    w = workers
    print(
        f"| case | simulate_landing | env | simulate_landings ×1 | simulate_landings ×{w} (per core) "
        f"| env / direct | ×1 / direct | ×{w} / ×1 | control: {w} processes / direct |"
    )
    print("| " + " | ".join(["---"] * 9) + " |")
    totals = dict.fromkeys(PATHS, 0.0)
    for name in [*PAPER_CASES, "both"]:
        if name == "both":
            wall = totals
        else:
            wall = {path: best[(name, path)] for path in PATHS}
            for path in PATHS:
                totals[path] += wall[path]
        n = args.landings * (len(PAPER_CASES) if name == "both" else 1)
        rate = {path: n / wall[path] for path in PATHS}
        direct = wall["simulate_landing"]
        control = rate["processes"] / rate["simulate_landing"]
        print(
            f"| {name} | {rate['simulate_landing']:.2f} | {rate['env']:.2f} | {rate['batch1']:.2f} "
            f"| {rate['batchN']:.2f} ({rate['batchN'] / w:.2f}) "
            f"| {wall['env'] / direct:.3f} | {wall['batch1'] / direct:.3f} "
            f"| **{rate['batchN'] / rate['batch1']:.2f}** | {control:.2f} |"
        )
    print(
        "landings/s (per core: the same on one core); ratios of wall times (env, ×1 against direct: ~1 is no "
        f"overhead), ×{w} / ×1 of landings/s (the speed-up), and the control: {w} independent processes "
        f"landing as many, no pool, against one (what this machine gives {w} processes now); best of "
        f"{args.rounds} rounds"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
