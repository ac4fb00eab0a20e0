"""The impedance lander bounded like the FLLWR: a landing longer than ``MAX_SIMULATED_STEPS`` or with a
meaningless fall is refused up front naming the fields, MuJoCo's warnings are captured and reported, and
a failure's reason names its cause."""

from __future__ import annotations

import math
import time
from pathlib import Path

import pytest

from fllwr_gym.impedance_leg.params import (
    CASE_A,
    PAPER_CONDITIONS,
    ImpedanceConditions,
    ImpedanceParams,
    LegParams,
    SimOptions,
)
from fllwr_gym.impedance_leg.simulate import METRIC_KEYS, simulate_impedance_landing
from fllwr_gym.mujoco_runtime import MAX_SIMULATED_STEPS

LEG = LegParams()
FAST = 5.0  # s a refusal may take at most: it must come before anything is simulated


def _refused(conditions: ImpedanceConditions, options: SimOptions | None, *fields: str) -> str:
    start = time.perf_counter()
    with pytest.raises(ValueError) as error:
        simulate_impedance_landing(conditions, CASE_A, LEG, options)
    assert time.perf_counter() - start < FAST
    message = str(error.value)
    for name in fields:
        assert name in message, (name, message)
    return message


@pytest.mark.parametrize(
    ("kwargs", "fields"),
    [
        ({"timestep": 1e-6}, ("window", "timestep", "1e-06", "MAX_SIMULATED_STEPS")),
        ({"window": 1e9}, ("window", "1000000000.0", "timestep", "MAX_SIMULATED_STEPS")),
        ({"window": 1e-3, "timestep": 1e-9}, ("window", "timestep", "1e-09")),
    ],
)
def test_options_over_the_step_limit_are_refused(kwargs: dict, fields: tuple[str, ...]) -> None:
    start = time.perf_counter()
    with pytest.raises(ValueError) as error:
        SimOptions(**kwargs)
    assert time.perf_counter() - start < FAST
    for name in fields:
        assert name in str(error.value)


def test_options_at_the_step_limit_are_admitted() -> None:
    options = SimOptions(window=MAX_SIMULATED_STEPS * 5.0e-4, timestep=5.0e-4)
    assert options.window / options.timestep <= MAX_SIMULATED_STEPS


def test_a_fall_over_the_step_limit_is_refused_naming_the_conditions() -> None:
    """Released at rest just above the clearance at g = 1e-9 m/s²: the simulated fall alone would take
    millions of steps."""
    conditions = ImpedanceConditions(gravity=1e-9, velocity=0.0, height=LEG.reach + 1e-3)
    message = _refused(conditions, None, "gravity", "1e-09", "velocity", "height", "MAX_SIMULATED_STEPS")
    assert "steps" in message


def test_a_long_but_admissible_fall_runs_bounded() -> None:
    """The same gravity released from the paper's height falls in closed form; what MuJoCo simulates
    stays within the step limit."""
    result = simulate_impedance_landing(ImpedanceConditions(gravity=1e-9, velocity=0.0), CASE_A, LEG)
    assert 0 < len(result.t) <= MAX_SIMULATED_STEPS
    assert result.metrics["touchdown_time"] > 1e4  # the closed-form fall took that long


@pytest.mark.parametrize(
    "kwargs",
    [
        {"height": 1e308},
        {"height": 1e12},  # reaches the ground faster than the divergence speed
        {"velocity": -1e308},
        {"velocity": -2e3},
        {"height": 1e9, "gravity": 1e-9},  # slow, but touches down too late for the clock to resolve a step
    ],
)
def test_a_meaningless_fall_is_refused_naming_the_conditions(kwargs: dict) -> None:
    message = _refused(ImpedanceConditions(**kwargs), None, "height", "velocity", "gravity")
    assert "singular" not in message
    for value in kwargs.values():
        assert repr(value) in message


def test_refusals_print_nothing_and_write_no_log(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capfd: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    _refused(ImpedanceConditions(height=1e308), None, "height")
    assert capfd.readouterr().out == ""
    assert list(tmp_path.iterdir()) == []


def test_mujoco_warnings_are_captured_and_name_the_failure(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capfd: pytest.CaptureFixture[str]
) -> None:
    """A 500 m/s impact on a 1e12 N/m ground at a 10 ms step: MuJoCo's acceleration is out of its range
    at once and it resets the state; the warning is counted, named, and the landing's reason."""
    monkeypatch.chdir(tmp_path)
    conditions = ImpedanceConditions(velocity=-500.0, ground_stiffness=1e12, ground_damping=0.0)
    options = SimOptions(timestep=0.01, ground_law="contact")
    result = simulate_impedance_landing(conditions, CASE_A, LEG, options)
    metrics = result.metrics
    assert capfd.readouterr().out == ""
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    assert metrics["mujoco_warnings"] >= 1
    assert metrics["mujoco_warning_names"]
    assert metrics["success"] is False
    reason = str(metrics["failure_reason"])
    assert reason.startswith("diverged")
    assert any(name in reason for name in str(metrics["mujoco_warning_names"]).split(","))
    assert all(math.isfinite(v) for v in metrics.values() if isinstance(v, float))


def test_a_clamped_torque_is_the_failure_reason() -> None:
    """An apparent mass of 1e-9 kg with a 1e9 N/m spring asks for torques MuJoCo rejects and zeroes; the
    landing is a divergence naming that, not a collapse of a leg gone limp."""
    wild = ImpedanceParams(m_fx=1e-9, m_fy=1e-9, b_fy=0.0, k_fy=1e9)
    result = simulate_impedance_landing(PAPER_CONDITIONS, wild, LEG, SimOptions(timestep=0.01))
    reason = str(result.metrics["failure_reason"])
    assert result.metrics["success"] is False
    assert result.metrics["mujoco_warnings"] >= 1
    assert "BADCTRL" in str(result.metrics["mujoco_warning_names"])
    assert reason.startswith("diverged") and "BADCTRL" in reason


def test_a_clean_landing_reports_no_warnings() -> None:
    result = simulate_impedance_landing(PAPER_CONDITIONS, CASE_A, LEG, SimOptions(window=1.0))
    assert set(result.metrics) == set(METRIC_KEYS)
    assert result.metrics["mujoco_warnings"] == 0.0
    assert result.metrics["mujoco_warning_names"] == ""
