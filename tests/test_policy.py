"""SB3 policies (train.policy, fllwr_gym.policy, evaluate.compare_methods): smoke train → save → reload →
evaluate, resume, bit-identical retraining from a seed, and clear errors for bad model files."""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path

import numpy as np
import optuna
import pytest

from evaluate import compare_methods
from fllwr_gym.command_line import build_parser
from fllwr_gym.errors import UsageError
from fllwr_gym.fllwr.objectives import RewardWeights, landing_reward, total_reward
from fllwr_gym.fllwr.params import BASELINE_PARAMS, PAPER_CASES, ComplianceParams
from fllwr_gym.fllwr.simulation.batch import simulate_landings
from fllwr_gym.fllwr.simulation.simulate import SimulationOptions, simulate_landing
from fllwr_gym.param_sets import params_to_dict
from fllwr_gym.policy import (
    FixedConditions,
    PolicyLoadError,
    atlas_transitions,
    env_kwargs_from_json,
    heldout_conditions,
    load_condition_set,
    load_policy,
    make_env,
    policy_params,
)
from fllwr_gym.tuning.storage import open_storage
from fllwr_gym.tuning.sweep.results import trial_params
from train import atlas as atlas_cli
from train import policy as train_policy

# Short landings (0.3 s after touchdown) over a narrow distribution keep each landing ~20-40 ms.
RANGES = ("vertical_velocity=-2.6:-1.6", "horizontal_velocity=0:0.4", "payload=80:140")


def tiny_args(out: Path, **changes) -> train_policy.Args:
    args = train_policy.Args(
        total_timesteps=120,
        seed=3,
        n_envs=1,
        vec_env="dummy",
        ranges=RANGES,
        duration=0.3,
        n_heldout=4,
        eval_freq=60,
        checkpoint_freq=60,
        learning_starts=40,
        batch_size=32,
        net_arch=(32, 32),
        progress=False,
        out=out,
    )
    return dataclasses.replace(args, **changes)


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("sac")
    train_policy.train(tiny_args(out, total_timesteps=200))
    return out


def test_out_defaults_per_algorithm():
    """TD3 (or PPO) does not write into SAC's folder; a resumed run stays in its own."""
    assert train_policy.out_of(train_policy.Args()) == Path("runs/policy/sac")
    assert train_policy.out_of(train_policy.Args(algo="TD3")) == Path("runs/policy/td3")
    assert train_policy.out_of(train_policy.Args(algo="PPO")) == Path("runs/policy/ppo")
    resume = Path("elsewhere/run/checkpoints/ckpt_60_steps.zip")
    assert train_policy.out_of(train_policy.Args(algo="TD3", resume=resume)) == Path("elsewhere/run")
    assert train_policy.out_of(train_policy.Args(algo="TD3", out=Path("x"))) == Path("x")


def test_prints_heldout_results_and_logs_to_tensorboard(tmp_path, capsys):
    pytest.importorskip("tensorboard", reason="tensorboard is not installed (the tensorboard extra)")
    out = tmp_path / "tb"
    train_policy.train(tiny_args(out, total_timesteps=60, checkpoint_freq=0, tensorboard=True))
    printed = capsys.readouterr().out
    evaluations = np.load(out / "eval" / "evaluations.npz")
    assert evaluations["timesteps"].tolist() == [60]
    reward = evaluations["results"].mean()
    assert "held-out evaluations (4 landings each, deterministic policy):" in printed
    assert f"      60 landings: mean reward {reward:.4f}, success " in printed
    assert "<- best_model.zip" in printed and f"tensorboard --logdir {out}" in printed
    assert list(out.glob("events.out.tfevents.*")), sorted(p.name for p in out.iterdir())


def test_help_documents_every_flag():
    text = build_parser(train_policy.Args).format_help()
    for f in dataclasses.fields(train_policy.Args):
        assert "--" + f.name.replace("_", "-") in text
    assert "SAC" in text and "PPO" in text and "TD3" in text


def test_smoke_train_save_reload_evaluate(trained, tmp_path, capsys):
    config = json.loads((trained / "config.json").read_text())
    assert config["algorithm"] == "SAC" and config["runs"][-1]["to_timesteps"] == 200
    assert config["run"]["versions"]["stable-baselines3"] and config["run"]["versions"]["torch"]
    assert config["env"]["condition_ranges"]["payload"] == [80.0, 140.0]
    assert config["observation_names"] == ["vertical_velocity", "horizontal_velocity", "payload"]
    for name in ("model.zip", "best_model.zip", "heldout.json", "eval/evaluations.npz"):
        assert (trained / name).is_file(), name
    assert sorted(p.name for p in (trained / "checkpoints").glob("ckpt_*_steps.zip")) == [
        "ckpt_120_steps.zip",
        "ckpt_180_steps.zip",
        "ckpt_60_steps.zip",
    ]
    evaluations = np.load(trained / "eval" / "evaluations.npz")
    assert evaluations["results"].shape == (3, 4)  # 3 evaluations × every held-out condition once

    policy = load_policy(trained / "model.zip")
    heldout = load_condition_set(trained / "heldout.json")
    params = policy_params(policy, heldout)
    assert len(params) == 4 and all(isinstance(p, ComplianceParams) for p in params)
    assert params[0] != BASELINE_PARAMS  # trained away from the zero action
    # the same as the env would simulate for the policy's action
    env = make_env(env_kwargs_from_json(config["env"]))
    obs = env.conditions_to_observation(heldout[0])
    action, _ = policy.model.predict(obs, deterministic=True)
    assert params[0] == env.action_to_params(np.clip(action, -1, 1))
    result = simulate_landing(heldout[0], params[0], options=policy.sim_options)
    assert np.isfinite(result.metrics["torque_margin"])

    atlas = {  # one safe cell holding the baseline: both atlas methods must land exactly as the baseline
        "system": "fllwr",
        "axes": {"vertical_velocity": [-2.1], "horizontal_velocity": [0.0], "payload": [140.0]},
        "tuned": list(env.parameter_space.names),
        "cells": [
            {"vertical_velocity": -2.1, "horizontal_velocity": 0.0, "payload": 140.0,
             "params": params_to_dict(BASELINE_PARAMS)}
        ],
    }  # fmt: skip
    (tmp_path / "atlas.json").write_text(json.dumps(atlas))
    cmp = compare_methods.Args(
        heldout=trained / "heldout.json",
        policy=trained / "model.zip",
        atlas=tmp_path / "atlas.json",
        optimum_trials=3,
        optimum_max=1,
        n_workers=1,
        out=tmp_path / "cmp",
    )
    capsys.readouterr()
    summary = {s["method"]: s for s in compare_methods.compare(cmp)}
    progress = capsys.readouterr().err  # the bars say what runs and how far it is
    assert "optimum: 1 studies of 3 trials: 100%" in progress and "landings of 5 methods: 100%" in progress
    assert set(summary) == set(compare_methods.METHODS)
    assert summary["optimum"]["n"] == 1 and summary["baseline"]["n"] == 4
    for method in ("atlas-nearest", "atlas-interp"):
        same = {k: v for k, v in summary[method].items() if k != "method"}
        assert same == {k: v for k, v in summary["baseline"].items() if k != "method"}
    document = json.loads((tmp_path / "cmp" / "summary.json").read_text())
    policy_rows = [r for r in document["landings"] if r["method"] == "policy"]
    assert [r["params"] for r in policy_rows] == [params_to_dict(p) for p in params]
    with (tmp_path / "cmp" / "summary.csv").open() as f:
        assert [r["method"] for r in csv.DictReader(f)] == list(compare_methods.METHODS)
    assert (tmp_path / "cmp" / "margins_vs_vz.png").stat().st_size > 10_000


def test_resume_continues_from_a_checkpoint(trained, tmp_path):
    args = tiny_args(
        tmp_path / "resumed",
        total_timesteps=240,
        resume=trained / "checkpoints" / "ckpt_180_steps.zip",
        eval_freq=0,
    )
    train_policy.train(args)
    config = json.loads((tmp_path / "resumed" / "config.json").read_text())
    assert config["runs"][-1]["from_timesteps"] == 180 and config["runs"][-1]["to_timesteps"] == 240
    assert config["env"] == json.loads((trained / "config.json").read_text())["env"]
    assert load_policy(tmp_path / "resumed" / "model.zip").model.num_timesteps == 240
    with pytest.raises(UsageError, match="trained with 1 envs; resume with --n-envs 1, not 2"):
        train_policy.train(dataclasses.replace(args, n_envs=2, out=tmp_path / "other"))


def test_same_seed_same_policy(tmp_path):
    def run(name: str, seed: int) -> list[dict[str, float]]:
        out = tmp_path / name
        train_policy.train(
            tiny_args(out, seed=seed, total_timesteps=64, eval_freq=0, checkpoint_freq=0, learning_starts=24)
        )
        policy = load_policy(out / "model.zip")
        return [params_to_dict(p) for p in policy_params(policy, load_condition_set(out / "heldout.json"))]

    first, again, other = run("a", 5), run("b", 5), run("c", 6)
    assert first == again  # bit-identical floats
    assert first != other


def test_a_ppo_model_and_its_checkpoints_load(tmp_path):
    """PPO's policy class is SB3's common ActorCriticPolicy (not in a ppo module): still recognised."""
    out = tmp_path / "ppo"
    args = tiny_args(
        out, algo="PPO", total_timesteps=16, n_steps=8, batch_size=8, eval_freq=0, checkpoint_freq=8
    )
    train_policy.train(dataclasses.replace(args, initial_checkpoint=True))
    for path in (
        out / "model.zip",
        out / "checkpoints" / "ckpt_0_steps.zip",
        out / "checkpoints" / "ckpt_8_steps.zip",
    ):
        policy = load_policy(path)
        assert isinstance(
            policy.params(policy.env.sample_conditions(np.random.default_rng(0))), ComplianceParams
        )
    again = tmp_path / "again"  # the initial checkpoint changes nothing of the run
    train_policy.train(dataclasses.replace(args, out=again))
    heldout = load_condition_set(out / "heldout.json")
    mine, theirs = (policy_params(load_policy(o / "model.zip"), heldout) for o in (out, again))
    assert [params_to_dict(p) for p in mine] == [params_to_dict(p) for p in theirs]


def test_heldout_set_is_seeded_and_fixed_conditions_cycle():
    kwargs = {"condition_ranges": train_policy.parse_ranges(RANGES)}
    a, b = heldout_conditions(kwargs, 5, 7), heldout_conditions(kwargs, 5, 7)
    assert a == b and heldout_conditions(kwargs, 5, 8) != a
    env = FixedConditions(make_env(kwargs), a[:3])
    seen = [env.reset()[1]["condition_vertical_velocity"] for _ in range(4)]
    assert seen == [c.vertical_velocity for c in (a[0], a[1], a[2], a[0])]
    with pytest.raises(ValueError, match="FIELD=LOW:HIGH"):
        train_policy.parse_ranges(("payload=80-140",))


def test_corrupt_and_mismatched_model_files(trained, tmp_path):
    model = trained / "model.zip"
    bad = tmp_path / "corrupt" / "model.zip"
    bad.parent.mkdir()
    (bad.parent / "config.json").write_text((trained / "config.json").read_text())
    bad.write_bytes(b"not a zip archive at all")
    with pytest.raises(PolicyLoadError, match="not a readable Stable-Baselines3 model archive"):
        load_policy(bad)
    bad.write_bytes(model.read_bytes()[: model.stat().st_size // 2])  # truncated
    with pytest.raises(PolicyLoadError, match="not a readable Stable-Baselines3 model archive"):
        load_policy(bad)
    with pytest.raises(PolicyLoadError, match="no model file"):
        load_policy(tmp_path / "missing.zip")
    with pytest.raises(PolicyLoadError, match="holds a SAC model, not PPO"):
        load_policy(model, algorithm="PPO")
    # other observed conditions (the env's default 9) and another tuned subset
    with pytest.raises(PolicyLoadError, match=r"observation_space .*shape=\(3,\).*shape=\(9,\)"):
        load_policy(model, env_kwargs={})
    ranges = train_policy.parse_ranges(RANGES)
    with pytest.raises(PolicyLoadError, match=r"action_space .*the env tunes \['k0', 'b2'\]"):
        load_policy(model, env_kwargs={"condition_ranges": ranges, "tuned": ("k0", "b2")})
    loaded = load_policy(model).model  # an SB3 model in memory with the wrong env
    with pytest.raises(PolicyLoadError, match="observation_space"):
        policy_params(loaded, "vertical")


def test_atlas_interpolation_between_safe_cells():
    low = dataclasses.replace(BASELINE_PARAMS, k0=100.0, compression=-0.1)
    high = dataclasses.replace(BASELINE_PARAMS, k0=400.0, compression=-0.3)
    cell = {"horizontal_velocity": 0.0, "payload": 140.0}
    atlas = {
        "system": "fllwr",
        "axes": {"vertical_velocity": [-1.0, -2.0, -3.0], "horizontal_velocity": [0.0], "payload": [140.0]},
        "tuned": ["k0", "compression"],
        "cells": [
            {**cell, "vertical_velocity": -1.0, "params": params_to_dict(low)},
            {**cell, "vertical_velocity": -2.0, "params": None},  # no safe set: not interpolated from
            {**cell, "vertical_velocity": -3.0, "params": params_to_dict(high)},
        ],
    }
    conditions = dataclasses.replace(PAPER_CASES["vertical"], vertical_velocity=-1.5, payload=140.0)
    mid = compare_methods.atlas_interpolated(atlas, conditions)  # box [-2, -1]: only -1 is safe
    assert mid == low
    atlas["cells"][1]["params"] = params_to_dict(high)
    mid = compare_methods.atlas_interpolated(atlas, conditions)  # halfway between -1 (low) and -2 (high)
    assert mid.k0 == pytest.approx(200.0, rel=1e-12)  # log-scaled: geometric mean
    assert mid.compression == pytest.approx(-0.2, rel=1e-12)  # linear: arithmetic mean
    assert compare_methods.atlas_lookup(atlas, conditions) in (low, high)
    far = dataclasses.replace(conditions, vertical_velocity=-0.5)  # outside the grid: the end cell
    assert compare_methods.atlas_interpolated(atlas, far) == low


def test_a_damaged_config_is_a_policy_load_error_naming_it(trained, tmp_path):
    """An empty, truncated or ill-typed config.json raised JSONDecodeError, AttributeError or TypeError."""
    good = json.loads((trained / "config.json").read_text())
    text = (trained / "config.json").read_text()

    def env_with(**changes):
        return json.dumps({**good, "env": {**good["env"], **changes}})

    damaged = {
        "empty": "",
        "truncated": text[: len(text) // 2],
        "list": "[]",
        "algorithm": json.dumps({**good, "algorithm": 3}),
        "env-string": json.dumps({**good, "env": "abc"}),
        "tuned-string": env_with(tuned="k0"),
        "base-null": env_with(base_params={**good["env"]["base_params"], "k0": None}),
        "base-partial": env_with(base_params={"k0": 100.0}),
        "ranges-string": env_with(condition_ranges={"payload": "x"}),
        "ranges-text": env_with(condition_ranges={"payload": ["80", "140"]}),
        "options-bool": env_with(sim_options={**good["env"]["sim_options"], "early_stop": "no"}),
        "weights-unknown": env_with(reward_weights={"w": 1.0}),
        "weights-null": env_with(reward_weights={**good["env"]["reward_weights"], "failure": None}),
    }
    for name, content in damaged.items():
        folder = tmp_path / name
        folder.mkdir()
        (folder / "model.zip").write_bytes((trained / "model.zip").read_bytes())
        (folder / "config.json").write_text(content)
        with pytest.raises(PolicyLoadError) as caught:
            load_policy(folder / "model.zip")
        assert str(folder / "config.json") in str(caught.value), (name, str(caught.value))


def test_worst_torque_column_is_the_commanded_margin_so_saturation_shows():
    """A saturated landing delivers exactly the 200 N·m limit (margin 0 %); the table's worst torque column
    is the commanded peak's margin, 1 − τ_cmd / 200 N·m, negative by how far it asked for more."""
    options = compare_methods.SimulationOptions(duration_after_touchdown=0.5)
    slope = dataclasses.replace(PAPER_CASES["vertical"], slope=0.15)
    landed = simulate_landings([PAPER_CASES["vertical"], slope], options=options, n_workers=1)
    safe, saturated = (compare_methods._row(landing.metrics) for landing in landed)
    assert saturated["failure_reason"] == "torque_saturated" and saturated["torque_margin"] == 0.0
    assert saturated["command_torque_margin"] == pytest.approx(1 - saturated["peak_command_torque"] / 200.0)
    assert saturated["command_torque_margin"] < 0.0
    assert safe["command_torque_margin"] == pytest.approx(safe["torque_margin"])
    summary = compare_methods.summarise("baseline", [safe, saturated])
    assert summary["command_torque_margin_worst"] == saturated["command_torque_margin"]
    table = compare_methods.markdown_table([summary])
    assert "| commanded torque m. worst |" in table
    assert f"| {100 * saturated['command_torque_margin']:.1f} % |" in table


def test_margins_plot_draws_failures_as_failures(tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    saved: list[Figure] = []
    monkeypatch.setattr(Figure, "savefig", lambda self, *args, **kwargs: saved.append(self))
    rows = [
        dict(method="baseline", vertical_velocity=vz, success=ok, torque_margin=tm, height_margin=hm)
        for vz, ok, tm, hm in ((-1.5, True, 0.2, 0.5), (-2.5, False, 0.0, 0.9))
    ]
    compare_methods.plot_margins(rows, tmp_path / "margins_vs_vz.png")
    (figure,) = saved
    torque, height = figure.axes
    assert (torque.get_ylabel(), height.get_ylabel()) == ("torque margin [%]", "height margin [%]")
    assert torque.get_xlabel() == height.get_xlabel() == "descent speed |v_z| at touchdown [m/s]"
    assert "baseline: failed (stopped early)" in torque.get_legend_handles_labels()[1]
    (points,) = height.collections  # the failed landing's height margin is left out
    assert points.get_offsets().tolist() == [[1.5 - 0.012 / 2, 50.0]]
    assert "1 failed landings left out" in height.get_title()


def test_the_shipped_policy_loads_and_gives_parameters_without_training():
    """models/sac-fllwr: loaded by name, its spaces those of the env it names, a deterministic parameter
    set per condition inside the parameter box, its recorded held-out success what its config says."""
    from fllwr_gym.policy import PRETRAINED, load_policy, policy_params

    assert PRETRAINED.is_file()
    assert PRETRAINED.stat().st_size < 5_000_000  # "a few MB at most"
    policy = load_policy("pretrained")
    assert policy.path == PRETRAINED
    config = json.loads((PRETRAINED.parent / "config.json").read_text())
    assert config["run"]["git"]["commit"] and config["total_timesteps"] == 12000
    params = policy_params(policy, [PAPER_CASES["vertical"], PAPER_CASES["parabolic"]])
    assert all(isinstance(p, ComplianceParams) for p in params)
    assert params[0] != params[1]  # the condition reaches the parameters
    assert policy_params(policy, PAPER_CASES["vertical"]) == params[0]  # deterministic
    space = policy.env.parameter_space
    for p in params:
        for name in space.names:
            low, high, _ = space.bounds(name)
            assert low <= getattr(p, name) <= high


@pytest.fixture(scope="module")
def tiny_atlas(tmp_path_factory) -> Path:
    """A two-cell atlas of 0.3 s landings inside RANGES (2 trials each: the baseline and one sampled)."""
    out = tmp_path_factory.mktemp("atlas")
    atlas_cli.main(
        ["--vz", "-1.8", "-2.4", "--vx", "0.2", "--payload", "120", "--n-trials", "2", "--duration", "0.3",
         "--storage", str(out / "journal.log"), "--out", str(out), "--range-points", "3", "--no-progress"]
    )  # fmt: skip
    return out / "atlas.json"


def test_atlas_transitions_are_the_env_rewards_of_the_atlas_landings(tiny_atlas):
    atlas = json.loads(tiny_atlas.read_text())
    weights = RewardWeights(clearance=2.0, weakest=1.5)
    env = make_env(env_kwargs_from_json(train_policy.env_kwargs_to_json(
        {**train_policy.env_kwargs_of(tiny_args(Path("unused"))), "reward_weights": weights}
    )))  # fmt: skip
    transitions = atlas_transitions(tiny_atlas, env)
    storage = open_storage(atlas["storage"])
    i = 0
    for cell in atlas["cells"]:
        study = optuna.load_study(study_name=cell["study"], storage=storage)
        conditions = dataclasses.replace(
            PAPER_CASES["vertical"], vertical_velocity=cell["vertical_velocity"], horizontal_velocity=0.2,
            payload=120.0,
        )  # fmt: skip
        for trial in study.trials:
            params = trial_params(study, trial)
            landed = simulate_landing(conditions, params, options=env.sim_options)  # the landing, again
            expected = total_reward(landing_reward(landed.metrics, weights))
            assert transitions.rewards[i] == expected  # bit for bit: the recorded metrics are the landing's
            np.testing.assert_array_equal(
                transitions.observations[i], env.conditions_to_observation(conditions)
            )
            np.testing.assert_array_equal(transitions.actions[i], env.params_to_action(params))
            i += 1
    assert i == len(transitions.rewards) == 4
    other = make_env(env_kwargs_from_json(train_policy.env_kwargs_to_json(
        {**train_policy.env_kwargs_of(tiny_args(Path("unused"))), "sim_options": SimulationOptions()}
    )))  # fmt: skip
    with pytest.raises(ValueError, match="options"):
        atlas_transitions(tiny_atlas, other)  # its landings were 0.3 s ones: not this env's


def test_prefill_puts_the_atlas_landings_in_the_replay_buffer(tiny_atlas, tmp_path):
    out = tmp_path / "prefilled"
    train_policy.train(
        tiny_args(
            out, total_timesteps=30, eval_freq=0, checkpoint_freq=0, learning_starts=10, prefill=tiny_atlas
        )
    )
    config = json.loads((out / "config.json").read_text())
    assert config["prefill"] == {"atlas": str(tiny_atlas), "landings": 4, "of": 4}
    model = load_policy(out / "model.zip").model
    env = make_env(env_kwargs_from_json(config["env"]))
    buffer = train_policy.algorithm_class("SAC")(
        "MlpPolicy", env, seed=0, device="cpu", buffer_size=64
    ).replay_buffer
    assert buffer.size() == 0 and model.num_timesteps == 30  # prefilled landings are not env steps
    sac = train_policy.algorithm_class("SAC")("MlpPolicy", env, seed=0, device="cpu", buffer_size=64)
    train_policy.prefill_replay_buffer(sac, tiny_atlas, config["env"])
    transitions = atlas_transitions(tiny_atlas, env)
    assert sac.replay_buffer.size() == 4
    np.testing.assert_array_equal(sac.replay_buffer.observations[:4, 0], transitions.observations)
    np.testing.assert_array_equal(sac.replay_buffer.actions[:4, 0], transitions.actions)
    np.testing.assert_array_equal(sac.replay_buffer.rewards[:4, 0], transitions.rewards.astype(np.float32))
    assert sac.replay_buffer.dones[:4, 0].all()
    with pytest.raises(UsageError, match="--prefill"):
        train_policy.train(tiny_args(tmp_path / "ppo", algo="PPO", prefill=tiny_atlas))
