"""FLLWRLanding-v0: API checks, determinism (in and across processes), reward/constraints, the paper
presets against simulate_landing, bad input, vector envs, pickling and headless rendering.

Landings run 0.1 s after touchdown (``FAST``) except where a test compares the full paper landings."""

from __future__ import annotations

import json
import math
import os
import pickle
import re
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import SubprocVecEnv

import fllwr_gym
from fllwr_gym.envs.landing import DEFAULT_CONDITION_RANGES, FLLWRLandingEnv, condition_values
from fllwr_gym.fllwr.objectives import CONSTRAINT_NAMES, REWARD_TERMS, landing_constraints
from fllwr_gym.fllwr.params import BASELINE_PARAMS, PAPER_CASES, DescentConditions
from fllwr_gym.fllwr.simulation.simulate import SimulationOptions, simulate_landing

FAST = {"duration_after_touchdown": 0.1, "early_stop": False}
SUBSET = {
    "tuned": ("k0", "b2", "compression"),
    "condition_ranges": {"vertical_velocity": (-3.0, -1.0), "payload": (100.0, 140.0)},
}
ROOT = Path(__file__).resolve().parents[1]
ACTION = np.linspace(-0.3, 0.4, 11, dtype=np.float32)


def run(env: gym.Env, seed: int, action: np.ndarray) -> tuple:
    obs, info0 = env.reset(seed=seed)
    out = env.step(action)
    return obs, info0, *out


def assert_same(a: tuple, b: tuple) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and np.array_equal(x, y)
        else:
            assert type(x) is type(y) and x == y


@pytest.mark.parametrize("kwargs", [{}, SUBSET], ids=["default", "subset"])
def test_check_env_passes_without_warnings(kwargs: dict) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(FLLWRLandingEnv(sim_options=FAST, **kwargs), skip_render_check=True)
        sb3_check_env(FLLWRLandingEnv(sim_options=FAST, **kwargs), warn=True)
    env = FLLWRLandingEnv(**kwargs)
    assert env.action_space.shape == (len(kwargs.get("tuned", fllwr_gym.DEFAULT_TUNED)),)
    assert env.observation_space.shape == (len(kwargs.get("condition_ranges", DEFAULT_CONDITION_RANGES)),)


def test_registered_after_import() -> None:
    env = gym.make("FLLWRLanding-v0", sim_options=FAST)
    assert isinstance(env.unwrapped, FLLWRLandingEnv)
    obs, _ = env.reset(seed=1)
    _, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs) and terminated and not truncated
    assert math.isfinite(reward) and "failure_reason" in info
    env.close()


def test_same_seed_same_landing_and_across_processes() -> None:
    a, b = FLLWRLandingEnv(sim_options=FAST), FLLWRLandingEnv(sim_options=FAST)
    first = run(a, 123, ACTION)
    assert_same(first, run(b, 123, ACTION))
    assert_same(first, run(a, 123, ACTION))  # the same env again
    assert not np.array_equal(first[0], run(a, 124, ACTION)[0])
    # A fresh interpreter that never imported fllwr_gym: make by "module:id" and land the same.
    script = (
        "import pickle, sys, numpy as np, gymnasium as gym\n"
        f"env = gym.make('fllwr_gym:FLLWRLanding-v0', sim_options={FAST!r}).unwrapped\n"
        "obs, info0 = env.reset(seed=123)\n"
        f"out = env.step(np.array({ACTION.tolist()!r}, dtype=np.float32))\n"
        "sys.stdout.buffer.write(pickle.dumps((obs, info0, *out)))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, check=True, cwd=ROOT, timeout=120
    )
    assert_same(first, pickle.loads(done.stdout))


def test_reward_terms_sum_to_the_reward_and_constraints_are_reported() -> None:
    env = FLLWRLandingEnv(sim_options=FAST)
    for seed in (0, 1, 2):
        env.reset(seed=seed)
        _, reward, _, _, info = env.step(env.action_space.sample())
        terms = [info[k] for k in REWARD_TERMS]
        assert reward == math.fsum(terms)
        assert sorted(k for k in info if k.startswith("reward_")) == sorted(REWARD_TERMS)
        metrics = {
            k: info[k]
            for k in (
                "peak_command_torque",
                "height_margin",
                "bounce_height",
                "max_roll_deg",
                "max_pitch_deg",
                "peak_joint_speed",
                "settle_excess",
                "success",
                "failure_reason",
            )
        }
        assert {f"constraint_{k}": v for k, v in landing_constraints(metrics).items()} == {
            f"constraint_{k}": info[f"constraint_{k}"] for k in CONSTRAINT_NAMES
        }
        feasible = all(info[f"constraint_{k}"] <= 0.0 for k in CONSTRAINT_NAMES)
        assert feasible == info["success"]


@pytest.mark.parametrize("case", sorted(PAPER_CASES))
def test_paper_presets_through_the_env_match_simulate_landing(case: str) -> None:
    env = FLLWRLandingEnv()  # default options: the full reproduction landing
    obs, info0 = env.reset(options={"conditions": case})
    assert np.array_equal(obs, env.conditions_to_observation(PAPER_CASES[case]))
    conditions = {f"condition_{k}": v for k, v in condition_values(PAPER_CASES[case]).items()}
    assert info0 == {**conditions, "unobserved_changes": {}}  # the presets differ in observed fields only
    action = env.params_to_action(BASELINE_PARAMS)
    _, reward, terminated, truncated, info = env.step(action)
    direct = simulate_landing(PAPER_CASES[case], BASELINE_PARAMS, options=SimulationOptions())
    assert terminated and not truncated
    assert {k: info[k] for k in direct.metrics} == direct.metrics  # every metric, bit for bit
    assert {k: info[f"param_{k}"] for k in env.parameter_space.names} == env.parameter_space.values(
        BASELINE_PARAMS
    )
    assert info["success"] and reward > 0.0


def test_baseline_action_round_trips_exactly() -> None:
    env = FLLWRLandingEnv(**SUBSET)
    action = env.params_to_action(BASELINE_PARAMS)
    assert action.dtype == np.float32 and np.array_equal(action, np.zeros(3, np.float32))
    assert env.action_to_params(action) == BASELINE_PARAMS
    assert env.action_space.contains(action)


@pytest.mark.parametrize(
    ("value", "index", "match"),
    [
        (np.nan, 3, r"action\[3\] \(b2\) must be finite"),
        (np.inf, 0, r"action\[0\] \(k0\) must be finite"),
        (-np.inf, 10, r"action\[10\] \(compression_duration\) must be finite"),
        (1.5, 9, r"action\[9\] \(compression\) must lie in \[-1, 1\]"),
    ],
)
def test_bad_action_raises_naming_the_component(value: float, index: int, match: str) -> None:
    env = FLLWRLandingEnv(sim_options=FAST)
    env.reset(seed=0)
    action = np.zeros(11, np.float32)
    action[index] = value
    with pytest.raises(ValueError, match=match):
        env.step(action)


def test_wrong_shape_raises() -> None:
    env = FLLWRLandingEnv(sim_options=FAST)
    env.reset(seed=0)
    for action in (np.zeros(10), np.zeros((1, 11)), 0.0):
        with pytest.raises(ValueError, match="shape"):
            env.step(action)


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"stiffness": 1.0}, TypeError, "stiffness"),
        ({"tuned": ("k0", "kx")}, ValueError, "'kx'"),
        ({"param_ranges": {"k0": (1.0, 1e5)}}, ValueError, "admissible"),
        ({"condition_ranges": {"speed": (0.0, 1.0)}}, ValueError, "'speed'"),
        ({"condition_ranges": {"payload": (140.0, 40.0)}}, ValueError, "payload"),
        ({"condition_ranges": {"vertical_velocity": (-9.0, -1.0)}}, ValueError, "vertical_velocity"),
        ({"condition_ranges": {"payload": (0.0, math.nan)}}, ValueError, "payload"),
        ({"condition_ranges": {}}, ValueError, "at least one"),
        ({"base_conditions": "orbital"}, ValueError, "orbital"),
        ({"sim_options": {"start": "touchdown", "dt": 1.0}}, ValueError, "'dt'"),
        ({"sim_options": {"duration_after_touchdown": -1.0}}, ValueError, "duration_after_touchdown"),
        ({"render_mode": "ansi"}, ValueError, "render_mode"),
        ({"width": 0}, ValueError, "width"),
        ({"camera": "top"}, ValueError, "camera"),
    ],
)
def test_bad_constructor_arguments_raise(kwargs: dict, error: type, match: str) -> None:
    with pytest.raises(error, match=match):
        FLLWRLandingEnv(**kwargs)
    with pytest.raises(error, match=match), warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*not in the possible render_modes")  # gym.make's own note
        gym.make("FLLWRLanding-v0", **kwargs)


def test_reset_conditions_presets_dicts_and_ranges() -> None:
    env = FLLWRLandingEnv(sim_options=FAST)
    _, info = env.reset(options={"conditions": "parabolic"})
    assert env.conditions == PAPER_CASES["parabolic"] and info["condition_horizontal_velocity"] == 0.4
    env.reset(options={"conditions": {"payload": 70.0, "roll": 0.05}})
    assert env.conditions == DescentConditions(payload=70.0, roll=0.05)
    env.reset(options={"conditions": DescentConditions(gravity=3.7)})  # unobserved field: any value
    with pytest.raises(ValueError, match=r"payload = 200\.0 lies outside"):
        env.reset(options={"conditions": {"payload": 200.0}})
    with pytest.raises(ValueError, match="mass"):
        env.reset(options={"conditions": {"mass": 1.0}})
    with pytest.raises(ValueError, match="lunar"):
        env.reset(options={"conditions": "lunar"})
    with pytest.raises(ValueError, match="seed_offset"):
        env.reset(options={"seed_offset": 1})
    # Drawn conditions stay inside the ranges; foot_offsets is one range observed per leg.
    ranges = {"foot_offsets": (0.0, 0.05), "ground_stiffness": (1e4, 1e6), "gravity": (1.633, 1.633)}
    env = FLLWRLandingEnv(sim_options=FAST, condition_ranges=ranges)
    assert env.observation_names == (
        "gravity",
        "ground_stiffness",
        *(f"foot_offset_{i}" for i in range(1, 5)),
    )
    stiffness = []
    for seed in range(200):
        obs, info = env.reset(seed=seed)
        assert env.observation_space.contains(obs) and obs[0] == 0.0
        assert all(0.0 <= x <= 0.05 for x in env.conditions.foot_offsets)
        stiffness.append(info["condition_ground_stiffness"])
    # log-uniform over two decades: about half the draws below the geometric mid-point 1e5
    assert 70 < sum(s < 1e5 for s in stiffness) < 130


def test_diverging_landing_is_a_terminated_failure(explicit_ground) -> None:
    ranges = {"ground_stiffness": (1e4, 1e7), "ground_damping": (1e3, 1e6)}
    env = FLLWRLandingEnv(sim_options=FAST, condition_ranges=ranges)
    env.reset(options={"conditions": {"ground_stiffness": 1e7, "ground_damping": 1e6}})
    obs, reward, terminated, truncated, info = env.step(np.zeros(11, np.float32))
    assert terminated and not truncated and env.observation_space.contains(obs)
    assert info["failure_reason"] == "diverged" and not info["success"]
    assert info["constraint_failure"] == 1.0 and info["reward_failure"] == -4.0
    assert all(math.isfinite(v) for v in info.values() if isinstance(v, float)) and math.isfinite(reward)


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_make_vec_matches_single_envs(mode: str) -> None:
    envs = gym.make_vec("FLLWRLanding-v0", num_envs=2, vectorization_mode=mode, sim_options=FAST)
    obs, _ = envs.reset(seed=[5, 6])
    actions = np.stack([ACTION, -ACTION])
    _, rewards, terminated, truncated, infos = envs.step(actions)
    envs.close()
    assert terminated.all() and not truncated.any()
    for i, seed in enumerate((5, 6)):
        single = run(FLLWRLandingEnv(sim_options=FAST), seed, actions[i])
        assert np.array_equal(obs[i], single[0]) and rewards[i] == single[3]
        assert infos["peak_torque"][i] == single[6]["peak_torque"]
        assert infos["failure_reason"][i] == single[6]["failure_reason"]


def test_sb3_subproc_vec_env() -> None:
    venv = make_vec_env(
        FLLWRLandingEnv, n_envs=2, seed=3, vec_env_cls=SubprocVecEnv, env_kwargs={"sim_options": FAST}
    )
    obs = venv.reset()
    _, rewards, dones, infos = venv.step(np.stack([ACTION, ACTION]))
    venv.close()
    assert obs.shape == (2, 9) and obs.dtype == np.float32 and dones.all()
    for rank in range(2):
        single = run(FLLWRLandingEnv(sim_options=FAST), 3 + rank, ACTION)
        assert np.array_equal(obs[rank], single[0])
        assert rewards[rank] == single[3]
        assert infos[rank]["min_body_height"] == single[6]["min_body_height"]


def test_pickled_env_lands_the_same() -> None:
    env = FLLWRLandingEnv(sim_options=FAST, **SUBSET)
    env.reset(seed=9)
    first = env.step(np.full(3, 0.2, np.float32))
    clone = pickle.loads(pickle.dumps(env))
    assert clone.conditions == env.conditions and clone.last_result is not None
    assert_same(first, clone.step(np.full(3, 0.2, np.float32)))


def run_rendering_child(script: str) -> dict:
    """Run ``script`` in a child with MUJOCO_GL=egl (mujoco picks its GL backend at import) and return the
    JSON of its last line; skip where the child exits 3, its sign that no GL context can be made."""
    environ = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, cwd=ROOT, env=environ, timeout=300
    )
    if done.returncode == 3:
        pytest.skip(f"no OpenGL context: {done.stderr.strip()[-200:]}")
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_render_headless(tmp_path: Path) -> None:
    """The documented command renders a PNG and a GIF; the env's render modes give frames. Runs in a child
    with MUJOCO_GL=egl (mujoco picks its GL backend at import); skips where no GL context can be made."""
    script = (
        "import json, sys, numpy as np\n"
        "from evaluate.render_landing import main\n"
        f"code = main(['--out', {str(tmp_path)!r}, '--duration', '0.2', '--case', 'vertical'])\n"
        "if code: sys.exit(code)\n"
        "from fllwr_gym.envs.landing import FLLWRLandingEnv\n"
        "out = {}\n"
        f"env = FLLWRLandingEnv(render_mode='rgb_array', width=64, height=48, sim_options={FAST!r})\n"
        "env.reset(seed=0)\n"
        "out['before'] = env.render().shape\n"
        "env.step(np.zeros(11, np.float32))\n"
        "out['after'] = env.render().shape\n"
        f"env = FLLWRLandingEnv(render_mode='rgb_array_list', width=64, height=48, sim_options={FAST!r})\n"
        "env.reset(seed=0)\n"
        "env.step(np.zeros(11, np.float32))\n"
        "frames = env.render()\n"
        "out['list'] = [len(frames), list(frames[0].shape), float(np.std(frames[-1]))]\n"
        "out['again'] = len(env.render())\n"
        "out['ticks'] = len(env.last_result.t)\n"
        "env.close()\n"
        "print(json.dumps(out))\n"
    )
    out = run_rendering_child(script)
    assert out["before"] == [48, 64, 3] and out["after"] == [48, 64, 3]
    # Ticks from 0.25 ms to ~0.1015 s at 30 frames per simulated second: 0, 1/30, 2/30, 3/30 s and the last.
    assert out["list"][0] == 5 and out["list"][1] == [48, 64, 3] and out["list"][2] > 5.0
    assert out["again"] == 1  # the landing's frames are handed out once; then the current state
    from PIL import Image

    png = Image.open(tmp_path / "landing_vertical.png")
    assert png.size == (320, 240) and np.asarray(png).std() > 5.0
    gif = Image.open(tmp_path / "landing_vertical.gif")
    assert gif.n_frames >= 4 and gif.size == (320, 240)


def test_make_vec_same_step_autoreset_lands_on_every_step() -> None:
    """One-step episodes: with AutoresetMode.SAME_STEP (as documented) every vector step is a landing, the
    returned observation is the next condition's and info["final_info"] the landing's; with Gymnasium's
    default NEXT_STEP every second step is a reset with reward 0."""
    actions = np.zeros((2, 11), np.float32)

    def run(mode: gym.vector.AutoresetMode) -> tuple[list[np.ndarray], list[dict]]:
        envs = gym.make_vec(
            "FLLWRLanding-v0",
            num_envs=2,
            vectorization_mode="sync",
            vector_kwargs={"autoreset_mode": mode},
            sim_options=FAST,
        )
        envs.reset(seed=0)
        steps = [envs.step(actions) for _ in range(4)]
        envs.close()
        return [s[1] for s in steps], steps

    next_rewards, _ = run(gym.vector.AutoresetMode.NEXT_STEP)
    assert np.all(next_rewards[1] == 0.0) and np.all(next_rewards[3] == 0.0)
    same_rewards, steps = run(gym.vector.AutoresetMode.SAME_STEP)
    assert all(np.all(r != 0.0) for r in same_rewards)
    np.testing.assert_array_equal(same_rewards[:2], [next_rewards[0], next_rewards[2]])  # same landings
    for k, (obs, reward, terminated, truncated, info) in enumerate(steps):
        assert terminated.all() and not truncated.any()
        final = info["final_info"]
        terms = sum(final[name] for name in REWARD_TERMS)  # the landing's reward terms
        np.testing.assert_allclose(terms, reward, rtol=0.0, atol=1e-12)
        if k + 1 < len(steps):  # the observation returned is the condition of the next landing
            assert not np.array_equal(obs, info["final_obs"])


def test_readme_env_snippet_prints_what_the_readme_shows():
    """The README's ``FLLWRLanding-v0`` snippet runs (seeded) and prints exactly the block shown under it."""
    root = Path(__file__).resolve().parent.parent
    text = (root / "README.md").read_text()
    section = text[text.index("## The environment `FLLWRLanding-v0`") :]
    match = re.search(r"```python\n(.*?)```\n\nprints[^\n]*\n\n```\n(.*?)```", section, re.DOTALL)
    assert match, "the env snippet and its printed output are missing from the README section"
    run = subprocess.run(
        [sys.executable, "-c", match.group(1)], capture_output=True, text=True, check=True, cwd=root
    )
    assert run.stdout == match.group(2)


def test_docstring_tables_are_generated_from_the_space_and_ranges() -> None:
    """The action and observation tables of the env's docstring are those of ParameterSpace and the
    default condition ranges (so k0's base is BASELINE_PARAMS.k0, not a stale copy)."""
    from fllwr_gym.envs.landing import action_table, observation_table
    from fllwr_gym.fllwr.system import FllwrSystem

    doc = FLLWRLandingEnv.__doc__ or ""
    space = FllwrSystem().space(fllwr_gym.DEFAULT_TUNED, BASELINE_PARAMS)
    assert action_table(space) in doc
    assert observation_table(FllwrSystem().condition_space(DEFAULT_CONDITION_RANGES)) in doc
    assert f"| {BASELINE_PARAMS.k0:g} |" in doc and "1187.14" not in doc
    for name in fllwr_gym.DEFAULT_TUNED:
        assert f"`{name}`" in doc


def test_fault_ranges_are_added_to_the_default_ranges_and_descent_ranges_replace_them() -> None:
    faults = {"faults.latency": (0.0, 0.005)}
    env = FLLWRLandingEnv(sim_options=FAST, condition_ranges=faults)
    assert env.observation_names == (*DEFAULT_CONDITION_RANGES, "faults.latency")
    draws = [env.reset(seed=seed)[1] for seed in range(4)]
    for name in ("condition_vertical_velocity", "condition_payload", "condition_faults.latency"):
        assert len({info[name] for info in draws}) == 4, name  # v_z still varies, and the latency
    descent = FLLWRLandingEnv(sim_options=FAST, condition_ranges={"payload": (0.0, 140.0), **faults})
    assert descent.observation_names == ("payload", "faults.latency")  # as given: only those vary
    assert {descent.reset(seed=s)[1]["condition_vertical_velocity"] for s in range(4)} == {-2.1}
    combined = FLLWRLandingEnv(
        sim_options=FAST, condition_ranges={**DEFAULT_CONDITION_RANGES, "slope": (0, 0.1)}
    )
    assert set(combined.observation_names) == {*DEFAULT_CONDITION_RANGES, "slope"}
    doc = " ".join((FLLWRLandingEnv.__doc__ or "").split())
    assert "Fault fields alone are added to the default ranges" in doc
    assert '{**DEFAULT_CONDITION_RANGES, "slope": (0.0, 0.1)}' in doc
