"""The "no safe set" answer: the policy's feasibility estimate (its critic's value through a logistic
map fitted on its own landings), contextual BO's (the GP's probability that the reward beats the gap
between failures and successes), and the scores of evaluate.feasibility."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import optuna
import pytest
from optuna.distributions import FloatDistribution

from evaluate import feasibility as job
from fllwr_gym.fllwr.objectives import RewardWeights, reward_bounds
from fllwr_gym.fllwr.params import PAPER_CASES
from fllwr_gym.policy import (
    FeasibilityModel,
    LandingPolicy,
    calibrate_feasibility,
    critic_values,
    fit_feasibility,
    load_policy,
    policy_params,
    policy_verdict,
)
from fllwr_gym.tuning.contextual import fit_model
from train import contextual_bo


def test_the_logistic_map_follows_the_outcomes():
    rng = np.random.default_rng(0)
    values = rng.normal(0.0, 2.0, 400)
    successes = rng.uniform(size=400) < 1.0 / (1.0 + np.exp(-(1.5 * values - 0.5)))
    model = fit_feasibility(values, successes)
    assert model.n == 400 and model.successes == int(successes.sum())
    assert model.slope == pytest.approx(1.5, rel=0.25) and model.intercept == pytest.approx(-0.5, abs=0.3)
    assert FeasibilityModel.from_dict(model.to_dict()) == model
    separated = fit_feasibility([-2.0, -1.0, 1.0, 2.0], [False, False, True, True])  # finite slope
    assert np.isfinite(separated.slope) and separated.probability([3.0])[0] > 0.99
    with pytest.raises(ValueError, match="no map to fit"):
        fit_feasibility([0.0, 1.0], [True, True])


def test_the_shipped_policy_answers_its_sets_with_p_safe():
    policy = load_policy("pretrained")
    conditions = [PAPER_CASES["vertical"], PAPER_CASES["parabolic"]]
    values = critic_values(policy, conditions)
    assert values.shape == (2,) and np.all(np.isfinite(values))
    model = calibrate_feasibility(policy, n=16, seed=5)
    assert model.n == 16 and 0 < model.successes < 16
    params, p_safe = policy_verdict(policy, conditions, model)
    assert params == policy_params(policy, conditions)  # the same sets as without the estimate
    assert np.all((p_safe >= 0.0) & (p_safe <= 1.0))
    # the slope is not observed: the policy's estimate cannot see it (the hidden-context split)
    sloped = dataclasses.replace(PAPER_CASES["vertical"], slope=0.15)
    assert policy_verdict(policy, [sloped], model)[1][0] == pytest.approx(p_safe[0], abs=1e-6)


def test_a_ppo_policy_uses_its_value_function():
    from stable_baselines3 import PPO

    env_policy = load_policy("pretrained")
    model = PPO("MlpPolicy", env_policy.env, n_steps=8, batch_size=8, seed=0, device="cpu")
    policy = LandingPolicy(model=model, env_kwargs={}, config={})
    assert critic_values(policy, [PAPER_CASES["vertical"]]).shape == (1,)


def test_scores_and_auroc():
    s = job.scores([True, True, False, False], [True, False, True, False])
    assert (s["precision"], s["recall"], s["positives"], s["n"]) == (0.5, 0.5, 2, 4)
    assert job.scores([False], [False])["precision"] is None
    assert job.auroc([0.9, 0.8, 0.1], [True, True, False]) == 1.0
    assert job.auroc([0.5, 0.5], [True, False]) == 0.5 and job.auroc([1.0], [True]) is None


def test_contextual_bo_returns_the_probability_that_its_set_is_safe():
    weights = RewardWeights(clearance=2.0)
    threshold = contextual_bo.safe_reward(weights)
    bounds = reward_bounds(weights)
    assert bounds["failure"][1] < threshold < bounds["success"][0]
    space = {"c": FloatDistribution(-1.0, 1.0), "x": FloatDistribution(-1.0, 1.0)}
    rng = np.random.default_rng(0)
    trials = []
    for c, x in rng.uniform(-1.0, 1.0, (40, 2)):
        value = 1.0 if c < 0.0 else -4.0  # safe where c < 0, whatever x
        trials.append(optuna.trial.create_trial(params={"c": c, "x": x}, distributions=space, value=value))
    study = optuna.create_study(direction="maximize")
    study.add_trials(trials)
    model = fit_model(study, ["c"])
    _, p_safe = model.recommend_with_feasibility({"c": -0.7}, -1.5)
    _, p_fail = model.recommend_with_feasibility({"c": 0.7}, -1.5)
    assert p_safe > 0.9 and p_fail < 0.1


def test_the_job_prints_and_writes_the_scores(tmp_path, capsys):
    out = tmp_path / "feasibility"
    argv = ["--n-conditions", "3", "--optimum-trials", "3", "--n-calibration", "20", "--no-progress"]
    job.main([*argv, "--hidden", "slope=0.05:0.2", "--out", str(out)])
    printed = capsys.readouterr().out
    assert "the optimum (no feasible trial)" in printed and "AUROC" in printed
    document = json.loads((out / "feasibility.json").read_text())
    assert document["split"] == "hidden" and len(document["conditions"]) == 3
    assert all(0.05 <= c["conditions"]["slope"] <= 0.2 for c in document["conditions"])
    assert document["against_optimum"]["n"] == 3 and document["calibration"]["n"] == 20
