"""The sweep and atlas tools on 001's impedance lander: one trial = one step of its env (small budgets).

The paper's torque limit (100 N·m) is out of reach at −0.4 m/s (docs/impedance_leg.md), so the tests
that need feasible sets raise it to 1000 N·m, where Case A (495 / 881 N·m, 17 mm bounce) is feasible.
"""

from __future__ import annotations

import dataclasses
import json

import gymnasium as gym
import optuna
import pytest
from optuna.trial import TrialState

import fllwr_gym  # noqa: F401 (registers the envs)
from fllwr_gym.envs.impedance_leg import PARAM_NAMES, action_to_params, params_to_action
from fllwr_gym.fllwr.params import BASELINE_PARAMS
from fllwr_gym.impedance_leg import (
    CASE_A,
    PAPER_CONDITIONS,
    Criteria,
    ImpedanceParams,
    LegParams,
    simulate_impedance_landing,
)
from fllwr_gym.impedance_leg.simulate import METRIC_KEYS
from fllwr_gym.param_sets import load_param_file
from fllwr_gym.registry import EnvOptions, get_system, impedance_space
from fllwr_gym.tuning import atlas as atlas_mod
from fllwr_gym.tuning.storage import open_storage
from fllwr_gym.tuning.sweep import (
    RunSettings,
    SweepSpec,
    feasible,
    named_constraints,
    open_study,
    optimize,
    trial_params,
)
from train import atlas as atlas_cli
from train import sweep

FAST = ["--no-progress", "--no-plots"]
LOOSE = EnvOptions(criteria=Criteria(torque_limit=1000.0))


def env_landing(conditions, params, options: EnvOptions, env_id: str = "ImpedanceLegLanding-v0"):
    """Reward and info of one fresh env episode of ``params`` on ``conditions``."""
    env = gym.make(env_id, **options.env_kwargs())
    env.reset(seed=0, options={"conditions": conditions})
    _, reward, terminated, _, info = env.step(params_to_action(params))
    assert terminated
    return reward, info


def assert_reproduces(path) -> None:
    """Every set of a sweep's file, stepped through a fresh env on the file's conditions and options,
    gives the metrics recorded with it bit for bit, and so does simulate_impedance_landing itself."""
    document = load_param_file(path)
    assert document.system == "impedance-leg" and document.params
    for params, action, recorded in zip(document.params, document.actions, document.metrics, strict=True):
        assert [float(a) for a in params_to_action(params)] == action
        _, info = env_landing(document.conditions, params, document.options)
        assert {k: recorded[k] for k in METRIC_KEYS} == {k: info[k] for k in METRIC_KEYS}
        assert (
            recorded["torque_margin"] == -info["constraint_torque"] / document.options.criteria.torque_limit
        )
        direct = simulate_impedance_landing(
            document.conditions, params, LegParams(), document.options.sim, document.options.criteria
        ).metrics
        assert {k: recorded[k] for k in METRIC_KEYS} == direct


def test_impedance_sweep_writes_sets_that_reproduce_through_the_env(tmp_path, capsys):
    journal, out = tmp_path / "j.log", tmp_path / "out"
    sweep.main(
        ["--system", "impedance-leg", "--study", "s", "--storage", str(journal), "--out", str(out),
         "--n-trials", "5", "--torque-limit", "1000", *FAST]
    )  # fmt: skip
    study = optuna.load_study(study_name="s", storage=open_storage(journal))
    trials = study.trials
    assert len(trials) == 5 and all(t.state == TrialState.COMPLETE for t in trials)
    assert trials[0].user_attrs["source"] == "base" and trials[0].params == dataclasses.asdict(CASE_A)
    # the env's action is float32: the base lands as Case A rounded through it, and that is what is recorded
    assert trial_params(study, trials[0]) == action_to_params(params_to_action(CASE_A)) != CASE_A
    for trial in trials:
        m = trial.user_attrs
        assert set(named_constraints(trial)) == {"torque", "bounce"}
        assert (
            feasible(trial)
            == m["success"]
            == (m["torque_ok"] and m["soft_landing"] and not m["failure_reason"])
        )
        assert trial.values == [m["torque_margin"], m["bounce_margin"]]
        if not m["failure_reason"]:
            assert m["torque_margin"] == pytest.approx(1.0 - m["peak_torque"] / 1000.0, abs=1e-12)
            assert m["bounce_margin"] == pytest.approx(1.0 - m["bounce_height"] / 0.8, abs=1e-12)
    assert feasible(trials[0]), "Case A: 881 N·m < 1000 N·m, 17 mm < 0.8 m"

    best = json.loads((out / "best.json").read_text())
    assert best["env"] == "ImpedanceLegLanding-v0" and best["options"]["criteria"]["torque_limit"] == 1000.0
    assert_reproduces(out / "best.json")
    assert load_param_file(out / "pareto.json").params
    assert_reproduces(out / "pareto.json")
    # resuming the study for another condition is refused, as for the FLLWR
    with pytest.raises(SystemExit) as caught:
        sweep.main(["--system", "impedance-leg", "--study", "s", "--storage", str(journal), "--out", str(out),
                    "--n-trials", "1", "--torque-limit", "1000", "--vz", "-0.8", *FAST])  # fmt: skip
    assert caught.value.code == 2 and "differs in ['conditions']" in capsys.readouterr().err


def test_paper_criteria_and_reward_objective_through_the_env(tmp_path):
    """With 001 Sec. 4's criteria Case A is infeasible at −0.4 m/s on torque only; the reward objective
    is the env's reward of the landed set, exactly."""
    spec = SweepSpec(system="impedance-leg", objective="reward")
    study = optimize(
        "r", spec, RunSettings(storage=str(tmp_path / "j.log"), sampler="random", progress=False), 3
    )
    base = study.trials[0]
    assert named_constraints(base)["torque"] == base.user_attrs["peak_torque"] - 100.0
    assert base.user_attrs["peak_torque"] > 800.0  # the knee, 881 N·m
    assert named_constraints(base)["bounce"] < 0 and not feasible(base)
    for trial in study.trials:
        reward, info = env_landing(spec.conditions, trial_params(study, trial), spec.options)
        assert trial.value == reward
        expected = {"torque": info["constraint_torque"], "bounce": info["constraint_bounce"]}
        assert named_constraints(trial) == expected


def test_impedance_atlas_over_three_velocities(tmp_path):
    out = tmp_path / "atlas"
    atlas_cli.main(
        ["--system", "impedance-leg", "--vz", "-0.2", "-0.4", "-0.8", "--n-trials", "3", "--torque-limit",
         "1000", "--storage", str(tmp_path / "j.log"), "--out", str(out), "--range-points", "3"]
    )  # fmt: skip
    atlas = json.loads((out / "atlas.json").read_text())
    assert atlas["system"] == "impedance-leg"
    assert [c["velocity"] for c in atlas["cells"]] == [-0.2, -0.4, -0.8]
    safe = [c for c in atlas["cells"] if c["params"] is not None]
    assert safe, "Case A is feasible at 1000 N·m in every cell, so each has a safe set"
    options = EnvOptions.from_dict(atlas["options"])
    for cell in safe:
        conditions = dataclasses.replace(PAPER_CONDITIONS, velocity=cell["velocity"])
        params = ImpedanceParams(**cell["params"])
        _, info = env_landing(conditions, params, options)
        assert info["success"] and info["peak_torque"] == cell["metrics"]["peak_torque"]
        assert atlas_mod.atlas_lookup(atlas, conditions) == params
    storage = open_storage(tmp_path / "j.log")
    second = optuna.load_study(study_name=atlas["cells"][1]["study"], storage=storage)
    assert second.trials[0].user_attrs["source"] == "base"
    assert any(t.user_attrs["source"].startswith("atlas/v=-0.20") for t in second.trials[1:])  # warm start
    ranges = json.loads((out / "atlas_ranges.json").read_text())
    assert len(ranges) == len(safe)
    for entry in ranges:
        params = ImpedanceParams(**next(c for c in safe if c["velocity"] == entry["velocity"])["params"])
        for row in entry["rows"]:
            conditions = dataclasses.replace(PAPER_CONDITIONS, velocity=row["velocity"])
            assert row["safe"] == env_landing(conditions, params, options)[1]["success"]
    for name in ("atlas_parameters.png", "atlas_ranges.png"):
        assert (out / name).stat().st_size > 10_000


def test_tripod_sweep_runs_through_its_env(tmp_path):
    spec = SweepSpec(system="impedance-tripod", options=LOOSE, tuned=("b_fy", "k_fy"))
    study = optimize("t", spec, RunSettings(storage=str(tmp_path / "j.log"), progress=False), 2)
    assert [t.state for t in study.trials] == [TrialState.COMPLETE] * 2
    params = trial_params(study, study.trials[1])
    assert params.m_fx == params.m_fy == action_to_params(params_to_action(CASE_A)).m_fx  # untuned: base
    _, info = env_landing(spec.conditions, params, LOOSE, "ImpedanceTripodLanding-v0")
    assert study.trials[1].user_attrs["peak_torque"] == info["peak_torque"]


def test_bad_impedance_specs_are_refused(tmp_path):
    with pytest.raises(ValueError, match="ImpedanceParams"):
        SweepSpec(system="impedance-leg", base=BASELINE_PARAMS)
    with pytest.raises(ValueError, match="system"):
        SweepSpec(system="lander")
    with pytest.raises(ValueError, match="tuned"):
        SweepSpec(system="impedance-leg", tuned=("k0",))
    space = impedance_space(PARAM_NAMES, CASE_A)
    with pytest.raises(ValueError, match="k_fy"):
        space.from_values({"k_fy": 2.0e4})  # above the env's 1e4 N/m
    with pytest.raises(ValueError, match="b_fx"):
        open_study("o", SweepSpec(system="impedance-leg"), open_storage(tmp_path / "j.log"),
                   warm_start=[(dataclasses.replace(CASE_A, b_fx=0.5), "file")])  # fmt: skip
    assert get_system("impedance-leg").tuning.axis_values(PAPER_CONDITIONS) == {
        "velocity": -0.4,
        "gravity": 1.0e-3,
        "ground_stiffness": 1.0e4,
    }


def test_robustness_with_a_varied_parameter_is_fig3(tmp_path, capsys):
    """``atlas_robustness --vary k_fy`` (001 Fig. 3): Case A lands softly at −1.6 m/s with k_fy = 8 N/m
    and not with 1000 N/m (a stiffer virtual spring absorbs less); each row is its env landing."""
    from train import atlas_robustness

    out = tmp_path / "rob"
    atlas_robustness.main(
        ["--system", "impedance-leg", "--case", "A", "--vary", "k_fy", "--values", "8", "1000",
         "--vz", "-1.6", "-0.4", "--out", str(out)]
    )  # fmt: skip
    document = json.loads((out / "robustness.json").read_text())
    soft = {entry["label"]: entry["soft"] for entry in document["summary"]}
    assert soft == {"k_fy = 8": [[-1.6, -0.4]], "k_fy = 1000": [[-0.4, -0.4]]}
    for label, rows in document["rows"].items():
        params = dataclasses.replace(CASE_A, k_fy=float(label.split("= ")[1]))
        for row in rows:
            conditions = dataclasses.replace(PAPER_CONDITIONS, velocity=row["velocity"])
            _, info = env_landing(conditions, params, EnvOptions())
            assert row["safe"] == info["success"] and row["bounce_height"] == info["bounce_height"]
    assert (out / "robustness.png").stat().st_size > 10_000
    with pytest.raises(SystemExit) as caught:
        atlas_robustness.main(
            ["--system", "impedance-leg", "--case", "A", "--vary", "k_fy", "--out", str(out)]
        )
    assert caught.value.code == 2 and "--vary and --values go together" in capsys.readouterr().err
