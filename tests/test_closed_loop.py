"""Closed-loop policies of FLLWRLandingControl-v0: the observation's scaling, a tiny training run's files,
its policy loaded and landed, the comparison's table and Wilson intervals."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from evaluate.closed_loop_comparison import Args as CompareArgs
from evaluate.closed_loop_comparison import compare, wilson_interval
from fllwr_gym.closed_loop import land, load_closed_loop_policy, make_env, observation_scale
from fllwr_gym.envs.landing_control import FLLWRLandingControlEnv
from fllwr_gym.fllwr.params import PAPER_CASES
from fllwr_gym.policy import PolicyLoadError
from train.closed_loop import Args, main_run

ROOT = Path(__file__).resolve().parents[1]


def test_every_observation_has_a_physical_scale() -> None:
    env = FLLWRLandingControlEnv()
    scale = observation_scale(env.observation_names)
    assert scale.shape == env.observation_space.shape and (scale > 0).all()
    assert scale[env.observation_names.index("torque_leg1_thigh")] == 200.0
    assert scale[env.observation_names.index("imu_roll_rate")] == 5.0
    wrapped = make_env({"action": "torque", "duration_after_touchdown": 0.3})
    obs, _ = wrapped.reset(seed=0)
    raw = wrapped.unwrapped._observe(wrapped.unwrapped._first_readout())
    np.testing.assert_array_equal(obs, (raw / wrapped.scale).astype(np.float32))
    with pytest.raises(ValueError, match="unknown env keys"):
        make_env({"actions": "torque"})


def test_the_zero_action_lands_as_the_controller() -> None:
    info, heights = land(make_env(), PAPER_CASES["vertical"])
    assert info["success"] and heights[0] > heights.min() > 0.0


def test_wilson_interval() -> None:
    low, high = wilson_interval(50, 100)
    assert math.isclose(low, 0.4038, abs_tol=1e-4) and math.isclose(high, 0.5962, abs_tol=1e-4)
    none = wilson_interval(0, 100)
    assert none[0] == 0.0 and math.isclose(none[1], 0.0370, abs_tol=1e-4)


def test_a_tiny_training_run_writes_its_curve_and_a_policy_the_comparison_lands(tmp_path) -> None:
    args = Args(actions=("torque_residual",), seeds=(0,), landings=2, eval_every=1, n_heldout=1, duration=0.3,
                out=tmp_path / "train")  # fmt: skip
    rows = main_run(args)
    assert [r["landings"] for r in rows] == [0, 1, 2]
    with (tmp_path / "train" / "curves.csv").open() as f:
        assert len(list(csv.DictReader(f))) == 3
    assert (tmp_path / "train" / "curves.png").stat().st_size > 0
    model = tmp_path / "train" / "torque_residual" / "seed0" / "model.zip"
    policy = load_closed_loop_policy(model)
    assert policy.action == "torque_residual" and policy.env.action_space.shape == (12,)
    settings = CompareArgs(policies=(model,), with_one_shot=False, n=1, duration=0.3, out=tmp_path / "cmp")
    document = compare(settings)
    methods = {(s["fault"], s["method"]) for s in document["summary"]}
    assert len(methods) == 2 * 4 and ("none", "closed loop: torque_residual") in methods
    assert json.loads((tmp_path / "cmp" / "summary.json").read_text())["settings"]["n"] == 1
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "model.zip").write_bytes(model.read_bytes())
    (tmp_path / "bad" / "config.json").write_text("{}")
    with pytest.raises(PolicyLoadError, match="format"):
        load_closed_loop_policy(tmp_path / "bad" / "model.zip")


def test_the_shipped_gain_scheduling_policy_loads_and_lands() -> None:
    policy = load_closed_loop_policy(ROOT / "models" / "ppo-fllwr-gain" / "model.zip")
    assert policy.action == "compliance" and policy.env.action_space.shape == (8,)
    info, heights = land(policy.env, PAPER_CASES["vertical"], policy.act)
    assert info["stop_reason"] and len(heights) > 10
