"""Bounded work and named divergence."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fllwr_gym import DescentConditions, simulate_landing
from fllwr_gym.fllwr.simulation import simulate as simulate_module
from fllwr_gym.fllwr.simulation import stopping
from fllwr_gym.fllwr.simulation.options import MAX_FALL_TIME
from fllwr_gym.fllwr.simulation.simulate import SimulationOptions
from fllwr_gym.fllwr.simulation.stopping import MAX_BODY_SPEED, MAX_CONTACT_SPEED, foot_penetration_bound
from fllwr_gym.mujoco_runtime import MAX_SIMULATED_STEPS

SHORT = {"duration_after_touchdown": 0.2, "early_stop": True}


def test_durations_that_exhaust_memory_are_refused_before_allocating() -> None:
    with pytest.raises(ValueError, match="duration_after_touchdown must be <= 60"):
        SimulationOptions(duration_after_touchdown=1e9)  # was a MemoryError of 2.44 PiB
    with pytest.raises(ValueError, match="MAX_SIMULATED_STEPS"):
        SimulationOptions(control_rate=100_000.0, duration_after_touchdown=10.0)
    SimulationOptions(control_rate=100_000.0, duration_after_touchdown=3.0)  # the paper's window: admitted


@pytest.mark.parametrize(("gravity", "height"), [(1e-9, 2.25), (1e-5, 20.0)])
def test_release_falls_longer_than_the_bound_are_refused(gravity: float, height: float) -> None:
    conditions = DescentConditions(gravity=gravity, release_height=height)
    with pytest.raises(ValueError, match=r"gravity = .* release_height = .*MAX_FALL_TIME = 60 s"):
        simulate_landing(conditions, start="release", **SHORT)


def test_the_whole_landing_is_bounded_where_a_long_fall_meets_a_fast_rate() -> None:
    # 8 kHz admits 60 s after touchdown alone, but not with a 54 s fall before it.
    conditions = DescentConditions(gravity=0.001)
    options = SimulationOptions(
        start="release", control_rate=8000.0, imu_rate=500.0, duration_after_touchdown=10.0
    )
    with pytest.raises(ValueError, match=r"release_height / gravity .* MAX_SIMULATED_STEPS"):
        simulate_landing(conditions, options=options)
    assert MAX_FALL_TIME * 4000.0 < MAX_SIMULATED_STEPS


def test_a_slow_release_reaches_its_touchdown() -> None:
    # The step budget comes from the real fall: at g = 0.001 m/s² the feet meet the ground at 54.41 s.
    result = simulate_landing(DescentConditions(gravity=0.001), start="release", duration_after_touchdown=0.1)
    assert result.metrics["failure_reason"] != "no_touchdown"
    assert result.metrics["touchdown_time"] == pytest.approx(math.sqrt(2 * 1.48 / 0.001), abs=0.1)
    assert result.t[-1] > result.metrics["touchdown_time"]


def test_the_speed_bound_covers_every_admissible_contact() -> None:
    assert MAX_CONTACT_SPEED == pytest.approx(math.sqrt(2 * 30.0 * 20.0 + 8.0))
    assert MAX_BODY_SPEED > 3 * 34.0
    # the paper's vertical case: its feet sink 6 mm, the bound is two orders of magnitude deeper
    assert 0.5 < foot_penetration_bound(180.0, 1.633, 12000.0, 2.1) < 0.6


@pytest.mark.parametrize("start", ["touchdown", "release"])
def test_a_blown_up_ground_contact_is_diverged_at_once_and_nothing_is_printed(
    start: str, capfd: pytest.CaptureFixture[str], explicit_ground: None
) -> None:
    # B_g = 1e6 N·s/m stepped explicitly at 4 kHz (h Â B_g = 154, unstable from 2): before the bounds,
    # speeds up to 9.6e3 m/s and foot forces of 3e8 N were recorded, and MuJoCo printed its instability
    # warning to stdout.
    result = simulate_landing(DescentConditions(ground_damping=1e6), start=start, **SHORT)
    m = result.metrics
    # whichever bound breaks first: the foot's energy (checked every 10 ms) or the body's speed (every tick)
    assert m["failure_reason"] == "diverged" and m["divergence"] in ("body_speed", "energy")
    assert np.linalg.norm(result.body_vel, axis=1).max() <= MAX_BODY_SPEED
    assert np.isfinite(result.foot_force).all()
    assert capfd.readouterr().out == ""


def test_mujoco_warnings_are_counted_in_the_metrics_not_printed(
    monkeypatch: pytest.MonkeyPatch, capfd: pytest.CaptureFixture[str], explicit_ground: None
) -> None:
    # Without the speed, force and energy bounds the same landing runs until MuJoCo resets its state.
    monkeypatch.setattr(simulate_module, "MAX_BODY_SPEED", math.inf)
    monkeypatch.setattr(simulate_module, "DIVERGENCE_FORCE_FACTOR", math.inf)
    monkeypatch.setattr(stopping, "DIVERGENCE_ENERGY_TOLERANCE", math.inf)  # where EnergyBound reads it
    result = simulate_landing(DescentConditions(ground_damping=1e6), **SHORT)
    m = result.metrics
    assert m["failure_reason"] == "diverged" and m["divergence"] == "mujoco_reset"
    assert m["mujoco_warnings"] >= 1.0 and "BADQACC" in str(m["mujoco_warning_names"]).split(",")
    assert capfd.readouterr().out == ""


def test_warnings_outside_a_landing_still_reach_stdout(capfd: pytest.CaptureFixture[str]) -> None:
    import mujoco

    simulate_landing(**SHORT)  # installs the landing's handler, process-wide
    handler = mujoco.get_mju_user_warning()
    assert handler is not None
    handler("outside a landing")
    assert "WARNING: outside a landing" in capfd.readouterr().out


def test_a_foot_through_a_massless_ground_is_stopped_by_the_body_not_the_bounds() -> None:
    # K_g = 0.001 N/m, B_g = 0: the feet sink until the body touches (no divergence: it is the ground law).
    conditions = DescentConditions(ground_stiffness=0.001, ground_damping=0.0)
    result = simulate_landing(conditions, duration_after_touchdown=1.0)
    assert result.metrics["failure_reason"] == "body_hit_ground" and result.metrics["divergence"] == ""
    assert result.foot_pos[:, :, 2].min() < -0.5


def test_a_foot_penetration_past_the_bound_is_diverged(monkeypatch: pytest.MonkeyPatch) -> None:
    # A near-viscous ground (K_g = 0.001 N/m) lets the feet sink ~4 cm/s; with a 5 cm bound the landing
    # ends as soon as a tiptoe is 5 cm below the plane.
    monkeypatch.setattr(simulate_module, "foot_penetration_bound", lambda *args: 0.05)
    result = simulate_landing(DescentConditions(ground_stiffness=0.001), duration_after_touchdown=3.0)
    assert result.metrics["failure_reason"] == "diverged" and result.metrics["divergence"] == "penetration"
    assert result.foot_pos[:, :, 2].min() >= -0.05


def test_an_energy_gain_past_the_idu_work_is_diverged(monkeypatch: pytest.MonkeyPatch) -> None:
    # The paper's landing loses energy; one that gained 1e9 J over its start (far more than 12 IDUs at
    # 200 N·m and 5.24 rad/s could put in within its ~1 s) has diverged.
    result = simulate_landing(**SHORT)
    assert result.metrics["divergence"] == "" and result.metrics["energy_dissipated"] > 0
    energies = iter([0.0, 1.0e9])
    monkeypatch.setattr(simulate_module, "mechanical_energy", lambda model, data: next(energies, 1.0e9))
    result = simulate_landing(**SHORT)
    assert result.metrics["failure_reason"] == "diverged" and result.metrics["divergence"] == "energy"
    assert math.isfinite(result.metrics["energy_dissipated"])


def test_an_energy_gain_mid_landing_stops_it_within_one_check(monkeypatch: pytest.MonkeyPatch) -> None:
    # The energy jumps 1e9 J after 21 ms: the check at tick 120 (30 ms) is the first to see it.
    monkeypatch.setattr(
        simulate_module, "mechanical_energy", lambda model, data: 1e9 if data.time > 0.021 else 0.0
    )
    result = simulate_landing(**SHORT)
    assert result.metrics["failure_reason"] == "diverged" and result.metrics["divergence"] == "energy"
    assert len(result.t) == 3 * simulate_module.ENERGY_CHECK_TICKS
