"""The outcome-decided stop (``SimulationOptions.stop_when_decided``) against the full
landing on a grid: feasible-set agreement, constraint differences, ticks and wall time saved.

    python -m evaluate.decided_stopping                   # the small default grid (60 landings + 4)
    python -m evaluate.decided_stopping --vz -3 -2.5 -2.1 -1.5 -1 --vx 0 0.3 0.6 --slope 0 0.1 0.2 \
        --rocks 0 3 --random 4 --n-workers 2              # docs/performance.md's grid (630 landings + 4)
    python -m evaluate.decided_stopping --failed          # stop_when_failed as well

Every landing of the grid (descent velocity v_z × horizontal velocity v_x × ground slope × rock density
× parameter set: the baseline, the low and high corners of K0 with B0, and ``--random`` seeded sets of
the env's action space) and the paper's two cases in both start modes are landed with the sweeps'
options (``SimulationOptions()``, or ``--duration``) and with ``stop_when_decided=True`` on top
(``--failed``: and ``stop_when_failed=True``), ``--repeats`` times each. Printed: how many landings
have the same feasibility (all constraints ≤ 0: what a sweep's feasible set holds) and the same sign
of each constraint, the stop reasons, the largest constraint difference (over the landings stopped as
``decided``, against :data:`TOLERANCES`, and over all, with whether every stopped value is at most the
full one), the objectives' largest difference (torque and height margins, the reward), and the ticks
and wall time saved (per landing mean and median, and in all); the paper cases also one by one.
``--out``: the records and the summary as JSON. Exits 1 if a feasibility differs or a decided
landing's constraint leaves its tolerance.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import json
import math
import sys
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fllwr_gym.command_line import SEED, cli_main, field, parse, user_errors
from fllwr_gym.fllwr.objectives import (
    CONSTRAINT_NAMES,
    TIP_OVER_ANGLE,
    landing_constraints,
    landing_reward,
    total_reward,
)
from fllwr_gym.fllwr.params import (
    BASELINE_PARAMS,
    NOZZLE_CLEARANCE,
    PAPER_CASES,
    ComplianceParams,
    DescentConditions,
)
from fllwr_gym.fllwr.params.faults import PERFECT, Faults
from fllwr_gym.fllwr.simulation.simulate import SimulationOptions, landing_model, simulate_landing
from fllwr_gym.fllwr.simulation.stopping import DECIDED_STOP
from fllwr_gym.fllwr.spaces import DEFAULT_TUNED, compliance_space
from fllwr_gym.parallel import parallel_map
from fllwr_gym.run_info import run_info

OBJECTIVES = ("torque_margin", "height_margin", "reward")
"""What a sweep maximises: the two margins (``--objective margins``) or the env reward."""

TOLERANCES = {
    "torque": 1e-3,
    "clearance": 2.0 * DECIDED_STOP.clearance_tolerance / NOZZLE_CLEARANCE,
    "bounce": 1e-3,
    "tip_over": 2.0 * math.degrees(DECIDED_STOP.tilt_margin) / TIP_OVER_ANGLE,
    "joint_overspeed": 1e-3,
    "settling": 0.0,
    "failure": 0.0,
}
"""Largest admissible constraint difference of a landing stopped as ``decided`` against the full landing
[-]: 0.2 N·m of peak command (of 200 N·m), twice ``DecidedStop.clearance_tolerance`` of lowest height
(1 mm of 0.2575 m: the tolerance and the height estimate's error), 5 µm of bounce (of 5 mm), twice
``DecidedStop.tilt_margin`` of tilt (1° of 45°), 5 mrad/s of peak joint speed (of 5.236 rad/s), and the
settling and failure constraints exactly (a decided landing has settled)."""


def corner_sets() -> dict[str, ComplianceParams]:
    """The baseline and the low and high corners of K0 with B0 (the ends of their admissible ranges, as
    the action space has them), the rest at the baseline."""
    space = compliance_space(("k0", "b0"), BASELINE_PARAMS)
    return {
        "baseline": BASELINE_PARAMS,
        "k0-low": space.from_values({"k0": space.bounds("k0")[0], "b0": space.bounds("b0")[0]}),
        "k0-high": space.from_values({"k0": space.bounds("k0")[1], "b0": space.bounds("b0")[1]}),
    }


def random_sets(n: int, seed: int) -> dict[str, ComplianceParams]:
    """``n`` seeded sets uniform over the action space of the tuned fields (``DEFAULT_TUNED``)."""
    space = compliance_space(DEFAULT_TUNED, BASELINE_PARAMS)
    rng = np.random.default_rng(seed)
    return {f"random{i}": space.to_params(rng.uniform(-1.0, 1.0, len(DEFAULT_TUNED))) for i in range(n)}


FAULT_SETS = {
    "sensors": Faults(latency=0.002, velocity_error=0.1, imu_noise=0.002),
    "dead thigh": PERFECT.with_idu(1, "thigh", scale=0.0),
    "weak rocker": PERFECT.with_idu(2, "rocker", scale=0.8),
}
"""The faults ``--faults`` lands every grid point under as well (assumed: a sensor set inside the robust
comparison's uncertainty, 2 ms latency, 0.1 m/s of navigation error, 0.11° of IMU noise; leg 1's thigh IDU
dead; leg 2's rocker IDU at 80 % of its rating)."""
ROCK_SIZE = 0.15
"""Mean rock diameter of the grid's rocky ground [m] (the env's uneven ranges span 0.05-0.2 m)."""


@dataclass(frozen=True)
class Job:
    name: str
    conditions: DescentConditions
    params: ComplianceParams
    options: SimulationOptions  # the full landing's
    stopped: SimulationOptions  # the same with the stop(s) on


def grid_jobs(
    vz: tuple[float, ...],
    vx: tuple[float, ...],
    slope: tuple[float, ...],
    sets: dict[str, ComplianceParams],
    options: SimulationOptions,
    paper: bool = True,
    when_failed: bool = False,
    rocks: tuple[float, ...] = (0.0,),
    faults: dict[str, Faults] | None = None,
) -> list[Job]:
    """The paper's cases in both start modes (``paper``), then every (v_z, v_x, slope, rock density, set)
    of the grid on the paper's other conditions (the slope falls along +x, the direction of travel; the
    rocks :data:`ROCK_SIZE` across, their field drawn from the landing's index)."""

    def job(
        name: str, conditions: DescentConditions, params: ComplianceParams, full: SimulationOptions
    ) -> Job:
        stopped = dataclasses.replace(full, stop_when_decided=True, stop_when_failed=when_failed)
        return Job(name, conditions, params, full, stopped)

    jobs = []
    if paper:
        for (case, conditions), start in itertools.product(PAPER_CASES.items(), ("touchdown", "release")):
            full = dataclasses.replace(options, start=start)
            jobs.append(job(f"paper {case}/{start}", conditions, BASELINE_PARAMS, full))
    fault_sets = {"": PERFECT, **(faults or {})}
    grid = itertools.product(fault_sets.items(), vz, vx, slope, rocks, sets.items())
    for i, ((fault_name, fault), v, u, s, density, (set_name, params)) in enumerate(grid):
        conditions = dataclasses.replace(
            DescentConditions(),
            vertical_velocity=v,
            horizontal_velocity=u,
            slope=s,
            slope_direction=0.0,
            rock_density=density,
            rock_size=ROCK_SIZE,
            terrain_seed=i % (len(vz) * len(vx) * len(slope) * len(rocks) * len(sets)),
            faults=fault,
        )
        name = f"vz={v:g} vx={u:g} slope={s:g}" + (f" rocks={density:g}" if density else "")
        name += f" {fault_name}" if fault_name else ""
        jobs.append(job(f"{name} {set_name}", conditions, params, options))
    return jobs


def _measures(metrics: dict[str, Any]) -> dict[str, Any]:
    constraints = landing_constraints(metrics)
    return {
        "constraints": constraints,
        "objectives": {
            "torque_margin": float(metrics["torque_margin"]),
            "height_margin": float(metrics["height_margin"]),
            "reward": total_reward(landing_reward(metrics)),
        },
        "feasible": all(v <= 0.0 for v in constraints.values()),
        "stop_reason": metrics["stop_reason"],
        "failure_reason": metrics["failure_reason"],
    }


_warm: list[bool] = []


def land_pair(job: Job, repeats: int = 1) -> dict[str, Any]:
    """One job landed with its options and with the stop(s) on, ``repeats`` times in alternating order;
    the fastest run of each counts (a process's first call lands once untimed: numba's kernels load; the
    condition's prepared model is made before either is timed)."""
    if not _warm:
        simulate_landing(job.conditions, job.params, options=job.stopped)
        _warm.append(True)
    landing_model(job.conditions, options=job.options)  # the prepared model, shared by both variants
    out: dict[str, Any] = {"name": job.name}
    walls: dict[str, list[float]] = {"full": [], "decided": []}
    results = {}
    for repeat in range(repeats):
        for which in ("full", "decided") if repeat % 2 == 0 else ("decided", "full"):
            start = time.perf_counter()
            result = simulate_landing(
                job.conditions, job.params, options=job.options if which == "full" else job.stopped
            )
            walls[which].append(time.perf_counter() - start)
            results[which] = result
    for which, result in results.items():
        record = _measures(result.metrics)
        record["ticks"] = int(result.t.size)
        record["wall"] = min(walls[which])
        out[which] = record
    return out


def compare(records: list[dict[str, Any]]) -> dict[str, Any]:
    """The agreement of the decided landings with the full ones over ``records`` (of :func:`land_pair`)."""
    n = len(records)
    feasible_same = sum(r["full"]["feasible"] == r["decided"]["feasible"] for r in records)
    sign_same = {
        name: sum(
            (r["full"]["constraints"][name] <= 0) == (r["decided"]["constraints"][name] <= 0) for r in records
        )
        for name in CONSTRAINT_NAMES
    }
    decided = [r for r in records if r["decided"]["stop_reason"] == "decided"]

    def largest(group: list[dict[str, Any]], kind: str) -> dict[str, float]:
        names = CONSTRAINT_NAMES if kind == "constraints" else OBJECTIVES
        return {
            name: max((abs(r["decided"][kind][name] - r["full"][kind][name]) for r in group), default=0.0)
            for name in names
        }

    below = all(
        r["decided"]["constraints"][name] <= r["full"]["constraints"][name] + 1e-12
        for r in records
        for name in CONSTRAINT_NAMES
    )
    ticks_full = np.array([r["full"]["ticks"] for r in records], float)
    ticks_decided = np.array([r["decided"]["ticks"] for r in records], float)
    saved = 1.0 - ticks_decided / ticks_full
    wall_full = sum(r["full"]["wall"] for r in records)
    wall_decided = sum(r["decided"]["wall"] for r in records)
    return {
        "landings": n,
        "feasible_same": feasible_same,
        "feasible_full": sum(r["full"]["feasible"] for r in records),
        "feasible_decided": sum(r["decided"]["feasible"] for r in records),
        "sign_same": sign_same,
        "stopped_decided": len(decided),
        "max_diff_decided": largest(decided, "constraints"),
        "max_diff_all": largest(records, "constraints"),
        "max_objective_diff_decided": largest(decided, "objectives"),
        "max_objective_diff_feasible": largest([r for r in records if r["full"]["feasible"]], "objectives"),
        "within_tolerances": all(
            largest(decided, "constraints")[name] <= tol for name, tol in TOLERANCES.items()
        ),
        "never_above_full": below,
        "stop_reasons": dict(Counter(r["decided"]["stop_reason"] for r in records)),
        "ticks_full": int(ticks_full.sum()),
        "ticks_decided": int(ticks_decided.sum()),
        "ticks_saved_mean": float(saved.mean()) if n else 0.0,
        "ticks_saved_median": float(np.median(saved)) if n else 0.0,
        "ticks_saved_total": float(1.0 - ticks_decided.sum() / ticks_full.sum()) if n else 0.0,
        "wall_full": wall_full,
        "wall_decided": wall_decided,
        "wall_saved": 1.0 - wall_decided / wall_full if wall_full else 0.0,
    }


def report(summary: dict[str, Any], title: str) -> list[str]:
    s = summary
    n = s["landings"]
    signs = ", ".join(f"{name} {count}/{n}" for name, count in s["sign_same"].items())
    diff = ", ".join(f"{k} {v:.2e}" for k, v in s["max_diff_decided"].items())
    diff_all = ", ".join(f"{k} {v:.2e}" for k, v in s["max_diff_all"].items())
    objectives = ", ".join(f"{k} {v:.2e}" for k, v in s["max_objective_diff_decided"].items())
    objectives_feasible = ", ".join(f"{k} {v:.2e}" for k, v in s["max_objective_diff_feasible"].items())
    reasons = ", ".join(f"{k} {v}" for k, v in sorted(s["stop_reasons"].items()))
    return [
        f"{title}: {n} landings",
        f"  feasible: {s['feasible_full']} full, {s['feasible_decided']} decided; same feasibility "
        f"{s['feasible_same']}/{n}",
        f"  same sign of each constraint: {signs}",
        f"  stop reasons with the flag: {reasons}",
        f"  largest constraint difference, stopped as decided ({s['stopped_decided']}): {diff}"
        f" ({'within' if s['within_tolerances'] else 'OUTSIDE'} the tolerances)",
        f"  largest constraint difference, all: {diff_all}; never above the full landing's: "
        f"{s['never_above_full']}",
        f"  largest objective difference, stopped as decided: {objectives}; feasible: {objectives_feasible}",
        f"  ticks: {s['ticks_full']:,} full, {s['ticks_decided']:,} decided; saved per landing: mean "
        f"{100 * s['ticks_saved_mean']:.1f} %, median {100 * s['ticks_saved_median']:.1f} %; in all "
        f"{100 * s['ticks_saved_total']:.1f} %",
        f"  wall time: {s['wall_full']:.2f} s full, {s['wall_decided']:.2f} s decided, saved "
        f"{100 * s['wall_saved']:.1f} %",
    ]


@dataclass(frozen=True)
class Args:
    vz: tuple[float, ...] = field((-3.0, -2.1, -1.0), "vertical velocities at touchdown [m/s]")
    vx: tuple[float, ...] = field((0.0, 0.4), "horizontal velocities at touchdown [m/s]")
    slope: tuple[float, ...] = field((0.0, 0.15), "ground slopes, falling along +x [rad]")
    rocks: tuple[float, ...] = field((0.0,), f"rock densities [1/m²] ({ROCK_SIZE:g} m rocks)")
    random: int = field(2, "random parameter sets of the action space, besides the baseline and K0 corners")
    seed: int = field(0, "seed of the random sets", **SEED)
    duration: float | None = field(
        None, "simulated seconds after touchdown at most (default: the sweeps' 3)", positive=True
    )
    failed: bool = field(False, "also stop_when_failed: stop at once when a landing has failed for good")
    faults: bool = field(False, "also land every grid point under each of FAULT_SETS")
    repeats: int = field(1, "runs of each landing and variant, alternating; the fastest is timed", low=1)
    n_workers: int = field(1, "processes (each landing's pair is timed inside one)", low=1)
    out: Path | None = field(None, "write the records and the summary here (JSON)", path="output-file")  # noqa: RUF009


@cli_main
def main(argv: list[str] | None = None) -> None:
    args = parse(Args, argv, __doc__)
    with user_errors(ValueError, TypeError):  # the options and the grid's conditions, before any landing
        options = SimulationOptions()
        if args.duration is not None:
            options = dataclasses.replace(options, duration_after_touchdown=args.duration)
        sets = {**corner_sets(), **random_sets(args.random, args.seed)}
        jobs = grid_jobs(
            args.vz, args.vx, args.slope, sets, options, when_failed=args.failed, rocks=args.rocks,
            faults=FAULT_SETS if args.faults else None,
        )  # fmt: skip
    started = time.perf_counter()
    land = functools.partial(land_pair, repeats=args.repeats)
    records = parallel_map(land, jobs, args.n_workers, what="landing")
    paper = [r for r in records if r["name"].startswith("paper ")]
    grid = [r for r in records if not r["name"].startswith("paper ")]
    for r in paper:
        f, d = r["full"], r["decided"]
        saved = 100 * (1 - d["ticks"] / f["ticks"])
        print(
            f"{r['name']}: {f['ticks']:,} -> {d['ticks']:,} ticks ({saved:.1f} % saved), "
            f"{1e3 * f['wall']:.0f} -> {1e3 * d['wall']:.0f} ms, stop {d['stop_reason']}, "
            f"feasible {f['feasible']} / {d['feasible']}, largest constraint difference "
            f"{max(abs(d['constraints'][k] - f['constraints'][k]) for k in CONSTRAINT_NAMES):.1e}"
        )
    summaries = {"grid": compare(grid), "all": compare(records)}
    shape = f"{len(args.vz)} v_z x {len(args.vx)} v_x x {len(args.slope)} slopes x {len(args.rocks)} grounds"
    shape += f" x {1 + len(FAULT_SETS)} fault sets" if args.faults else ""
    lines = report(summaries["grid"], f"grid {shape} x {len(sets)} sets")
    lines += report(summaries["all"], "grid and paper cases")
    print("\n".join(lines))
    print(f"({time.perf_counter() - started:.0f} s)")
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(
            json.dumps({"summary": summaries, "records": records, "run": run_info()}, indent=1, default=str)
        )
    ok = all(s["feasible_same"] == s["landings"] and s["within_tolerances"] for s in summaries.values())
    if not ok:
        sys.exit(1)


if __name__ == "__main__":
    main()
