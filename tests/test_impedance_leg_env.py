"""The envs ImpedanceLegLanding-v0 / ImpedanceTripodLanding-v0 and the Sec. 4 search tools."""

from __future__ import annotations

import dataclasses
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

from fllwr_gym.envs import register
from fllwr_gym.envs.impedance_leg import (
    ImpedanceLegLandingEnv,
    action_to_params,
    conditions_to_observation,
    params_to_action,
)
from fllwr_gym.fllwr.simulation.metrics import flagged_runs
from fllwr_gym.impedance_leg.params import (
    CASE_A,
    CASE_B,
    PAPER_CONDITIONS,
    ConditionBounds,
    Criteria,
    ImpedanceBounds,
    SimOptions,
    TripodParams,
)
from fllwr_gym.impedance_leg.search import grid_search, velocity_sweep

FAST = SimOptions(window=0.5, flight_cutoff=0.3)


def ImpedanceTripodLandingEnv(**kwargs: object) -> ImpedanceLegLandingEnv:
    """The tripod env as ``ImpedanceTripodLanding-v0`` registers it: the one env with a TripodParams."""
    return ImpedanceLegLandingEnv(lander=TripodParams(), **kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize("cls", [ImpedanceLegLandingEnv, ImpedanceTripodLandingEnv])
def test_check_env_passes_without_warnings(cls: type[ImpedanceLegLandingEnv]) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(cls(options=FAST), skip_render_check=True)
        sb3_check_env(cls(options=FAST), warn=True)


def test_registered_and_made_by_id() -> None:
    register()
    register()  # idempotent
    for env_id in ("ImpedanceLegLanding-v0", "ImpedanceTripodLanding-v0"):
        env = gym.make(env_id, options=FAST)
        obs, _ = env.reset(seed=0)
        assert env.observation_space.contains(obs)
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
        assert terminated and not truncated
        assert "bounce_height" in info
        env.close()


def test_case_a_through_the_env_matches_the_library() -> None:
    env = ImpedanceLegLandingEnv()
    obs, _ = env.reset(options={"conditions": PAPER_CONDITIONS})
    np.testing.assert_allclose(obs, conditions_to_observation(PAPER_CONDITIONS))
    _, reward, terminated, _, info = env.step(params_to_action(CASE_A))
    assert terminated
    assert info["touchdown_time"] == pytest.approx(24.29, abs=0.01)
    assert info["soft_landing"] and not info["torque_ok"]  # 001: Case A's torques far exceed 100 N·m
    assert info["param_b_fy"] == pytest.approx(1000.0, rel=1e-5)
    terms = [info[k] for k in ("reward_soft", "reward_bounce", "reward_torque", "reward_failure")]
    total = 0.0
    for term in terms:
        total += term
    assert reward == total
    assert info["constraint_torque"] > 0.0 and info["constraint_bounce"] < 0.0


def test_deterministic_with_seed() -> None:
    a, b = ImpedanceLegLandingEnv(options=FAST), ImpedanceLegLandingEnv(options=FAST)
    obs_a, _ = a.reset(seed=123)
    obs_b, _ = b.reset(seed=123)
    np.testing.assert_array_equal(obs_a, obs_b)
    action = np.linspace(-0.5, 0.5, 6, dtype=np.float32)
    ra, rb = a.step(action), b.step(action)
    assert ra[1] == rb[1]
    assert ra[4] == rb[4]
    obs_c, _ = a.reset(seed=124)
    assert not np.array_equal(obs_a, obs_c)


def test_action_mapping_round_trips() -> None:
    for params in (CASE_A, CASE_B):
        back = action_to_params(params_to_action(params))
        np.testing.assert_allclose(back.as_tuple(), params.as_tuple(), rtol=1e-5)
    low = action_to_params(-np.ones(6))
    high = action_to_params(np.ones(6))
    bounds = ImpedanceBounds()
    assert low.m_fx == pytest.approx(bounds.mass[0]) and high.k_fy == pytest.approx(bounds.stiffness[1])


@pytest.mark.parametrize(
    ("action", "match"),
    [
        (np.zeros(5), "shape"),
        (np.array([0, 0, 0, np.nan, 0, 0]), "finite"),
        (np.array([0, 0, 0, 1.5, 0, 0]), r"\[-1, 1\]"),
    ],
)
def test_bad_action_raises(action: np.ndarray, match: str) -> None:
    env = ImpedanceLegLandingEnv(options=FAST)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)


def test_bad_conditions_and_arguments_raise() -> None:
    env = ImpedanceLegLandingEnv(options=FAST)
    with pytest.raises(ValueError, match="velocity"):
        env.reset(options={"conditions": {"velocity": -5.0}})
    with pytest.raises(ValueError, match="unknown"):
        env.reset(options={"conditions": {"speed": -0.4}})
    with pytest.raises(ValueError, match="gravity"):
        env.reset(options={"conditions": {"gravity": float("nan")}})
    with pytest.raises(ValueError, match="torque_weight"):
        ImpedanceLegLandingEnv(torque_weight=-1.0)
    with pytest.raises(ValueError, match="TripodParams"):
        ImpedanceLegLandingEnv(lander=CASE_A)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="m_fx"):
        params_to_action(dataclasses.replace(CASE_A, m_fx=1000.0))


def test_condition_dict_and_fixed_bounds() -> None:
    bounds = ConditionBounds(gravity=(1e-3, 1e-3))
    env = ImpedanceLegLandingEnv(options=FAST, condition_bounds=bounds)
    obs, info = env.reset(seed=5)
    assert obs[1] == 0.0 and info["condition_gravity"] == 1e-3
    obs, info = env.reset(options={"conditions": {"velocity": -1.0, "ground_stiffness": 20000.0}})
    assert info["condition_velocity"] == -1.0 and info["condition_ground_stiffness"] == 20000.0


def test_velocity_sweep_and_intervals() -> None:
    rows = velocity_sweep(CASE_A, [-0.4, -1.0], options=FAST)
    assert [r.velocity for r in rows] == [-0.4, -1.0]
    assert all(r.soft for r in rows) and not any(r.feasible for r in rows)
    values = [-0.3, -0.35, -0.4, -0.45, -0.5, -0.55, -0.6]
    flags = [False, True, True, False, True, False, True]
    assert flagged_runs(values, flags) == [(-0.35, -0.4), (-0.5, -0.5), (-0.6, -0.6)]
    with pytest.raises(ValueError, match="velocities"):
        velocity_sweep(CASE_A, [0.2])


def test_grid_search_torque_is_set_by_the_apparent_mass() -> None:
    """Sec. 4's search at m_f = 10 kg: the peak torque comes at contact, where the ground's B·v drives
    the filter before b_f and k_f act, so it hardly depends on them; and from 10.85 m on a 1 mm/s²
    comet even a zero release velocity touches down at ≥ √(2 g h) ≈ 0.14 m/s, so no set meets
    100 N·m. With a looser torque limit the same rows become feasible."""
    rows = grid_search([-0.4, -0.02], damping=[8.0, 1000.0], stiffness=[8.0], mass=10.0, options=FAST)
    assert len(rows) == 8
    assert {r.params.b_fx for r in rows} == {8.0, 1000.0}
    for velocity in (-0.4, -0.02):
        knees = [float(r.metrics["peak_torque_knee"]) for r in rows if r.velocity == velocity]
        assert max(knees) < 1.05 * min(knees)
        assert min(knees) > 100.0
    assert not any(r.feasible for r in rows)
    loose = grid_search([-0.02], [1000.0], [8.0], options=FAST, criteria=Criteria(torque_limit=400.0))
    assert loose[0].feasible


def test_docstring_tables_are_generated_from_the_spaces() -> None:
    from fllwr_gym.envs.impedance_leg import action_table, observation_table
    from fllwr_gym.impedance_leg.spaces import PARAM_NAMES, condition_space, impedance_space

    doc = ImpedanceLegLandingEnv.__doc__ or ""
    assert action_table(impedance_space(PARAM_NAMES)) in doc
    assert observation_table(condition_space()) in doc
    low, high = ImpedanceBounds().damping
    assert f"| 2 | `b_fx`, horizontal damping | {low:g} | {high:g} | N·s/m | log |" in doc
