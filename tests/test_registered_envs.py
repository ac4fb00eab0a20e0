"""An env made with gym.make stays usable after a reset that raised (a bad condition value)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import fllwr_gym
from fllwr_gym.impedance_leg import ENV_KWARGS


@pytest.mark.parametrize("env_id", [fllwr_gym.LANDING_ENV_ID, *ENV_KWARGS])
def test_a_failed_first_reset_leaves_the_env_usable(env_id):
    env = gym.make(env_id)
    with pytest.raises(ValueError):
        env.reset(seed=0, options={"payload": -1.0} if env_id == fllwr_gym.LANDING_ENV_ID else {"mass": -1.0})
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    _, reward, terminated, truncated, _ = env.step(env.action_space.sample())
    assert np.isfinite(reward) and (terminated or truncated)
    env.close()


def test_the_envs_pass_gymnasiums_checker():
    check_env(gym.make(fllwr_gym.LANDING_ENV_ID).unwrapped, skip_render_check=True)
