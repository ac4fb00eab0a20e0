"""Every field takes only its declared type: real numbers, tuples of them, bools; bad values are named."""

from __future__ import annotations

import dataclasses
import typing

import gymnasium as gym
import numpy as np
import pytest

import fllwr_gym  # noqa: F401 (registers FLLWRLanding-v0)
from fllwr_gym.fllwr.params import ComplianceParams, DescentConditions, GroundParams, RobotParams
from fllwr_gym.fllwr.simulation.options import CONTROL_RATE_RANGE, MIN_DURATION_AFTER_TOUCHDOWN, MIN_IMU_RATE
from fllwr_gym.fllwr.simulation.simulate import SimulationOptions, simulate_landing

NOT_REAL = [True, False, np.bool_(True), "100", None, 1 + 0j, [1.0], (1.0,), {"v": 1.0}]
CLASSES = [DescentConditions, ComplianceParams, RobotParams, GroundParams]


def float_fields(cls: type) -> list[str]:
    hints = typing.get_type_hints(cls)
    return [f.name for f in dataclasses.fields(cls) if hints[f.name] is float]


def tuple_fields(cls: type) -> list[str]:
    hints = typing.get_type_hints(cls)
    return [f.name for f in dataclasses.fields(cls) if typing.get_origin(hints[f.name]) is tuple]


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_every_numeric_field_refuses_what_is_not_a_real_number(cls):
    names = float_fields(cls)
    assert names
    for name in names:
        for bad in NOT_REAL:
            with pytest.raises((TypeError, ValueError)) as caught:
                cls(**{name: bad})
            message = str(caught.value)
            assert f"{cls.__name__}.{name} " in message and repr(bad) in message, message


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_numpy_and_int_scalars_are_taken_as_floats(cls):
    default = cls()
    for name in float_fields(cls):
        value = getattr(default, name)
        for kind in (np.float32, np.float64):
            built = cls(**{name: kind(value)})
            assert type(getattr(built, name)) is float and getattr(built, name) == float(kind(value))
        if float(value).is_integer():
            built = cls(**{name: np.int64(int(value))})
            assert type(getattr(built, name)) is float and getattr(built, name) == value


def test_tuple_fields_take_tuples_of_real_numbers_only():
    assert tuple_fields(DescentConditions) == ["foot_offsets"] and tuple_fields(RobotParams)
    bad_offsets = [(0, 0, 0, "0.1"), (0, None, 0, 0), (0, 0, True, 0), [0.0] * 4, None, "0000"]
    for bad in bad_offsets:
        with pytest.raises((TypeError, ValueError), match=r"DescentConditions\.foot_offsets"):
            DescentConditions(foot_offsets=bad)
    offsets = DescentConditions(foot_offsets=(0, np.float32(0.25), 0.0, np.int64(0))).foot_offsets
    assert offsets == (0.0, float(np.float32(0.25)), 0.0, 0.0) and all(type(v) is float for v in offsets)
    for name in tuple_fields(RobotParams):
        low, high = getattr(RobotParams(), name)
        for bad in [(str(low), high), [low, high], (low,), (low, high, high), (low, None)]:
            with pytest.raises((TypeError, ValueError), match=rf"RobotParams\.{name}"):
                RobotParams(**{name: bad})


def test_simulation_options_check_types():
    for name in ("duration_after_touchdown", "imu_rate", "control_rate"):
        for bad in NOT_REAL:
            with pytest.raises((TypeError, ValueError), match=f"SimulationOptions.{name} "):
                SimulationOptions(**{name: bad})
    for bad in ("no", "", 0, 1, None, np.float64(1.0)):
        with pytest.raises(TypeError, match=r"SimulationOptions\.early_stop must be True or False"):
            SimulationOptions(early_stop=bad)
    assert SimulationOptions(early_stop=np.bool_(False)).early_stop is False
    with pytest.raises(TypeError, match=r"SimulationOptions\.solver"):
        SimulationOptions(solver=None)
    with pytest.raises(TypeError, match=r"SimulationOptions\.imu_rate"):
        simulate_landing(DescentConditions(), imu_rate=True)  # was a 1 Hz IMU


def test_simulation_options_refuse_rates_and_windows_the_model_cannot_run():
    low, high = CONTROL_RATE_RANGE
    for rate in (1.0, 1000.0, low / 2, high * 2, 1e8):
        with pytest.raises(ValueError, match=r"SimulationOptions\.control_rate must lie in"):
            SimulationOptions(control_rate=rate, imu_rate=rate)
    for rate in (low, 4000, high):
        assert SimulationOptions(control_rate=rate, imu_rate=500).control_rate == rate
    with pytest.raises(ValueError, match=r"SimulationOptions\.control_rate"):
        SimulationOptions(control_rate=1, imu_rate=1)  # was a 1 s physics step
    for imu in (1.0, MIN_IMU_RATE / 2, 8000.0):
        with pytest.raises(ValueError, match=r"SimulationOptions\.imu_rate must lie in"):
            SimulationOptions(imu_rate=imu)
    assert SimulationOptions(imu_rate=MIN_IMU_RATE).imu_period == 40
    for duration in (1e-9, 0.01, MIN_DURATION_AFTER_TOUCHDOWN / 2):
        with pytest.raises(ValueError, match=r"SimulationOptions\.duration_after_touchdown must be >="):
            SimulationOptions(duration_after_touchdown=duration)
    assert SimulationOptions(duration_after_touchdown=MIN_DURATION_AFTER_TOUCHDOWN)


@pytest.fixture(scope="module")
def env():
    environment = gym.make("FLLWRLanding-v0", tuned=("k0", "b2"))
    yield environment
    environment.close()


@pytest.mark.parametrize(
    "action",
    [
        ["0.1", "0.2"],
        np.array(["0", "0"]),
        [True, False],
        np.array([True, True]),
        [0.0, None],
        [1j, 0.0],
        "00",
        None,
    ],
    ids=repr,
)
def test_step_refuses_actions_that_are_not_real_numbers(env, action):
    env.reset(seed=0, options={"conditions": "vertical"})
    with pytest.raises(TypeError, match=r"action must be 2 real numbers"):
        env.step(action)


def test_env_arguments_are_checked(env):
    with pytest.raises(TypeError, match=r"DescentConditions\.pitch"):
        env.reset(options={"conditions": {"pitch": None}})  # was landed as "diverged"
    with pytest.raises(TypeError, match=r"DescentConditions\.foot_offsets"):
        env.reset(options={"conditions": {"foot_offsets": ["0", "0", "0", "0"]}})
    env.reset(options={"conditions": {"foot_offsets": [0.0, 0.1, 0.0, 0.0]}})
    assert env.unwrapped.conditions.foot_offsets == (0.0, 0.1, 0.0, 0.0)
    with pytest.raises(TypeError, match=r"ranges\['k0'\]"):
        gym.make("FLLWRLanding-v0", tuned=("k0",), param_ranges={"k0": ("100", 2000.0)})
    with pytest.raises(TypeError, match=r"condition_ranges\['payload'\]"):
        gym.make("FLLWRLanding-v0", condition_ranges={"payload": (True, 140.0)})
    with pytest.raises(TypeError, match=r"SimulationOptions\.early_stop"):
        gym.make("FLLWRLanding-v0", sim_options={"early_stop": "no"})  # turned early stop on
    with pytest.raises(ValueError, match=r"SimulationOptions\.control_rate"):
        gym.make("FLLWRLanding-v0", sim_options={"control_rate": 1, "imu_rate": 1})


def test_an_unknown_solver_and_a_huge_integer_are_refused_when_made():
    """An unknown solver name is refused by SimulationOptions itself (not at landing time), and an
    integer too large for a float gives a ValueError naming the field (not an OverflowError)."""
    with pytest.raises(ValueError, match=r"SimulationOptions\.solver: unknown force distribution solver 'x'"):
        SimulationOptions(solver="x")
    with pytest.raises(ValueError, match=r"DescentConditions\.payload must be finite, got an integer of 401"):
        DescentConditions(payload=10**400)
