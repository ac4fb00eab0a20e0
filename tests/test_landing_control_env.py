"""``FLLWRLandingControl-v0``: the landing paused every agent step, the compliance schedule re-tuned at
each. Zero action is the one-step env's landing bit for bit; Gymnasium's conventions (checker, seeding,
pickling, vector envs, rendering)."""

from __future__ import annotations

import math
import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from test_landing_env import run_rendering_child

import fllwr_gym
from fllwr_gym.envs import CONTROL_ENV_ID
from fllwr_gym.envs.landing_control import FLLWRLandingControlEnv
from fllwr_gym.fllwr.objectives import CONSTRAINT_NAMES, REWARD_TERMS
from fllwr_gym.fllwr.params import BASELINE_PARAMS, PAPER_CASES
from fllwr_gym.fllwr.simulation.simulate import simulate_landing

SHORT = {"duration_after_touchdown": 0.3}


def episode(env, actions=None, **reset):
    """Every step's (obs, reward, terminated, truncated, info) of one episode; ``actions(k)`` the k-th
    action (default zero)."""
    obs, info = env.reset(**reset)
    steps = [(obs, 0.0, False, False, info)]
    while not (steps[-1][2] or steps[-1][3]):
        action = np.zeros(8, np.float32) if actions is None else actions(len(steps) - 1)
        steps.append(env.step(action))
        assert len(steps) < 1000
    return steps


def assert_same_steps(a, b) -> None:
    assert len(a) == len(b)
    for (obs_a, r_a, te_a, tr_a, info_a), (obs_b, r_b, te_b, tr_b, info_b) in zip(a, b, strict=True):
        np.testing.assert_array_equal(obs_a, obs_b)
        assert (r_a, te_a, tr_a) == (r_b, te_b, tr_b)
        assert info_a.keys() == info_b.keys()
        for key, value in info_a.items():
            assert value == info_b[key] or (value != value and info_b[key] != info_b[key]), key


def test_the_env_passes_gymnasiums_checker() -> None:
    check_env(FLLWRLandingControlEnv(sim_options=SHORT), skip_render_check=True)


@pytest.mark.parametrize("case", ["vertical", "parabolic"])
def test_zero_action_is_the_one_step_landing_bit_for_bit(case: str) -> None:
    env = FLLWRLandingControlEnv()
    steps = episode(env, options={"conditions": case})
    *_, info = steps[-1]
    direct = simulate_landing(PAPER_CASES[case], BASELINE_PARAMS)
    for key, value in direct.metrics.items():
        assert info[key] == value or (value != value and info[key] != info[key]), key
    one_step = gym.make(fllwr_gym.LANDING_ENV_ID)
    one_step.reset(options={"conditions": case})
    _, reward, *_, one_info = one_step.step(np.zeros(11, np.float32))
    assert math.fsum(r for _, r, *_ in steps) == reward == steps[-1][1]
    for name in (*REWARD_TERMS, *(f"constraint_{c}" for c in CONSTRAINT_NAMES)):
        assert info[name] == one_info[name], name
    assert info["ticks"] == env.landing.max_steps + 1 and info["stop_reason"] == direct.metrics["stop_reason"]
    assert len(steps) - 1 == math.ceil(len(direct.t) / env.ticks_per_step)


def test_every_steps_reward_is_the_exact_sum_of_its_terms() -> None:
    rng = np.random.default_rng(1)
    steps = episode(
        FLLWRLandingControlEnv(sim_options=SHORT),
        lambda k: rng.uniform(-1, 1, 8).astype(np.float32),
        seed=2,
    )
    for _, reward, terminated, truncated, info in steps[1:]:
        assert reward == math.fsum(info[name] for name in REWARD_TERMS)
        assert (reward == 0.0) or terminated or truncated
    assert "constraint_torque" in steps[-1][4] and "constraint_torque" not in steps[-2][4]


def test_a_residual_changes_the_landing_and_the_window_end_truncates() -> None:
    zero = episode(FLLWRLandingControlEnv(sim_options={**SHORT, "early_stop": False}), seed=0)
    stiff = episode(
        FLLWRLandingControlEnv(sim_options={**SHORT, "early_stop": False}),
        lambda k: np.full(8, 0.5, np.float32),
        seed=0,
    )
    assert zero[-1][3] and not zero[-1][2]  # the window's end: truncated
    assert stiff[-1][4]["peak_command_torque"] != zero[-1][4]["peak_command_torque"]
    assert stiff[-1][0][-8] > zero[-1][0][-8]  # leg1's commanded stiffness


def test_the_same_seed_gives_the_same_episode_bit_for_bit() -> None:
    def run(seed):
        rng = np.random.default_rng(5)
        env = FLLWRLandingControlEnv(sim_options=SHORT)
        return episode(env, lambda k: rng.uniform(-1, 1, 8).astype(np.float32), seed=seed)

    first = run(7)
    assert_same_steps(first, run(7))
    assert not np.array_equal(first[0][0], run(8)[0][0])


def test_an_env_pickled_mid_episode_goes_on_as_the_original() -> None:
    env = FLLWRLandingControlEnv(sim_options=SHORT)
    env.reset(seed=4)
    for _ in range(5):
        env.step(np.full(8, 0.2, np.float32))
    clone = pickle.loads(pickle.dumps(env))
    for _ in range(10):
        assert_same_steps(
            [env.step(np.full(8, -0.1, np.float32))], [clone.step(np.full(8, -0.1, np.float32))]
        )


@pytest.mark.parametrize(
    ("action", "message"),
    [
        (np.zeros(7, np.float32), r"shape \(8,\)"),
        (np.array([0, 0, math.nan, 0, 0, 0, 0, 0], np.float32), r"action\[2\] \(stiffness_leg2\) .* nan"),
        (np.array([0, 1.5, 0, 0, 0, 0, 0, 0]), r"action\[1\] \(damping_leg1\) .* 1.5"),
        (["a"] * 8, "real numbers"),
    ],
)
def test_bad_actions_raise_naming_the_value(action, message) -> None:
    env = FLLWRLandingControlEnv(sim_options=SHORT)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=message):
        env.step(action)


def test_bad_arguments_raise() -> None:
    with pytest.raises(ValueError, match="agent_period"):
        FLLWRLandingControlEnv(agent_period=0.001)
    with pytest.raises(ValueError, match="agent_period"):
        FLLWRLandingControlEnv(agent_period=0.01001)
    with pytest.raises(ValueError, match="render_mode"):
        FLLWRLandingControlEnv(render_mode="human")
    env = FLLWRLandingControlEnv(sim_options=SHORT)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(8, np.float32))


def test_vector_envs_of_two() -> None:
    envs = gym.make_vec(CONTROL_ENV_ID, num_envs=2, vectorization_mode="sync", sim_options=SHORT)
    obs, _ = envs.reset(seed=3)
    assert obs.shape == (2, 64)
    ended = np.zeros(2, bool)
    for _ in range(200):
        obs, reward, terminated, truncated, _ = envs.step(np.zeros((2, 8), np.float32))
        assert np.isfinite(obs).all() and np.isfinite(reward).all()
        ended |= terminated | truncated
        if ended.all():
            break
    assert ended.all()
    envs.close()


def test_render_headless() -> None:
    """rgb_array and rgb_array_list frames, in a child with MUJOCO_GL=egl; skips where no GL context can
    be made."""
    script = (
        "import json, sys, numpy as np\n"
        "from fllwr_gym.envs.landing_control import FLLWRLandingControlEnv\n"
        "out = {}\n"
        f"env = FLLWRLandingControlEnv(render_mode='rgb_array', width=64, height=48, sim_options={SHORT!r})\n"
        "env.reset(seed=0)\n"
        "try:\n"
        "    out['before'] = env.render().shape\n"
        "except Exception as error:\n"
        "    print(error, file=sys.stderr)\n"
        "    sys.exit(3)\n"
        "env.step(np.zeros(8, np.float32))\n"
        "out['after'] = env.render().shape\n"
        "env = FLLWRLandingControlEnv(\n"
        f"    render_mode='rgb_array_list', width=64, height=48, sim_options={SHORT!r}\n"
        ")\n"
        "env.reset(seed=0)\n"
        "for _ in range(3):\n"
        "    env.step(np.zeros(8, np.float32))\n"
        "frames = env.render()\n"
        "out['list'] = [len(frames), list(frames[0].shape), float(np.std(frames[-1]))]\n"
        "out['again'] = len(env.render())\n"
        "env.close()\n"
        "print(json.dumps(out))\n"
    )
    out = run_rendering_child(script)
    assert out["before"] == [48, 64, 3] and out["after"] == [48, 64, 3]
    assert out["list"][0] == 4 and out["list"][1] == [48, 64, 3] and out["list"][2] > 5.0
    assert out["again"] == 1


@pytest.mark.parametrize("action", ["torque_residual", "torque"])
def test_the_torque_variants_pass_gymnasiums_checker(action: str) -> None:
    env = FLLWRLandingControlEnv(sim_options=SHORT, action=action)
    assert env.action_space.shape == (12,)
    assert env.action_names[:2] == ("torque_leg1_side", "torque_leg1_thigh")
    check_env(env, skip_render_check=True)


@pytest.mark.parametrize("case", ["vertical", "parabolic"])
def test_a_zero_torque_residual_is_the_controllers_landing_bit_for_bit(case: str) -> None:
    compliance = episode(FLLWRLandingControlEnv(), options={"conditions": case})
    residual = episode(
        FLLWRLandingControlEnv(action="torque_residual"),
        lambda k: np.zeros(12, np.float32),
        options={"conditions": case},
    )
    assert_same_steps(compliance, residual)


def test_a_torque_residual_moves_the_command_by_its_span() -> None:
    env = FLLWRLandingControlEnv(sim_options=SHORT, action="torque_residual")
    env.reset(seed=0)
    env.step(np.zeros(12, np.float32))
    action = np.zeros(12, np.float32)
    action[4] = 0.5  # leg2's thigh
    env.step(action)
    assert env.landing.config[0]["torque_offset"][1, 1] == 0.5 * 50.0
    assert env.landing.state[0]["command"][1, 1] != 0.0


def test_learned_torques_alone_zero_fall_and_full_the_command_is_the_action() -> None:
    env = FLLWRLandingControlEnv(action="torque")
    steps = episode(env, lambda k: np.zeros(12, np.float32), options={"conditions": "vertical"})
    info = steps[-1][4]
    assert not info["success"] and steps[-1][1] < 0.0
    assert info["peak_command_torque"] == 0.0
    env.reset(options={"conditions": "vertical"})
    env.step(np.full(12, 0.25, np.float32))
    np.testing.assert_array_equal(env.landing.state[0]["command"], np.full((4, 3), 50.0))
    assert env.observation_space.shape == FLLWRLandingControlEnv().observation_space.shape


def test_an_unknown_action_variant_raises() -> None:
    with pytest.raises(ValueError, match="action must be one of"):
        FLLWRLandingControlEnv(action="joints")
