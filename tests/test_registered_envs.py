"""The envs ``import fllwr_gym`` registers (``fllwr_gym.envs.ENVS``): each id with its entry point and
keyword arguments and without Gymnasium's passive checker, and an env made with gym.make stays usable
after a reset that raised (a bad condition value)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import fllwr_gym
from fllwr_gym.envs import CONTROL_ENV_ID, ENVS, register
from fllwr_gym.impedance_leg.params import TripodParams


def test_every_env_id_is_registered_as_the_table_says():
    register()  # idempotent: a second call registers nothing
    assert set(ENVS) == {
        fllwr_gym.LANDING_ENV_ID,
        CONTROL_ENV_ID,
        "ImpedanceLegLanding-v0",
        "ImpedanceTripodLanding-v0",
    }
    for env_id, entry in ENVS.items():
        spec = gym.spec(env_id)
        assert (spec.entry_point, spec.kwargs) == (entry.entry_point, entry.kwargs)
        assert spec.disable_env_checker
    assert gym.spec("ImpedanceTripodLanding-v0").kwargs == {"lander": TripodParams()}


@pytest.mark.parametrize("env_id", list(ENVS))
def test_a_failed_first_reset_leaves_the_env_usable(env_id):
    env = gym.make(env_id)
    with pytest.raises(ValueError):
        env.reset(seed=0, options={"mass": -1.0} if env_id.startswith("Impedance") else {"payload": -1.0})
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    for _ in range(1000):  # one step but for the multi-step env
        _, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            break
    assert np.isfinite(reward) and (terminated or truncated)
    env.close()


def test_the_envs_pass_gymnasiums_checker():
    check_env(gym.make(fllwr_gym.LANDING_ENV_ID).unwrapped, skip_render_check=True)
