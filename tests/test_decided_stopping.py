"""The outcome-decided stops (``SimulationOptions.stop_when_decided`` / ``stop_when_failed``): they
never change a sweep's feasible set, the decided stop keeps every constraint value, and with both off
a landing is unchanged. The larger grid:
``python -m evaluate.decided_stopping``."""

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from evaluate.decided_stopping import (
    TOLERANCES,
    Args,
    compare,
    corner_sets,
    grid_jobs,
    land_pair,
    random_sets,
)
from fllwr_gym import simulate_landing
from fllwr_gym.fllwr.model.terrain import Terrain, terrain_height, terrain_height_bound
from fllwr_gym.fllwr.objectives import _NEEDED, CONSTRAINT_NAMES, landing_constraints
from fllwr_gym.fllwr.params import BASELINE_PARAMS, PAPER_CASES, DescentConditions
from fllwr_gym.fllwr.simulation.loop import LOOP_CONFIG_DTYPE
from fllwr_gym.fllwr.simulation.result import SERIES_NAMES
from fllwr_gym.fllwr.simulation.simulate import SimulationOptions, _schedule_end
from fllwr_gym.fllwr.simulation.stopping import (
    DECIDED_METRICS,
    DECIDED_STOP,
    STOP_REASONS,
    DecidedStop,
    fill_decided_config,
)
from fllwr_gym.fllwr.system import FllwrSystem

REPO = Path(__file__).resolve().parents[1]
GRID = {"vz": (-2.5, -1.2), "vx": (0.0, 0.5), "slope": (0.0, 0.15)}
"""Descent velocity × horizontal velocity × slope; × the baseline and the K0/B0 corners: 24 landings."""


@pytest.fixture(scope="module")
def decided_grid() -> list[dict]:
    # Against the whole window: with the calm stop on (the default) the full landings of this grid already
    # end about as early (20 of 24 by the calm stop, 0.2 % of the ticks left for the decided stop).
    options = SimulationOptions(early_stop=False)
    jobs = grid_jobs(GRID["vz"], GRID["vx"], GRID["slope"], corner_sets(), options, paper=False)
    return [land_pair(job) for job in jobs]


def test_the_decided_stop_keeps_the_feasible_set_and_every_constraint(decided_grid: list[dict]) -> None:
    summary = compare(decided_grid)
    n = summary["landings"]
    assert n == 24
    assert summary["feasible_same"] == n and 0 < summary["feasible_full"] < n  # both kinds on the grid
    assert summary["sign_same"] == {name: n for name in CONSTRAINT_NAMES}
    for record in decided_grid:
        full, decided = record["full"]["constraints"], record["decided"]["constraints"]
        for name, tolerance in TOLERANCES.items():
            assert abs(decided[name] - full[name]) <= tolerance, (record["name"], name)
            assert decided[name] <= full[name] + 1e-12, (record["name"], name)  # a prefix's extremes
        for name in ("torque_margin", "height_margin"):  # the margins objective (the reward: its terms)
            assert record["decided"]["objectives"][name] == pytest.approx(
                record["full"]["objectives"][name], abs=max(TOLERANCES.values())
            )
    # not vacuous: most landings that settle stop early, and the grid's ticks shrink
    assert summary["stop_reasons"].get("decided", 0) >= n // 3
    assert summary["ticks_decided"] < 0.9 * summary["ticks_full"]


def test_the_failure_stop_keeps_the_feasible_set() -> None:
    """``stop_when_failed`` stops a failed landing at once: the same feasibility and ``failure``, every
    other constraint at most the full landing's (its value at the stop)."""
    jobs = grid_jobs((-2.5,), (0.0, 0.5), (0.15,), corner_sets(), SimulationOptions(), paper=False)
    jobs = [
        dataclasses.replace(job, stopped=dataclasses.replace(job.stopped, stop_when_failed=True))
        for job in jobs
    ]
    records = [land_pair(job) for job in jobs]
    reasons = {r["decided"]["stop_reason"] for r in records}
    assert reasons & {"torque_saturated", "height_violation", "bounced"}  # the K0 corners fail
    for record in records:
        full, stopped = record["full"], record["decided"]
        assert full["feasible"] == stopped["feasible"], record["name"]
        assert full["constraints"]["failure"] == stopped["constraints"]["failure"]
        for name in CONSTRAINT_NAMES:
            assert stopped["constraints"][name] <= full["constraints"][name] + 1e-12, (record["name"], name)
        if stopped["stop_reason"] in ("torque_saturated", "height_violation", "bounced"):
            assert stopped["failure_reason"] == stopped["stop_reason"] and stopped["ticks"] < full["ticks"]


def test_a_decided_landing_is_the_first_ticks_of_the_full_one() -> None:
    """The stop only reads: the parabolic landing stopped as decided is the full landing's first ticks,
    bit for bit, and stops after the compression plan, the peak torque and the lowest height."""
    case = PAPER_CASES["parabolic"]
    full = simulate_landing(case, early_stop=False)
    decided = simulate_landing(case, stop_when_decided=True, early_stop=False)
    n = decided.t.size
    assert decided.metrics["stop_reason"] == "decided" and full.metrics["stop_reason"] == "done"
    assert n < 0.5 * full.t.size
    for name in SERIES_NAMES:
        np.testing.assert_array_equal(getattr(decided, name), getattr(full, name)[:n], err_msg=name)
    m = decided.metrics
    assert decided.t[-1] >= m["full_support_time"] + _schedule_end(BASELINE_PARAMS, SimulationOptions())
    assert decided.t[-1] > max(m["peak_torque_time"], m["min_body_height_time"])
    assert landing_constraints(m) == landing_constraints(full.metrics)


_UNCOMPILED = """
import json, sys
import fllwr_gym.fllwr.simulation.loop as loop
from fllwr_gym import simulate_landing
from fllwr_gym.fllwr.params import PAPER_CASES
from evaluate.decided_stopping import corner_sets
stiff = simulate_landing(PAPER_CASES["vertical"], corner_sets()["k0-high"], stop_when_decided=True,
                         stop_when_failed=True)
def never(*args):
    raise AssertionError("decided_stop called with both stops off")
loop.decided_stop = never
result = simulate_landing(PAPER_CASES["parabolic"], duration_after_touchdown=0.25, early_stop=False)
print(json.dumps({"torque": result.joint_torque.tolist(), "qpos": result.qpos.tolist(),
                  "stiff": [stiff.metrics["stop_reason"], stiff.qpos.tolist()]}))
"""


def test_with_both_stops_off_the_loop_never_consults_them() -> None:
    """With both flags off (the default) the loop is the loop before them: run as plain Python with the
    decided check replaced by one that fails, a landing runs through and matches the compiled one bit
    for bit; its stop reasons are those of before (the tools.landing_snapshot comparison of the whole
    snapshot with the commit before them: 0 metrics differ). With them on, plain Python stops a stiff
    landing where the compiled loop does."""
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1", "PYTHONPATH": str(REPO)}
    run = subprocess.run(
        [sys.executable, "-c", _UNCOMPILED], cwd=REPO, env=env, capture_output=True, text=True, check=True,
        timeout=300,
    )  # fmt: skip
    uncompiled = json.loads(run.stdout)
    compiled = simulate_landing(PAPER_CASES["parabolic"], duration_after_touchdown=0.25, early_stop=False)
    np.testing.assert_array_equal(np.array(uncompiled["torque"]), compiled.joint_torque)
    np.testing.assert_array_equal(np.array(uncompiled["qpos"]), compiled.qpos)
    before = ("done", "diverged", "nonfinite_command", "body_hit_ground", "tipped_over")
    assert STOP_REASONS[:7] == ("", *before, "unreachable_reference")
    options = SimulationOptions()
    assert not options.stop_when_decided and not options.stop_when_failed
    stiff = simulate_landing(
        PAPER_CASES["vertical"], corner_sets()["k0-high"], stop_when_decided=True, stop_when_failed=True
    )
    assert uncompiled["stiff"][0] == stiff.metrics["stop_reason"] == "torque_saturated"
    np.testing.assert_array_equal(np.array(uncompiled["stiff"][1]), stiff.qpos)


def test_the_loops_ground_is_the_metrics_ground() -> None:
    """:func:`terrain_height` is :meth:`Terrain.height` (steps, rocks, slope), and
    :func:`terrain_height_bound` lies above the ground everywhere near its segment."""
    rng = np.random.default_rng(5)
    config = np.zeros(1, LOOP_CONFIG_DTYPE)
    for seed in range(6):
        conditions = DescentConditions(
            slope=float(rng.uniform(0.0, 0.3)),
            slope_direction=float(rng.uniform(-3.0, 3.0)),
            foot_offsets=tuple(float(v) for v in rng.uniform(0.0, 0.1, 4)),
            rock_density=float(rng.uniform(2.0, 8.0)),
            rock_size=float(rng.uniform(0.1, 0.3)),
            terrain_seed=seed,
        )
        terrain = Terrain.from_conditions(conditions)
        fill_decided_config(
            config[0], when_decided=True, when_failed=True, schedule=0.0, control_rate=4000.0,
            torque_limit=200.0, nozzle_clearance=0.2575, bounce_limit=0.005,
        )  # fmt: skip
        terrain.fill(config[0])
        lc = config.view(np.recarray)[0]
        points = rng.uniform(-1.3, 1.3, (400, 2))
        expected = terrain.height(points)
        got = np.array([terrain_height(lc, x, y) for x, y in points])
        np.testing.assert_allclose(got, expected, rtol=0.0, atol=1e-12)
        for (x0, y0), (x1, y1) in rng.uniform(-1.0, 1.0, (20, 2, 2)):
            radius = float(rng.uniform(0.0, 0.05))
            bound = terrain_height_bound(lc, x0, y0, x1, y1, radius)
            u = rng.uniform(0.0, 1.0, 200)
            angle, r = rng.uniform(0.0, 2 * np.pi, 200), radius * np.sqrt(rng.uniform(0.0, 1.0, 200))
            near = np.column_stack(
                [x0 + u * (x1 - x0) + r * np.cos(angle), y0 + u * (y1 - y0) + r * np.sin(angle)]
            )
            assert terrain.height(near).max() <= bound + 1e-12


def test_what_a_sweep_reads_is_what_the_stop_keeps_decided() -> None:
    """A constraint, the reward or an objective that starts reading another metric must make the decided
    stop wait for it too (``stopping.DECIDED_METRICS``)."""
    assert set(_NEEDED) <= set(DECIDED_METRICS)
    objectives = {name for names in FllwrSystem().tuning.objective_names.values() for name in names}
    assert objectives - {"reward"} <= set(DECIDED_METRICS)


def test_the_thresholds_and_the_options_are_checked() -> None:
    with pytest.raises(ValueError, match="hold_time"):
        DecidedStop(hold_time=0.0)
    with pytest.raises(ValueError, match="path_radius"):
        DecidedStop(path_radius=-0.01)
    assert DECIDED_STOP == DecidedStop()
    for name in ("stop_when_decided", "stop_when_failed"):
        with pytest.raises(TypeError, match=name):
            SimulationOptions(**{name: "yes"})


def test_a_foot_on_a_rock_keeps_the_landing_going() -> None:
    # Of the docs' 630-landing grid, the one whose stance was calm with foot 4 on a rock's flank, 53 mm
    # above the others: the foot slid off it afterwards and the body sank 2.2 mm below its lowest so far.
    sets = {**corner_sets(), **random_sets(4, Args().seed)}
    jobs = grid_jobs((-3, -2.5, -2.1, -1.5, -1), (0, 0.3, 0.6), (0, 0.1, 0.2), sets, SimulationOptions(),
                     paper=False, rocks=(0.0, 3.0))  # fmt: skip
    (job,) = [j for j in jobs if j.name == "vz=-1 vx=0 slope=0 rocks=3 random3"]
    record = land_pair(job)
    full, decided = record["full"]["constraints"], record["decided"]["constraints"]
    assert full["clearance"] - decided["clearance"] >= 0.0
    assert abs(decided["clearance"] - full["clearance"]) <= TOLERANCES["clearance"]
