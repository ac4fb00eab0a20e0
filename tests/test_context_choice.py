"""Context as a choice: fields drawn but hidden from the observation, what changed unseen flagged in
``info``, the navigation preset, and the CARL-style evaluation splits (fllwr_gym.envs.splits)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fllwr_gym.envs.landing import (
    DEFAULT_CONDITION_RANGES,
    NAVIGATION_CONDITION_RANGES,
    NAVIGATION_HIDDEN,
    FLLWRLandingEnv,
)
from fllwr_gym.envs.splits import ContextSplits, SplitTraining
from fllwr_gym.policy import env_kwargs_from_json, env_kwargs_to_json, load_policy, make_env


def test_the_default_observation_and_the_shipped_policy_are_unchanged():
    env = FLLWRLandingEnv()
    assert env.observation_names == tuple(DEFAULT_CONDITION_RANGES) and env.hidden == ()
    policy = load_policy("pretrained")
    assert policy.env.hidden == () and policy.env.observation_space.shape == (9,)


def test_a_hidden_field_is_drawn_not_observed_and_flagged():
    env = FLLWRLandingEnv(
        condition_ranges={**DEFAULT_CONDITION_RANGES, "slope": (0.0, 0.2)}, hidden=["slope"]
    )
    assert "slope" not in env.observation_names and env.observation_space.shape == (9,)
    slopes = set()
    for seed in range(5):
        obs, info = env.reset(seed=seed)
        assert obs.shape == (9,)
        slopes.add(env.conditions.slope)
        assert info["unobserved_changes"] == {"slope": env.conditions.slope}
        assert info["condition_slope"] == env.conditions.slope
    assert len(slopes) == 5 and all(0.0 < s <= 0.2 for s in slopes)
    # a hidden field is not range-checked (it is not observed): any admissible value lands
    _, info = env.reset(options={"conditions": {"slope": 0.3}})
    assert info["unobserved_changes"] == {"slope": 0.3}


def test_an_unobserved_field_set_at_reset_is_flagged_and_observed_ones_are_refused_outside():
    env = FLLWRLandingEnv()
    _, info = env.reset(seed=0)
    assert info["unobserved_changes"] == {}  # only observed fields vary
    _, info = env.reset(options={"conditions": {"slope": 0.15, "faults.latency": 0.002}})
    assert info["unobserved_changes"] == {"slope": 0.15, "faults.latency": 0.002}
    with pytest.raises(ValueError, match="payload"):
        env.reset(options={"conditions": {"payload": 200.0}})


def test_hidden_names_are_checked():
    with pytest.raises(ValueError, match="no condition range varies"):
        FLLWRLandingEnv(hidden=["slope"])
    with pytest.raises(ValueError, match="sequence of condition names"):
        FLLWRLandingEnv(hidden="payload")


def test_the_navigation_preset_observes_what_the_lander_measures():
    env = FLLWRLandingEnv(condition_ranges=NAVIGATION_CONDITION_RANGES, hidden=NAVIGATION_HIDDEN)
    assert env.observation_names == (
        "vertical_velocity",
        "horizontal_velocity",
        "lateral_velocity",
        "payload",
        "slope",
        "slope_direction",
        "rock_density",
        "roll",
        "pitch",
    )
    _, info = env.reset(seed=3)
    assert set(info["unobserved_changes"]) == set(NAVIGATION_HIDDEN)


def test_hidden_travels_with_the_env_configuration():
    kwargs = {"condition_ranges": NAVIGATION_CONDITION_RANGES, "hidden": NAVIGATION_HIDDEN}
    saved = json.loads(json.dumps(env_kwargs_to_json(kwargs)))
    assert saved["hidden"] == list(NAVIGATION_HIDDEN)
    env = make_env(env_kwargs_from_json(saved))
    assert env.hidden == NAVIGATION_HIDDEN
    assert "hidden" not in json.loads(json.dumps(load_policy("pretrained").config["env"]))


def splits_of(env: FLLWRLandingEnv) -> ContextSplits:
    return ContextSplits.of_env(
        env,
        train={"vertical_velocity": (-2.5, -1.0)},
        gaps={"payload": (60.0, 80.0)},
        hidden={"slope": (0.05, 0.2)},
    )


def test_each_split_draws_where_it_says():
    env = FLLWRLandingEnv()
    splits = splits_of(env)
    iid = splits.draw("iid", 200, 0)
    assert all(-2.5 <= c.vertical_velocity <= -1.0 for c in iid)
    assert not any(60.0 < c.payload < 80.0 for c in iid) and all(c.slope == 0.0 for c in iid)
    inter = splits.draw("interpolation", 50, 1)
    assert all(60.0 <= c.payload <= 80.0 and -2.5 <= c.vertical_velocity <= -1.0 for c in inter)
    extra = splits.draw("extrapolation", 50, 2)
    assert all(-3.0 <= c.vertical_velocity < -2.5 for c in extra)
    hidden = splits.draw("hidden", 50, 3)
    assert all(0.05 <= c.slope <= 0.2 for c in hidden)
    for c in extra + hidden:  # every split lies in the observation box: the env observes them
        _, info = env.reset(options={"conditions": c})
    assert info["unobserved_changes"] == {"slope": hidden[-1].slope}
    assert splits.draw("iid", 5, 0) == iid[:5]  # seeded


def test_split_training_draws_the_iid_split():
    env = SplitTraining(FLLWRLandingEnv(), splits_of(FLLWRLandingEnv()))
    env.reset(seed=0)
    for _ in range(30):
        env.reset()
        c = env.unwrapped.conditions
        assert -2.5 <= c.vertical_velocity <= -1.0 and not 60.0 < c.payload < 80.0
    first = [env.reset(seed=4)[0] for _ in range(2)]
    assert np.array_equal(*first)


def test_bad_splits_are_refused():
    env = FLLWRLandingEnv()
    with pytest.raises(ValueError, match="inside the env's range"):
        ContextSplits.of_env(env, train={"vertical_velocity": (-4.0, -1.0)})
    with pytest.raises(ValueError, match="inside training"):
        ContextSplits.of_env(env, train={"payload": (50.0, 140.0)}, gaps={"payload": (40.0, 60.0)})
    with pytest.raises(ValueError, match="which the env observes"):
        ContextSplits.of_env(env, hidden={"payload": (0.0, 10.0)})
    with pytest.raises(ValueError, match="needs gaps"):
        ContextSplits.of_env(env).draw("interpolation", 1, 0)
